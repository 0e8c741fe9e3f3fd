"""Every kind of result folder, declared in one table: its manifest kind, the module that writes and
reads it, its loader, and how its figures are drawn from what was read.

A result folder (see :mod:`.folders`) names its kind in its manifest. :func:`load` reads any
folder with its own kind's loader (every file checked against the manifest, then against each
other) and gives the result the command that wrote it returned; ``longjump-ocp plot DIR`` draws a
folder's figures from that result (:mod:`.redraw`). The table is explicit, so that nothing is
declared by importing a module: a kind's module is imported only when a folder of that kind is
read. Every folder holds its ``config.yaml`` (``longjump-ocp COMMAND DIR/config.yaml`` runs it
again), except a Fig. 7 folder written from data alone (``save_fig7(data, folder)``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from . import folders
from .folders import ResultFolderError


@dataclass(frozen=True)
class Kind:
    """One kind of result folder."""

    name: str  #: the manifest's ``kind``
    module: str  #: the module that writes and reads it
    load: str  #: its loader in ``module`` (``folder -> result``; a dotted name for a classmethod)
    #: how its figures are drawn: ``"method"`` (the result's ``draw_figures(out, fmt)``), a function
    #: ``(result, out, fmt) -> [paths]`` as ``"module:name"`` (``":name"``: in ``module``), or None
    #: (the kind has no figures)
    draw: str | None
    what: str  #: what the folder holds, in a few words

    def loader(self):
        """The loader (the module imported now)."""
        target = importlib.import_module(self.module)
        for part in self.load.split("."):
            target = getattr(target, part)
        return target

    def drawer(self):
        """``(result, out, fmt) -> [paths]``, or None for a kind without figures."""
        if self.draw is None:
            return None
        if self.draw == "method":
            return lambda result, out, fmt: result.draw_figures(out, fmt)
        module, _, name = self.draw.partition(":")
        return getattr(importlib.import_module(module or self.module), name)


#: Every kind of result folder, by manifest kind.
KINDS: dict[str, Kind] = {k.name: k for k in (
    Kind("simulation", "longjump_ocp.results", "SimulationResult.load", "method",
         "one simulated take-off (simulate)"),
    Kind("optimization", "longjump_ocp.ocp.solution", "OptimizationResult.load", "method",
         "an optimum, of one problem or of several scenarios (optimize)"),
    Kind("continuation", "longjump_ocp.ocp.continuation_result", "ContinuationResult.load", "method",
         "optima along a parameter (optimize with a continuation)"),
    Kind("study", "longjump_ocp.studies.result", "StudyResult.load",
         "longjump_ocp.plotting.study:save_study_figures",
         "a grid or one-at-a-time study (sweep)"),
    Kind("design", "longjump_ocp.studies.result", "load_dataset", None,
         "a factorial or sampled design's dataset (sweep)"),
    Kind("sensitivity", "longjump_ocp.sensitivity_report", "load_report", ":draw_figures",
         "a gradient sensitivity report (sensitivity)"),
    Kind("gsa", "longjump_ocp.gsa_report", "load_gsa_report", ":draw_figures",
         "a global sensitivity report (gsa)"),
    Kind("fit", "longjump_ocp.fit.folder", "load", "method", "a fit of an athlete (fit)"),
    Kind("fig7", "longjump_ocp.paper.fig7", "load", ":draw_figures", "the paper's Fig. 7 (fig7)"),
    Kind("replication", "longjump_ocp.paper.replicate", "load", None,
         "the replication report of the paper (replicate)"),
)}


def kind_of(folder: str | Path) -> Kind:
    """The :class:`Kind` of the result folder ``folder`` (its manifest read, not yet verified);
    ResultFolderError for a folder that is none, or of a kind this version does not know."""
    name = folders.read_manifest(folder).get("kind")
    if name not in KINDS:
        raise ResultFolderError(folder, f"holds a result of kind {name!r}; this version reads "
                                f"{', '.join(KINDS)}", folders.MANIFEST)
    return KINDS[name]


def load(folder: str | Path):
    """The result of any result folder, read and verified by its own kind's loader (a
    :class:`~longjump_ocp.results.SimulationResult`, an
    :class:`~longjump_ocp.ocp.solution.OptimizationResult`, a
    :class:`~longjump_ocp.studies.StudyResult`, ...; see :data:`KINDS`). Raises
    :class:`~longjump_ocp.folders.ResultFolderError`."""
    return kind_of(folder).loader()(folder)


__all__ = ["KINDS", "Kind", "kind_of", "load"]
