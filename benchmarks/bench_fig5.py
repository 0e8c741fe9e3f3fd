"""The whole Fig. 5 process as a user runs it, and one jump on the batch kernel against scipy LSODA.

    python benchmarks/bench_fig5.py               # each measurement best of 3
    python benchmarks/bench_fig5.py --repeat 5

Measured, in one run:

(a) the whole process ``longjump-ocp sweep configs/fig5.yaml --json`` (the paper's Fig. 5 grid,
    100 x 100 jumps, and the alpha_opt ridge per speed; cached kernels, cached bytecode), wall time,
    best of ``--repeat``; beside it a process that only starts Python and imports the command line;
(b) where the time of that process goes, phase by phase in one process (best of ``--repeat`` each):
    importing the command line, the grid's jumps (:func:`longjump_ocp.studies.run.run_chunk`), the
    ridge (:func:`longjump_ocp.studies.alpha.grid_ridge`), the Dataset (importing xarray included)
    and the JSON document; which of dask, SciPy, Matplotlib and Zarr the process imported;
(c) one jump on the checked batch kernel (:func:`longjump_ocp.batch.run_checked`, one jump per
    call, and per jump within the whole grid) against one jump of the same model (the exact laws,
    the fibre length a state, its take-off events) by scipy's ``solve_ivp(method="LSODA", rtol=1e-8,
    atol=1e-10)`` (``lsoda_distance`` of benchmarks/bench_batch.py), on every ``LSODA_EVERY``-th
    jump of the grid; the ratios, and how many times the whole process LSODA would take for the
    grid's jumps alone.

Times depend on the machine and its load (the figures that matter are the ratios within one run).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/studies",
    "longjump_ocp/batch.py",
    "longjump_ocp/compile_cache.py",
    "longjump_ocp/cli.py",
    "longjump_ocp/config",
    "longjump_ocp/__init__.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
    "longjump_ocp/simulate.py",
)

CONFIG = ROOT / "configs" / "fig5.yaml"
#: Every LSODA_EVERY-th jump of the grid is integrated by LSODA (a few tens of ms a jump).
LSODA_EVERY = 250
LSODA = {"rtol": 1e-8, "atol": 1e-10}
#: The imports a grid sweep without figures or store does not need.
HEAVY = ("dask", "dask.array", "scipy", "matplotlib", "zarr", "SALib", "pandas", "xarray")

PHASES = """
import json, sys, time
t0 = time.perf_counter()
import longjump_ocp.cli  # noqa: F401  (what the command imports before it runs)
import longjump_ocp as lj
from longjump_ocp.studies import run as study_run
t_import = time.perf_counter() - t0
spent = {{}}

def timed(name, f):
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return f(*args, **kwargs)
        finally:
            spent[name] = spent.get(name, 0.0) + time.perf_counter() - t
    return wrapper

study_run.run_chunk = timed("grid jumps", study_run.run_chunk)
study_run.ridge = timed("ridge", study_run.ridge)
lj.StudyResult.from_flat = timed("result", lj.StudyResult.from_flat)
t0 = time.perf_counter()
cfg, study = lj.load_study({config!r})
res = lj.run_study(cfg, study)  # (what sweep runs for a grid: its Dataset is built for --out only)
t_design = time.perf_counter() - t0
t0 = time.perf_counter()
text = json.dumps(res.to_json_dict())
spent["json"] = time.perf_counter() - t0
spent["import"] = t_import
parts = sum(spent[k] for k in ("grid jumps", "ridge", "result"))
spent["other (config, checks, gathering)"] = t_design - parts
print(json.dumps({{"spent": spent, "loaded": [m for m in {heavy!r} if m in sys.modules]}}))
"""


def _load(name: str):
    """benchmarks/``name``.py as a module (the benchmarks are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _best_wall(cmd: list[str], repeat: int) -> float:
    """The best wall time [s] of ``repeat`` runs of ``cmd`` (each must succeed)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def _env() -> dict:
    """The environment of the timed processes: bytecode cached, as a user's install has it."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def whole_process(repeat: int) -> float:
    """(a): the whole ``longjump-ocp sweep configs/fig5.yaml --json`` process, best of ``repeat``."""
    exe = Path(sys.executable).with_name("longjump-ocp")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "longjump_ocp.cli"]
    subprocess.run([*cmd, "sweep", str(CONFIG), "--json"], check=True, capture_output=True, env=_env())
    t_sweep = _best_wall([*cmd, "sweep", str(CONFIG), "--json"], repeat)
    t_start = _best_wall([sys.executable, "-c", "import longjump_ocp.cli"], repeat)
    t_python = _best_wall([sys.executable, "-c", "pass"], repeat)
    print(f"(a) the whole process `longjump-ocp sweep configs/fig5.yaml --json`, best of {repeat} "
          f"(load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores):")
    print("| process | wall [s] |")
    print("|---|---:|")
    print(f"| `longjump-ocp sweep configs/fig5.yaml --json` | {t_sweep:.3f} |")
    print(f"| `python -c 'import longjump_ocp.cli'` | {t_start:.3f} |")
    print(f"| `python -c pass` | {t_python:.3f} |")
    return t_sweep


