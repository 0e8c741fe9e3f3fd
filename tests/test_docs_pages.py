"""The numbers and messages the docs pages state are the code's: the config example is the defaults,
the size limits are the parsers' constants, the error examples are what the command prints, and
the exit codes are the command line's."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import yaml

from longjump_ocp import studies
from longjump_ocp.cli import (
    EXIT_BAD_INPUT,
    EXIT_BROKEN_PIPE,
    EXIT_INTERNAL,
    EXIT_NO_TAKEOFF,
    EXIT_OK,
    EXIT_SIGINT,
    EXIT_SIGTERM,
    main,
)
from longjump_ocp.config import Config, from_dict
from longjump_ocp.ocp import problem, settings

SIMULATE = sys.modules["longjump_ocp.simulate"]  # the module (the package's name is the function)
DOCS = Path(__file__).parent.parent / "docs"


def _blocks(page: str, lang: str = "") -> list[str]:
    """The fenced code blocks of ``page`` in language ``lang`` ("" for none)."""
    found = re.findall(r"^```(\w*)\n(.*?)^```$", (DOCS / page).read_text(encoding="utf-8"), re.S | re.M)
    return [body for tag, body in found if tag == lang]


def test_the_config_example_is_the_defaults():
    data = yaml.safe_load(_blocks("configs.md", "yaml")[0])
    assert from_dict(data) == Config()  # "keys left out take the defaults": the example shows them


def test_the_stated_limits_are_the_parsers():
    text = " ".join((DOCS / "configs.md").read_text(encoding="utf-8").split())
    assert studies.MAX_JUMPS == settings.MAX_SWEEP_JUMPS == 2 * 10**5
    assert "a study runs at most 2 × 10^5 jumps" in text and "`sweep_guess` grids ≤ 2 × 10^5 jumps" in text
    assert f"`optimize.intervals` ≤ {settings.MAX_INTERVALS}" in text
    assert f"intervals × degree ≤ {settings.MAX_POINTS}" in text
    assert f"`degree` 1–{settings.MAX_DEGREE}" in text
    assert f"≤ {settings.MAX_STARTS} `multistart` guesses" in text
    assert f"≤ {problem.MAX_CONTINUATION} `continuation` values" in text


def test_the_error_examples_are_what_the_command_prints(capsys):
    lines = _blocks("configs.md")[-1].splitlines()
    for command, expected in zip(lines[::2], lines[1::2], strict=True):
        args = command.removeprefix("$ longjump-ocp ").split()
        assert main(args) == EXIT_BAD_INPUT
        err = capsys.readouterr().err.strip()
        if expected.endswith("..."):
            assert err.startswith(expected[:-3]), (err, expected)
        else:
            assert err == expected


def test_the_guarantees_page_states_the_exit_codes_and_the_detection_grid():
    text = " ".join((DOCS / "guarantees.md").read_text(encoding="utf-8").split())
    assert f"{EXIT_OK} an answer; {EXIT_BAD_INPUT} bad input" in text
    assert f"; {EXIT_NO_TAKEOFF} the run finished without an answer" in text
    assert f"; {EXIT_INTERNAL} an internal error" in text
    assert f"{EXIT_SIGINT} / {EXIT_SIGTERM} interrupted by Ctrl-C / SIGTERM" in text
    assert f"{EXIT_BROKEN_PIPE} the reader of standard output closed it" in text
    assert SIMULATE.DETECTION_STEP == 1e-4 and "detection grid of at most 0.1 ms" in text
