"""The batch engine against the IDAS layer and a plain scipy implementation, in one run.

    python benchmarks/bench_batch.py [--jumps N]

1. The same N jumps (alpha0 50-85 deg x v0 3-12 m/s, v0,y = 0, a deterministic spread) are run by
   the compiled batch kernel (longjump_ocp.batch), by IDAS one at a time (longjump_ocp.simulate),
   and by scipy's solve_ivp (LSODA, rtol 1e-8, atol 1e-10, exact laws, take-off event;
   tests/reference_impl.py). Prints jumps per second, the ratios and the largest distance
   differences.
2. The Fig. 5 grid (configs/fig5.yaml: 100 x 100 jumps) on the checked batch engine
   (longjump_ocp.batch.run_checked: error estimates, step refinement and IDAS fallback), against
   the unchecked kernel of a baseline revision (``--baseline``, default the last revision before
   the checks: its batch.py is loaded from git into this process), best of ``--repeat`` runs
   each, interleaved. Prints the ratio, how many jumps each method settled and the whole study's
   time.
Timings are ratios measured in the same process, not promises: load on the machine moves them all.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

from longjump_ocp import load_config, simulate
from longjump_ocp.batch import METHODS, BatchEngine, run_checked
from longjump_ocp.config import PARAM_KEYS
from longjump_ocp.studies import load_study, run_study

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


def baseline_engine_class(rev: str):
    """BatchEngine of ``rev``'s longjump_ocp/batch.py, loaded as a module of this package (or None)."""
    try:
        source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:longjump_ocp/batch.py"],
                                check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"  (no baseline: git show {rev} failed: {exc})")
        return None
    path = Path(tempfile.mkdtemp()) / "batch_baseline.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("longjump_ocp._batch_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
    except ImportError as exc:  # a revision whose batch.py needs modules this checkout lacks
        print(f"  (no baseline: {rev}'s batch.py does not import here: {exc})")
        return None
    return module.BatchEngine


def fig5(rev: str, repeat: int) -> None:
    cfg, study = load_study(ROOT / "configs" / "fig5.yaml")
    xs, ys = np.meshgrid(study.x.values, study.y.values)
    P = np.tile(np.asarray(cfg.vector())[:, None], (1, xs.size))
    P[PARAM_KEYS.index("touchdown.angle_of_attack")] = xs.ravel()
    P[PARAM_KEYS.index("touchdown.speed")] = ys.ravel()
    sim = cfg.simulation
    t0 = time.perf_counter()
    run_checked(cfg, P[:, :4])
    t_build = time.perf_counter() - t0
    Base = baseline_engine_class(rev)
    base = Base.for_config(cfg) if Base else None
    if base:
        base.run(P[:, :4], sim.t_max, sim.min_knee_angle)
    t_new, t_old = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = run_checked(cfg, P)
        t_new.append(time.perf_counter() - t0)
        if base:
            t0 = time.perf_counter()
            old = base.run(P, sim.t_max, sim.min_knee_angle)
            t_old.append(time.perf_counter() - t0)
    counts = Counter(METHODS[m] for m in out["method"])
    print(f"Fig. 5 grid (configs/fig5.yaml), {P.shape[1]} jumps, best of {repeat}:")
    print(f"  checked batch engine: {min(t_new):.2f} s (kernel compilation once: {t_build:.2f} s)")
    if base:
        took = np.isfinite(out["distance"]) & np.isfinite(old["distance"])
        diff = float(np.max(np.abs(out["distance"][took] - old["distance"][took]))) if took.any() else 0.0
        print(f"  unchecked kernel of {rev}: {min(t_old):.2f} s;  ratio checked / baseline = "
              f"{min(t_new) / min(t_old):.3f}  (largest distance change {diff:.1e} m)")
    print(f"  jumps settled by: {dict(counts)}")
    # where the kernel's time goes: the size of one compiled step and the cost per jump-step
    eng = BatchEngine.for_config(cfg)
    steps = float(np.sum(out["steps"]))
    print(f"  kernel: {eng._step_sx.n_instructions()} SX instructions per step, "
          f"{steps / P.shape[1]:.1f} full steps per jump on average; "
          f"{1e6 * min(t_new) / P.shape[1]:.1f} us per jump, {1e6 * min(t_new) / steps:.3f} us per jump-step "
          f"(checked engine, all cores)")
    t0 = time.perf_counter()
    res = run_study(cfg, study)
    t_study = time.perf_counter() - t0
    a9 = next(e for e in res.alpha_opt if e["y"] == 9.0)
    print(f"  the whole study with the refined alpha_opt per v0: {t_study:.2f} s;"
          f" alpha_opt at 9 m/s = {a9['alpha_opt']:.2f} deg, distance {a9['distance']:.3f} m")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jumps", type=int, default=100)
    ap.add_argument("--baseline", default=BASELINE, help="git revision of the unchecked baseline kernel")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fig5-only", action="store_true")
    args = ap.parse_args()
    if args.fig5_only:
        fig5(args.baseline, args.repeat)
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

    fig5(args.baseline, args.repeat)

if __name__ == "__main__":
    main()
