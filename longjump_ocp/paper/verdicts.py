"""The rows of the replication report: for each target, the project's value (as text) and its verdict,
from the computed :class:`~longjump_ocp.paper.cases.Data` of one reading.

Every paper number and tolerance is read from :mod:`~longjump_ocp.paper.targets`; a row whose stage
failed says "not computed: <why>" instead of a number.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..batch import STATUS, TAKEOFF_CODES
from ..studies import StudyResult
from . import targets as T
from .cases import READINGS, Data, NotComputed, alpha_text, first_line
from .compare import (
    combine,
    fmt,
    judge_bound,
    judge_range,
    judge_value,
    verdict_bound,
    verdict_check,
    verdict_range,
    verdict_value,
)

Evaluate = Callable[[Data], tuple[str, str]]  #: data of one reading -> (project text, verdict)


@dataclass(frozen=True)
class Row:
    """One row: its group, its target and how it is evaluated."""

    group: str
    target: T.Target
    evaluate: Evaluate


# --------------------------------------------------------------------------- helpers

def _opt(res: StudyResult, y: float) -> dict:
    for e in res.alpha_opt:
        if math.isclose(e["y"], y):
            return e
    raise NotComputed(f"not computed: no alpha_opt entry at {y:g}")


def _alphas(res: StudyResult, keep: Callable[[float], bool]) -> tuple[list[float], list[dict]]:
    entries = [e for e in res.alpha_opt if keep(e["y"])]
    return [e["alpha_opt"] for e in entries], entries


def _from(res: StudyResult, v0: float) -> tuple[list[float], list[dict]]:
    """alpha_opt (and the entries) of a study over v0 from ``v0`` on."""
    return _alphas(res, lambda y: y >= v0 - 1e-9)


def _span_text(values: list[float]) -> str:
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "no take-off"
    return f"{min(v):.1f}–{max(v):.1f}° (spread {max(v) - min(v):.1f}°)"


def _range_all(values: list[float], t: T.Target) -> str:
    """Every value inside the target's range (min and max judged)."""
    v = [x for x in values if math.isfinite(x)]
    if len(v) < len(values):
        return "differs: no take-off for some values"
    return combine({"min": judge_range(min(v), t), "max": judge_range(max(v), t)})


def _ms(x) -> float:
    return float("nan") if x is None else 1e3 * x


def crossing(x: np.ndarray, f: np.ndarray) -> float:
    """First x where f changes sign, by linear interpolation (NaN if it does not)."""
    for i in range(len(x) - 1):
        if np.isfinite(f[i]) and np.isfinite(f[i + 1]) and f[i] * f[i + 1] <= 0 and f[i] != f[i + 1]:
            return float(x[i] + (x[i + 1] - x[i]) * f[i] / (f[i] - f[i + 1]))
    return float("nan")


# --------------------------------------------------------------------------- the Fig. 2 case

def _fig2(d: Data) -> dict:
    res = d["fig2"]
    if not res.ok:
        raise NotComputed(f"not computed: {res.reason}")
    return res.summary


def _ke0(d: Data) -> float:
    """½ m |v0|² [J], the paper's "initial kinetic energy"."""
    td, m = d.cfg.touchdown, d.cfg.body.mass
    return 0.5 * m * (td.speed ** 2 + td.vertical_speed ** 2)


def _fig2_rows(group: str) -> list[Row]:
    t = {x.id.split(".")[1]: x for x in T.FIG2}

    def distance(d):
        x = _fig2(d)
        text = f"{x['distance']:.3f} m (flight {x['flight_distance']:.3f} m + x_E {x['x_E']:.3f} m)"
        return text, judge_value(x["distance"], t["distance"], 2)

    def angle(d):
        x = _fig2(d)["takeoff_angle_deg"]
        return f"{x:.1f}°", judge_value(x, t["takeoff_angle"], 1)

    def grf(d):
        x = _fig2(d)["peak_grf"] / 1e3
        return f"{x:.2f} kN at {1e3 * _fig2(d)['peak_grf_time']:.1f} ms", judge_value(x, t["peak_grf"], 2)

    def lost(d):
        x = _fig2(d)["energy_lost"]
        return f"{x:.0f} J (E_E/E_0 = {_fig2(d)['energy_ratio']:.4f})", judge_value(x, t["energy_lost"], 0)

    def lost_share(d):
        x = 100 * _fig2(d)["energy_lost"] / _ke0(d)
        return f"{x:.1f} % of ½ m v0² = {_ke0(d):.0f} J", judge_value(x, t["energy_lost_share"], 1)

    def lengthening(d):
        x, r = _fig2(d), t["lengthening"]
        a, b = _ms(x["fibre_shortening_until"]), _ms(x["fibre_lengthening_until"])
        parts = {"start": verdict_value_at(a, r.low, r), "end": verdict_value_at(b, r.high, r)}
        return f"{a:.1f}–{b:.1f} ms", combine(parts)

    def conc_start(d):
        a = _ms(_fig2(d)["fibre_shortening_until"])
        r = t["concentric_start"]
        return f"first {a:.1f} ms", judge_bound(a, r, 1)  # "≈ 10 ms": a bound from below

    def conc_end(d):
        x = _fig2(d)
        last = _ms(x["contact_time"]) - _ms(x["fibre_lengthening_until"])
        text = f"last {last:.1f} ms (contact {_ms(x['contact_time']):.1f} ms)"
        return text, judge_range(last, t["concentric_end"], 1)

    evaluators = {"distance": distance, "takeoff_angle": angle, "peak_grf": grf, "energy_lost": lost,
                  "energy_lost_share": lost_share, "lengthening": lengthening, "concentric_start": conc_start,
                  "concentric_end": conc_end}
    return [Row(group, t[k], evaluators[k]) for k in t]


