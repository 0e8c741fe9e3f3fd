"""Every kind of result folder, declared in one table: its manifest kind, the module that writes and
reads it, its loader, and how its figures are drawn from what was read.

A result folder (see :mod:`.folders`) names its kind in its manifest. :func:`load` reads any
folder with its own kind's loader (every file checked against the manifest, then against each
other) and gives the result the command that wrote it returned; ``longjump-ocp plot DIR`` draws a
folder's figures from that result (:mod:`.redraw`). The table is explicit, so that nothing is
declared by importing a module: a kind's module is imported only when a folder of that kind is
read. Every folder holds its ``config.yaml`` (``longjump-ocp COMMAND DIR/config.yaml`` runs it
again).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from . import arguments as check
from . import folders
from .config import ConfigError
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
    #: the results saved as this kind by :func:`save`, as ``"module:Class"`` (none: the kind's folder
    #: is written by its command's own function)
    results: tuple[str, ...] = ()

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
    Kind("simulation", "longjump_ocp.results", "SimulationResult.load",
         "longjump_ocp.plotting.jump:save_figures",
         "one simulated take-off (simulate)", ("longjump_ocp.results:SimulationResult",)),
    Kind("optimization", "longjump_ocp.ocp.solution", "OptimizationResult.load",
         "longjump_ocp.plotting.jump:optimum_figures",
         "an optimum, of one problem or of several scenarios (optimize)",
         ("longjump_ocp.ocp.solution:OptimizationResult",)),
    Kind("continuation", "longjump_ocp.ocp.continuation_result", "ContinuationResult.load",
         "longjump_ocp.plotting.continuation:continuation_figures",
         "optima along a parameter (optimize with a continuation)",
         ("longjump_ocp.ocp.continuation_result:ContinuationResult",)),
    Kind("study", "longjump_ocp.studies.result", "StudyResult.load",
         "longjump_ocp.plotting.study:save_study_figures",
         "a grid or one-at-a-time study (sweep)", ("longjump_ocp.studies.result:StudyResult",)),
    Kind("design", "longjump_ocp.studies.result", "load_dataset", None,
         "a factorial or sampled design's dataset (sweep)"),
    Kind("sensitivity", "longjump_ocp.sensitivity_report", "load_report", ":draw_figures",
         "a gradient sensitivity report (sensitivity)"),
    Kind("gsa", "longjump_ocp.gsa_report", "load_gsa_report", ":draw_figures",
         "a global sensitivity report (gsa)"),
    Kind("fit", "longjump_ocp.fit.folder", "load", "method", "a fit of an athlete (fit)",
         ("longjump_ocp.fit.athlete:FitResult", "longjump_ocp.fit.folder:LoadedFit")),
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


#: Every result :func:`save` takes, as ``"module:Class"``.
SAVED = tuple(name for kind in KINDS.values() for name in kind.results)


def _kind_holding(result) -> Kind | None:
    """The kind ``result`` is saved as, or None."""
    name = f"{type(result).__module__}:{type(result).__qualname__}"
    return next((kind for kind in KINDS.values() if name in kind.results), None)


def drawing(result, fmt: str = "png"):
    """What draws ``result``'s figures into a folder, ``draw(folder) -> [paths]`` (the ``draw`` of
    its ``save``): the drawer of its kind in :data:`KINDS` (plotting is the caller: a result never
    imports the figures). ValueError for a result no kind with a drawing function holds."""
    kind = _kind_holding(result)
    if kind is None or kind.draw in (None, "method"):
        raise ValueError(f"{type(result).__name__}: no kind of result folder draws its figures for it")
    drawer = kind.drawer()
    return lambda folder: drawer(result, folder, fmt)


@check.checked(result=check.instance(SAVED, "what simulate, optimize, continuation, run_study or "
                                            "fit_athlete returned", config_first=False),
               folder=check.path, figures=check.flag)
def save(result, folder: str | Path, figures: bool = True) -> Path:
    """``result.save(folder)`` whole or not at all, with its figures (:func:`drawing`) unless
    ``figures`` is False (``longjump-ocp plot FOLDER`` draws them later). A result of a layer above
    plotting (a fit) draws its own: its ``save(folder, figures)``."""
    if _kind_holding(result).draw == "method":
        return result.save(folder, figures=figures)
    return result.save(folder, draw=drawing(result) if figures else None)


def take_offs(result) -> list[tuple[str, object]]:
    """The simulated take-offs a result holds, (name, SimulationResult): a simulation's jump
    (``takeoff``), an optimum's IDAS re-simulation (``optimum``, or ``scenario_<i>`` per scenario),
    a continuation's optima (``<key>_<value>``). ValueError for a result without any (a failed
    optimum, a study, a report)."""
    kind = _kind_holding(result)
    name = kind.name if kind is not None else type(result).__name__
    if name == "simulation":
        return [("takeoff", result)]
    if name == "optimization":
        out = [("optimum" if result.single else f"scenario_{i}", t)
               for i, t in enumerate(result.trajectories) if t is not None]
    elif name == "continuation":
        key = result.key.rpartition(".")[2]
        out = [(f"{key}_{v:g}", run.trajectory) for v, run in zip(result.values, result.runs, strict=True)
               if run.trajectory is not None]
    else:
        raise ValueError(f"a {name} result holds no simulated take-off to export (a simulation, an "
                         f"optimum or a continuation does)")
    if not out:
        raise ValueError(f"this {name} result has no take-off to export: its optimisation failed "
                         f"({result.status if name == 'optimization' else 'every value'})")
    return out


def export_opensim(folder: str | Path, to: str | Path) -> list[Path]:
    """The take-offs of the result folder ``folder`` (:func:`take_offs` of :func:`load`) as OpenSim
    files in the folder ``to`` (made if missing; it must not be a result folder): per take-off
    ``<name>_states.sto`` and ``<name>_grf.mot``
    (:meth:`~longjump_ocp.results.SimulationResult.export_opensim`). Returns their paths."""
    target = Path(to)
    if target.exists() and not target.is_dir():
        raise ConfigError(f"export: --to {to}: is a file, not a folder; give the folder to write into")
    if (target / folders.MANIFEST).exists():
        raise ConfigError(f"export: --to {to}: is a result folder; give another folder (made if missing)")
    jumps = take_offs(load(folder))  # (refused before anything is made)
    target.mkdir(parents=True, exist_ok=True)
    return [p for name, jump in jumps for p in jump.export_opensim(target, name)]


def load(folder: str | Path):
    """The result of any result folder, read and verified by its own kind's loader (a
    :class:`~longjump_ocp.results.SimulationResult`, an
    :class:`~longjump_ocp.ocp.solution.OptimizationResult`, a
    :class:`~longjump_ocp.studies.StudyResult`, ...; see :data:`KINDS`). Raises
    :class:`~longjump_ocp.folders.ResultFolderError`."""
    return kind_of(folder).loader()(folder)


__all__ = ["KINDS", "SAVED", "Kind", "drawing", "export_opensim", "kind_of", "load", "save", "take_offs"]
