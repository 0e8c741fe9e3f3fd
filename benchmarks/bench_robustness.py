"""Robustness of the collocation optimum from random starts.

    python benchmarks/bench_robustness.py            # 20 starts on every optimisation config
    python benchmarks/bench_robustness.py --quick    # 5 starts on optimal_technique and technique_and_knee

For each optimisation config in ``configs/``, ``--starts`` guesses drawn uniformly within the bounds
of its decisions (numpy's default generator, seeded with ``--seed``; one generator per config, so a
config's starts do not depend on which others run). Each is solved by
:func:`longjump_ocp.ocp.optimize` with that start as the guess and nothing else: no multistart, no
start grid (``sweep_guess`` off), no re-solve on twice the intervals (it starts from the optimum
and says nothing about the start). The IDAS re-simulation stays: a start counts as converged only
when ``optimize`` reports it optimal, i.e. IPOPT converged and IDAS reproduced the distance.
The continuation config is solved at its config's own speed, without the continuation.

Reported per config: how many starts converged; the distinct optima they reached (two optima are
the same when every decision agrees within ``SAME_DECISION`` of its range and the IDAS distances
within ``SAME_DISTANCE``), each with its count, local optima included; the time per start; and every
failure with IPOPT's status from each of its attempts. A failed solve must come back sealed: no
distance in its summary, and asking it for its distance or decision raises ``OptimizationFailed``;
the benchmark checks that for every failure and exits with status 1 if one is not.

The output is Markdown tables, to paste into docs/peers.md as they are.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from longjump_ocp import simulate
from longjump_ocp.config import Config
from longjump_ocp.ocp import OptimizationFailed, Problem, load_problem, optimize

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/ocp",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("optimal_technique", "technique_and_knee", "optimal_design", "optimal_excitation",
           "optimal_speed_continuation")
QUICK_CONFIGS = ("optimal_technique", "technique_and_knee")
SEED = 13
STARTS = 20  #: starts per config (--quick: 5)
#: two optima are one when every decision agrees within this fraction of its range ...
SAME_DECISION = 0.01
#: ... and their IDAS distances within this [m] (and they end with the same take-off event)
SAME_DISTANCE = 1e-3
#: the local-maximum check: each decision moved by this fraction of its range either way ...
PERTURB = 0.005
#: ... must not gain more than this IDAS distance [m]
GAIN_TOL = 1e-3
SYMBOL = {"touchdown.angle_of_attack": "α0", "touchdown.knee_angle": "φ0", "muscle.area_ratio": "R_A",
          "muscle.fibre_length_ratio": "R_ℓ"}
UNIT = {"touchdown.angle_of_attack": "°", "touchdown.knee_angle": "°"}


def fmt_decision(decision: dict) -> str:
    return ", ".join(f"{SYMBOL.get(k, k)} = {v:.4g}{UNIT.get(k, '')}" for k, v in decision.items())


@dataclass
class Start:
    """One random start and what ``optimize`` made of it."""

    guess: dict
    ok: bool
    time: float
    iterations: int
    decision: dict = field(default_factory=dict)
    distance: float = math.nan  # the collocation's [m]
    idas: float = math.nan  # the IDAS re-simulation's [m]
    ending: str = ""  # the take-off event the optimum ends with
    profile: dict = field(default_factory=dict)  # the control profiles {key: (knots, values)}, if any
    statuses: list = field(default_factory=list)  # "ending: IPOPT's status" of each attempt
    reason: str = ""
    sealed: bool = True  # a failure: no distance, and asking for one raises OptimizationFailed


def random_starts(problem: Problem, n: int, seed: int) -> list[dict]:
    """``n`` guesses uniform within the decisions' bounds (config units), seeded."""
    rng = np.random.default_rng(seed)
    lo = np.array([d.lower for d in problem.decisions])
    hi = np.array([d.upper for d in problem.decisions])
    return [dict(zip(problem.keys, map(float, lo + rng.random(lo.size) * (hi - lo)), strict=True))
            for _ in range(n)]


