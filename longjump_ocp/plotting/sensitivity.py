"""The figure of the sensitivity report (:mod:`longjump_ocp.sensitivity_report`): the tornado chart
of the elasticities, each bar with its value written at its end."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..sensitivity import ranking
from .labels import label, tick
from .style import REPORT_DPI, panel_figure, save_as, sign_colors, value_labels, widen_for_values, zero_line

if TYPE_CHECKING:
    from pathlib import Path

    from matplotlib.figure import Figure

TOP = 14  #: at most this many keys, the largest |elasticity| first
ELASTICITY = "elasticity d ln y / d ln p [% per %]"  #: the x axis: % change of y per % change of p


def tornado(doc: dict, top: int = TOP) -> Figure:
    """The elasticities of ``doc`` (a sensitivity report's document: ``quantity``, ``at`` and
    ``elasticity`` by config key), largest |d ln y / d ln p| at the top, each key named by its
    name and symbol and each bar by its value (gid ``"value <i>"``, i from 0 at the bottom)."""
    items = ranking(doc, top)[::-1]
    fig = panel_figure((7.5, 0.4 * len(items) + 1.5))
    ax = fig.subplots()
    values = [v for _, v in items]
    bars = ax.barh(range(len(items)), values, color=sign_colors(values), gid="elasticity")
    value_labels(ax, bars, values, "{:+.3f}")
    widen_for_values(ax, values)
    ax.set_yticks(range(len(items)), [tick(k) for k, _ in items], fontsize="small")
    zero_line(ax, vertical=True)
    ax.set_xlabel(ELASTICITY)
    ax.set_title(f"{label(doc['quantity'])}: {doc['at'].replace('_', ' ')}")
    return fig


def save_tornado(doc: dict, folder: str | Path, fmt: str = "png") -> list[Path]:
    """The report's figure, ``tornado.<fmt>``, into ``folder``."""
    return [save_as(tornado(doc), folder, "tornado", fmt, REPORT_DPI)]


__all__ = ["ELASTICITY", "save_tornado", "tornado"]
