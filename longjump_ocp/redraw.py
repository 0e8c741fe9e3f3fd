"""The figures of a result folder, drawn again from its data: ``longjump-ocp plot DIR``.

Every kind of result folder that draws figures when it is written (:data:`KINDS`) can have them
drawn later, or again in another format: the folder is read with its own loader (every file checked
against the manifest, then against each other), its figures are drawn from what was read, and the
folder is written again whole (:func:`longjump_ocp.folders.rewrite`): the same data files, the new
figures (a figure of the same name replaced, the other figures kept), and a new manifest over all
of it. So a folder written with ``--no-figures`` gets the figures the command would have drawn, and
the folder stays a verified result folder that its loader reads and its ``config.yaml`` re-runs.
"""

from __future__ import annotations

from pathlib import Path

from . import folders
from .config import read_choice
from .folders import ResultFolderError
from .plotting.style import FORMATS


class NoFigures(ValueError):
    """A result folder whose result has no figures to draw (a failed optimisation: no trajectory)."""


def _simulation(folder):
    from .results import SimulationResult

    return SimulationResult.load(folder).draw_figures


def _optimization(folder):
    from .ocp.solution import OptimizationResult

    return OptimizationResult.load(folder).draw_figures


def _continuation(folder):
    from .ocp.continuation_result import ContinuationResult

    return ContinuationResult.load(folder).draw_figures


def _study(folder):
    from .plotting import study
    from .studies import StudyResult

    res = StudyResult.load(folder)
    return lambda out, fmt: study.save_study_figures(res, out, fmt)


def _sensitivity(folder):
    from . import sensitivity_report

    doc = sensitivity_report.load_report(folder)
    return lambda out, fmt: sensitivity_report.draw_figures(doc, out, fmt)


def _gsa(folder):
    from . import gsa_report

    doc = gsa_report.load_gsa_report(folder)
    return lambda out, fmt: gsa_report.draw_figures(doc, out, fmt)


def _fit(folder):
    from .fit import folder as fit_folder

    return fit_folder.load(folder).draw_figures


#: The manifest kinds whose folders have figures, and how each is read: ``loader(folder)`` gives
#: ``draw(out, fmt) -> [paths]``, the figures of what it read, drawn into the folder ``out``. The
#: paper's folders (``fig7``) register theirs (:func:`register`): the core never imports the paper.
KINDS = {"simulation": _simulation, "optimization": _optimization, "continuation": _continuation,
         "study": _study, "sensitivity": _sensitivity, "gsa": _gsa, "fit": _fit}


def register(kind: str, loader) -> None:
    """Declare the figures of result folders of the manifest kind ``kind`` (see :data:`KINDS`)."""
    KINDS[kind] = loader


def redraw(folder: str | Path, fmt: str = "png") -> tuple[str, list[str]]:
    """Draw the figures of the result folder ``folder`` as ``<name>.<fmt>`` (see the module
    docstring): ``(its manifest kind, the figures' paths relative to it)``.

    Raises :class:`~longjump_ocp.folders.ResultFolderError` for a folder that is missing, damaged
    or of a kind without figures, ConfigError for a format not in :data:`FORMATS`, and
    :class:`NoFigures` when its result has none to draw; the folder is left as it was then."""
    fmt = read_choice("plot --format", fmt, FORMATS)
    manifest, files = folders.read_folder(folder)
    kind = manifest.get("kind")
    if kind not in KINDS:
        raise ResultFolderError(folder, f"holds a {kind!r} result, which has no figures (plot draws those "
                                f"of {', '.join(KINDS)} folders)")
    draw = KINDS[kind](folder)  # the result's own loader: its files checked against each other
    if folders.read_manifest(folder) != manifest:
        raise ResultFolderError(folder, "was written again while it was read: not changed; run plot again")

    def add(tmp: Path) -> list[str]:
        paths = draw(tmp, fmt)
        if not paths:  # (raised inside the rewrite: the folder stays as it was)
            raise NoFigures(f"result folder {folder}: its {kind} result has no figures to draw "
                            f"(status {_status(files)}); the folder is left as it was")
        return [Path(p).relative_to(tmp).as_posix() for p in paths]

    return kind, folders.rewrite(folder, manifest, files, add)


def _status(files: dict[str, bytes]) -> str:
    """The status of an optimum's folder (its optimum.json, which its loader has checked), for the
    message of :class:`NoFigures`."""
    import json

    try:
        return str(json.loads(files["optimum.json"])["status"])
    except (KeyError, ValueError, TypeError):
        return "unknown"


__all__ = ["KINDS", "NoFigures", "redraw", "register"]
