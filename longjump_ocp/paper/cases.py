"""The replication's cases and the data they give: the two readings of the model, the alpha0 grid of
every study, and :class:`Data`, what was computed for one reading (a failed stage holds its error).

Shared by the computing (:mod:`.replicate`), the verdicts, the figures and the markdown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..config import Bounds, Config

ALPHA_START, ALPHA_STOP = 50.0, 85.0  #: alpha0 grid of every study [deg]
ALPHA_STEP = 0.5  #: default grid step [deg]; alpha_opt is refined between grid points anyway
ALPHA_STEP_BOUNDS = Bounds(0.01, ALPHA_STOP - ALPHA_START)  #: the steps allowed [deg]

#: The two readings of the parallel element's slack length: the default (λ = 1.4) and the literal
#: one (λ = 1, taut from the fibres' rest length).
READINGS = ("default", "literal_pe")
READING_TITLES = {"default": "default reading (λ = 1.4)", "literal_pe": "literal PE reading (λ = 1)"}
LITERAL_PE_SLACK = 1.0  #: muscle.pe_slack_length of the literal reading


class NotComputed(Exception):
    """A stage a row needs failed; the message (``"not computed: ..."``) says why."""


def first_line(exc: BaseException) -> str:
    """The first line of an error's message (its type name when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


@dataclass
class Data:
    """Everything computed for one reading: ``values[stage]`` is the stage's result or its error."""

    cfg: Config
    values: dict

    def __getitem__(self, name: str) -> Any:
        """The stage's result; :class:`NotComputed` when it failed or is missing."""
        v = self.values.get(name)
        if isinstance(v, NotComputed):
            raise v
        if isinstance(v, BaseException):
            raise NotComputed(f"not computed: {type(v).__name__}: {first_line(v)}")
        if v is None:
            raise NotComputed(f"not computed: {name} missing")
        return v


def on_edge(e: dict) -> bool:
    """An alpha_opt entry sits on the first or last alpha0 grid value (not bracketed: only a bound)."""
    a = e["alpha_opt"]
    return bool(e.get("at_grid_edge")) and min(abs(a - ALPHA_START), abs(a - ALPHA_STOP)) < 0.01


def alpha_text(e: dict) -> str:
    """An alpha_opt entry as the report prints it: ``"67.1°"``, ``"≤ 50.0° (grid edge)"``."""
    a = e["alpha_opt"]
    if not math.isfinite(a):
        return "no take-off"
    if on_edge(e):
        return f"{'≤' if abs(a - ALPHA_START) < 0.01 else '≥'} {a:.1f}° (grid edge)"
    return f"{a:.1f}°"
