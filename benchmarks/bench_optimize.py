"""Speed of the collocation optimum, against a golden-section search on IDAS simulations (the
simulation-based way to find alpha_opt) in the same process.

    python benchmarks/bench_optimize.py

1. configs/optimal_technique.yaml, one start (guess 62 deg), no multistart, no refinement check:
   first solve (building the NLP and its derivatives) and a repeat solve; the golden-section search
   over alpha0 in [40, 89] deg on IDAS to 0.01 deg as the baseline.
2. configs/optimal_speed_continuation.yaml: 10 speeds, each warm-started from its neighbour.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from longjump_ocp import simulate
from longjump_ocp.ocp import continuation, load_problem, optimize

ROOT = Path(__file__).resolve().parents[1]
ALPHA = "touchdown.angle_of_attack"


def golden(cfg, lo=40.0, hi=89.0, tol=0.01):
    invphi = (math.sqrt(5) - 1) / 2
    n = 0

    def f(a):
        nonlocal n
        n += 1
        return simulate(cfg.replace(**{ALPHA: a})).summary["distance"] or -math.inf

    c, d = hi - invphi * (hi - lo), lo + invphi * (hi - lo)
    fc, fd = f(c), f(d)
    while hi - lo > tol:
        if fc >= fd:
            hi, d, fd = d, c, fc
            c = hi - invphi * (hi - lo)
            fc = f(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + invphi * (hi - lo)
            fd = f(d)
    a = 0.5 * (lo + hi)
    return a, f(a), n


def main() -> None:
    cfg, problem = load_problem(ROOT / "configs" / "optimal_technique.yaml")
    single = problem.with_settings(multistart=(), refine_check=False)
    t0 = time.perf_counter()
    first = optimize(cfg, single)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    again = optimize(cfg, single)
    t_again = time.perf_counter() - t0
    t0 = time.perf_counter()
    a_g, d_g, n_g = golden(cfg)
    t_golden = time.perf_counter() - t0
    s = again.summary
    print("one optimum (configs/optimal_technique.yaml, one start from 62 deg, incl. IDAS guess and "
          "IDAS re-simulation):")
    print(f"  collocation: first solve {t_first:.2f} s (builds the NLP), repeat {t_again:.2f} s;"
          f" alpha_opt {s['decision'][ALPHA]:.3f} deg, {s['distance']:.5f} m"
          f" (IDAS re-simulation {s['resimulated_distance']:.5f} m), {s['iterations']} IPOPT iterations")
    print(f"  golden section on IDAS to 0.01 deg: {t_golden:.2f} s, {n_g} simulations,"
          f" alpha_opt {a_g:.3f} deg, {d_g:.5f} m")
    print(f"  ratio golden / collocation (repeat): {t_golden / t_again:.1f}x")
    assert first.ok and again.ok

    cfg, problem = load_problem(ROOT / "configs" / "optimal_speed_continuation.yaml")
    t0 = time.perf_counter()
    runs = continuation(cfg, problem, problem.continuation_key, problem.continuation_values)
    t_cont = time.perf_counter() - t0
    ok = sum(r.ok for r in runs)
    print(f"continuation over v0 = {', '.join(f'{v:g}' for v in problem.continuation_values)} m/s:"
          f" {t_cont:.2f} s in total, {ok}/{len(runs)} converged and verified")


if __name__ == "__main__":
    main()
