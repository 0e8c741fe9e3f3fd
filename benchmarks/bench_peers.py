"""The collocation optimum against what a user would do without it, timed in the same process.

    python benchmarks/bench_peers.py            # every optimisation config (a few minutes)
    python benchmarks/bench_peers.py --quick    # two configs, coarse grids (< 60 s)

For each optimisation config in ``configs/``:

- **collocation**: :func:`longjump_ocp.ocp.optimize` with the config's own settings, as
  ``longjump-ocp optimize CONFIG`` runs it (its multistart, its start grid, the IDAS re-simulation and
  the re-solve on twice the intervals included); the continuation config through
  :func:`longjump_ocp.ocp.continuation`, as the command runs it. Timed twice: the first call in this
  process (it builds the NLP and its derivatives) and a repeat (the NLP is cached).
- **grid + Nelder-Mead**: a full grid over the decisions' ranges on the checked batch kernel
  (:func:`longjump_ocp.batch.run_checked`, every jump under the kernel's error control), then scipy's
  bounded Nelder-Mead on the same kernel from the best grid point, one jump per evaluation, the
  decisions scaled to [0, 1]. The constraints are rejections: a jump that does not take off (knee
  collapse below the knee-angle limit, no long jump, ...) or whose peak tendon strain exceeds
  ``optimize.max_tendon_strain`` is not an answer and counts as infinitely bad; the answer is the
  best feasible jump evaluated. Timed twice as well (the first call loads the compiled kernel).

Both answers are then re-simulated by IDAS (:func:`longjump_ocp.simulate`, the config's own
smoothing and tolerances), which is the distance to compare: the kernel integrates the exact laws
with a fixed step and the collocation the smoothed laws on its mesh, so their own distances differ
by a fraction of a millimetre.

``optimal_excitation`` has a control, the excitation u(t), one value per collocation interval (40
values) besides alpha0: no grid can cover 41 dimensions, and the batch kernel takes parameters that
are constant over the contact. The peer here searches alpha0 and a *constant* excitation, the best a
user can do on the kernel; the collocation's profile must do at least as well.

The output is Markdown tables, to paste into docs/peers.md as they are.
"""

from __future__ import annotations

import argparse
import itertools
import math
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from longjump_ocp import simulate
from longjump_ocp.batch import run_checked
from longjump_ocp.config import PARAM_KEYS, Config
from longjump_ocp.ocp import Decision, Problem, continuation, load_problem, optimize

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/ocp",
    "longjump_ocp/batch.py",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("optimal_technique", "technique_and_knee", "optimal_design", "optimal_excitation",
           "optimal_speed_continuation")
QUICK_CONFIGS = ("optimal_technique", "technique_and_knee")
#: grid values per decision, by number of decisions (full run, --quick)
GRID = {1: 50, 2: 25, 3: 12}
QUICK_GRID = {1: 15, 2: 8, 3: 6}
#: Nelder-Mead: stop when the simplex is this small (decisions scaled to [0, 1]) and its distances
#: agree to FATOL [m]; at most MAXFEV jumps
XATOL = 1e-4
FATOL = 1e-7
MAXFEV = 3000
ALPHA = "touchdown.angle_of_attack"
EXCITATION = "activation.excitation"
SYMBOL = {ALPHA: "α0", "touchdown.knee_angle": "φ0", "muscle.area_ratio": "R_A",
          "muscle.fibre_length_ratio": "R_ℓ", EXCITATION: "u", "touchdown.speed": "v0"}
UNIT = {ALPHA: "°", "touchdown.knee_angle": "°", "touchdown.speed": " m/s"}


def fmt_decision(decision: dict) -> str:
    """α0 = 66.81°, R_A = 123.4, ... (4 significant figures)."""
    return ", ".join(f"{SYMBOL.get(k, k)} = {v:.4g}{UNIT.get(k, '')}" for k, v in decision.items())


#: the least and largest fibre strain eps_CE [-] over every IDAS re-simulation of an answer: the
#: peer does not check the collocation's fibre-strain limits (the kernel does not report it)
FIBRE_STRAIN = [math.inf, -math.inf]


