"""The same jumps at several output steps: how far the take-off and the summary move, and the cost.

    python benchmarks/bench_output_step.py [CONFIG] [--set KEY=VALUE ...]

For each output step (1e-5 ... 0.05 s) prints the status, ending and the summary entries that must
not depend on the sampling, then the largest spread of each over the steps (relative for values,
absolute [s] for instants) and the time per jump.
"""

from __future__ import annotations

import argparse
import time

from longjump_ocp import load_config, simulate

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

STEPS = (1e-5, 1e-4, 3.7e-4, 2e-3, 0.02, 0.05)
VALUES = ("distance", "peak_grf", "peak_mtc_force", "min_knee_angle", "max_tendon_strain", "max_fibre_strain")
INSTANTS = ("contact_time", "peak_grf_time", "peak_mtc_force_time", "fibre_shortening_until",
            "fibre_lengthening_until")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("config", nargs="?")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    rows = {}
    for h in STEPS:
        cfg = load_config(args.config, [*args.overrides, f"simulation.output_step={h}"])
        t0 = time.perf_counter()
        rows[h] = simulate(cfg).summary
        ms = 1e3 * (time.perf_counter() - t0)
        s = rows[h]
        print(f"output_step {h:<8g} {s['status']:<14} {s['ending'] or '-':<15} contact {s['contact_time']} "
              f"distance {s['distance']}  peak_grf {s['peak_grf']:.6f}  ({ms:.0f} ms)")
    print("largest spread over the output steps:")
    for key in VALUES + INSTANTS:
        vals = [r[key] for r in rows.values() if r[key] is not None]
        if not vals:
            continue
        spread = max(vals) - min(vals)
        if key in VALUES:
            spread /= max(abs(max(vals, key=abs)), 1e-300)
        print(f"  {key:<24} {spread:.2g} {'(relative)' if key in VALUES else 's'}")


if __name__ == "__main__":
    main()
