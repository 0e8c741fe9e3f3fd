"""The figure of a continuation (:mod:`longjump_ocp.ocp.continuation_result`): the decisions and
the distance against the continued key."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .labels import label
from .style import LEGEND_SIZE, SINGLE_FIGSIZE, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def continuation_figure(key: str, rows: list[dict], decisions: list[str]) -> Figure:
    """The decisions (one panel each) and the distance (collocation, and IDAS re-simulated)
    against the continued ``key``, every axis labelled by name, symbol and unit; values without an
    optimum are marked with a red cross on the distance panel's axis, each panel drawn only where
    there are numbers. ``rows``: ``ContinuationResult.rows()``."""
    panels = len(decisions) + 1
    height = 1.0 + 2.0 * panels  # [inches]: 2 per panel, and fixed room for the labels and title
    fig = new_figure(figsize=(SINGLE_FIGSIZE[0], height))
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.6 / height, top=1 - 0.4 / height, hspace=0.3)
    axes = fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    kept = [r["decision"] is not None for r in rows]
    xs = [r[key] for r, k in zip(rows, kept, strict=True) if k]
    for ax, name in zip(axes, decisions, strict=False):
        ax.plot(xs, [r["decision"][name] for r, k in zip(rows, kept, strict=True) if k], marker="o",
                color="tab:blue", gid=name)
        ax.set_ylabel(label(name), fontsize="small")
    ax = axes[-1]
    lines = (("distance", "-o", "black", "collocation"),
             ("resimulated_distance", "--", "tab:orange", "IDAS re-simulated"))
    for field, style, color, text in lines:
        ax.plot(xs, [r[field] for r, k in zip(rows, kept, strict=True) if k], style, label=text, gid=field,
                color=color)
    failed = [(r[key], r["status"]) for r in rows if r["status"] != "optimal"]
    if failed:
        ax.plot([v for v, _ in failed], [0] * len(failed), linestyle="none", marker="x", color="tab:red",
                markersize=9, clip_on=False, transform=ax.get_xaxis_transform(), gid="not optimal",
                label="not optimal: " + ", ".join(sorted({s for _, s in failed})))
    ax.set(xlabel=label(key), ylabel=label("distance"))
    ax.legend(fontsize=LEGEND_SIZE)
    optimal = sum(r["status"] == "optimal" for r in rows)
    axes[0].set_title(f"Continuation over the {label(key)}: {optimal} of {len(rows)} optimal")
    return fig


__all__ = ["continuation_figure"]


def continuation_figures(res, folder, fmt: str = "png") -> list:
    """``continuation.<fmt>`` of a :class:`~longjump_ocp.ocp.ContinuationResult` into ``folder``
    (:func:`continuation_figure` of its rows)."""
    from .style import save_as

    return [save_as(continuation_figure(res.key, res.rows(), res.decisions), folder, "continuation", fmt)]