def _seen(res) -> None:
    if res is not None and "eps_CE" in res.series:
        e = np.asarray(res.series["eps_CE"], dtype=float)
        FIBRE_STRAIN[0], FIBRE_STRAIN[1] = min(FIBRE_STRAIN[0], e.min()), max(FIBRE_STRAIN[1], e.max())


def idas_distance(cfg: Config, decision: dict) -> float:
    """The distance [m] of ``cfg`` with ``decision`` applied, simulated by IDAS (NaN: no take-off)."""
    res = simulate(cfg.replace(**decision))
    _seen(res)
    d = res.summary["distance"]
    return math.nan if d is None else float(d)


# --------------------------------------------------------------------------- the peer

@dataclass
class KernelObjective:
    """The distance of a problem's decisions on the checked batch kernel, constraints as rejections.

    ``decisions`` in config units; ``evaluate(S)`` takes scaled decisions (rows of ``S`` in [0, 1])
    and returns the distances [m], NaN where the jump is rejected. Counts every jump run and keeps
    the best feasible one."""

    cfg: Config
    decisions: tuple[Decision, ...]
    max_tendon_strain: float
    jumps: int = 0
    best_s: np.ndarray | None = None
    best_d: float = -math.inf
    rejected: dict = field(default_factory=dict)

    def __post_init__(self):
        self.lo = np.array([d.lower for d in self.decisions])
        self.hi = np.array([d.upper for d in self.decisions])
        self.rows = [PARAM_KEYS.index(d.key) for d in self.decisions]
        self.base = np.asarray(self.cfg.vector(), dtype=float)

    def unscaled(self, s) -> np.ndarray:
        return self.lo + np.clip(np.asarray(s, dtype=float), 0.0, 1.0) * (self.hi - self.lo)

    def decision(self, s) -> dict:
        return {d.key: float(v) for d, v in zip(self.decisions, self.unscaled(s), strict=True)}

    def evaluate(self, S: np.ndarray) -> np.ndarray:
        S = np.atleast_2d(np.asarray(S, dtype=float))
        P = np.tile(self.base[:, None], (1, S.shape[0]))
        for r, col in zip(self.rows, self.unscaled(S).T, strict=True):
            P[r] = col
        out = run_checked(self.cfg, P)
        self.jumps += S.shape[0]
        d = out["distance"].copy()
        no_takeoff = np.isnan(d)
        over = ~no_takeoff & ~(out["max_tendon_strain"] <= self.max_tendon_strain)
        self.rejected["no take-off"] = self.rejected.get("no take-off", 0) + int(no_takeoff.sum())
        self.rejected["tendon strain"] = self.rejected.get("tendon strain", 0) + int(over.sum())
        d[over] = math.nan
        if np.any(~np.isnan(d)):
            i = int(np.nanargmax(d))
            if d[i] > self.best_d:
                self.best_d, self.best_s = float(d[i]), np.clip(S[i], 0.0, 1.0)
        return d


def grid_points(n_dec: int, n: int) -> np.ndarray:
    """The full n-per-decision grid over [0, 1]^n_dec (bounds included), one point per row."""
    axis = np.linspace(0.0, 1.0, n)
    return np.array(list(itertools.product(axis, repeat=n_dec)), dtype=float)


def nelder_mead(obj: KernelObjective, s0: np.ndarray, step: float) -> dict:
    """Bounded Nelder-Mead on the kernel from ``s0``, the first simplex one grid step along each
    decision (towards the inside of [0, 1]); rejected jumps count as infinitely bad."""

    def f(s):
        d = obj.evaluate(s)[0]
        return math.inf if math.isnan(d) else -d

    simplex = [s0]
    for i in range(s0.size):
        v = s0.copy()
        v[i] += step if v[i] + step <= 1.0 else -step
        simplex.append(v)
    res = minimize(f, s0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * s0.size,
                   options={"xatol": XATOL, "fatol": FATOL, "maxfev": MAXFEV,
                            "initial_simplex": np.array(simplex)})
    return {"nfev": int(res.nfev), "message": str(res.message), "success": bool(res.success)}