def verdict_value_at(value: float, at: float, t: T.Target) -> str:
    """One end of a target's range judged as a value (``at`` ± the target's tolerance)."""
    return verdict_value(value, at, t.tolerance, t.unit, 1)


# --------------------------------------------------------------------------- knee angle at touch-down

def _phi0_rows(group: str) -> list[Row]:
    def delta(t: T.Target) -> Evaluate:
        what = t.id.split(".")[1]

        def ev(d: Data):
            base = d["fig2"]
            var = d["phi0"][t.at]
            if not base.ok or var["status"] != "takeoff":
                raise NotComputed(f"not computed: no take-off ({var['reason']})")
            b = base.summary
            if what == "distance":
                x = 100 * (var["distance"] - b["distance"])
                return f"{x:+.1f} cm", judge_value(x, t, 1)
            if what == "takeoff_angle":
                x = var["takeoff_angle_deg"] - b["takeoff_angle_deg"]
                return f"{x:+.2f}°", judge_value(x, t, 2)
            x = 100 * (var["energy_ratio"] - b["energy_ratio"])
            return f"{x:+.2f} pp (E_E/E_0 {var['energy_ratio']:.4f})", judge_value(x, t, 2)
        return ev

    return [Row(group, t, delta(t)) for t in T.PHI0]


# --------------------------------------------------------------------------- Fig. 5

def _fig5_rows(group: str) -> list[Row]:
    above_7, above_6, low_t, energy_t, work_t = T.FIG5

    def flat(t: T.Target) -> Evaluate:
        def ev(d: Data):
            a, _ = _from(d["fig5"], t.at)
            return _span_text(a), _range_all(a, t)
        return ev

    def low(d: Data):
        a, e = _alphas(d["fig5"], lambda y: y <= low_t.at + 1e-9)
        text = ", ".join(f"{x['y']:g} m/s: {alpha_text(x)}" for x in e)
        return text, combine({f"{x['y']:g} m/s": judge_bound(x["alpha_opt"], low_t, 1) for x in e})

    def energy(d: Data):
        r = np.asarray(d["fig5_energy"])
        ok = r[np.isfinite(r)]
        if not ok.size:
            raise NotComputed("not computed: no take-off at any alpha_opt")
        dev = 100 * np.abs(ok - 1)
        text = f"E_E/E_0 at α_opt {ok.min():.3f}–{ok.max():.3f} (largest change {dev.max():.1f} %)"
        return text, judge_bound(float(dev.max()), energy_t, 1)  # "≈ ±5 %": |change| from below

    def positive_work(d: Data):
        res, r = d["fig5"], np.asarray(d["fig5_energy"])
        v = work_t.at
        ys = np.array([e["y"] for e in res.alpha_opt])
        below, above = r[ys < v - 1e-9], r[ys > v + 1e-9]
        cross = crossing(ys, r - 1.0)
        text = (f"E_E/E_0 at α_opt: {', '.join(f'{y:g}: {x:.3f}' for y, x in zip(ys, r, strict=True))}"
                f"; = 1 at v0 ≈ {fmt(cross, 1)} m/s")
        ok = bool(np.all(below > 1) and np.all(above < 1))
        detail = (f"E_E/E_0 at α_opt changes sign at v0 ≈ {fmt(cross, 1)} m/s, not {v:g} m/s (lowest below "
                  f"{v:g} m/s {fmt(float(np.min(below)), 3)}, highest above {fmt(float(np.max(above)), 3)})")
        return text, verdict_check(ok, detail)

    return [Row(group, above_7, flat(above_7)), Row(group, above_6, flat(above_6)), Row(group, low_t, low),
            Row(group, energy_t, energy), Row(group, work_t, positive_work)]


