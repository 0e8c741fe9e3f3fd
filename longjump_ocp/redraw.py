"""The figures of a result folder, drawn again from its data: ``longjump-ocp plot DIR``.

Every kind of result folder that draws figures when it is written (:data:`.result_kinds.KINDS`) can have them
drawn later, or again in another format: the folder is read with its own loader (every file checked
against the manifest, then against each other), its figures are drawn from what was read, and the
folder is written again whole (:func:`longjump_ocp.folders.rewrite`): the same data files, the new
figures (a figure of the same name replaced, the other figures kept), and a new manifest over all
of it. So a folder written with ``--no-figures`` gets the figures the command would have drawn, and
the folder stays a verified result folder that its loader reads and its ``config.yaml`` re-runs.
"""

from __future__ import annotations

from pathlib import Path

from . import folders, result_kinds
from .config import read_choice
from .folders import ResultFolderError
from .plotting.style import FORMATS


class NoFigures(ValueError):
    """A result folder whose result has no figures to draw (a failed optimisation: no trajectory)."""


def redraw(folder: str | Path, fmt: str = "png") -> tuple[str, list[str]]:
    """Draw the figures of the result folder ``folder`` as ``<name>.<fmt>`` (see the module
    docstring): ``(its manifest kind, the figures' paths relative to it)``.

    Raises :class:`~longjump_ocp.folders.ResultFolderError` for a folder that is missing, damaged
    or of a kind without figures, ConfigError for a format not in :data:`FORMATS`, and
    :class:`NoFigures` when its result has none to draw; the folder is left as it was then."""
    fmt = read_choice("plot --format", fmt, FORMATS)
    manifest, files = folders.read_folder(folder)
    kind = result_kinds.kind_of(folder)
    drawer = kind.drawer()
    if drawer is None:
        with_figures = ", ".join(k.name for k in result_kinds.KINDS.values() if k.draw is not None)
        raise ResultFolderError(folder, f"holds a {kind.name!r} result, which has no figures (plot draws "
                                f"those of {with_figures} folders)")
    result = kind.loader()(folder)  # the result's own loader: its files checked against each other
    if folders.read_manifest(folder) != manifest:
        raise ResultFolderError(folder, "was written again while it was read: not changed; run plot again")

    def add(tmp: Path) -> list[str]:
        paths = drawer(result, tmp, fmt)
        if not paths:  # (raised inside the rewrite: the folder stays as it was)
            raise NoFigures(f"result folder {folder}: its {kind.name} result has no figures to draw "
                            f"(status {_status(files)}); the folder is left as it was")
        return [Path(p).relative_to(tmp).as_posix() for p in paths]

    return kind.name, folders.rewrite(folder, manifest, files, add)


def _status(files: dict[str, bytes]) -> str:
    """The status of an optimum's folder (its optimum.json, which its loader has checked), for the
    message of :class:`NoFigures`."""
    import json

    try:
        return str(json.loads(files["optimum.json"])["status"])
    except (KeyError, ValueError, TypeError):
        return "unknown"


__all__ = ["NoFigures", "redraw"]
