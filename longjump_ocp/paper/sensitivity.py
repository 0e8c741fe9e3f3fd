"""The sensitivity report with the paper's one-at-a-time changes beside the gradient's prediction.

The changes are :data:`~longjump_ocp.paper.targets.ONE_AT_A_TIME` (reported at the Fig. 2
technique); the report itself is the generic :func:`~longjump_ocp.sensitivity_report.build_report`.
"""

from __future__ import annotations

from pathlib import Path

from .. import arguments as check
from .. import sensitivity_report
from ..arguments import checked
from ..config import Config
from .targets import ONE_AT_A_TIME

#: The paper's one-at-a-time changes, each with the change in distance it reports.
PAPER_CHANGES = sensitivity_report.FiniteChanges(
    changes=tuple((o.change, o.target.paper) for o in ONE_AT_A_TIME),
    source="paper", title="The paper's one-at-a-time changes",
    note="The paper reports them at the fixed Fig. 2 technique.")


@checked(cfg=check.config,
         spec=check.mapping("at", "quantity", what="the second item of load_sensitivity(path)"),
         out=check.optional(check.path), progress=check.progress, figures=check.flag)
def build_report(cfg: Config, spec: dict, out: str | Path | None = None, progress=None,
                 figures: bool = True) -> dict:
    """:func:`~longjump_ocp.sensitivity_report.build_report` with :data:`PAPER_CHANGES`. ``cfg``: a
    Config, or the path or shipped name of a config file (its model sections)."""
    return sensitivity_report.build_report(cfg, spec, out, PAPER_CHANGES, progress, figures)
