"""The replication's figures: the Fig. 2 jump of each reading, alpha_opt against v0 (Figs. 5 and 7),
distance against alpha0 for the Fig. 6 designs, and the studies' contour plots with their results.
They are drawn by :mod:`longjump_ocp.plotting` from the data gathered here."""

from __future__ import annotations

from pathlib import Path

from ..plotting import jump, study, style
from ..plotting import paper as paper_plots
from ..studies import StudyResult
from . import targets as T
from .cases import ALPHA_START, ALPHA_STOP, READING_TITLES, READINGS, Data, first_line

#: The studies saved under studies/<reading>/<stage>/.
STUDY_STAGES = ("fig5", "fig6a", "fig6b", "fig6c", "fig7_fl", "one_at_a_time")
#: The curves of :func:`alpha_opt_figure`: (reading, stage) and their colour, line style and marker.
ALPHA_OPT_CURVES = {("default", "fig5"): ("black", "-", "o"), ("literal_pe", "fig5"): ("tab:red", "-", "s"),
                    ("default", "fig7_fl"): ("black", "--", "x"),
                    ("literal_pe", "fig7_fl"): ("tab:red", "--", "x")}


def alpha_opt_figure(data: dict[str, Data]):
    """alpha_opt against v0 of the muscle model without and with force-length, both readings, over
    the paper's band."""
    band = T.TARGETS["fig5.alpha_opt_above_6"]
    curves = []
    for (reading, stage), style_ in ALPHA_OPT_CURVES.items():
        res = data[reading].values.get(stage)
        if isinstance(res, StudyResult):
            what = "muscle model" if stage == "fig5" else "with force–length"
            curves.append((f"{what}, {READING_TITLES[reading]}", f"{reading} {stage}", res, style_))
    return paper_plots.alpha_opt_figure(curves, (band.low, band.high, band.unit), (ALPHA_START, ALPHA_STOP))


def fig6_figure(d: Data, reading: str):
    """Distance against alpha0 for each design of Figs. 6A-C, alpha_opt marked."""
    panels = []
    for stage in ("fig6a", "fig6b", "fig6c"):
        res = d.values.get(stage)
        panels.append((stage[-1].upper(), res if isinstance(res, StudyResult) else first_line(res)))
    return paper_plots.fig6_figure(panels, READING_TITLES[reading])


def write_figures(out: Path, data: dict[str, Data]) -> list[Path]:
    """Every figure and study result of the replication into ``out``; returns the files written."""
    paths: list[Path] = []
    for reading, folder in (("default", "fig2"), ("literal_pe", "fig2_literal_pe")):
        res = data[reading].values.get("fig2")
        if hasattr(res, "series"):
            paths += jump.save_figures(res, out / folder)
    paths.append(style.save_as(alpha_opt_figure(data), out, "alpha_opt_vs_v0", dpi=style.REPORT_DPI))
    for reading in READINGS:
        paths.append(style.save_as(fig6_figure(data[reading], reading), out, f"fig6_distance_{reading}",
                                   dpi=style.REPORT_DPI))
    for reading in READINGS:
        for stage in STUDY_STAGES:
            res = data[reading].values.get(stage)
            if not isinstance(res, StudyResult):
                continue
            folder = out / "studies" / reading / stage
            folder.mkdir(parents=True)
            if res.study.kind == "grid":
                paths.append(style.save_as(study.contour(res, "distance"), folder, "distance",
                                           dpi=style.REPORT_DPI))
            # Its own manifest, written after the figure so that it lists it: StudyResult.load reads
            # the sub-folder on its own.
            res.write(folder)
    return paths
