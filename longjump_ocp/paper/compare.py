"""Verdict helpers: plain functions of numbers that say whether a computed value agrees with a
paper's value, and by how much it differs.

A verdict is ``"agrees"``, ``"differs: <project> vs <paper> (<difference>)"`` or
``"not computed: <reason>"``. The ``judge_*`` functions read the paper's value, unit and tolerance from
a :class:`~longjump_ocp.paper.targets.Target`.
"""

from __future__ import annotations

import math

from .targets import Target


def fmt(x: float, digits: int = 2, sign: bool = False) -> str:
    """``x`` with ``digits`` decimals (``+`` shown when ``sign``); ``"n/a"`` for None or NaN."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{x:+.{digits}f}" if sign else f"{x:.{digits}f}"


def _pct_text(p: float) -> str:
    return f"{p:+.0f} %" if abs(p) >= 10 else f"{p:+.1f} %"


def _is_points(unit: str) -> bool:
    return unit.strip() in ("%", "pp")


def difference(value: float, target: float, unit: str = "", digits: int = 2) -> str:
    """The signed difference value - target, e.g. ``"+1.19 m, +19 %"``.

    Quantities that are themselves percentages (unit ``" %"`` or ``" pp"``) differ in percentage
    points (``"-2.0 pp"``); others also by the relative difference, unless the target is zero.
    """
    d = value - target
    if _is_points(unit):
        return f"{d:+.{digits}f} pp"
    text = f"{d:+.{digits}f}{unit}"
    if target != 0:
        text += f", {_pct_text(100 * d / abs(target))}"
    return text


def _bad(value) -> bool:
    return value is None or not math.isfinite(float(value))


def verdict_value(value: float, target: float, tol: float, unit: str = "", digits: int = 2,
                  signed: bool = False) -> str:
    """``"agrees"`` if ``|value - target| <= tol``, else ``"differs: <value> vs <target> (<diff>)"``.

    ``signed``: show the sign of value and target (for changes, e.g. ``"+10.9 % vs +25 %"``).
    """
    if _bad(value):
        return "differs: no result"
    if abs(value - target) <= tol + 1e-12:
        return "agrees"
    v, t = (f"{value:+.{digits}f}", f"{target:+g}") if signed else (f"{value:.{digits}f}", f"{target:g}")
    return f"differs: {v}{unit} vs {t}{unit} ({difference(value, target, unit, digits)})"



def verdict_range(value: float, lo: float, hi: float, tol: float, unit: str = "", digits: int = 1) -> str:
    """``"agrees"`` if ``lo - tol <= value <= hi + tol``; else how far outside ``lo-hi`` it is."""
    if _bad(value):
        return "differs: no result"
    if lo - tol - 1e-12 <= value <= hi + tol + 1e-12:
        return "agrees"
    if value < lo:
        off = f"{value - lo:+.{digits}f}{unit} below the range"
    else:
        off = f"{value - hi:+.{digits}f}{unit} above the range"
    return f"differs: {value:.{digits}f}{unit} vs {lo:g}–{hi:g}{unit} ({off})"


def verdict_bound(value: float, bound: float, above: bool, tol: float = 0.0, unit: str = "",
                  digits: int = 2) -> str:
    """``"agrees"`` if ``value > bound - tol`` (``above``) or ``value < bound + tol`` (not ``above``)."""
    if _bad(value):
        return "differs: no result"
    ok = value > bound - tol if above else value < bound + tol
    if ok:
        return "agrees"
    rel = "" if bound == 0 or _is_points(unit) else f", {_pct_text(100 * (value - bound) / abs(bound))}"
    d = value - bound
    diff = f"{d:+.{digits}f} pp" if _is_points(unit) else f"{d:+.{digits}f}{unit}"
    return f"differs: {value:.{digits}f}{unit} vs {'>' if above else '<'} {bound:g}{unit} ({diff}{rel})"


def verdict_check(ok: bool, detail: str) -> str:
    """``"agrees"`` when ``ok``, else ``"differs: <detail>"``."""
    return "agrees" if ok else f"differs: {detail}"


def combine(parts: dict[str, str]) -> str:
    """One verdict from labelled verdicts: ``"agrees"`` if all agree, else the failing ones joined."""
    bad = [(k, v) for k, v in parts.items() if v != "agrees"]
    if not bad:
        return "agrees"
    if any(v.startswith("differs") for _, v in bad):
        return "differs: " + "; ".join(f"{k} {v.removeprefix('differs: ')}" for k, v in bad)
    return "; ".join(f"{k}: {v}" for k, v in bad)


def verdict_kind(verdict: str) -> str:
    """``"agrees"``, ``"differs"`` or ``"not computed"``."""
    if verdict == "agrees":
        return "agrees"
    if verdict.startswith("differs"):
        return "differs"
    return "not computed"


def count_verdicts(rows: dict, reading: str) -> dict:
    """How many rows of ``reading`` agree, differ and were not computed."""
    out = {"agrees": 0, "differs": 0, "not computed": 0}
    for row in rows.values():
        out[verdict_kind(row[f"verdict_{reading}"])] += 1
    return out


def judge_value(value: float, t: Target, digits: int = 2) -> str:
    """:func:`verdict_value` against the target's value and tolerance (signed when it is a change)."""
    return verdict_value(value, t.value, t.tolerance, t.judged_in or t.unit, digits, signed=t.signed)


def judge_range(value: float, t: Target, digits: int = 1) -> str:
    """:func:`verdict_range` against the target's range and tolerance."""
    return verdict_range(value, t.low, t.high, t.tolerance, t.judged_in or t.unit, digits)


def judge_bound(value: float, t: Target, digits: int = 2) -> str:
    """:func:`verdict_bound` against the target's bound (``"> "``: above it, else below it)."""
    above = t.relation.startswith(">")
    return verdict_bound(value, t.value, above, t.tolerance, t.judged_in or t.unit, digits)