# --------------------------------------------------------------------------- Fig. 6

def _fig6a_rows(group: str) -> list[Row]:
    level_t, spread_t = T.FIG6A

    def heavy(d):
        return _alphas(d["fig6a"], lambda y: y > level_t.at + 1e-9)

    def mass_level(d):
        _, e = heavy(d)
        text = ", ".join(f"{x['y']:g} kg: {alpha_text(x)}" for x in e)
        return text, combine({f"{x['y']:g} kg": judge_value(x["alpha_opt"], level_t, 1) for x in e})

    def mass_spread(d):
        a, e = heavy(d)
        lo = _opt(d["fig6a"], T.MASSES[0])
        spread = max(a) - min(a)
        text = (f"{_span_text(a)} for m_MTC = {e[0]['y']:g}–{e[-1]['y']:g} kg "
                f"({lo['y']:g} kg: {alpha_text(lo)})")
        return text, verdict_bound(spread, spread_t.tolerance, above=False, unit=spread_t.unit, digits=1)

    return [Row(group, level_t, mass_level), Row(group, spread_t, mass_spread)]


def _fig6b_rows(group: str) -> list[Row]:
    ra_t, low_t, high_t = T.FIG6B

    def ra_100(d):
        e = _opt(d["fig6b"], ra_t.at)
        return alpha_text(e), judge_range(e["alpha_opt"], ra_t)

    def ra_low(d):
        _, e = _alphas(d["fig6b"], lambda y: y < low_t.at - 1e-9)
        text = ", ".join(f"R_A = {x['y']:g}: {alpha_text(x)}" for x in e)
        return text, combine({f"R_A = {x['y']:g}": judge_bound(x["alpha_opt"], low_t, 1) for x in e})

    def ra_high(d):
        # the comparison the row names: at alpha0 = 60 deg (below the paper's 65), R_A = 200 against 100
        res = d["fig6b"]
        xs = np.asarray(res.study.x.values)
        i = int(np.argmin(np.abs(xs - 60.0)))
        ys = list(res.study.y.values)
        dist = res.results["distance"]
        d100, d140, d200 = (float(dist[ys.index(v), i]) for v in (ra_t.at, high_t.at, T.AREA_RATIOS[-1]))
        gain = 100 * (d200 / d100 - 1)
        text = (f"at α0 = {xs[i]:g}°: R_A = 200 {d200:.3f} m, 140 {d140:.3f} m, 100 {d100:.3f} m "
                f"(200 vs 100: {100 * (d200 - d100):+.0f} cm, {gain:+.1f} %)")
        detail = f"R_A = 200 vs 100 at α0 = 60°: {gain:+.1f} % (not slightly longer)"
        return text, verdict_check(0 < gain <= high_t.tolerance, detail)

    return [Row(group, ra_t, ra_100), Row(group, low_t, ra_low), Row(group, high_t, ra_high)]


def _fig6c_rows(group: str) -> list[Row]:
    def at_alpha(t: T.Target) -> Evaluate:
        def ev(d):
            e = _opt(d["fig6c"], t.at)
            text = f"{e['distance']:.2f} m at α_opt {alpha_text(e)}"
            if t.unit == " m":  # a distance: a bound ("> 9 m") or a value
                return text, judge_bound(e["distance"], t, 2) if t.relation == "> " else judge_value(
                    e["distance"], t, 2)
            if t.low is not None:
                return alpha_text(e), judge_range(e["alpha_opt"], t)
            return alpha_text(e), judge_value(e["alpha_opt"], t, 1)
        return ev

    def rl_min(d):
        t = T.TARGETS["fig6c.rl_min"]
        res = d["fig6c"]
        ys = np.array([e["y"] for e in res.alpha_opt])
        a = np.array([e["alpha_opt"] for e in res.alpha_opt])
        if not np.isfinite(a).any():
            raise NotComputed("not computed: no take-off")
        i = int(np.nanargmin(a))
        rising = bool(np.all(np.diff(a[i:]) > 0))
        text = f"smallest α_opt {a[i]:.1f}° at R_ℓ = {ys[i]:g}; " + ", ".join(
            f"{y:g}: {x:.1f}°" for y, x in zip(ys, a, strict=True))
        lo, hi = t.tolerance
        parts = {"smallest at": verdict_range(float(ys[i]), lo, hi, 0.0, "", 2),
                 "longer fibres:": verdict_check(rising, "α_opt does not rise for all R_ℓ above the minimum")}
        return text, combine(parts)

    return [Row(group, t, rl_min if t.id == "fig6c.rl_min" else at_alpha(t)) for t in T.FIG6C]


