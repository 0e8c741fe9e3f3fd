"""Nothing a user sees refers to a file outside the repository or to the team's issue tracker: the
README, the docs, the shipped configs, the notebooks, the package's source (docstrings and
messages) and every command's ``--help``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from longjump_ocp.cli import main

ROOT = Path(__file__).parent.parent
# the team files in capitals only: the repository has its own docs/model.md
OUTSIDE = re.compile(r"(?-i:MODEL\.md|DESIGN\.md)|\.\./shared|(?<!casadi )\bissues? #?\d+|open issue", re.I)


def _user_visible_files():
    yield ROOT / "README.md"
    yield from sorted((ROOT / "docs").rglob("*.md"))
    yield from sorted((ROOT / "configs").glob("*.yaml"))
    yield from sorted((ROOT / "notebooks").glob("*.ipynb"))
    yield from sorted((ROOT / "longjump_ocp").rglob("*.py"))
    yield from sorted((ROOT / "benchmarks").glob("*.py"))


def test_the_pattern_finds_what_it_is_for():
    for text in ("see MODEL.md", "../shared/paper", "(open issue 7)", "issue 11 asks", "DESIGN.md"):
        assert OUTSIDE.search(text), text
    assert not OUTSIDE.search("casadi issue 4393")  # an upstream bug report is a public reference
    assert not OUTSIDE.search("see [docs/model.md](docs/model.md)")  # the repository's own page


def test_no_user_visible_file_refers_outside_the_repository():
    found = [f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}"
             for path in _user_visible_files()
             for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
             if OUTSIDE.search(line)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("command", [[], ["keys"], ["configs"], ["simulate"], ["sweep"], ["optimize"],
                                     ["sensitivity"], ["gsa"], ["fig7"], ["replicate"], ["synth"],
                                     ["fit"]])
def test_no_help_text_refers_outside_the_repository(command, capsys):
    with pytest.raises(SystemExit):
        main([*command, "--help"])
    text = capsys.readouterr().out
    assert "usage: longjump-ocp" in text and not OUTSIDE.search(text)
