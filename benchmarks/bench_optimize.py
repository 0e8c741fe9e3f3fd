"""Where the time of an optimum goes, for every optimisation config, and the collocation against a
golden-section search on IDAS simulations (the simulation-based way to find alpha_opt).

    python benchmarks/bench_optimize.py              # phase table per config, in this process
    python benchmarks/bench_optimize.py --process    # and the whole process from the shell
    python benchmarks/bench_optimize.py --before     # beside the solver as it was (BEFORE)
    python benchmarks/bench_optimize.py --fast       # trust region against one solve first (fast_start),
                                                     # and that solve on the expanded NLP against MX
    python benchmarks/bench_optimize.py --only optimal_design --repeat 3
    python benchmarks/bench_optimize.py --diagnose   # why the design problem was slow

1. For each optimisation config (and the sensitivity report at the optimum): the first solve in
   this process, split into its phases (``summary["phases"]`` of :func:`longjump_ocp.ocp.optimize`):
   building the NLP, the starting guesses (batch-engine sweep, IDAS simulation of the guess),
   IPOPT (and of that the time in the NLP's function evaluations), the IDAS re-simulation, the 2N
   refinement check; then IPOPT's iterations and a repeat solve (the NLP already built).
   ``--before``: each config also solved with the solver as it was before its fast paths, as
   settings (:data:`BEFORE`: MX evaluation, the exact Hessian, the 2N check from an IDAS
   simulation), alternating with the solver as it is, in the same process. ``--fast``: instead,
   each config with ``fast_start`` off (square problem and trust region) and on (one free solve
   from the guess first, the trust region as its fallback), alternating, the rest as configured.
2. ``--process``: the same configs as ``longjump-ocp optimize CONFIG --out DIR`` (and
   ``longjump-ocp sensitivity``), timed from the shell, best of ``--repeat`` runs.
3. ``--diagnose``: IPOPT's log of the design problem's first free round with the exact and the
   limited-memory Hessian, and the design problem from hand-picked starts.
4. configs/optimal_technique.yaml, one start, no refinement check, against the golden-section
   search over alpha0 in [40, 89] deg on IDAS to 0.01 deg (the baseline).

Times depend on the machine and its load: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from longjump_ocp import simulate
from longjump_ocp.ocp import continuation, load_problem, optimize

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/ocp",
    "longjump_ocp/sensitivity.py",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

ROOT = Path(__file__).resolve().parents[1]
ALPHA = "touchdown.angle_of_attack"
#: The optimisation configs benchmarked, and the report at the optimum.
CONFIGS = ("optimal_technique", "technique_and_knee", "optimal_design", "optimal_excitation",
           "optimal_speed_continuation")
REPORT = "sensitivity_optimum"
COLUMNS = ("build", "guess", "global_scan", "ipopt", "ipopt_functions", "resimulation", "refinement")
#: The solver as it was before the fast paths, as settings: MX evaluation, IPOPT's exact Hessian,
#: the 2N check started from an IDAS simulation (``--before`` runs every config this way too).
BEFORE = {"expand": False, "hessian": "exact", "refine_from": "simulation"}
#: ``--fast``: the two ways a start is solved, as settings (the rest as each config says).
FAST = {"trust region": {"fast_start": False}, "one solve": {"fast_start": True}}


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


def _add(total: dict, phases: dict) -> None:
    for k, v in phases.items():
        total[k] = total.get(k, 0) + v


def solve_config(name: str, before: bool | dict = False) -> dict:
    """One run of config ``name`` in this process (``before``: with :data:`BEFORE`, or with these
    settings): wall time, summed phases, iterations, answer."""
    cfg, problem = load_problem(ROOT / "configs" / f"{name}.yaml")
    if before:
        problem = problem.with_settings(**(BEFORE if before is True else before))
    t0 = time.perf_counter()
    if problem.continuation_key:
        runs = continuation(cfg, problem, problem.continuation_key, problem.continuation_values)
    else:
        runs = [optimize(cfg, problem)]
    wall = time.perf_counter() - t0
    phases: dict = {}
    for r in runs:
        _add(phases, r.summary.get("phases", {}))
    ok = sum(r.ok for r in runs)
    last = runs[-1] if len(runs) == 1 else None
    return {"wall": wall, "phases": phases, "ok": f"{ok}/{len(runs)}",
            "iterations": sum(r.summary["iterations"] for r in runs),
            "refinement_iterations": sum(r.summary.get("refinement_iterations", 0) for r in runs),
            "answer": "" if last is None or not last.ok else
            f"{last.distance:.5f} m at " + ", ".join(f"{k.split('.')[-1]} {v:.4g}"
                                                     for k, v in last.decision.items())}


def report_run(before: bool | dict = False) -> dict:
    """The sensitivity report at the optimum as the command line makes it (with the paper's
    one-at-a-time changes, each re-optimised), in this process: optimum, derivatives, the rest."""
    from longjump_ocp.paper.sensitivity import build_report
    from longjump_ocp.sensitivity_report import load_sensitivity

    cfg, spec = load_sensitivity(ROOT / "configs" / f"{REPORT}.yaml")
    if before:
        spec = {**spec, "problem": spec["problem"].with_settings(**(BEFORE if before is True else before))}
    import longjump_ocp.ocp as ocp

    iterations, solve = [], ocp.optimize

    def counted(*args, **kw):  # every optimum the report solves, with its IPOPT iterations
        res = solve(*args, **kw)
        iterations.append(res.summary["iterations"])
        return res

    ocp.optimize = counted
    try:
        t0 = time.perf_counter()
        doc = build_report(cfg, spec)
        wall = time.perf_counter() - t0
    finally:
        ocp.optimize = solve
    return {"wall": wall, "optimum": doc["optimum_time"], "derivatives": doc["time"],
            "finite_changes": wall - doc["optimum_time"] - doc["time"],
            "iterations": doc["optimum"]["iterations"], "changes": len(doc.get("finite_changes", [])),
            "change_iterations": iterations[1:]}


def diagnose_design() -> None:
    """Why configs/optimal_design.yaml was slow: IPOPT's log (print_level 5) of the first free round
    from the sweep start (the decisions free within +-0.05 of their range, warm-started from the
    square problem as the solver does), with the exact and with the limited-memory Hessian:
    iterations, restoration-phase iterations, iterations whose Hessian IPOPT had to regularise and
    the largest regularisation delta_w, and how the round ended."""
    import re

    import casadi as ca
    import numpy as np

    from longjump_ocp.ocp import nlp_bounds, problem_solvers, sweep_start
    from longjump_ocp.ocp.solver import WARM_START

    cfg, problem = load_problem(ROOT / "configs" / "optimal_design.yaml")
    guess = sweep_start(cfg, problem, problem.settings.sweep_guess)
    sim = simulate(cfg.replace(**guess))
    tr, cold, _ = problem_solvers(cfg, problem, sim.ending)
    lbw, ubw, lbg, ubg = nlp_bounds(tr, cfg, problem)
    theta0 = np.array([guess[k] for k in problem.keys])
    w0 = tr.guess_from(theta0, sim.summary["contact_time"], sim.series,
                       tr.model.algebraic_series(sim.series, cfg))
    th, p, s0 = tr.layout.w["theta"], np.asarray(cfg.vector()), tr.scaled(theta0)
    lo, hi = lbw.copy(), ubw.copy()
    lo[th] = hi[th] = s0
    sq = cold(x0=w0, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg, p=p)
    radius = problem.settings.trust_region
    lo[th], hi[th] = np.maximum(0, s0 - radius), np.minimum(1, s0 + radius)
    lam_x = np.asarray(sq["lam_x"]).ravel().copy()
    lam_x[th] = 0.0
    nlp = {"x": tr.w, "f": -tr.distance, "g": tr.g, "p": tr.p_nlp}
    print(f"\nconfigs/optimal_design.yaml, first free round from the sweep start "
          f"{ {k.split('.')[-1]: round(v, 4) for k, v in guess.items()} } "
          f"(square problem: {cold.stats()['iter_count']} iterations):\n")
    print("| Hessian | status | iterations | restoration iterations | regularised iterations | "
          "largest delta_w | distance [m] |\n|---|---|---:|---:|---:|---:|---:|")
    for hessian in ("exact", "limited-memory"):
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "ipopt.txt"
            opts = {"print_level": 0, "file_print_level": 5, "output_file": str(log), "sb": "yes",
                    "tol": problem.settings.tol, "max_iter": problem.settings.max_iter,
                    "hessian_approximation": hessian, **WARM_START}
            free = ca.nlpsol("free", "ipopt", nlp, {"ipopt": opts, "print_time": False})
            r = free(x0=sq["x"], lam_x0=lam_x, lam_g0=sq["lam_g"], lbx=lo, ubx=hi, lbg=lbg, ubg=ubg, p=p)
            rows = [ln.split() for ln in log.read_text().splitlines() if re.match(r"^\s*\d+r?\s+-?\d", ln)]
        rg = [float(x[6]) for x in rows if x[6] != "-"]
        st = free.stats()
        print(f"| {hessian} | {st['return_status']} | {st['iter_count']} | "
              f"{sum(x[0].endswith('r') for x in rows)} | {len(rg)} | "
              f"{f'1e{max(rg):.0f}' if rg else '-'} | {-float(r['f']):.5f} |")


def design_starts() -> None:
    """configs/optimal_design.yaml from five hand-picked starts (no sweep, no refinement check), with
    the exact and the limited-memory Hessian: how many converge, to what, in how many iterations."""
    cfg, problem = load_problem(ROOT / "configs" / "optimal_design.yaml")
    starts = [(65, 100, 0.16), (60, 500, 0.3), (45, 50, 0.1), (75, 800, 0.45), (55, 300, 0.06)]
    print("\nconfigs/optimal_design.yaml from hand-picked starts (alpha0, R_A, R_l), sweep off:\n")
    print("| start | Hessian | status | distance [m] | alpha0, R_A, R_l | iterations |")
    print("|---|---|---|---:|---|---:|")
    for hessian in ("exact", "limited-memory"):
        for g in starts:
            pr = problem.with_settings(sweep_guess=0, refine_check=False, hessian=hessian)
            r = optimize(cfg, pr.with_guess(dict(zip(problem.keys, g, strict=True))))
            s = r.summary
            dec = ", ".join(f"{v:.4g}" for v in s["decision"].values()) if r.ok else "-"
            why = "" if r.ok else " (" + s["reason"].split("}: ")[-1].split(" after")[0] + ")"
            print(f"| {g} | {hessian} | {s['status']}{why} | "
                  f"{'-' if not r.ok else f'{r.distance:.6f}'} | {dec} | {s['iterations']} |", flush=True)


def fast_expand() -> None:
    """The one free solve (fast_start) on the whole NLP expanded to SX (as the solver builds it)
    against the MX NLP, on the configs that use it (one start, no 2N check): the first solve with
    that solver's build, a repeat, the build and IPOPT's iterations."""
    import longjump_ocp.ocp.solver as solver

    expand_default = solver.FAST_EXPAND

    print("\none solve first on the expanded NLP (SX) and on the MX NLP (one start, no 2N check) [s]:\n")
    print("| config | NLP | first solve | of it the build | repeat | iterations |")
    print("|---|---|---:|---:|---:|---:|")
    for name in ("optimal_technique", "technique_and_knee", "optimal_excitation"):
        cfg, problem = load_problem(ROOT / "configs" / f"{name}.yaml")
        pr = problem.with_settings(multistart=(), refine_check=False, fast_start=True)
        optimize(cfg, pr.with_settings(fast_start=False))  # the square and trust-region NLP built
        for expand in (False, True):
            solver.FAST_EXPAND = expand
            solver._fast_solver.cache_clear()
            t0 = time.perf_counter()
            first = optimize(cfg, pr)
            t1 = time.perf_counter()
            optimize(cfg, pr)
            t2 = time.perf_counter()
            print(f"| {name} | {'SX (expanded)' if expand else 'MX'} | {t1 - t0:.2f} | "
                  f"{first.summary['phases']['build']:.2f} | {t2 - t1:.2f} | {first.summary['iterations']} |",
                  flush=True)
    solver.FAST_EXPAND = expand_default
    solver._fast_solver.cache_clear()


def folder_time() -> None:
    """What the command line spends after the solve: writing one optimum's result folder (its
    figures, the IDAS trajectory, optimum.json), which a continuation does once per value."""
    cfg, problem = load_problem(ROOT / "configs" / "optimal_technique.yaml")
    res = optimize(cfg, problem.with_settings(multistart=(), refine_check=False))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res.save(Path(tmp) / "out")
        t_save = time.perf_counter() - t0
        figures = len(list((Path(tmp) / "out").glob("*.png")))
    print(f"\nwriting one optimum's result folder ({figures} figures): {t_save:.2f} s, against "
          f"{res.summary['solve_time']:.2f} s for its solve (one start, no 2N check)", flush=True)


def process_time(name: str, repeat: int) -> float:
    """Best of ``repeat`` whole processes of the command-line run of config ``name`` [s]."""
    command = "sensitivity" if name == REPORT else "optimize"
    best = math.inf
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "longjump_ocp.cli", command,
                            str(ROOT / "configs" / f"{name}.yaml"), "--out", str(Path(tmp) / "out")],
                           check=True, stdout=subprocess.DEVNULL)
            best = min(best, time.perf_counter() - t0)
    return best


def phase_table(names, repeat: int, before: bool, fast: bool = False) -> None:
    variants = ([(k, v) for k, v in FAST.items()] if fast else
                [("before", True), ("now", False)] if before else [("now", False)])
    print("Phases of the first solve in this process [s] (IPOPT's function evaluations are part of "
          "its time; 2N: the refinement check's re-solve), IPOPT iterations, and the best of "
          f"{repeat} repeat solves" + (" (before: the solver settings of BEFORE)" if before else "")
          + (" (fast_start off: trust region; on: one solve first)" if fast else "") + ":\n")
    print("| config | solver | wall | NLP build | guesses | global check | IPOPT | of it functions "
          "| IDAS re-simulation | 2N check | iterations | 2N iterations | repeat | verified | optimum |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|")
    for name in names:
        for label, old in variants:
            first = solve_config(name, old)
            again = min((solve_config(name, old)["wall"] for _ in range(repeat)), default=math.nan)
            ph = first["phases"]
            print(f"| {name} | {label} | {first['wall']:.2f} | "
                  + " | ".join(f"{ph.get(c, 0):.2f}" for c in COLUMNS)
                  + f" | {first['iterations']} | {first['refinement_iterations']} | {again:.2f} | "
                  f"{first['ok']} | {first['answer']} |", flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--process", action="store_true", help="also time each config from the shell")
    ap.add_argument("--repeat", type=int, default=1, help="runs per timing (the best is shown)")
    ap.add_argument("--only", nargs="*", help="these configs only (names without .yaml)")
    ap.add_argument("--no-golden", action="store_true", help="leave out the golden-section baseline")
    ap.add_argument("--process-only", action="store_true", help="only the whole-process timings")
    ap.add_argument("--before", action="store_true",
                    help="also solve every config with the solver as it was (BEFORE), alternating")
    ap.add_argument("--diagnose", action="store_true",
                    help="only IPOPT's log of the design problem, and its hand-picked starts")
    ap.add_argument("--fast", action="store_true",
                    help="solve every config with fast_start off and on, alternating (instead of --before)")
    args = ap.parse_args(argv)
    if args.fast and not args.process_only:
        fast_expand()
    if args.diagnose:
        diagnose_design()
        design_starts()
        return
    names = [n for n in CONFIGS if not args.only or n in args.only]
    if not args.process_only:
        phase_table(names, args.repeat, args.before, args.fast)
    if (not args.only or REPORT in args.only) and not args.process_only:
        variants = (list(FAST.items()) if args.fast else
                    [("before", True), ("now", False)] if args.before else [("now", False)])
        for label, old in variants:
            r = report_run(old)
            print(f"\n{REPORT} report in process ({label}): {r['wall']:.2f} s = the "
                  f"optimum {r['optimum']:.2f} s ({r['iterations']} iterations) + the derivatives "
                  f"{r['derivatives']:.2f} s + {r['changes']} finite changes, each re-optimised, and the "
                  f"rest {r['finite_changes']:.2f} s; the changes' IPOPT iterations "
                  f"{r['change_iterations']} = {sum(r['change_iterations'])}", flush=True)
    if args.process or args.process_only:
        folder_time()
        print(f"\nWhole process from the shell (longjump-ocp optimize/sensitivity CONFIG --out DIR), "
              f"best of {args.repeat} [s]:\n")
        print("| config | process |\n|---|---:|")
        for name in names + ([REPORT] if not args.only or REPORT in args.only else []):
            print(f"| {name} | {process_time(name, args.repeat):.2f} |", flush=True)
    if args.no_golden or args.process_only or (args.only and "optimal_technique" not in args.only):
        return
    cfg, problem = load_problem(ROOT / "configs" / "optimal_technique.yaml")
    single = problem.with_settings(multistart=(), refine_check=False)
    optimize(cfg, single)
    t0 = time.perf_counter()
    again = optimize(cfg, single)
    t_again = time.perf_counter() - t0
    t0 = time.perf_counter()
    a_g, d_g, n_g = golden(cfg)
    t_golden = time.perf_counter() - t0
    s = again.summary
    print("\none optimum (configs/optimal_technique.yaml, one start from 62 deg, no refinement check, "
          "incl. the IDAS guess and re-simulation):")
    print(f"  collocation (NLP built): {t_again:.3f} s, IPOPT {s['phases']['ipopt']:.3f} s;"
          f" alpha_opt {s['decision'][ALPHA]:.3f} deg, {s['distance']:.5f} m"
          f" (IDAS re-simulation {s['resimulated_distance']:.5f} m), {s['iterations']} IPOPT iterations")
    print(f"  golden section on IDAS to 0.01 deg: {t_golden:.2f} s, {n_g} simulations,"
          f" alpha_opt {a_g:.3f} deg, {d_g:.5f} m")
    print(f"  ratio golden / collocation: {t_golden / t_again:.1f}x")
    assert again.ok


if __name__ == "__main__":
    main()
