"""The replication's figures: the Fig. 2 jump of each reading, alpha_opt against v0 (Figs. 5 and 7),
distance against alpha0 for the Fig. 6 designs, and the studies' contour plots with their results."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from .. import study_plots
from ..plots import new_figure, save_figures
from ..studies import StudyResult
from . import targets as T
from .cases import ALPHA_START, ALPHA_STOP, READING_TITLES, READINGS, Data, first_line

#: The studies saved under studies/<reading>/<stage>/.
STUDY_STAGES = ("fig5", "fig6a", "fig6b", "fig6c", "fig7_fl", "one_at_a_time")


def alpha_opt_figure(data: dict[str, Data]) -> Figure:
    """alpha_opt against v0 of the muscle model without and with force-length, both readings, over
    the paper's band."""
    band = T.TARGETS["fig5.alpha_opt_above_6"]
    fig = new_figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    ax.axhspan(band.low, band.high, color="0.9", label=f"paper: {band.low:g}–{band.high:g}{band.unit}")
    styles = {("default", "fig5"): ("black", "-", "o"), ("literal_pe", "fig5"): ("tab:red", "-", "s"),
              ("default", "fig7_fl"): ("black", "--", "x"), ("literal_pe", "fig7_fl"): ("tab:red", "--", "x")}
    for (reading, stage), (color, ls, marker) in styles.items():
        res = data[reading].values.get(stage)
        if not isinstance(res, StudyResult):
            continue
        y = [e["y"] for e in res.alpha_opt]
        a = [e["alpha_opt"] for e in res.alpha_opt]
        what = "muscle model" if stage == "fig5" else "with force–length"
        ax.plot(y, a, color=color, linestyle=ls, marker=marker, markerfacecolor="white",
                label=f"{what}, {READING_TITLES[reading]}", gid=f"{reading} {stage}")
    ax.set(xlabel="approach speed v0 [m/s]", ylabel="optimal angle of attack α_opt [deg]",
           title=f"α_opt against v0 (Figs. 5 and 7; v0,y = 0; grid {ALPHA_START:g}–{ALPHA_STOP:g}°)")
    ax.legend(fontsize="small")
    return fig


def fig6_figure(d: Data, reading: str) -> Figure:
    """Distance against alpha0 for each design of Figs. 6A-C, alpha_opt marked."""
    fig = new_figure(figsize=(15, 4.5), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, (stage, label, unit) in zip(axes, (("fig6a", "m_MTC", " kg"), ("fig6b", "R_A", ""),
                                               ("fig6c", "R_ℓ", "")), strict=True):
        res = d.values.get(stage)
        if not isinstance(res, StudyResult):
            ax.text(0.5, 0.5, f"not computed: {first_line(res)}", ha="center", transform=ax.transAxes)
            continue
        xs = np.asarray(res.study.x.values)
        colors = [f"C{i}" for i in range(len(res.study.y.values))]
        for j, (yv, e) in enumerate(zip(res.study.y.values, res.alpha_opt, strict=True)):
            ax.plot(xs, res.results["distance"][j], color=colors[j], label=f"{label} = {yv:g}{unit}")
            if math.isfinite(e["alpha_opt"]):
                ax.plot([e["alpha_opt"]], [e["distance"]], "o", color=colors[j], markerfacecolor="white")
        ax.set(xlabel="angle of attack α0 [deg]", ylabel="jumping distance [m]",
               title=f"Fig. 6{stage[-1].upper()}: {label} ({READING_TITLES[reading]})")
        ax.legend(fontsize="x-small")
    return fig


def write_figures(out: Path, data: dict[str, Data]) -> list[Path]:
    """Every figure and study result of the replication into ``out``; returns the files written."""
    paths: list[Path] = []
    for reading, folder in (("default", "fig2"), ("literal_pe", "fig2_literal_pe")):
        res = data[reading].values.get("fig2")
        if hasattr(res, "series"):
            paths += save_figures(res, out / folder)

    def save(fig: Figure, path: Path) -> None:
        fig.savefig(path, dpi=120)
        fig.clear()
        paths.append(path)

    save(alpha_opt_figure(data), out / "alpha_opt_vs_v0.png")
    for reading in READINGS:
        save(fig6_figure(data[reading], reading), out / f"fig6_distance_{reading}.png")
    for reading in READINGS:
        for stage in STUDY_STAGES:
            res = data[reading].values.get(stage)
            if not isinstance(res, StudyResult):
                continue
            folder = out / "studies" / reading / stage
            folder.mkdir(parents=True)
            if res.study.kind == "grid":
                save(study_plots.contour(res, "distance"), folder / "distance.png")
            # Its own manifest, written after the figure so that it lists it: StudyResult.load reads
            # the sub-folder on its own.
            res.write(folder)
    return paths
