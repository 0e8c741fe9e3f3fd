"""The figures of the paper's replication (``longjump_ocp.paper``): alpha_opt against v0 of the
readings (Figs. 5 and 7), distance against alpha0 for the Fig. 6 designs, and Fig. 7 by
optimisation and sweeps. They are drawn from the data the paper's layer hands them (its targets,
titles and results): this module does not import the paper."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .labels import label, short, unit
from .study import ENDING_COLOR
from .style import LEGEND_SIZE, WIDE_FIGSIZE, panel_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Fig. 7's variants: their legend text and marker (the paper's: + spring-mass, o muscle, x with
#: force-length); other variants are named by their name, with squares.
FIG7_LABELS = {"spring_mass": "spring-mass (+)", "muscle": "muscle model (o)",
               "force_length": "with force-length (x)"}
FIG7_MARKERS = {"spring_mass": "+", "muscle": "o", "force_length": "x"}


def alpha_opt_figure(curves: list[tuple[str, str, object, tuple[str, str, str]]],
                     band: tuple[float, float, str], alpha_range: tuple[float, float]) -> Figure:
    """alpha_opt against v0 of each of ``curves`` ``(legend text, gid, StudyResult, (colour, line
    style, marker))``, over the paper's ``band`` ``(low, high, unit)`` of alpha_opt; ``alpha_range``
    is the studies' alpha0 grid [deg], said in the title."""
    low, high, band_unit = band
    fig = panel_figure(WIDE_FIGSIZE)
    ax = fig.add_subplot()
    ax.axhspan(low, high, color="0.9", label=f"paper: {low:g}–{high:g}{band_unit}")
    for text, gid, res, (color, ls, marker) in curves:
        y = [e["y"] for e in res.alpha_opt]
        a = [e["alpha_opt"] for e in res.alpha_opt]
        ax.plot(y, a, color=color, linestyle=ls, marker=marker, markerfacecolor="white", label=text, gid=gid)
    ax.set(xlabel=label("touchdown.speed"), ylabel=label("alpha_opt"),
           title=f"α_opt against v0 (Figs. 5 and 7; v0,y = 0; grid {alpha_range[0]:g}–{alpha_range[1]:g}°)")
    ax.legend(fontsize=LEGEND_SIZE)
    return fig


def fig6_figure(panels: list[tuple[str, object]], reading: str) -> Figure:
    """Distance against alpha0 for each design of Figs. 6A-C, alpha_opt marked: ``panels`` are
    ``(letter, StudyResult)``, or ``(letter, text)`` saying why a design was not computed;
    ``reading`` names the reading (``default reading (λ = 1.4)``), said once, above the panels."""
    fig = panel_figure((15, 4.5))
    axes = fig.subplots(1, len(panels))
    for ax, (letter, res) in zip(np.atleast_1d(axes), panels, strict=True):
        if isinstance(res, str):
            ax.axis("off")
            ax.text(0.5, 0.5, f"not computed: {res}", ha="center", transform=ax.transAxes)
            ax.set_title(f"Fig. 6{letter}")
            continue
        key = res.study.y.key
        shown = unit(key)
        shown = "" if shown in ("", "-") else f" {shown}"
        xs = np.asarray(res.study.x.values)
        for j, (yv, e) in enumerate(zip(res.study.y.values, res.alpha_opt, strict=True)):
            color = f"C{j}"
            ax.plot(xs, res.results["distance"][j], color=color, label=f"{short(key)} = {yv:g}{shown}",
                    gid=f"{key} = {yv:g}")
            if math.isfinite(e["alpha_opt"]):
                ax.plot([e["alpha_opt"]], [e["distance"]], "o", color=color, markerfacecolor="white")
        ax.set(xlabel=label(res.study.x.key), ylabel=label("distance"), title=f"Fig. 6{letter}: {label(key)}")
        ax.legend(fontsize="x-small")
    fig.suptitle(f"Jumping distance against the angle of attack, α_opt marked: {reading}")
    return fig


def fig7_figure(data: dict) -> Figure:
    """alpha_opt against v0 of every variant of ``data`` (as ``paper.fig7.run_fig7`` gives it):
    optimisation (lines with the variant's marker) and sweep (large open squares drawn on top: the
    two agree within a few tenths of a degree, so a line for the sweep would hide under the
    optimisation's). Where a variant's optimal take-off ending changes between two speeds, a
    dotted line of its colour marks it (gid ``"<variant> ending change"``)."""
    fig = panel_figure(WIDE_FIGSIZE)
    ax = fig.subplots()
    for variant, d in data.items():
        v = np.array(d["speeds"], dtype=float)
        opt = np.array([np.nan if a is None else a for a in d["optimisation"]], dtype=float)
        line, = ax.plot(v, opt, "-", marker=FIG7_MARKERS.get(variant, "s"),
                        label=FIG7_LABELS.get(variant, variant), gid=f"{variant} optimisation")
        ax.plot(v, np.array(d["sweep"], dtype=float), linestyle="none", marker="s", ms=9, mfc="none",
                mew=1.0, color=line.get_color(), zorder=3, gid=f"{variant} sweep")
        _mark_endings(ax, v, d.get("ending"), line.get_color(), variant)
    ax.set_xlabel(label("touchdown.speed"))
    ax.set_ylabel(label("alpha_opt"))
    ax.set_title("Fig. 7: α_opt against v0 (lines: optimisation; open squares: sweep)")
    ax.plot([], [], linestyle="none", marker="s", ms=9, mfc="none", color="0.3", label="sweep (batch kernel)")
    if any((line.get_gid() or "").endswith("ending change") for line in ax.lines):
        ax.plot([], [], color=ENDING_COLOR, linestyle=":", label="take-off ending changes")
    ax.legend(fontsize=LEGEND_SIZE)
    ax.grid(alpha=0.3)
    return fig


def _mark_endings(ax, speeds, endings, color: str, variant: str) -> None:
    """A dotted line of ``color`` halfway between two speeds whose optima end differently (None:
    no optimum there, not counted)."""
    if not endings:
        return
    known = [(float(s), e) for s, e in zip(speeds, endings, strict=True) if e]
    for (s0, e0), (s1, e1) in zip(known, known[1:], strict=False):
        if e0 != e1:
            ax.axvline(0.5 * (s0 + s1), color=color, linestyle=":", linewidth=1.0,
                       gid=f"{variant} ending change")


__all__ = ["FIG7_LABELS", "FIG7_MARKERS", "alpha_opt_figure", "fig6_figure", "fig7_figure"]
