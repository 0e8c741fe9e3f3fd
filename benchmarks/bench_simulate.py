"""Speed of one IDAS take-off against the plain scipy implementation, in the same process.

    python benchmarks/bench_simulate.py [--jumps N]

Both integrate the same jumps (a spread of angles of attack and speeds); the scipy reference is
tests/reference_impl.py (LSODA, rtol 1e-10, atol 1e-12, exact laws, take-off event). Prints jumps
per second of each, their ratio, and the largest distance difference. Timings are ratios measured in
one run, not absolute promises: the machine's load moves both.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

from longjump_ocp import load_config, simulate

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("reference_impl", ROOT / "tests" / "reference_impl.py")
reference_impl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference_impl)


SIMULATE = sys.modules["longjump_ocp.simulate"]  # the module (the package's name is the function)
REF_RTOL = 1e-10


def cases(n: int) -> list[dict]:
    out = []
    for k in range(n):
        out.append({"touchdown.angle_of_attack": 55 + 20 * (k % 5) / 4,
                    "touchdown.speed": 5 + 6 * (k // 5 % 4) / 3, "touchdown.vertical_speed": 0.0})
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jumps", type=int, default=20)
    n = ap.parse_args().jumps
    jumps = cases(n)
    simulate(load_config(None))  # build and cache the integrators once, as a session would
    t0 = time.perf_counter()
    ours = [simulate(load_config(None, c)).summary["distance"] for c in jumps]
    t_idas = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = [reference_impl.reference_jump(c, rtol=REF_RTOL)["distance"] for c in jumps]
    t_scipy = time.perf_counter() - t0
    worst = max(abs(a / b - 1) for a, b in zip(ours, ref, strict=True))
    print(f"jumps: {n} (IDAS events on a detection grid of {1e3 * SIMULATE.DETECTION_STEP:g} ms; "
          f"scipy LSODA at rtol {REF_RTOL:g})")
    print(f"IDAS (longjump_ocp.simulate): {n / t_idas:8.1f} jumps/s  ({1e3 * t_idas / n:.1f} ms/jump)")
    print(f"scipy LSODA reference:        {n / t_scipy:8.1f} jumps/s  ({1e3 * t_scipy / n:.1f} ms/jump)")
    print(f"speed ratio IDAS / scipy:     {t_scipy / t_idas:8.2f}x")
    print(f"largest relative distance difference: {worst:.2e}")


if __name__ == "__main__":
    main()
