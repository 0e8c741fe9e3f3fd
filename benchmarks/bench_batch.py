"""The batch engine against the IDAS layer and a plain scipy implementation, in one run.

    python benchmarks/bench_batch.py [--jumps N]

1. The same N jumps (alpha0 50-85 deg x v0 3-12 m/s, v0,y = 0, a deterministic spread) are run by
   the compiled batch kernel (longjump_ocp.batch), by IDAS one at a time (longjump_ocp.simulate),
   and by scipy's solve_ivp (LSODA, rtol 1e-8, atol 1e-10, exact laws, take-off event;
   tests/reference_impl.py). Prints jumps per second, the ratios and the largest distance
   differences.
2. The Fig. 5 grid (configs/fig5.yaml: 100 x 100 jumps) on the checked batch engine
   (longjump_ocp.batch.run_checked: error estimates, step refinement and IDAS fallback), against
   the checked engine of the revision before the faster kernel (``--before``) and the unchecked
   kernel of the revision before the checks (``--baseline``), each revision's batch.py loaded from
   git into this process; best of ``--repeat`` runs each, interleaved. Prints the time per jump,
   the SX instructions per step, the steps per jump and the time per jump-step, how many jumps
   each method settled, the largest distance change; a plain scipy LSODA integration
   (:func:`lsoda_distance`, settings ``LSODA``) of every ``LSODA_EVERY``-th jump of the grid, its
   time per jump against the checked engine's and against the whole process; the whole study's
   time (alpha_opt refined per v0) and the whole ``longjump-ocp sweep`` process's.
   ``--fig5-only`` runs this part alone.
Timings are ratios measured in the same process, not promises: load on the machine moves them all.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from longjump_ocp import batch, load_config, simulate
from longjump_ocp.batch import METHODS, BatchEngine, run_checked
from longjump_ocp.config import PARAM_KEYS
from longjump_ocp.studies import load_study, run_study

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/batch.py",
    "longjump_ocp/compile_cache.py",
    "longjump_ocp/studies",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("reference_impl", ROOT / "tests" / "reference_impl.py")
reference_impl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference_impl)


def jumps(n: int) -> list[dict]:
    rng = np.random.default_rng(0)
    return [{"touchdown.angle_of_attack": float(a), "touchdown.speed": float(v),
             "touchdown.vertical_speed": 0.0}
            for a, v in zip(rng.uniform(50, 85, n), rng.uniform(3, 12, n), strict=True)]


#: The last revision of batch.py before the checked kernel (its unchecked kernel is the baseline).
BASELINE = "c79eb6c"
#: The last revision before the faster kernel: its checked engine is the "before" of this record.
BEFORE = "5a23562"
#: scipy LSODA settings of the peer integration (:func:`lsoda_distance`), strict and loose.
LSODA = ({"rtol": 1e-8, "atol": 1e-10}, {"rtol": 1e-6, "atol": 1e-8})
#: Every LSODA_EVERY-th jump of the Fig. 5 grid is integrated by scipy LSODA (its time per jump
#: against the kernel's on the whole grid: LSODA takes a few ms a jump).
LSODA_EVERY = 250


def lsoda_distance(case: dict, rtol: float, atol: float, t_max: float = 0.5) -> float:
    """The distance [m] of one jump by a plain scipy LSODA integration (NaN without a take-off):
    the independent implementation of the exact laws in tests/reference_impl.py (the fibre length a
    state, v_CE from the inverted force-velocity law), its take-off events, nothing else (no dense
    output, no peaks: reference_impl.reference_jump samples those on a 0.01 ms grid, ten times the
    integration's cost)."""
    ref = reference_impl
    p = {**ref.DEFAULTS, **case}
    mod = ref._Model(p)
    alpha0 = np.radians(p["touchdown.angle_of_attack"])
    l_leg0 = 2.0 * mod.l * np.sin(mod.phi0 / 2.0)
    y0 = [-l_leg0 * np.cos(alpha0), l_leg0 * np.sin(alpha0), p["touchdown.speed"],
          p["touchdown.vertical_speed"], mod.l_f]
    events = [ref._event(lambda t, y: mod.tendon_strain(y), -1.0),
              ref._event(lambda t, y: np.hypot(y[0], y[1]) - 2.0 * mod.l, 1.0),
              ref._event(lambda t, y: mod.leg(y)[1] - np.radians(ref.KNEE_FLOOR_DEG), -1.0),
              ref._event(lambda t, y: y[1], -1.0)]
    sol = solve_ivp(mod.rhs, (0.0, t_max), y0, method="LSODA", rtol=rtol, atol=atol, events=events)
    fired = [i for i, te in enumerate(sol.t_events) if te.size]
    if not fired:
        return float("nan")
    first = min(fired, key=lambda k: sol.t_events[k][0])
    if first > 1:  # the knee floor or the hip on the ground: no take-off
        return float("nan")
    x, y, vx, vy = sol.y_events[first][0][:4]
    return float(x + vx / mod.g * (vy + np.sqrt(vy * vy + 2 * mod.g * max(y, 0.0))))


def baseline_module(rev: str):
    """``rev``'s longjump_ocp/batch.py, loaded as a module of this package (or None)."""
    try:
        source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:longjump_ocp/batch.py"],
                                check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"  (no baseline: git show {rev} failed: {exc})")
        return None
    path = Path(tempfile.mkdtemp()) / f"batch_{rev}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(f"longjump_ocp._batch_{rev}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
    except ImportError as exc:  # a revision whose batch.py needs modules this checkout lacks
        print(f"  (no baseline: {rev}'s batch.py does not import here: {exc})")
        return None
    return module


