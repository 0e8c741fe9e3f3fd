"""Replication report: every target of MODEL.md's table "What the paper reports", computed twice.

:func:`replicate` runs the paper's cases for a base config (default: MODEL.md's defaults, PE slack
length lambda = 1.4) and for the literal PE reading (the same config with lambda = 1), compares each
number with the paper and writes into ``out_dir``::

    replication.md      summary, one table per item of MODEL.md's table, detail tables, notes
    replication.json    the returned rows (see below)
    config.yaml         the base config
    fig2/, fig2_literal_pe/          the Fig. 2 jump (plots.save_figures): Figs. 2A, 2B, 3A, 3B, 4
    alpha_opt_vs_v0.png              alpha_opt against v0 (Figs. 5 and 7), both readings
    fig6_distance_<reading>.png      distance against alpha0 for the Fig. 6 designs
    studies/<reading>/<study>/       the study results (StudyResult.save), and their contour plots
                                     when longjump_ocp.study_plots is available

Where it is computed: single jumps (the Fig. 2 case and the phi0 variants, at v0,y = -0.4) with IDAS
(:func:`~longjump_ocp.simulate.simulate`); sweeps with the batch engine
(:func:`~longjump_ocp.studies.run_study`), Figs. 5-7 at v0,y = 0 as in the paper, the one-at-a-time
changes at the Fig. 2 case. alpha_opt is the refined optimum of a grid over alpha0 (50-85 deg, step
``alpha_step``).

Each row of the result: ``{group, item, paper, tolerance, project_default, project_literal_pe,
verdict_default, verdict_literal_pe}``; a verdict is ``"agrees"``, ``"differs: <project> vs <paper>
(<difference>)"`` or ``"not computed: <reason>"`` / ``"not yet implemented (issue 6)"``. The verdict
helpers (:func:`verdict_value`, :func:`verdict_range`, :func:`verdict_bound`, :func:`verdict_check`,
:func:`combine`) are plain functions of numbers.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from . import folders
from .batch import STATUS, TAKEOFF_CODES, run_checked
from .config import Config, from_dict
from .plots import save_figures
from .results import versions
from .simulate import simulate
from .studies import ALPHA, Axis, Change, Study, StudyResult, run_study

# --------------------------------------------------------------------------- the cases

ALPHA_START, ALPHA_STOP = 50.0, 85.0  # alpha0 grid of every study [deg]
ALPHA_STEP = 0.5  # default grid step [deg]; alpha_opt is refined between grid points anyway
SPEEDS = (3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0)  # Fig. 5 / Fig. 7 [m/s]
MASSES = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)  # Fig. 6A, m_MTC [kg]
AREA_RATIOS = (10.0, 20.0, 30.0, 50.0, 100.0, 140.0, 200.0)  # Fig. 6B, R_A
FIBRE_RATIOS = (0.01, 0.03, 0.05, 0.08, 0.1, 0.15, 0.2, 0.3)  # Fig. 6C, R_l
KNEE_ANGLES = (160.0, 150.0)  # phi0 variants of the Fig. 2 case [deg]
ONE_AT_A_TIME = (  # (row id, label, change, paper [% change in distance])
    ("mass_half", "m_MTC x0.5", Change("muscle.mass", factor=0.5), -24.0),
    ("mass_double", "m_MTC x2", Change("muscle.mass", factor=2.0), 25.0),
    ("stress_half", "σ_max x0.5", Change("muscle.max_stress", factor=0.5), -22.0),
    ("stress_double", "σ_max x2", Change("muscle.max_stress", factor=2.0), 35.0),
    ("necc_14", "N_ECC = 1.4", Change("muscle.eccentric_enhancement", value=1.4), -8.0),
    ("necc_22", "N_ECC = 2.2", Change("muscle.eccentric_enhancement", value=2.2), 8.0),
    ("vmax_half", "v_max x0.5", Change("muscle.max_strain_rate", factor=0.5), "< 1"),
    ("vmax_double", "v_max x2", Change("muscle.max_strain_rate", factor=2.0), "< 1"),
    ("tendon_half", "tendon compliance x0.5", Change("muscle.tendon_compliance", factor=0.5), "< 3"),
    ("tendon_double", "tendon compliance x2", Change("muscle.tendon_compliance", factor=2.0), "< 3"),
)
READINGS = ("default", "literal_pe")
READING_TITLES = {"default": "default reading (λ = 1.4)", "literal_pe": "literal PE reading (λ = 1)"}

#: The items of MODEL.md's table "What the paper reports (replication targets)", in its order.
MODEL_ITEMS = (
    "Fig. 2 case",
    "φ0 = 160° / 150° vs 170°",
    "Fig. 5, v0,y = 0",
    "Fig. 6A m_MTC",
    "Fig. 6B R_A",
    "Fig. 6C R_ℓ",
    "one at a time, Fig. 2 case",
    "Fig. 7",
)
SPRING_MASS_TODO = "not yet implemented (issue 6)"


# --------------------------------------------------------------------------- verdict helpers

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
    """``"agrees"``, ``"differs"`` or ``"not computed"`` (also for not implemented)."""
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


# --------------------------------------------------------------------------- computing

class _NotComputed(Exception):
    """A stage the row needs failed; the message says why."""


@dataclass
class _Data:
    """Everything computed for one reading; failed stages hold their error."""

    cfg: Config
    values: dict

    def __getitem__(self, name: str) -> Any:
        v = self.values.get(name)
        if isinstance(v, _NotComputed):
            raise v
        if isinstance(v, BaseException):
            if isinstance(v, NotImplementedError) or "not implemented" in str(v).lower():
                raise _NotComputed(f"not yet implemented ({_first_line(v)})")
            raise _NotComputed(f"not computed: {type(v).__name__}: {_first_line(v)}")
        if v is None:
            raise _NotComputed(f"not computed: {name} missing")
        return v


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _alpha_axis(step: float, start: float = ALPHA_START) -> Axis:
    n = int(round((ALPHA_STOP - start) / step)) + 1
    return Axis(ALPHA, tuple(float(v) for v in np.linspace(start, ALPHA_STOP, n)))


def _grid(cfg: Config, key: str, values, step: float, start: float = ALPHA_START) -> StudyResult:
    return run_study(cfg, Study("grid", _alpha_axis(step, start), Axis(key, tuple(float(v) for v in values))))


def _batch_points(cfg: Config, changes: list[dict]) -> dict:
    """Single jumps, one per change dict, on the checked batch path (:func:`run_checked`: every
    reported number under error control, refined or re-run by IDAS where the kernel's is not)."""
    P = np.array([cfg.replace(**ch).vector() for ch in changes], dtype=float).T
    return run_checked(cfg, P)


def _energy_at_opt(cfg0: Config, res: StudyResult) -> np.ndarray:
    """E_E/E_0 at the refined alpha_opt of each y value (NaN where there is none)."""
    out = np.full(len(res.alpha_opt), np.nan)
    idx = [i for i, e in enumerate(res.alpha_opt) if math.isfinite(e["alpha_opt"])]
    if idx:
        key = res.study.y.key
        pts = _batch_points(cfg0, [{ALPHA: res.alpha_opt[i]["alpha_opt"], key: res.alpha_opt[i]["y"]}
                                   for i in idx])
        out[idx] = pts["energy_ratio"]
    return out


def _compute(cfg: Config, alpha_step: float, tick: Callable[[str], None]) -> _Data:
    """Run every case of one reading; a failing stage is stored as its exception."""
    vals: dict[str, Any] = {}
    cfg0 = cfg.replace(**{"touchdown.vertical_speed": 0.0})  # the paper's studies

    def stage(name: str, fn: Callable[[], Any]) -> None:
        try:
            vals[name] = fn()
        except Exception as exc:  # noqa: BLE001 - reported in the rows that need it
            vals[name] = exc
        tick(name)

    stage("fig2", lambda: simulate(cfg))
    stage("phi0", lambda: {phi: simulate(cfg.replace(**{"touchdown.knee_angle": phi})).summary
                           for phi in KNEE_ANGLES})
    stage("fig5", lambda: _grid(cfg0, "touchdown.speed", SPEEDS, alpha_step))
    stage("fig5_energy", lambda: _energy_at_opt(cfg0, _Data(cfg, vals)["fig5"]))
    stage("fig6a", lambda: _grid(cfg0, "muscle.mass", MASSES, alpha_step))
    stage("fig6b", lambda: _grid(cfg0, "muscle.area_ratio", AREA_RATIOS, alpha_step))
    stage("fig6c", lambda: _grid(cfg0, "muscle.fibre_length_ratio", FIBRE_RATIOS, alpha_step))
    stage("one_at_a_time", lambda: run_study(cfg, Study("one_at_a_time",
                                                        changes=tuple(c for _, _, c, _ in ONE_AT_A_TIME))))
    stage("fig7_fl", lambda: _grid(cfg0.replace(**{"muscle.force_length": True}), "touchdown.speed",
                                   SPEEDS, alpha_step))
    stage("fig7_sm", lambda: _spring_mass(cfg0, alpha_step))
    return _Data(cfg, vals)


def _spring_mass(cfg0: Config, alpha_step: float) -> StudyResult:
    """Fig. 7 (+): alpha_opt against v0 of the spring-mass model; its optimum falls below the
    muscle models' 50 deg, so its alpha0 grid starts at 20 deg."""
    spring = cfg0.replace(model="spring_mass")
    return _grid(spring, "touchdown.speed", SPEEDS, alpha_step, start=20.0)


# --------------------------------------------------------------------------- rows

@dataclass
class _Spec:
    id: str
    group: str
    item: str
    paper: str
    tolerance: str
    evaluate: Callable[[_Data], tuple[str, str]]  # -> (project text, verdict)


def _opt(res: StudyResult, y: float) -> dict:
    for e in res.alpha_opt:
        if math.isclose(e["y"], y):
            return e
    raise _NotComputed(f"not computed: no alpha_opt entry at {y:g}")


def _on_edge(e: dict) -> bool:
    """alpha_opt sits on the first or last alpha0 grid value (not bracketed: only a bound)."""
    a = e["alpha_opt"]
    return bool(e.get("at_grid_edge")) and min(abs(a - ALPHA_START), abs(a - ALPHA_STOP)) < 0.01


def _alpha_text(e: dict) -> str:
    a = e["alpha_opt"]
    if not math.isfinite(a):
        return "no take-off"
    if _on_edge(e):
        return f"{'≤' if abs(a - ALPHA_START) < 0.01 else '≥'} {a:.1f}° (grid edge)"
    return f"{a:.1f}°"


def _alphas(res: StudyResult, keep: Callable[[float], bool]) -> tuple[list[float], list[dict]]:
    entries = [e for e in res.alpha_opt if keep(e["y"])]
    return [e["alpha_opt"] for e in entries], entries


def _span_text(values: list[float]) -> str:
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "no take-off"
    return f"{min(v):.1f}–{max(v):.1f}° (spread {max(v) - min(v):.1f}°)"


def _range_all(values: list[float], lo: float, hi: float, tol: float) -> str:
    v = [x for x in values if math.isfinite(x)]
    if len(v) < len(values):
        return "differs: no take-off for some values"
    parts = {"min": verdict_range(min(v), lo, hi, tol, "°"), "max": verdict_range(max(v), lo, hi, tol, "°")}
    return combine(parts)


def _ms(x) -> float:
    return float("nan") if x is None else 1e3 * x


def _fig2_rows() -> list[_Spec]:
    g = "Fig. 2 case"

    def s(d: _Data) -> dict:
        res = d["fig2"]
        if not res.ok:
            raise _NotComputed(f"not computed: {res.reason}")
        return res.summary

    def ke0(d: _Data) -> float:
        td, m = d.cfg.touchdown, d.cfg.body.mass
        return 0.5 * m * (td.speed ** 2 + td.vertical_speed ** 2)

    def distance(d):
        x = s(d)
        text = f"{x['distance']:.3f} m (flight {x['flight_distance']:.3f} m + x_E {x['x_E']:.3f} m)"
        return text, verdict_value(x["distance"], 6.3, 0.05, " m", 2)

    def angle(d):
        x = s(d)["takeoff_angle_deg"]
        return f"{x:.1f}°", verdict_value(x, 14.0, 1.0, "°", 1)

    def grf(d):
        x = s(d)["peak_grf"] / 1e3
        return f"{x:.2f} kN at {1e3 * s(d)['peak_grf_time']:.1f} ms", verdict_value(x, 5.0, 0.5, " kN", 2)

    def lost(d):
        x = s(d)["energy_lost"]
        return f"{x:.0f} J (E_E/E_0 = {s(d)['energy_ratio']:.4f})", verdict_value(x, 280.0, 20.0, " J", 0)

    def lost_share(d):
        x = 100 * s(d)["energy_lost"] / ke0(d)
        return f"{x:.1f} % of ½ m v0² = {ke0(d):.0f} J", verdict_value(x, 9.0, 1.0, " %", 1)

    def lengthening(d):
        x = s(d)
        a, b = _ms(x["fibre_shortening_until"]), _ms(x["fibre_lengthening_until"])
        parts = {"start": verdict_value(a, 10.0, 5.0, " ms", 1), "end": verdict_value(b, 80.0, 5.0, " ms", 1)}
        return f"{a:.1f}–{b:.1f} ms", combine(parts)

    def conc_start(d):
        a = _ms(s(d)["fibre_shortening_until"])
        return f"first {a:.1f} ms", verdict_bound(a, 10.0, above=False, tol=2.0, unit=" ms", digits=1)

    def conc_end(d):
        x = s(d)
        last = _ms(x["contact_time"]) - _ms(x["fibre_lengthening_until"])
        text = f"last {last:.1f} ms (contact {_ms(x['contact_time']):.1f} ms)"
        return text, verdict_range(last, 30.0, 35.0, 2.0, " ms", 1)

    return [
        _Spec("fig2.distance", g, "jumping distance", "6.3 m", "±0.05 m (printed precision)", distance),
        _Spec("fig2.takeoff_angle", g, "take-off velocity angle", "≈ 14°", "±1°", angle),
        _Spec("fig2.peak_grf", g, "peak ground reaction force F_G", "up to ≈ 5 kN", "±0.5 kN", grf),
        _Spec("fig2.energy_lost", g, "energy lost", "≈ 280 J", "±20 J", lost),
        _Spec("fig2.energy_lost_share", g, "energy lost / initial kinetic energy", "≈ 9 %", "±1 pp",
              lost_share),
        _Spec("fig2.lengthening", g, "fibres lengthen", "≈ 10–80 ms", "±5 ms at each end", lengthening),
        _Spec("fig2.concentric_start", g, "concentric at the start", "first ≈ 10 ms (text: first few ms)",
              "≤ 10 ms + 2 ms", conc_start),
        _Spec("fig2.concentric_end", g, "concentric at the end", "last ≈ 30–35 ms", "range ±2 ms", conc_end),
    ]


def _phi0_rows() -> list[_Spec]:
    g = MODEL_ITEMS[1]

    def delta(phi: float, what: str):
        def ev(d: _Data):
            base = d["fig2"]
            var = d["phi0"][phi]
            if not base.ok or var["status"] != "takeoff":
                raise _NotComputed(f"not computed: no take-off ({var['reason']})")
            b = base.summary
            if what == "distance":
                x = 100 * (var["distance"] - b["distance"])
                paper = {160.0: -19.0, 150.0: -38.0}[phi]
                return f"{x:+.1f} cm", verdict_value(x, paper, 3.0, " cm", 1, signed=True)
            if what == "angle":
                x = var["takeoff_angle_deg"] - b["takeoff_angle_deg"]
                paper = {160.0: -2.0, 150.0: -4.0}[phi]
                return f"{x:+.2f}°", verdict_value(x, paper, 0.5, "°", 2, signed=True)
            x = 100 * (var["energy_ratio"] - b["energy_ratio"])
            paper = {160.0: 1.7, 150.0: 3.2}[phi]
            text = f"{x:+.2f} pp (E_E/E_0 {var['energy_ratio']:.4f})"
            return text, verdict_value(x, paper, 0.3, " pp", 2, signed=True)
        return ev

    rows = []
    for phi, dd, da, de in ((160.0, "-19 cm", "-2°", "+1.7 %"), (150.0, "-38 cm", "-4°", "+3.2 %")):
        p = f"{phi:.0f}"
        rows += [
            _Spec(f"phi0_{p}.distance", g, f"φ0 = {p}°: Δ distance", dd, "±3 cm", delta(phi, "distance")),
            _Spec(f"phi0_{p}.takeoff_angle", g, f"φ0 = {p}°: Δ take-off angle", da, "±0.5°",
                  delta(phi, "angle")),
            _Spec(f"phi0_{p}.energy_ratio", g, f"φ0 = {p}°: Δ energy ratio E_E/E_0 (percentage points)", de,
                  "±0.3 pp", delta(phi, "energy")),
        ]
    return rows


def _fig5_rows() -> list[_Spec]:
    g = MODEL_ITEMS[2]

    def flat(vmin: float):
        def ev(d: _Data):
            a, _ = _alphas(d["fig5"], lambda y: y >= vmin - 1e-9)
            return _span_text(a), _range_all(a, 65.0, 70.0, 1.0)
        return ev

    def low(d: _Data):
        a, e = _alphas(d["fig5"], lambda y: y <= 5.0 + 1e-9)
        text = ", ".join(f"{x['y']:g} m/s: {_alpha_text(x)}" for x in e)
        parts = {f"{x['y']:g} m/s": verdict_bound(x["alpha_opt"], 70.0, True, 1.0, "°", 1) for x in e}
        return text, combine(parts)

    def energy(d: _Data):
        r = np.asarray(d["fig5_energy"])
        ok = r[np.isfinite(r)]
        if not ok.size:
            raise _NotComputed("not computed: no take-off at any alpha_opt")
        dev = 100 * np.abs(ok - 1)
        text = f"E_E/E_0 at α_opt {ok.min():.3f}–{ok.max():.3f} (largest change {dev.max():.1f} %)"
        return text, verdict_bound(float(dev.max()), 5.0, above=False, tol=1.0, unit=" %", digits=1)

    def positive_work(d: _Data):
        res, r = d["fig5"], np.asarray(d["fig5_energy"])
        ys = np.array([e["y"] for e in res.alpha_opt])
        below, above = r[ys < 5.0 - 1e-9], r[ys > 5.0 + 1e-9]
        cross = _crossing(ys, r - 1.0)
        text = (f"E_E/E_0 at α_opt: {', '.join(f'{y:g}: {x:.3f}' for y, x in zip(ys, r, strict=True))}"
                f"; = 1 at v0 ≈ {fmt(cross, 1)} m/s")
        ok = bool(np.all(below > 1) and np.all(above < 1))
        detail = (f"E_E/E_0 at α_opt changes sign at v0 ≈ {fmt(cross, 1)} m/s, not 5 m/s (lowest below "
                  f"5 m/s {fmt(float(np.min(below)), 3)}, highest above {fmt(float(np.max(above)), 3)})")
        return text, verdict_check(ok, detail)

    return [
        _Spec("fig5.alpha_opt_above_7", g, "α_opt at v0 ≥ 7 m/s (insensitive to v0)", "≈ 65–70°", "range ±1°",
              flat(7.0)),
        _Spec("fig5.alpha_opt_above_6", g, "α_opt at v0 ≥ 6 m/s (insensitive to v0)",
              "≈ 65–70° above 6 m/s", "range ±1°", flat(6.0)),
        _Spec("fig5.alpha_opt_low", g, "α_opt at low speeds (v0 ≤ 5 m/s)", "> 70°", "> 70° − 1°", low),
        _Spec("fig5.energy_at_opt", g, "energy change at α_opt (v0 = 3–12 m/s)", "≈ ±5 %",
              "|E_E/E_0 − 1| ≤ 5 % + 1 pp", energy),
        _Spec("fig5.net_work", g, "net positive work at α_opt for v0 < 5 m/s, net loss above",
              "E_E > E_0 below 5 m/s, E_E < E_0 above", "sign of E_E/E_0 − 1", positive_work),
    ]


def _crossing(x: np.ndarray, f: np.ndarray) -> float:
    """First x where f changes sign, by linear interpolation (NaN if it does not)."""
    for i in range(len(x) - 1):
        if np.isfinite(f[i]) and np.isfinite(f[i + 1]) and f[i] * f[i + 1] <= 0 and f[i] != f[i + 1]:
            return float(x[i] + (x[i + 1] - x[i]) * f[i] / (f[i] - f[i + 1]))
    return float("nan")


def _fig6_rows() -> list[_Spec]:
    ga, gb, gc = MODEL_ITEMS[3], MODEL_ITEMS[4], MODEL_ITEMS[5]

    def mass_level(d):
        a, e = _alphas(d["fig6a"], lambda y: y > 4.0 + 1e-9)
        text = ", ".join(f"{x['y']:g} kg: {_alpha_text(x)}" for x in e)
        return text, combine({f"{x['y']:g} kg": verdict_value(x["alpha_opt"], 65.0, 2.0, "°", 1) for x in e})

    def mass_spread(d):
        a, e = _alphas(d["fig6a"], lambda y: y > 4.0 + 1e-9)
        lo = _opt(d["fig6a"], MASSES[0])
        spread = max(a) - min(a)
        text = (f"{_span_text(a)} for m_MTC = {e[0]['y']:g}–{e[-1]['y']:g} kg "
                f"({lo['y']:g} kg: {_alpha_text(lo)})")
        return text, verdict_bound(spread, 2.5, above=False, unit="°", digits=1)

    def ra_100(d):
        e = _opt(d["fig6b"], 100.0)
        return _alpha_text(e), verdict_range(e["alpha_opt"], 65.0, 70.0, 1.0, "°")

    def ra_low(d):
        a, e = _alphas(d["fig6b"], lambda y: y < 30.0 - 1e-9)
        text = ", ".join(f"R_A = {x['y']:g}: {_alpha_text(x)}" for x in e)
        return text, combine({f"R_A = {x['y']:g}": verdict_bound(x["alpha_opt"], 70.0, True, 1.0, "°", 1)
                              for x in e})

    def ra_high(d):
        res = d["fig6b"]
        xs = np.asarray(res.study.x.values)
        i = int(np.argmin(np.abs(xs - 60.0)))
        ys = list(res.study.y.values)
        dist = res.results["distance"]
        d100, d140, d200 = (float(dist[ys.index(v), i]) for v in (100.0, 140.0, 200.0))
        gain = 100 * (d200 / d100 - 1)
        text = (f"at α0 = {xs[i]:g}°: R_A = 200 {d200:.3f} m, 140 {d140:.3f} m, 100 {d100:.3f} m "
                f"(200 vs 100: {100 * (d200 - d100):+.0f} cm, {gain:+.1f} %)")
        return text, verdict_check(0 < gain <= 10, f"R_A = 200 vs 100 at α0 = 60°: {gain:+.1f} % "
                                   "(not slightly longer)")

    def rl(value: float, what: str):
        def ev(d):
            e = _opt(d["fig6c"], value)
            if what == "distance_above":
                return (f"{e['distance']:.2f} m at α_opt {_alpha_text(e)}",
                        verdict_bound(e["distance"], 9.0, True, 0.0, " m", 2))
            if what == "distance_9":
                return (f"{e['distance']:.2f} m at α_opt {_alpha_text(e)}",
                        verdict_value(e["distance"], 9.0, 0.5, " m", 2))
            if what == "distance_67":
                return (f"{e['distance']:.2f} m at α_opt {_alpha_text(e)}",
                        verdict_value(e["distance"], 6.7, 0.05, " m", 2))
            if what == "alpha_60_65":
                return _alpha_text(e), verdict_range(e["alpha_opt"], 60.0, 65.0, 1.0, "°")
            if what == "alpha_65_70":
                return _alpha_text(e), verdict_range(e["alpha_opt"], 65.0, 70.0, 1.0, "°")
            return _alpha_text(e), verdict_value(e["alpha_opt"], 60.0, 2.0, "°", 1)
        return ev

    def rl_min(d):
        res = d["fig6c"]
        ys = np.array([e["y"] for e in res.alpha_opt])
        a = np.array([e["alpha_opt"] for e in res.alpha_opt])
        if not np.isfinite(a).any():
            raise _NotComputed("not computed: no take-off")
        i = int(np.nanargmin(a))
        rising = bool(np.all(np.diff(a[i:]) > 0))
        text = f"smallest α_opt {a[i]:.1f}° at R_ℓ = {ys[i]:g}; " + ", ".join(
            f"{y:g}: {x:.1f}°" for y, x in zip(ys, a, strict=True))
        parts = {"smallest at": verdict_range(float(ys[i]), 0.03, 0.08, 0.0, "", 2),
                 "longer fibres:": verdict_check(rising, "α_opt does not rise for all R_ℓ above the minimum")}
        return text, combine(parts)

    return [
        _Spec("fig6a.alpha_opt", ga, "α_opt for m_MTC > 4 kg", "≈ 65°", "±2° each", mass_level),
        _Spec("fig6a.insensitive", ga, "α_opt insensitive to m_MTC > 4 kg", "insensitive",
              "spread < 2.5°", mass_spread),
        _Spec("fig6b.alpha_opt_100", gb, "α_opt at R_A = 100", "≈ 65–70°", "range ±1°", ra_100),
        _Spec("fig6b.alpha_opt_low", gb, "α_opt for R_A < 30 (R_A = 10, 20)", "> 70°", "> 70° − 1°", ra_low),
        _Spec("fig6b.longer_high_ra", gb,
              "longer jumps at R_A > 140 and α0 < 65° (α0 = 60°, R_A = 200 vs 100)",
              "slightly longer", "0 < gain ≤ 10 %", ra_high),
        _Spec("fig6c.rl001_distance", gc, "R_ℓ = 0.01: distance at α_opt", "> 9 m", "> 9 m", rl(0.01,
              "distance_above")),
        _Spec("fig6c.rl001_alpha", gc, "R_ℓ = 0.01: α_opt", "60–65°", "range ±1°", rl(0.01, "alpha_60_65")),
        _Spec("fig6c.rl005_alpha", gc, "R_ℓ = 0.05: α_opt", "≈ 60°", "±2°", rl(0.05, "alpha_60")),
        _Spec("fig6c.rl005_distance", gc, "R_ℓ = 0.05: distance at α_opt", "≈ 9 m", "±0.5 m",
              rl(0.05, "distance_9")),
        _Spec("fig6c.rl_min", gc, "smallest α_opt at R_ℓ ≈ 0.05, rising for longer fibres",
              "smallest at ≈ 0.05", "minimum at R_ℓ = 0.03–0.08", rl_min),
        _Spec("fig6c.rl015_distance", gc, "R_ℓ = 0.15: distance at α_opt", "6.7 m", "±0.05 m (printed)",
              rl(0.15, "distance_67")),
        _Spec("fig6c.rl015_alpha", gc, "R_ℓ = 0.15: α_opt", "65–70°", "range ±1°", rl(0.15, "alpha_65_70")),
    ]


def _oat_rows() -> list[_Spec]:
    g = MODEL_ITEMS[6]

    def change(k: int, paper):
        def ev(d):
            res = d["one_at_a_time"]
            dist, status = res.results["distance"], res.status
            if int(status[k + 1]) not in TAKEOFF_CODES:
                raise _NotComputed(f"not computed: no take-off ({STATUS[int(status[k + 1])]})")
            x = 100 * (dist[k + 1] / dist[0] - 1)
            ending = "" if int(status[k + 1]) == 1 else f", ends by {STATUS[int(status[k + 1])]}"
            text = f"{x:+.1f} % ({dist[k + 1]:.3f} m vs {dist[0]:.3f} m{ending})"
            if isinstance(paper, str):
                return text, verdict_bound(abs(x), float(paper.strip("< ")), above=False, unit=" %", digits=1)
            return text, verdict_value(x, paper, 2.0, " %", 1, signed=True)
        return ev

    rows = []
    for k, (rid, label, _, paper) in enumerate(ONE_AT_A_TIME):
        paper_text = f"{paper} %" if isinstance(paper, str) else f"{paper:+.0f} %"
        tol = f"|Δ| {paper} %" if isinstance(paper, str) else "±2 pp"
        rows.append(_Spec(f"one_at_a_time.{rid}", g, f"{label}: Δ distance", paper_text, tol,
                          change(k, paper)))
    return rows


def _fig7_rows() -> list[_Spec]:
    g = MODEL_ITEMS[7]

    def muscle(d):
        a, _ = _alphas(d["fig5"], lambda y: y >= 6.0 - 1e-9)
        return f"v0 = 6–12 m/s: {_span_text(a)}", _range_all(a, 65.0, 70.0, 1.0)

    def force_length(d):
        base, _ = _alphas(d["fig5"], lambda y: y >= 6.0 - 1e-9)
        fl, e = _alphas(d["fig7_fl"], lambda y: y >= 6.0 - 1e-9)
        if not all(math.isfinite(x) for x in fl + base):
            raise _NotComputed("not computed: no take-off for some v0")
        s_b, s_f = max(base) - min(base), max(fl) - min(fl)
        at9 = _opt(d["fig7_fl"], 9.0)
        text = (f"v0 = 6–12 m/s: {_span_text(fl)} vs {s_b:.1f}° without; at 9 m/s {_alpha_text(at9)}, "
                f"{at9['distance']:.2f} m")
        more = s_f - s_b
        return text, verdict_check(0 < more <= 5.0, f"spread {s_f:.1f}° vs {s_b:.1f}° without force–length "
                                   f"({more:+.1f}°; 'slightly more' taken as 0–5° more)")

    def spring_mass(d):
        res = d["fig7_sm"]
        a, _ = _alphas(res, lambda y: y >= 6.0 - 1e-9)
        text = ", ".join(f"{e['y']:g}: {_alpha_text(e)}" for e in res.alpha_opt)
        falls = all(math.isfinite(x) for x in a) and bool(np.all(np.diff(a) < 0)) and a[0] - a[-1] > 2.0
        return text, verdict_check(falls, "α_opt does not fall steadily (by > 2°) over v0 = 6–12 m/s")

    return [
        _Spec("fig7.muscle", g, "muscle model: α_opt against v0 (from Fig. 5)", "flat at 65–70°",
              "range ±1° for v0 ≥ 6 m/s", muscle),
        _Spec("fig7.force_length", g, "with force–length (l_opt = 1.4 l_f): α_opt against v0",
              "slightly more speed-dependent", "spread over v0 = 6–12 m/s 0–5° larger", force_length),
        _Spec("fig7.spring_mass", g, "spring–mass (k = 16 kN/m): α_opt against v0", "falls with speed",
              "α_opt falls by > 2° over v0 = 6–12 m/s", spring_mass),
    ]


def _specs() -> list[_Spec]:
    return _fig2_rows() + _phi0_rows() + _fig5_rows() + _fig6_rows() + _oat_rows() + _fig7_rows()


def _evaluate(spec: _Spec, data: _Data) -> tuple[str, str]:
    try:
        return spec.evaluate(data)
    except _NotComputed as exc:
        msg = str(exc)
        if spec.id == "fig7.spring_mass" and msg.startswith("not yet implemented"):
            return "not computed", SPRING_MASS_TODO
        return "not computed", msg
    except Exception as exc:  # noqa: BLE001 - one broken row must not sink the report
        return "not computed", f"not computed: {type(exc).__name__}: {_first_line(exc)}"


def build_rows(data: dict[str, _Data]) -> dict:
    """The rows (by id) from the computed data of both readings."""
    rows = {}
    for spec in _specs():
        row = {"group": spec.group, "item": spec.item, "paper": spec.paper, "tolerance": spec.tolerance}
        for reading in READINGS:
            text, verdict = _evaluate(spec, data[reading])
            row[f"project_{reading}"] = text
            row[f"verdict_{reading}"] = verdict
        rows[spec.id] = row
    return rows


# --------------------------------------------------------------------------- figures

def _alpha_opt_figure(data: dict[str, _Data]) -> Figure:
    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    ax.axhspan(65, 70, color="0.9", label="paper: 65–70°")
    styles = {("default", "fig5"): ("black", "-", "o"), ("literal_pe", "fig5"): ("tab:red", "-", "s"),
              ("default", "fig7_fl"): ("black", "--", "x"), ("literal_pe", "fig7_fl"): ("tab:red", "--", "x")}
    for (reading, stage), (color, ls, marker) in styles.items():
        res = data[reading].values.get(stage)
        if not isinstance(res, StudyResult):
            continue
        y = [e["y"] for e in res.alpha_opt]
        a = [e["alpha_opt"] for e in res.alpha_opt]
        what = "muscle model" if stage == "fig5" else "with force–length"
        ax.plot(y, a, color=color, linestyle=ls, marker=marker, markerfacecolor="white",
                label=f"{what}, {READING_TITLES[reading]}", gid=f"{reading} {stage}")
    ax.set(xlabel="approach speed v0 [m/s]", ylabel="optimal angle of attack α_opt [deg]",
           title="α_opt against v0 (Figs. 5 and 7; v0,y = 0; grid 50–85°)")
    ax.legend(fontsize="small")
    return fig


def _fig6_figure(d: _Data, reading: str) -> Figure:
    fig = Figure(figsize=(15, 4.5), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, (stage, label, unit) in zip(axes, (("fig6a", "m_MTC", " kg"), ("fig6b", "R_A", ""),
                                               ("fig6c", "R_ℓ", "")), strict=True):
        res = d.values.get(stage)
        if not isinstance(res, StudyResult):
            ax.text(0.5, 0.5, f"not computed: {_first_line(res)}", ha="center", transform=ax.transAxes)
            continue
        xs = np.asarray(res.study.x.values)
        colors = [f"C{i}" for i in range(len(res.study.y.values))]
        for j, (yv, e) in enumerate(zip(res.study.y.values, res.alpha_opt, strict=True)):
            ax.plot(xs, res.results["distance"][j], color=colors[j], label=f"{label} = {yv:g}{unit}")
            if math.isfinite(e["alpha_opt"]):
                ax.plot([e["alpha_opt"]], [e["distance"]], "o", color=colors[j], markerfacecolor="white")
        ax.set(xlabel="angle of attack α0 [deg]", ylabel="jumping distance [m]",
               title=f"Fig. 6{stage[-1].upper()}: {label} ({READING_TITLES[reading]})")
        ax.legend(fontsize="x-small")
    return fig


def _study_plots():
    """longjump_ocp.study_plots if it is importable (written separately), else None."""
    try:
        if importlib.util.find_spec("longjump_ocp.study_plots") is None:
            return None
        return importlib.import_module("longjump_ocp.study_plots")
    except Exception:  # noqa: BLE001 - a broken optional module only costs its figures
        return None


def _write_figures(out: Path, data: dict[str, _Data], notes: list[str]) -> list[Path]:
    paths: list[Path] = []
    for reading, folder in (("default", "fig2"), ("literal_pe", "fig2_literal_pe")):
        res = data[reading].values.get("fig2")
        if hasattr(res, "series"):
            paths += save_figures(res, out / folder)

    def save(fig: Figure, name: str) -> None:
        fig.savefig(out / name, dpi=120)
        fig.clear()
        paths.append(out / name)

    save(_alpha_opt_figure(data), "alpha_opt_vs_v0.png")
    for reading in READINGS:
        save(_fig6_figure(data[reading], reading), f"fig6_distance_{reading}.png")

    sp = _study_plots()
    contour = getattr(sp, "contour", None) if sp else None
    for reading in READINGS:
        for stage in ("fig5", "fig6a", "fig6b", "fig6c", "fig7_fl", "one_at_a_time"):
            res = data[reading].values.get(stage)
            if not isinstance(res, StudyResult):
                continue
            folder = out / "studies" / reading / stage
            folder.mkdir(parents=True)
            if contour is not None and res.study.kind == "grid":
                try:
                    fig = contour(res, "distance")
                    fig.savefig(folder / "distance.png", dpi=120)
                    fig.clear()
                    paths.append(folder / "distance.png")
                except Exception as exc:  # noqa: BLE001 - the plots are extras
                    notes.append(f"study_plots.contour failed for {reading}/{stage}: {_first_line(exc)}")
                    (folder / "distance.png").unlink(missing_ok=True)
                    contour = None
            # Its own manifest, written after the figure so that it lists it: StudyResult.load reads
            # the sub-folder on its own.
            res.write(folder)
    if contour is None and sp is None:
        notes.append("longjump_ocp.study_plots not available: no contour plots, only the simple figures.")
    return paths


# --------------------------------------------------------------------------- markdown

def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _detail_tables(data: dict[str, _Data]) -> list[str]:
    lines: list[str] = []

    def entries(reading: str, stage: str) -> list[dict] | None:
        res = data[reading].values.get(stage)
        return res.alpha_opt if isinstance(res, StudyResult) else None

    # alpha_opt against v0
    cols = [("default", "fig5"), ("literal_pe", "fig5"), ("default", "fig7_fl"), ("literal_pe", "fig7_fl")]
    heads = ["α_opt, d, E_E/E_0 (λ = 1.4)", "α_opt, d, E_E/E_0 (λ = 1)",
             "α_opt, d with force–length (λ = 1.4)", "α_opt, d with force–length (λ = 1)"]
    lines += ["### α_opt against v0 (Figs. 5 and 7, v0,y = 0)", "",
              "| v0 [m/s] | " + " | ".join(heads) + " |", "|---" * (len(heads) + 1) + "|"]
    energy = {r: data[r].values.get("fig5_energy") for r in READINGS}
    for j, v in enumerate(SPEEDS):
        cells = []
        for reading, stage in cols:
            e = entries(reading, stage)
            if e is None:
                cells.append("not computed")
                continue
            text = f"{_alpha_text(e[j])}, {fmt(e[j]['distance'], 2)} m"
            en = energy[reading]
            if stage == "fig5" and isinstance(en, np.ndarray):
                text += f", {fmt(float(en[j]), 3)}"
            cells.append(text)
        lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
    lines.append("")
    # Fig. 6
    fig6 = (("fig6a", "Fig. 6A: m_MTC [kg]"), ("fig6b", "Fig. 6B: R_A"), ("fig6c", "Fig. 6C: R_ℓ"))
    for stage, title in fig6:
        ed, el = entries("default", stage), entries("literal_pe", stage)
        lines += [f"### {title} (v0 = {data['default'].cfg.touchdown.speed:g} m/s, v0,y = 0)", "",
                  "| value | α_opt (λ = 1.4) | distance (λ = 1.4) | α_opt (λ = 1) | distance (λ = 1) |",
                  "|---|---|---|---|---|"]
        n = len(ed or el or [])
        for j in range(n):
            y = (ed or el)[j]["y"]
            cells = []
            for e in (ed, el):
                if e is None:
                    cells += ["not computed"] * 2
                else:
                    cells += [_alpha_text(e[j]), f"{fmt(e[j]['distance'], 3)} m"]
            lines.append(f"| {y:g} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


_STUDY_LABELS = {"fig5": ("v0", " m/s"), "fig6a": ("m_MTC", " kg"), "fig6b": ("R_A", ""),
                 "fig6c": ("R_ℓ", "")}


def _where(data: dict[str, _Data], test: Callable[[dict, dict], bool]) -> str:
    """The study cells (as 'v0 = 9 m/s') where ``test(default entry, literal entry)`` holds."""
    found = []
    for stage, (label, unit) in _STUDY_LABELS.items():
        rd, rl = data["default"].values.get(stage), data["literal_pe"].values.get(stage)
        if not (isinstance(rd, StudyResult) and isinstance(rl, StudyResult)):
            continue
        ys = [f"{ed['y']:g}" for ed, el in zip(rd.alpha_opt, rl.alpha_opt, strict=True) if test(ed, el)]
        if ys:
            found.append(f"{label} = {', '.join(ys)}{unit}")
    return "; ".join(found) if found else "none"


def _notes(data: dict[str, _Data]) -> list[str]:
    d = data["default"].values.get("fig2")
    lit = data["literal_pe"].values.get("fig2")
    s = d.summary if hasattr(d, "summary") and d.ok else None
    sl = lit.summary if hasattr(lit, "summary") and lit.ok else None
    cfg = data["default"].cfg
    m = cfg.muscle
    f_l = math.exp(math.log(0.05) * abs((1 - m.optimal_length_ratio)
                                        / (m.force_length_width * m.optimal_length_ratio)) ** 3)
    ke0 = 0.5 * cfg.body.mass * (cfg.touchdown.speed ** 2 + cfg.touchdown.vertical_speed ** 2)
    at_edge = _where(data, lambda ed, el: _on_edge(el) and el["alpha_opt"] < ALPHA_START + 0.01)
    same = _where(data, lambda ed, el: math.isfinite(ed["alpha_opt"])
                  and abs(ed["alpha_opt"] - el["alpha_opt"]) < 1e-6
                  and abs(ed["distance"] - el["distance"]) < 1e-9)
    fl = data["default"].values.get("fig7_fl")
    fl_text = ""
    if isinstance(fl, StudyResult):
        e9 = [e for e in fl.alpha_opt if math.isclose(e["y"], 9.0)]
        if e9:
            fl_text = (f" Here α_opt with force–length is {_alpha_text(e9[0])} at 9 m/s "
                       f"({e9[0]['distance']:.2f} m).")
    fig2_text = ""
    if s:
        fig2_text = (f" Here: flight {s['flight_distance']:.3f} m + x_E {s['x_E']:.3f} m = "
                     f"{s['distance']:.3f} m; the flight part alone would be "
                     f"{100 * (s['flight_distance'] / 6.3 - 1):+.0f} % off 6.3 m.")
    step_ms = 1e3 * cfg.batch.step
    return [
        "## Notes: known reasons for differences",
        "",
        f"- **Moment arm r = {m.moment_arm:g} m is assumed** (MODEL.md reading; the paper gives no "
        "value). F_G = r F_MTC / d and the MTC length change both scale with r, so every Fig. 2 number "
        "depends on it.",
        f"- **PE slack length λ** (here {m.pe_slack_length:g}; literal reading 1). The paper does not "
        "state it. With λ = 1 the parallel element (area A_PE = A_t, same elastic law, but l_f instead "
        "of l_t long: about five times stiffer than the tendon) is taut from the fibres' rest length "
        "and takes the load whenever the fibres are stretched. "
        + (f"The literal Fig. 2 jump: {sl['distance']:.3f} m at {sl['takeoff_angle_deg']:.1f}° "
           f"(MODEL.md: 7.5 m, 21°). " if sl else "")
        + f"Literal α_opt on the lower grid edge ({ALPHA_START:g}°): {at_edge}. Where the fibres never "
        f"lengthen past l_f the PE stays slack in both readings and they coincide: {same}.",
        "- **The distance includes x_E**, the hip ahead of the foot at take-off (MODEL.md reading of "
        "A10, which as printed is the flight part only)." + fig2_text,
        "- **6.3 m vs 6.194 m.** For MODEL.md's defaults an independent implementation of the exact "
        "laws also gives 6.194 m (12.83°), so the −1.7 % (and the flatter take-off angle) come from the "
        "readings (r, λ, the A1/A2 constants N and N − 1), not from the numerics.",
        "- **Energy.** E_E/E_0 uses the total mechanical energy ½ m |v|² + m g y"
        + (f" (E_0 = {s['energy_touchdown']:.0f} J)" if s else "")
        + f"; the paper's '9 %' is of the initial kinetic energy ½ m |v0|² = {ke0:.0f} J, "
        "v0 = (v0,x, v0,y).",
        "- **φ0 rows**: the energy-ratio change '+1.7 %' is read as percentage points of E_E/E_0. The "
        "φ0 variants keep α0 and the MTC at its reference length at touch-down (no force at "
        "touch-down), so a smaller φ0 also lowers the hip.",
        "- **Studies** (Figs. 5–7) use v0,y = 0, as the paper states for all its studies; Fig. 6 is at "
        f"v0 = {cfg.touchdown.speed:g} m/s. They run on the batch engine (fixed {step_ms:g} ms IMEX "
        "step, distance within ~1e-4 of IDAS); α_opt is refined between grid points by golden section. "
        f"An α_opt on the grid edge ({ALPHA_START:g}° or {ALPHA_STOP:g}°) is only a bound. The "
        "one-at-a-time changes run on the batch engine at the Fig. 2 case; the Fig. 2 and φ0 rows "
        "with IDAS.",
        "- **Tolerances.** Values the paper prints as exact are compared at their printed precision "
        "(6.3 m, 6.7 m: ±0.05 m) or within a stated band (±3 cm, ±0.5°, ±0.3 pp, ±2 pp); '≈' values "
        "within the band in the table; ranges ('65–70°') agree inside the range ±1°; bounds ('> 70°') "
        "with a 1° margin for angles and none otherwise.",
        "- **Take-off by knee extension**: where the knee straightens before the tendon unloads, the "
        "jump ends there (MODEL.md reading); one-at-a-time rows say so when it happens.",
        f"- **Force–length (Fig. 7, ×).** The f_L formula (w = {m.force_length_width:g}) is MODEL.md's "
        f"reading, not the paper's. With l_opt = {m.optimal_length_ratio:g} l_f the fibres start at "
        f"l_f, where f_L = {f_l:.2f}: the muscle begins the contact at about a third of F_max "
        f"({cfg.geometry.F_max / 1e3:.2f} kN) and gains force only as it is stretched." + fl_text,
        "- **Spring–mass (Fig. 7, +)** is issue 6; no number is reported until it is implemented.",
    ]


def _markdown(rows: dict, data: dict[str, _Data], runtime: float, extra_notes: list[str],
              figures: list[Path], out: Path, alpha_step: float) -> str:
    counts = {r: count_verdicts(rows, r) for r in READINGS}
    n = len(rows)

    def summary_of(r: str) -> str:
        c = counts[r]
        return (f"the **{READING_TITLES[r]}** agrees with the paper in **{c['agrees']}** of {n} rows and "
                f"differs in **{c['differs']}** ({c['not computed']} not computed)")

    differing = [row["item"] + f" ({row['group']})" for row in rows.values()
                 if verdict_kind(row["verdict_default"]) == "differs"]
    by_group = []
    for group in MODEL_ITEMS:
        g_rows = [row for row in rows.values() if row["group"] == group]
        agree = [sum(verdict_kind(row[f"verdict_{r}"]) == "agrees" for row in g_rows) for r in READINGS]
        by_group.append(f"{group} {agree[0]}/{agree[1]} of {len(g_rows)}")
    lines = [
        "# Replication of Seyfarth, Blickhan & Van Leeuwen (2000)",
        "",
        "Every target of MODEL.md's table *What the paper reports (replication targets)*, computed for the "
        f"base config and for the literal PE reading (muscle.pe_slack_length = 1). Of {n} rows, "
        f"{summary_of('default')}; {summary_of('literal_pe')}. "
        f"Rows agreeing by item (default/literal): {'; '.join(by_group)}. "
        "Where the default reading differs: " + ("; ".join(differing) if differing else "nowhere") + ".",
        "",
        f"Runtime {runtime:.1f} s; α0 grid {ALPHA_START:g}–{ALPHA_STOP:g}° in steps of {alpha_step:g}°.",
        "",
    ]
    head = ("| item | paper | tolerance | λ = 1.4 (default) | verdict | λ = 1 (literal PE) | verdict |",
            "|---|---|---|---|---|---|---|")
    for group in MODEL_ITEMS:
        lines += [f"## {group}", "", *head]
        for row in rows.values():
            if row["group"] != group:
                continue
            lines.append("| " + " | ".join(_cell(row[k]) for k in (
                "item", "paper", "tolerance", "project_default", "verdict_default", "project_literal_pe",
                "verdict_literal_pe")) + " |")
        lines.append("")
    lines += ["## Details", "", *_detail_tables(data)]
    lines += _notes(data)
    if extra_notes:
        lines += ["", *[f"- {t}" for t in extra_notes]]
    lines += ["", "## Files", ""]
    lines += [f"- `{p.relative_to(out)}`" for p in figures if p.suffix == ".png" and p.parent == out]
    contours = any(p.name == "distance.png" for p in figures)
    lines += ["- `fig2/`, `fig2_literal_pe/`: Figs. 2A, 2B, 3A, 3B, 4 of the Fig. 2 jump",
              "- `studies/<reading>/<study>/`: the study results (study.json, study.npz, config.yaml)"
              + (", with distance.png (study_plots.contour)" if contours else ""),
              "- `replication.json`: the rows above", ""]
    v = versions()
    lines.append("Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- entry point

def replicate(cfg: Config | None = None, out_dir: str | Path = "replication", progress=None,
              alpha_step: float = ALPHA_STEP) -> dict:
    """Compute every replication target for ``cfg`` and its literal PE variant; write the report.

    Args:
        cfg: base config (default: MODEL.md's defaults, the Fig. 2 case).
        out_dir: folder for replication.md, replication.json, figures and study results, written
            atomically (whole or not at all, see :mod:`longjump_ocp.folders`); checked first.
        progress: optional ``progress(done, total, what)``, called after each computed stage.
        alpha_step: step of the alpha0 grids [deg] (alpha_opt is refined between grid points).

    Returns:
        The rows, by id (e.g. ``"fig2.distance"``): ``{group, item, paper, tolerance,
        project_default, project_literal_pe, verdict_default, verdict_literal_pe}``.
    """
    t0 = time.perf_counter()
    cfg = from_dict(None) if cfg is None else cfg
    out = folders.check_target(out_dir)  # before hours of computation, not after
    configs = {"default": cfg, "literal_pe": cfg.replace(**{"muscle.pe_slack_length": 1.0})}
    n_stages, done = 10, [0]

    def tick(reading: str):
        def inner(name: str) -> None:
            done[0] += 1
            if progress is not None:
                progress(done[0], 2 * n_stages, f"{reading}: {name}")
        return inner

    data = {r: _compute(c, alpha_step, tick(r)) for r, c in configs.items()}
    rows = build_rows(data)
    notes: list[str] = []
    with folders.staging(out) as tmp:  # whole or not at all: markdown, JSON and figures agree
        figures = _write_figures(tmp, data, notes)
        cfg.save(tmp / "config.yaml")
        (tmp / "replication.json").write_text(json.dumps(rows, indent=2, ensure_ascii=False))
        runtime = time.perf_counter() - t0
        (tmp / "replication.md").write_text(_markdown(rows, data, runtime, notes, figures, tmp, alpha_step))
        folders.finish(tmp, "replication")
    return rows
