"""An optimisation's result as the terminal shows it: the optimum, its checks and verdicts."""

from __future__ import annotations

import numpy as np

from .. import plausibility
from ..results import exact_text
from . import global_check

#: Pairs (interval start, value) per line of the controls' table.
CONTROL_COLUMNS = 4
MS_PER_S = 1e3


def control_rows(controls: dict, knots) -> list[tuple[str, float, float]]:
    """The controls u(t) as rows ``(key, interval start [ms], value)``, in time order per key."""
    starts = np.asarray(knots, dtype=float)[:-1] * MS_PER_S
    return [(key, float(t), float(v)) for key, values in controls.items()
            for t, v in zip(starts, values, strict=True)]


def control_table(controls: dict, knots) -> list[str]:
    """The optimised controls u(t) as text: per key, the value on each collocation interval after its
    start time [ms], :data:`CONTROL_COLUMNS` intervals a line, in time order."""
    lines = []
    for key in controls:
        rows = [(t, v) for k, t, v in control_rows(controls, knots) if k == key]
        lines.append(f"  {key} u(t), one value per interval from its start [ms]:")
        for i in range(0, len(rows), CONTROL_COLUMNS):
            lines.append("   " + "".join(f" {t:8.3f} ms {v:8.4f}" for t, v in rows[i:i + CONTROL_COLUMNS]))
    return lines


def _domain(verdict: dict, check: dict | None, on_bound: list, prefix: str = "  ") -> list[str]:
    """The plausibility verdict, the global check and the decisions on a bound."""
    return [prefix + line for line in (*plausibility.text_lines(verdict),
                                       *global_check.text_lines(check, on_bound))]


def single_lines(status: str, s: dict, answered: bool) -> list[str]:
    """A single problem's optimum from its summary ``s``: decisions, the distance by collocation, by
    IDAS and on the exact laws, the 2N check, contact, controls, verdicts, and the reason."""
    lines = [f"status: {status}"]
    if answered:
        lines += [f"  {k:<32} {v:.4f}" for k, v in s["decision"].items()]
        lines += [f"  distance (collocation)           {s['distance']:.5f} m",
                  f"  distance (IDAS re-simulation)    {s['resimulated_distance']:.5f} m"
                  f" ({100 * s['resimulation_difference']:+.4f} %)",
                  f"  distance (IDAS, exact laws)      {exact_text(s)}"]
        if s.get("refinement_change") is not None:
            lines.append(f"  2N intervals change the optimum  {100 * s['refinement_change']:+.4f} %")
        lines.append(f"  contact time {1e3 * s['contact_time']:.2f} ms, ending {s['ending']}, "
                     f"{s['iterations']} IPOPT iterations, {s['solve_time']:.2f} s")
        if s.get("controls"):
            lines += control_table(s["controls"], s["control_knots"])
        lines += _domain(s["plausibility"], s.get("global_check"), s.get("on_bound", []))
    if "reason" in s:
        lines.append(f"  {s['reason']}" if status == "failed" else f"warning: {s['reason']}")
    return lines


def scenario_lines(status: str, s: dict, answered: bool, own: tuple[str, ...]) -> list[str]:
    """Several scenarios' optimum from its summary ``s``: the shared decisions, each scenario's own
    ones (``own``) and distances, the weighted mean, the checks, each scenario's verdicts."""
    lines = [f"status: {status}"]
    if not answered:
        return lines + [f"  {s['reason']}"]
    lines.append("  shared decisions")
    lines += [f"    {k:<30} {v:.4f}" for k, v in s["shared"].items()]
    lines.append("  " + f"{'scenario':<14} {'weight':>6}  " + "  ".join(f"{k:>26}" for k in own)
                 + "  distance [m]  IDAS [m]  exact [m]  ending")
    for row in s["scenarios"]:
        vals = "  ".join(f"{row['decision'][k]:>26.4f}" for k in own)
        exact = "-" if row.get("exact_distance") is None else f"{row['exact_distance']:.5f}"
        lines.append(f"  {row['name']:<14} {row['weight']:>6.3f}  {vals}  {row['distance']:>12.5f}  "
                     f"{row['resimulated_distance']:>8.5f}  {exact:>9}  {row['ending']}")
    exact = s.get("exact_objective")
    lines.append(f"  weighted mean distance           {s['objective']:.5f} m (collocation), "
                 f"{s['resimulated_objective']:.5f} m (IDAS)"
                 + ("" if exact is None else f", {exact:.5f} m (IDAS, exact laws)"))
    if s.get("refinement_change") is not None:
        lines.append(f"  2N intervals change the objective {100 * s['refinement_change']:+.4f} %")
    lines.append(f"  {s['iterations']} IPOPT iterations, {s['solve_time']:.2f} s")
    for row in s["scenarios"]:
        lines += _domain(row["plausibility"], None, row["on_bound"], f"  {row['name']}: ")
    lines += [f"  {line}" for line in global_check.text_lines(s.get("global_check"), [])]
    if "reason" in s:
        lines.append(f"warning: {s['reason']}")
    return lines