def peer(cfg: Config, problem: Problem, n: int, decisions: tuple[Decision, ...] | None = None) -> dict:
    """Grid + Nelder-Mead on the checked batch kernel for ``problem`` (or over ``decisions``):
    the best feasible decision, its kernel distance, the jumps run and the time [s]."""
    t0 = time.perf_counter()
    obj = KernelObjective(cfg, decisions or problem.decisions, problem.max_tendon_strain)
    k = len(obj.decisions)
    obj.evaluate(grid_points(k, n))
    grid_jumps, grid_best = obj.jumps, obj.best_d
    if obj.best_s is None:
        return {"ok": False, "time": time.perf_counter() - t0, "jumps": obj.jumps, "rejected": obj.rejected}
    nm = nelder_mead(obj, obj.best_s.copy(), 1.0 / (n - 1))
    return {"ok": True, "time": time.perf_counter() - t0, "jumps": obj.jumps, "grid_jumps": grid_jumps,
            "grid_distance": grid_best, "decision": obj.decision(obj.best_s), "distance": obj.best_d,
            "nm": nm, "rejected": dict(obj.rejected)}


def peer_continuation(cfg: Config, problem: Problem, n: int) -> dict:
    """The peer along the continuation: the grid over alpha0 at every speed in one kernel call (as a
    user would run it), then Nelder-Mead at each speed from its best grid point."""
    t0 = time.perf_counter()
    key, values = problem.continuation_key, problem.continuation_values
    objs = [KernelObjective(cfg.replace(**{key: float(v)}), problem.decisions, problem.max_tendon_strain)
            for v in values]
    k = len(problem.decisions)
    S = grid_points(k, n)
    P = np.concatenate([np.tile(o.base[:, None], (1, len(S))) for o in objs], axis=1)
    for r, col in zip(objs[0].rows, np.tile(objs[0].unscaled(S), (len(values), 1)).T, strict=True):
        P[r] = col
    out = run_checked(cfg, P)
    d = out["distance"].reshape(len(values), len(S))
    d = np.where(out["max_tendon_strain"].reshape(d.shape) <= problem.max_tendon_strain, d, math.nan)
    per = []
    for o, row in zip(objs, d, strict=True):
        o.jumps += len(S)
        if np.all(np.isnan(row)):
            per.append(None)
            continue
        i = int(np.nanargmax(row))
        o.best_s, o.best_d = S[i].copy(), float(row[i])
        nelder_mead(o, o.best_s.copy(), 1.0 / (n - 1))
        per.append({"decision": o.decision(o.best_s), "distance": o.best_d})
    return {"time": time.perf_counter() - t0, "jumps": sum(o.jumps for o in objs), "per": per}


# --------------------------------------------------------------------------- the comparison

def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def compare(name: str, grid: dict, repeat: bool = True) -> dict:
    """Both methods on ``configs/<name>.yaml`` (``grid``: values per decision by number of
    decisions), each timed twice (once if not ``repeat``: the first call's time is then reported
    as the time as well), both answers re-simulated by IDAS."""
    cfg, problem = load_problem(ROOT / "configs" / f"{name}.yaml")
    if problem.continuation_key:
        return compare_continuation(name, cfg, problem, grid[len(problem.decisions)], repeat)
    decisions = problem.decisions
    note = ""
    if problem.controls:  # a profile: the peer can only search a constant value of each control
        decisions = decisions + tuple(Decision(c.key, c.lower, c.upper, c.guess) for c in problem.controls)
        note = "peer: constant u (the kernel takes no profile)"
    n = grid[len(decisions)]
    peer_run, t_peer_first = _timed(lambda: peer(cfg, problem, n, decisions))
    coll, t_coll_first = _timed(lambda: optimize(cfg, problem))
    t_peer, t_coll = t_peer_first, t_coll_first
    if repeat:
        peer_run, t_peer = _timed(lambda: peer(cfg, problem, n, decisions))
        coll, t_coll = _timed(lambda: optimize(cfg, problem))
    rows = []
    if coll.ok:
        _seen(coll.trajectory)
        s = coll.summary
        rows.append({"method": "collocation", "time": t_coll, "first": t_coll_first,
                     "work": f"{s['iterations']} IPOPT iterations, {s['starts']} start"
                             + ("s" if s["starts"] != 1 else "")
                             + (", re-solve at 2N" if problem.settings.refine_check else ""),
                     "decision": coll.decision, "distance": coll.distance,
                     # the IDAS re-simulation of optimize (with the control profile, if any)
                     "idas": s["resimulated_distance"], "profile": bool(problem.controls)})
    else:
        rows.append({"method": "collocation", "time": t_coll, "first": t_coll_first, "failed": True,
                     "work": f"failed: {coll.summary['reason'][:120]}", "decision": {}, "distance": math.nan,
                     "idas": math.nan})
    if peer_run["ok"]:
        nm = peer_run["nm"]
        rows.append({"method": "grid + Nelder-Mead", "time": t_peer, "first": t_peer_first,
                     "work": f"{peer_run['jumps']} jumps ({peer_run['grid_jumps']} grid + {nm['nfev']} NM)",
                     "decision": peer_run["decision"], "distance": peer_run["distance"],
                     "idas": idas_distance(cfg, peer_run["decision"]), "rejected": peer_run["rejected"]})
    else:
        rows.append({"method": "grid + Nelder-Mead", "time": t_peer, "first": t_peer_first, "failed": True,
                     "work": f"{peer_run['jumps']} jumps, none feasible", "decision": {},
                     "distance": math.nan, "idas": math.nan})
    return {"config": name, "rows": rows, "note": note, "decisions": len(decisions),
            "decision_ranges": decisions}