def single(problem: Problem) -> Problem:
    """``problem`` solved from its guess alone: no multistart, no start grid, no refinement."""
    return problem.with_settings(multistart=(), sweep_guess=0, refine_check=False)


def is_sealed(res) -> bool:
    """Whether a failed result carries no answer: no distance or decision in its summary, and
    ``distance`` and ``decision`` raise :class:`OptimizationFailed`."""
    if res.summary.get("distance") is not None or res.summary.get("decision") is not None:
        return False
    for name in ("distance", "decision"):
        try:
            getattr(res, name)
        except OptimizationFailed:
            continue
        return False
    return True


def solve_start(cfg: Config, problem: Problem, guess: dict) -> Start:
    """``optimize`` from ``guess`` alone (see :func:`single`), recorded."""
    t0 = time.perf_counter()
    res = optimize(cfg, single(problem).with_guess(guess))
    t = time.perf_counter() - t0
    statuses = [f"{a.ending}: {a.status}" for a in res.attempts]
    iters = int(res.summary.get("iterations") or 0)
    if res.ok:
        ranges = {c.key: (c.lower, c.upper) for c in problem.controls}
        profile = {k: (res.summary["control_knots"], np.clip(v, *ranges[k]))
                   for k, v in res.summary.get("controls", {}).items()}
        return Start(guess, True, t, iters, res.decision, res.distance, res.summary["resimulated_distance"],
                     res.summary["ending"], profile, statuses)
    return Start(guess, False, t, iters, statuses=statuses, reason=res.summary.get("reason", ""),
                 sealed=is_sealed(res))


def clusters(problem: Problem, starts: list[Start]) -> list[dict]:
    """The distinct optima of the converged starts, best first: decision, distances, count."""
    span = np.array([d.upper - d.lower for d in problem.decisions])
    found: list[dict] = []
    for s in sorted((s for s in starts if s.ok), key=lambda s: -s.idas):
        x = np.array([s.decision[k] for k in problem.keys])
        for c in found:
            same_x = np.all(np.abs(x - c["x"]) <= SAME_DECISION * span)
            if same_x and abs(s.idas - c["idas"]) <= SAME_DISTANCE and s.ending == c["ending"]:
                c["count"] += 1
                break
        else:
            found.append({"x": x, "decision": s.decision, "distance": s.distance, "idas": s.idas, "count": 1,
                          "ending": s.ending, "profile": s.profile})
    return found


def local_check(cfg: Config, problem: Problem, optimum: dict) -> str:
    """Whether an optimum is a local maximum of the IDAS distance: each decision moved by
    ``PERTURB`` of its range either way (within its bounds; a control profile held), re-simulated by
    IDAS; no move may gain more than ``GAIN_TOL``. "yes", or which move gains how much."""
    best_gain, best_move = -math.inf, ""
    for d in problem.decisions:
        step = PERTURB * (d.upper - d.lower)
        for sign in (-1, 1):
            v = min(max(optimum["decision"][d.key] + sign * step, d.lower), d.upper)
            if v == optimum["decision"][d.key]:
                continue
            moved_cfg = cfg.replace(**{**optimum["decision"], d.key: v})
            res = simulate(moved_cfg, controls=optimum["profile"] or None)
            moved = res.summary["distance"]
            if moved is not None and moved - optimum["idas"] > best_gain:
                best_gain = moved - optimum["idas"]
                best_move = f"{SYMBOL.get(d.key, d.key)} {sign * step:+.3g}{UNIT.get(d.key, '')}"
    if best_gain <= GAIN_TOL:
        return "yes"
    return f"no: {best_move} gains {1e3 * best_gain:.1f} mm"


def run(name: str, n: int, seed: int) -> dict:
    cfg, problem = load_problem(ROOT / "configs" / f"{name}.yaml")
    starts = [solve_start(cfg, problem, g) for g in random_starts(problem, n, seed)]
    found = clusters(problem, starts)
    for c in found:
        c["local"] = local_check(cfg, problem, c)
    return {"config": name, "problem": problem, "starts": starts, "optima": found}


