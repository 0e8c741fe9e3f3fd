"""The one table of result-folder kinds (longjump_ocp.result_kinds) against the code that writes the
folders: every kind a module writes is in it, every entry resolves, unknown kinds are refused."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from longjump_ocp import folders, result_kinds
from longjump_ocp.folders import ResultFolderError
from longjump_ocp.redraw import redraw

PACKAGE = Path(result_kinds.__file__).parent


def _written_kinds() -> set[str]:
    """The manifest kinds the package's sources write: ``finish(folder, "kind")`` calls, and the
    module constants (``KIND = "kind"``) such calls name."""
    kinds = set()
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        kinds |= set(re.findall(r"finish\(\w+, \"(\w+)\"", text))
        if re.search(r"finish\(\w+, KIND\b", text):
            kinds |= set(re.findall(r"^KIND = \"(\w+)\"", text, re.M))
    return kinds - {"simulation"} | {"simulation"}  # (results.py writes its kind as an argument)


def test_every_kind_the_package_writes_is_in_the_table():
    assert _written_kinds() == set(result_kinds.KINDS)


@pytest.mark.parametrize("name", sorted(result_kinds.KINDS))
def test_every_entry_resolves_to_a_loader_and_its_figures(name):
    kind = result_kinds.KINDS[name]
    assert kind.name == name and callable(kind.loader()) and kind.what
    assert kind.draw is None or callable(kind.drawer())


def _folder_of_kind(tmp_path: Path, kind: str) -> Path:
    with folders.staging(tmp_path / kind) as tmp:
        (tmp / "config.yaml").write_text("touchdown: {speed: 9.0}\n")
        folders.finish(tmp, kind)
    return tmp_path / kind


def test_a_kind_this_version_does_not_know_is_one_line(tmp_path):
    folder = _folder_of_kind(tmp_path, "hologram")
    with pytest.raises(ResultFolderError, match="kind 'hologram'; this version reads simulation, ") as err:
        result_kinds.load(folder)
    assert "\n" not in str(err.value)


def test_plot_refuses_a_kind_without_figures_naming_those_with(tmp_path):
    folder = _folder_of_kind(tmp_path, "replication")
    with pytest.raises(ResultFolderError, match="'replication' result, which has no figures.*simulation"):
        redraw(folder)