def compare_continuation(name: str, cfg: Config, problem: Problem, n: int, repeat: bool = True) -> dict:
    key, values = problem.continuation_key, problem.continuation_values
    peer_run, t_peer_first = _timed(lambda: peer_continuation(cfg, problem, n))
    runs, t_coll_first = _timed(lambda: continuation(cfg, problem, key, values))
    t_peer, t_coll = t_peer_first, t_coll_first
    if repeat:
        peer_run, t_peer = _timed(lambda: peer_continuation(cfg, problem, n))
        runs, t_coll = _timed(lambda: continuation(cfg, problem, key, values))
    speeds = []
    for v, r, p in zip(values, runs, peer_run["per"], strict=True):
        cv = cfg.replace(**{key: float(v)})
        _seen(r.trajectory if r.ok else None)
        speeds.append({"value": float(v),
                       "coll": r.decision if r.ok else None, "coll_idas": r.summary["resimulated_distance"]
                       if r.ok else math.nan, "coll_status": r.status,
                       "peer": p["decision"] if p else None,
                       "peer_idas": idas_distance(cv, p["decision"]) if p else math.nan})
    iters = sum(r.summary["iterations"] for r in runs)
    ok = sum(r.ok for r in runs)
    rows = [{"method": "collocation", "time": t_coll, "first": t_coll_first,
             "work": f"{iters} IPOPT iterations, {ok}/{len(runs)} verified", "speeds": speeds,
             "side": "coll"},
            {"method": "grid + Nelder-Mead", "time": t_peer, "first": t_peer_first,
             "work": f"{peer_run['jumps']} jumps", "speeds": speeds, "side": "peer"}]
    return {"config": name, "rows": rows, "note": f"{len(values)} speeds", "speeds": speeds,
            "key": key, "decisions": len(problem.decisions), "decision_ranges": problem.decisions}


# --------------------------------------------------------------------------- tables