def _pct(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.0f} %)"


def summary_table(results: list[dict]) -> str:
    lines = ["| config | decisions | starts | converged | to the best optimum | distinct optima | "
             "reported optima that are no local maximum | time per start [s] (median, max) | "
             "failures sealed |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        st, opt = r["starts"], r["optima"]
        n, ok = len(st), sum(s.ok for s in st)
        best = opt[0]["count"] if opt else 0
        times = np.array([s.time for s in st])
        fails = [s for s in st if not s.ok]
        sealed = f"{sum(s.sealed for s in fails)}/{len(fails)}" if fails else "–"
        false = sum(c["count"] for c in opt if c.get("local", "yes") != "yes")
        lines.append(f"| {r['config']} | {len(r['problem'].decisions)} | {n} | {_pct(ok, n)} | "
                     f"{_pct(best, n)} | {len(opt)} | {_pct(false, n)} | "
                     f"{np.median(times):.2f}, {times.max():.2f} | {sealed} |")
    return "\n".join(lines)


def optima_table(results: list[dict]) -> str:
    lines = ["| config | optimum | decisions | ending | distance, collocation [m] | distance, IDAS [m] | "
             f"starts | local maximum of the IDAS distance (±{100 * PERTURB:g} % of each range) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        for i, c in enumerate(r["optima"]):
            label = "best" if i == 0 else f"local {i}"
            dec = fmt_decision(c["decision"]) + (" and a profile" if c.get("profile") else "")
            lines.append(f"| {r['config']} | {label} | {dec} | {c['ending']} | {c['distance']:.5f} | "
                         f"{c['idas']:.5f} | {c['count']} | {c.get('local', '–')} |")
    return "\n".join(lines)


def failures_table(results: list[dict]) -> str:
    lines = ["| config | start | ending: IPOPT status of each attempt | time [s] | sealed |",
             "| --- | --- | --- | --- | --- |"]
    for r in results:
        for s in r["starts"]:
            if not s.ok:
                what = "; ".join(s.statuses) or s.reason
                if not s.statuses or all(a.endswith("Solve_Succeeded") for a in s.statuses):
                    what = s.reason  # converged, but not verified by IDAS: say why
                lines.append(f"| {r['config']} | {fmt_decision(s.guess)} | {what} | {s.time:.2f} | "
                             f"{'yes' if s.sealed else 'NO'} |")
    return "\n".join(lines) if len(lines) > 2 else "No start failed."


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 starts on two configs")
    ap.add_argument("--starts", type=int, help=f"starts per config (default {STARTS}, --quick 5)")
    ap.add_argument("--seed", type=int, default=SEED, help=f"seed of the starts (default {SEED})")
    ap.add_argument("--config", action="append", choices=CONFIGS, help="only this config (repeatable)")
    args = ap.parse_args(argv)
    n = args.starts or (5 if args.quick else STARTS)
    names = args.config or (QUICK_CONFIGS if args.quick else CONFIGS)
    t0 = time.perf_counter()
    results = [run(name, n, args.seed) for name in names]
    print(f"Random starts uniform within the decisions' bounds (seed {args.seed}), each solved by optimize "
          "alone (no multistart, no start grid, no re-solve at 2N; the IDAS re-simulation kept).\n")
    print(summary_table(results))
    print(f"\nThe optima reached (one optimum: decisions within {SAME_DECISION:g} of their range and IDAS "
          f"distances within {1e3 * SAME_DISTANCE:g} mm):\n")
    print(optima_table(results))
    print("\nFailures:\n")
    print(failures_table(results))
    print(f"\n(benchmark total {time.perf_counter() - t0:.1f} s)")
    if not all(s.sealed for r in results for s in r["starts"]):
        print("a failed solve came back with an answer", file=sys.stderr)
        sys.exit(1)
    return results


if __name__ == "__main__":
    main()