def phases(repeat: int) -> None:
    """(b): the process's phases, best of ``repeat`` fresh processes each."""
    code = PHASES.format(config=str(CONFIG), heavy=HEAVY)
    best: dict[str, float] = {}
    loaded: list[str] = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                             env=_env())
        doc = json.loads(out.stdout.strip().splitlines()[-1])
        loaded = doc["loaded"]
        for name, t in doc["spent"].items():
            best[name] = min(best.get(name, float("inf")), t)
    print(f"\n(b) where the time goes, in one process (best of {repeat} each):")
    print("| phase | [s] |")
    print("|---|---:|")
    for name in ("import", "grid jumps", "ridge", "result", "json", "other (config, checks, gathering)"):
        print(f"| {name} | {best[name]:.3f} |")
    print(f"imported by the process of {', '.join(HEAVY)}: {', '.join(loaded) or 'none'}")


def one_jump(repeat: int, t_process: float) -> None:
    """(c): one jump on the checked batch kernel against one scipy LSODA jump of the same model."""
    from longjump_ocp.batch import run_checked
    from longjump_ocp.config import PARAM_KEYS
    from longjump_ocp.studies import load_study
    from longjump_ocp.studies.design import design_vectors

    lsoda_distance = _load("bench_batch").lsoda_distance
    cfg, study = load_study(CONFIG)
    P = design_vectors(cfg, study, 0, study.jumps)
    n = P.shape[1]
    pick = np.arange(0, n, LSODA_EVERY)
    ia, iv = PARAM_KEYS.index("touchdown.angle_of_attack"), PARAM_KEYS.index("touchdown.speed")
    cases = [{"touchdown.angle_of_attack": float(P[ia, j]), "touchdown.speed": float(P[iv, j]),
              "touchdown.vertical_speed": float(cfg.touchdown.vertical_speed)} for j in pick]
    run_checked(cfg, P[:, :2])  # the compiled kernel loaded once
    t_single, t_grid, t_lsoda = float("inf"), float("inf"), float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        single = np.array([run_checked(cfg, P[:, j:j + 1])["distance"][0] for j in pick])
        t_single = min(t_single, (time.perf_counter() - t0) / pick.size)
        t0 = time.perf_counter()
        grid = run_checked(cfg, P)["distance"]
        t_grid = min(t_grid, (time.perf_counter() - t0) / n)
    for _ in range(max(1, repeat - 1)):  # LSODA's time varies little; its runs are long
        t0 = time.perf_counter()
        ref = np.array([lsoda_distance(c, **LSODA) for c in cases])
        t_lsoda = min(t_lsoda, (time.perf_counter() - t0) / pick.size)
    both = np.isfinite(ref) & np.isfinite(single)
    diff = float(np.max(np.abs(single[both] - ref[both]) / np.maximum(np.abs(ref[both]), 1.0)))
    same = bool(np.array_equal(single, grid[pick], equal_nan=True))
    print(f"\n(c) one jump, on {pick.size} jumps of the grid (every {LSODA_EVERY}th), best of {repeat}:")
    print("| one jump by | [ms] | LSODA / this |")
    print("|---|---:|---:|")
    print(f"| scipy `solve_ivp` LSODA (rtol {LSODA['rtol']:g}, atol {LSODA['atol']:g}) | "
          f"{1e3 * t_lsoda:.2f} | 1 |")
    print(f"| checked batch kernel, one jump per call | {1e3 * t_single:.3f} | {t_lsoda / t_single:.0f} |")
    print(f"| checked batch kernel, per jump of the whole grid ({n} jumps in one call) | "
          f"{1e3 * t_grid:.4f} | {t_lsoda / t_grid:.0f} |")
    print(f"largest distance difference kernel-LSODA {diff:.1e} of max(|d|, 1 m); the kernel's "
          f"distances {'are' if same else 'are NOT'} the same one jump per call and in the grid")
    print(f"LSODA on the grid's {n} jumps alone would take {t_lsoda * n:.1f} s: "
          f"{t_lsoda * n / t_process:.0f}x the whole Fig. 5 process (jumps, ridge, Dataset, JSON)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    t_process = whole_process(args.repeat)
    phases(args.repeat)
    one_jump(args.repeat, t_process)


if __name__ == "__main__":
    main()