# --------------------------------------------------------------------------- one at a time

def _oat_rows(group: str) -> list[Row]:
    def change(k: int, t: T.Target) -> Evaluate:
        def ev(d):
            res = d["one_at_a_time"]
            dist, status = res.results["distance"], res.status
            code = int(status[k + 1])  # entry 0 is the unchanged case
            if code not in TAKEOFF_CODES:
                raise NotComputed(f"not computed: no take-off ({STATUS[code]})")
            x = 100 * (dist[k + 1] / dist[0] - 1)
            ending = "" if code == TAKEOFF_CODES[0] else f", ends by {STATUS[code]}"
            text = f"{x:+.1f} % ({dist[k + 1]:.3f} m vs {dist[0]:.3f} m{ending})"
            if t.relation == "< ":  # a bound on |Δ|
                return text, judge_bound(abs(x), t, 1)
            return text, judge_value(x, t, 1)
        return ev

    return [Row(group, o.target, change(k, o.target)) for k, o in enumerate(T.ONE_AT_A_TIME)]


# --------------------------------------------------------------------------- Fig. 7

def _fig7_rows(group: str) -> list[Row]:
    muscle_t, fl_t, sm_t = T.FIG7

    def muscle(d):
        a, _ = _from(d["fig5"], muscle_t.at)
        return f"v0 = {muscle_t.at:g}–12 m/s: {_span_text(a)}", _range_all(a, muscle_t)

    def force_length(d):
        base, _ = _from(d["fig5"], fl_t.at)
        fl, _ = _from(d["fig7_fl"], fl_t.at)
        if not all(math.isfinite(x) for x in fl + base):
            raise NotComputed("not computed: no take-off for some v0")
        s_b, s_f = max(base) - min(base), max(fl) - min(fl)
        at9 = _opt(d["fig7_fl"], 9.0)
        text = (f"v0 = {fl_t.at:g}–12 m/s: {_span_text(fl)} vs {s_b:.1f}° without; "
                f"at 9 m/s {alpha_text(at9)}, {at9['distance']:.2f} m")
        more, tol = s_f - s_b, fl_t.tolerance
        return text, verdict_check(0 < more <= tol, f"spread {s_f:.1f}° vs {s_b:.1f}° without force–length "
                                   f"({more:+.1f}°; 'slightly more' taken as 0–{tol:g}° more)")

    def spring_mass(d):
        res = d["fig7_sm"]
        a, _ = _from(res, sm_t.at)
        text = ", ".join(f"{e['y']:g}: {alpha_text(e)}" for e in res.alpha_opt)
        falls = (all(math.isfinite(x) for x in a) and bool(np.all(np.diff(a) < 0))
                 and a[0] - a[-1] > sm_t.tolerance)
        return text, verdict_check(falls, f"α_opt does not fall steadily (by > {sm_t.tolerance:g}°) over "
                                   f"v0 = {sm_t.at:g}–12 m/s")

    return [Row(group, muscle_t, muscle), Row(group, fl_t, force_length), Row(group, sm_t, spring_mass)]


# --------------------------------------------------------------------------- all rows

_BUILDERS = (_fig2_rows, _phi0_rows, _fig5_rows, _fig6a_rows, _fig6b_rows, _fig6c_rows, _oat_rows, _fig7_rows)


def rows_spec() -> list[Row]:
    """Every row, in the order of :data:`~longjump_ocp.paper.targets.GROUPS`."""
    return [r for group, build in zip(T.GROUPS, _BUILDERS, strict=True) for r in build(group)]


def evaluate(row: Row, data: Data) -> tuple[str, str]:
    """(project text, verdict) of one row; a failure says "not computed" instead of sinking the report."""
    try:
        return row.evaluate(data)
    except NotComputed as exc:
        return "not computed", str(exc)
    except Exception as exc:  # noqa: BLE001 - one broken row must not sink the report
        return "not computed", f"not computed: {type(exc).__name__}: {first_line(exc)}"


def build_rows(data: dict[str, Data]) -> dict:
    """The rows (by id) from the computed data of both readings: ``{group, item, paper, tolerance,
    project_<reading>, verdict_<reading>}``."""
    rows = {}
    for row in rows_spec():
        t = row.target
        out = {"group": row.group, "item": t.item, "paper": t.paper, "tolerance": t.band_text}
        for reading in READINGS:
            text, verdict = evaluate(row, data[reading])
            out[f"project_{reading}"] = text
            out[f"verdict_{reading}"] = verdict
        rows[t.id] = out
    return rows
