"""The configs shipped with longjump-ocp: the repository's ``configs/`` folder, installed with the
package, so that a bare name works from any folder (``longjump-ocp simulate fig2``).

A name is a file name without ``.yaml``; its purpose is the first line of the file's leading
comment. :func:`resolve` turns a bare name that is not an existing file into the shipped config.
"""

from __future__ import annotations

import importlib
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent


def folder() -> Path:
    """The folder of the shipped configs: installed package data, or the source tree's ``configs/``."""
    try:  # the data folder is a namespace package (no __init__.py): its __path__ names the folder
        for entry in importlib.import_module("longjump_ocp.configs").__path__:
            if Path(entry).is_dir():
                return Path(entry)
    except ModuleNotFoundError:
        pass
    return _REPO / "configs"  # running from a checkout (the tests, an editable install)


def names() -> list[str]:
    """The shipped configs' names, sorted."""
    return sorted(p.stem for p in folder().glob("*.yaml"))


def purpose(name: str, width: int = 100) -> str:
    """The leading comment of shipped config ``name`` as one line, shortened to ``width`` characters
    at a word boundary."""
    words = []
    for line in path(name).read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        words += line.lstrip("#").split()
    text = " ".join(words)
    if len(text) <= width:
        return text
    return text[: width - 1].rsplit(" ", 1)[0] + " …"


def path(name: str) -> Path:
    """The file of shipped config ``name``; ValueError naming the shipped ones otherwise."""
    p = folder() / f"{name}.yaml"
    if name not in names():
        raise ValueError(f"{name!r} is not a shipped config; shipped: {', '.join(names())}")
    return p


def is_bare_name(text: str) -> bool:
    """Whether ``text`` looks like a shipped config's name rather than a path (no folder, no suffix)."""
    return bool(text) and "/" not in text and "\\" not in text and "." not in text


def resolve(config: str | Path) -> Path:
    """``config`` as a path: an existing file as it is, a bare name of a shipped config as that
    config's file, anything else unchanged (the reader then says what is wrong with it)."""
    p = Path(config)
    if not p.exists() and is_bare_name(str(config)) and str(config) in names():
        return path(str(config))
    return p