def baseline_engine_class(rev: str):
    """BatchEngine of ``rev``'s longjump_ocp/batch.py (or None)."""
    module = baseline_module(rev)
    return module.BatchEngine if module else None


def _step_instructions(eng) -> int:
    """SX instructions of one kernel step (the IMEX step; its event checks come on top)."""
    return eng._step_sx.n_instructions()


def fig5(rev: str, before: str, repeat: int) -> None:
    cfg, study = load_study(ROOT / "configs" / "fig5.yaml")
    xs, ys = np.meshgrid(study.x.values, study.y.values)
    P = np.tile(np.asarray(cfg.vector())[:, None], (1, xs.size))
    P[PARAM_KEYS.index("touchdown.angle_of_attack")] = xs.ravel()
    P[PARAM_KEYS.index("touchdown.speed")] = ys.ravel()
    n = P.shape[1]
    sim = cfg.simulation
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    run_checked(cfg, P[:, :4])
    t_build = time.perf_counter() - t0
    Base = baseline_engine_class(rev)
    base = Base.for_config(cfg) if Base else None
    if base:
        base.run(P[:, :4], sim.t_max, sim.min_knee_angle)
    prior = baseline_module(before)
    if prior:
        prior.run_checked(cfg, P[:, :4])
    runs = {"new": [], "base": [], "before": []}
    for _ in range(repeat):  # interleaved, best of repeat each
        t0 = time.perf_counter()
        out = run_checked(cfg, P)
        runs["new"].append(time.perf_counter() - t0)
        if base:
            t0 = time.perf_counter()
            base.run(P, sim.t_max, sim.min_knee_angle)
            runs["base"].append(time.perf_counter() - t0)
        if prior:
            t0 = time.perf_counter()
            was = prior.run_checked(cfg, P)
            runs["before"].append(time.perf_counter() - t0)
    t_new = min(runs["new"])
    counts = Counter(METHODS[m] for m in out["method"])
    print(f"Fig. 5 grid (configs/fig5.yaml), {n} jumps, best of {repeat}, interleaved (load average "
          f"{load_before:.2f} before, {os.getloadavg()[0]:.2f} after, on {os.cpu_count()} cores):")
    print(f"  checked batch engine: {t_new:.3f} s = {1e6 * t_new / n:.1f} us per jump "
          f"(kernel compilation or loading once: {t_build:.2f} s)")
    print(f"  jumps settled by: {dict(counts)}")
    eng = BatchEngine.for_config(cfg)
    steps = float(np.sum(out["steps"]))
    print(f"  kernel: {_step_instructions(eng)} SX instructions per step, {steps / n:.1f} full steps "
          f"per jump on average, {1e6 * t_new / steps:.3f} us per jump-step (checked engine, 2 threads)")
    # where the time goes: one more checked run with the compiled calls timed
    spent: Counter = Counter()
    calls: Counter = Counter()
    evaluate = batch._evaluate

    def timed(f, *args):
        t0 = time.perf_counter()
        try:
            return evaluate(f, *args)
        finally:
            spent[f.name()] += time.perf_counter() - t0
            calls[f.name()] += 1

    batch._evaluate = timed
    try:
        t0 = time.perf_counter()
        run_checked(cfg, P)
        t_all = time.perf_counter() - t0
    finally:
        batch._evaluate = evaluate
    rest = t_all - sum(spent.values())
    per_instruction = 1e9 * spent["chunk"] / steps / _step_instructions(eng)
    print(f"  where a checked run's {1e6 * t_all / n:.1f} us per jump go: compiled chunks of steps "
          f"{1e6 * spent['chunk'] / n:.1f} (with the verifications at 2h; {per_instruction:.2f} ns per "
          f"SX instruction of a step, 2 threads), locating the take-off {1e6 * spent['refine'] / n:.1f}, "
          f"touch-down {1e6 * spent['touchdown'] / n:.1f}, energy checks "
          f"{1e6 * spent['energy_check'] / n:.1f}, Python (the chunk loop, the checks, the reasons) "
          f"{1e6 * rest / n:.1f}; {calls['chunk']} calls of the compiled chunk from Python")
    if prior:
        t_was = min(runs["before"])
        took = np.isfinite(out["distance"]) & np.isfinite(was["distance"])
        rel = np.abs(out["distance"] - was["distance"]) / np.maximum(np.abs(was["distance"]), 1.0)
        worst = float(np.max(rel[took])) if took.any() else 0.0
        same = took & (out["method"] == 0) & (was["method"] == 0)  # settled at the 1 ms step by both
        worst_same = float(np.max(rel[same])) if same.any() else 0.0
        steps_was = float(np.sum(was["steps"]))
        print(f"  before ({before}, checked): {t_was:.3f} s = {1e6 * t_was / n:.1f} us per jump; "
              f"{_step_instructions(prior.BatchEngine.for_config(cfg))} SX instructions per step, "
              f"{1e6 * t_was / steps_was:.3f} us per jump-step; speed-up {t_was / t_new:.2f}x; "
              f"largest distance change {worst:.1e} of max(|d|, 1 m) ({worst_same:.1e} among the "
              f"jumps both settled at the batch step), statuses "
              f"{'unchanged' if np.array_equal(out['status'], was['status']) else 'changed'}")
    if base:
        t_old = min(runs["base"])
        print(f"  unchecked kernel of {rev}: {t_old:.3f} s;  ratio checked / baseline = {t_new / t_old:.3f}")
    # the peer: plain scipy LSODA on every LSODA_EVERY-th jump of the same grid
    pick = np.arange(0, n, LSODA_EVERY)
    cases = [{"touchdown.angle_of_attack": float(P[PARAM_KEYS.index("touchdown.angle_of_attack"), j]),
              "touchdown.speed": float(P[PARAM_KEYS.index("touchdown.speed"), j]),
              "touchdown.vertical_speed": 0.0} for j in pick]
    lsoda = []
    for settings in LSODA:
        t0 = time.perf_counter()
        ref = np.array([lsoda_distance(c, **settings) for c in cases])
        t_lsoda = (time.perf_counter() - t0) / pick.size
        lsoda.append(t_lsoda)
        d = out["distance"][pick]
        both = np.isfinite(d) & np.isfinite(ref)
        diff = float(np.max(np.abs(d[both] - ref[both]) / np.maximum(np.abs(ref[both]), 1.0)))
        print(f"  scipy LSODA (rtol {settings['rtol']:g}, atol {settings['atol']:g}, one jump at a time) on "
              f"{pick.size} of these jumps: {1e3 * t_lsoda:.2f} ms per jump, {t_lsoda * n:.1f} s for the "
              f"grid; the checked engine is {t_lsoda * n / t_new:.0f}x faster (largest distance "
              f"difference {diff:.1e} of max(|d|, 1 m))")
    t0 = time.perf_counter()
    res = run_study(cfg, study)
    t_study = time.perf_counter() - t0
    a9 = next(e for e in res.alpha_opt if e["y"] == 9.0)
    print(f"  the whole study with the refined alpha_opt per v0: {t_study:.2f} s;"
          f" alpha_opt at 9 m/s = {a9['alpha_opt']:.2f} deg, distance {a9['distance']:.3f} m")
    exe = Path(sys.executable).with_name("longjump-ocp")
    if exe.exists():
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            subprocess.run([str(exe), "sweep", str(ROOT / "configs" / "fig5.yaml")], check=True,
                           capture_output=True)
            walls.append(time.perf_counter() - t0)
        def start(code: str) -> float:
            best = float("inf")
            for _ in range(repeat):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-c", code], check=True)
                best = min(best, time.perf_counter() - t0)
            return best

        t_import, t_base = start("import longjump_ocp"), start("import casadi, numpy")
        print(f"  the whole process `longjump-ocp sweep configs/fig5.yaml` (cached kernels): "
              f"{min(walls):.2f} s, of which starting Python and importing the package "
              f"{t_import:.2f} s (casadi and numpy alone {t_base:.2f} s); scipy LSODA (rtol "
              f"{LSODA[0]['rtol']:g}) on the same jumps takes {lsoda[0] * n / min(walls):.0f}x the whole "
              f"process")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jumps", type=int, default=100)
    ap.add_argument("--baseline", default=BASELINE, help="git revision of the unchecked baseline kernel")
    ap.add_argument("--before", default=BEFORE, help="git revision of the checked engine before this one")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--fig5-only", action="store_true")
    args = ap.parse_args()
    if args.fig5_only:
        fig5(args.baseline, args.before, args.repeat)
        return
    n = args.jumps
    cases = jumps(n)
    cfgs = [load_config(None, c) for c in cases]

    t0 = time.perf_counter()
    engine = BatchEngine.for_config(cfgs[0])
    t_build = time.perf_counter() - t0
    P = np.array([c.vector() for c in cfgs]).T
    engine.run(P[:, :2], 0.5, 30.0)  # warm the mapped kernels once
    t0 = time.perf_counter()
    batch = engine.run(P, 0.5, 30.0)["distance"]
    t_batch = time.perf_counter() - t0

    simulate(cfgs[0])
    t0 = time.perf_counter()
    idas = np.array([simulate(c).summary["distance"] for c in cfgs])
    t_idas = time.perf_counter() - t0

    t0 = time.perf_counter()
    scipy = np.array([reference_impl.reference_jump(c, rtol=1e-8, atol=1e-10)["distance"] for c in cases])
    t_scipy = time.perf_counter() - t0

    def rel(a, b):
        return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)))

    print(f"same {n} jumps (alpha0 50-85 deg, v0 3-12 m/s):")
    for name, t in (("batch engine", t_batch), ("IDAS layer", t_idas), ("scipy LSODA", t_scipy)):
        print(f"  {name:<13} {n / t:10.1f} jumps/s  ({1e6 * t / n:9.1f} us/jump)")
    print(f"  batch vs scipy: {t_scipy / t_batch:8.0f}x faster;  batch vs IDAS: {t_idas / t_batch:6.0f}x;"
          f"  IDAS vs scipy: {t_scipy / t_idas:5.1f}x")
    print(f"  largest distance difference (relative to max(|d|, 1 m)): batch-IDAS {rel(batch, idas):.1e},"
          f" batch-scipy {rel(batch, scipy):.1e}, IDAS-scipy {rel(idas, scipy):.1e}")
    print(f"  batch kernel compilation (once per process and model structure): {t_build:.2f} s")

    fig5(args.baseline, args.before, args.repeat)

if __name__ == "__main__":
    main()