def _f(x, digits):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def table(results: list[dict]) -> str:
    lines = ["| config | method | time [s] (first call) | work | decisions | distance, own [m] | "
             "distance, IDAS [m] |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for res in results:
        for row in res["rows"]:
            t = f"{row['time']:.3f} ({row['first']:.3f})"
            if "speeds" in row:
                side = row["side"]
                d = [s[f"{side}_idas"] for s in row["speeds"]]
                dec = f"{SYMBOL[ALPHA]} at {len(d)} speeds (table below)"
                lines.append(f"| {res['config']} | {row['method']} | {t} | {row['work']} | {dec} | – | "
                             f"mean {_f(float(np.nanmean(d)), 5)} |")
                continue
            dec = fmt_decision(row["decision"]) if row["decision"] else "–"
            if row.get("profile"):
                dec += " and a profile u(t)"
            lines.append(f"| {res['config']} | {row['method']} | {t} | {row['work']} | {dec} | "
                         f"{_f(row['distance'], 5)} | {_f(row['idas'], 5)} |")
    return "\n".join(lines)


def speed_table(res: dict) -> str:
    key = res["key"]
    lines = [f"| {SYMBOL.get(key, key)}{UNIT.get(key, '')} | α0 collocation [°] | α0 grid + NM [°] | "
             "IDAS collocation [m] | IDAS grid + NM [m] | difference [mm] |",
             "| --- | --- | --- | --- | --- | --- |"]
    for s in res["speeds"]:
        a_c = s["coll"][ALPHA] if s["coll"] else None
        a_p = s["peer"][ALPHA] if s["peer"] else None
        diff = 1e3 * (s["coll_idas"] - s["peer_idas"])
        lines.append(f"| {s['value']:g} | {_f(a_c, 3)} | {_f(a_p, 3)} | {_f(s['coll_idas'], 5)} | "
                     f"{_f(s['peer_idas'], 5)} | {_f(diff, 3)} |")
    return "\n".join(lines)


def on_bounds(decision: dict | None, decisions) -> list[str]:
    """The decisions of ``decision`` that sit on a bound of their range, as "α0 = 20° (lower)"."""
    out = []
    for d in decisions:
        v = (decision or {}).get(d.key)
        for bound, name in ((d.lower, "lower"), (d.upper, "upper")):
            if v is not None and abs(v - bound) <= 1e-6 * (d.upper - d.lower):
                out.append(f"{SYMBOL.get(d.key, d.key)} = {bound:g}{UNIT.get(d.key, '')} ({name})")
    return out


def verdict(results: list[dict]) -> str:
    """One line per config: which is faster (repeat calls) and by how much, the IDAS difference,
    and where the two answers sit on different bounds (different maxima)."""
    lines = ["| config | decisions | time collocation / peer | IDAS distance collocation − peer [mm] | "
             "decisions on a bound (collocation; peer) |", "| --- | --- | --- | --- | --- |"]
    for res in results:
        c, p = res["rows"]
        decs = res["decision_ranges"]
        if "speeds" in c:
            diffs = [1e3 * (s["coll_idas"] - s["peer_idas"]) for s in res["speeds"]]
            dd = f"{np.nanmin(diffs):+.3f} … {np.nanmax(diffs):+.3f} ({res['note']})"
            nc = sum(bool(on_bounds(s["coll"], decs)) for s in res["speeds"])
            npr = sum(bool(on_bounds(s["peer"], decs)) for s in res["speeds"])
            where = f"{nc} of {len(diffs)} speeds; {npr} of {len(diffs)} speeds"
        else:
            dd = f"{1e3 * (c['idas'] - p['idas']):+.3f}"
            if res["note"]:
                dd += f" ({res['note']})"
            where = (f"{', '.join(on_bounds(c['decision'], decs)) or 'none'}; "
                     f"{', '.join(on_bounds(p['decision'], decs)) or 'none'}")
        ratio = c["time"] / p["time"]
        lines.append(f"| {res['config']} | {res['decisions']} | {ratio:.2f} | {dd} | {where} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="optimal_technique and technique_and_knee, coarse grids")
    ap.add_argument("--config", action="append", choices=CONFIGS, help="only this config (repeatable)")
    args = ap.parse_args(argv)
    grid = QUICK_GRID if args.quick else GRID
    names = args.config or (QUICK_CONFIGS if args.quick else CONFIGS)
    t0 = time.perf_counter()
    results = [compare(name, grid) for name in names]
    sizes = ", ".join(f"{n}^{k}" for k, n in grid.items())
    print(f"Collocation against grid + Nelder-Mead on the checked batch kernel "
          f"({'--quick' if args.quick else 'full'}: grids {sizes} by number of decisions; "
          f"{platform.python_implementation()} {platform.python_version()}, {platform.machine()}).\n")
    print(table(results))
    for res in results:
        if "speeds" in res:
            print(f"\n{res['config']}, per speed:\n")
            print(speed_table(res))
    print("\nSummary (repeat calls):\n")
    print(verdict(results))
    _, problem = load_problem(ROOT / "configs" / f"{names[0]}.yaml")
    print(f"\nFibre strain over every IDAS re-simulation of an answer: {FIBRE_STRAIN[0]:.3f} … "
          f"{FIBRE_STRAIN[1]:.3f} (the collocation's limits, not checked by the peer: "
          f"{problem.min_fibre_strain:g} … {problem.max_fibre_strain:g}).")
    print(f"\n(benchmark total {time.perf_counter() - t0:.1f} s)")
    return results


if __name__ == "__main__":
    main()
