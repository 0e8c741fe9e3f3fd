"""A global sensitivity analysis of a million-jump scale, with its time and peak memory, in one run.

    python benchmarks/bench_gsa_scale.py [--samples N] [--outputs distance ...]

Ten keys (six muscle and tendon properties, the muscle mass, v0, alpha0 and phi0, each over a range
about the Fig. 2 jump), Saltelli's scheme on a scrambled Sobol' sequence without second-order
indices: N (k + 2) = 12 N jumps; the default N = 2^17 gives 1,572,864 jumps. The rows run on the
checked batch engine ``gsa.CHUNK`` at a time (:func:`longjump_ocp.studies.gsa.run_rows`), so memory holds
one chunk's jumps besides the sample and the analysed outputs. Prints the time of each phase
(sampling, jumps, SALib's analysis with its bootstrap intervals, the local comparison), the jumps per
second against the same engine on the sample's first rows in one batch, timed first in this
process (the ratio says whether running chunk by chunk costs anything), and the process's peak
resident memory.
Timings move with the load on the machine: the ratio is the comparable figure.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np

from longjump_ocp import load_config
from longjump_ocp.batch import run_checked
from longjump_ocp.studies import gsa

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/studies",
    "longjump_ocp/batch.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

REFERENCE = 16384  #: rows of the one-batch reference

#: The ten keys and their ranges (config units): +-20 % of the muscle and tendon properties about the
#: defaults, the approach about the Fig. 2 jump.
KEYS = {
    "muscle.max_stress": {"factor": [0.8, 1.2]},
    "muscle.area_ratio": {"factor": [0.8, 1.2]},
    "muscle.fibre_length_ratio": {"factor": [0.8, 1.2]},
    "muscle.max_strain_rate": {"factor": [0.8, 1.2]},
    "muscle.eccentric_enhancement": {"factor": [0.8, 1.2]},
    "muscle.tendon_compliance": {"factor": [0.8, 1.2]},
    "muscle.mass": {"factor": [0.8, 1.2]},
    "touchdown.speed": {"min": 8.0, "max": 10.0},
    "touchdown.angle_of_attack": {"min": 55.0, "max": 70.0},
    "touchdown.knee_angle": {"min": 160.0, "max": 175.0},
}


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2 ** 17, help="base samples N (a power of 2)")
    ap.add_argument("--outputs", nargs="+", default=["distance"])
    args = ap.parse_args()

    cfg = load_config("fig2")
    spec = gsa.parse_gsa({"method": "sobol", "keys": KEYS, "samples": args.samples,
                          "outputs": args.outputs, "seed": 1}, cfg)
    print(f"Sobol' analysis: {len(KEYS)} keys, N = {spec.samples} base samples, {spec.jumps} jumps "
          f"(N (k + 2)), outputs {', '.join(spec.outputs)}; rows run {gsa.CHUNK} at a time")

    t0 = time.perf_counter()
    X = gsa.sample(spec)
    t_sample = time.perf_counter() - t0
    # the reference: the same engine on the first REFERENCE rows in one batch (kernel compiled first)
    ref = X[:REFERENCE]
    run_checked(cfg, gsa._columns(cfg, spec, ref[:64]))
    t = time.perf_counter()
    run_checked(cfg, gsa._columns(cfg, spec, ref))
    ref_rate = ref.shape[0] / (time.perf_counter() - t)
    base_mb = peak_mb()
    t0 = time.perf_counter()
    last = [t0]

    def progress(done: int) -> None:
        if time.perf_counter() - last[0] > 10:
            last[0] = time.perf_counter()
            print(f"    {done} of {spec.jumps} jumps, {last[0] - t0:.0f} s", file=sys.stderr, flush=True)

    out = gsa.run_rows(cfg, spec, X, progress)
    t_jumps = time.perf_counter() - t0
    finite = np.all([np.isfinite(out[o]) for o in spec.outputs], axis=0)
    keep = gsa.complete_blocks(spec, finite)
    t1 = time.perf_counter()
    indices = {o: gsa.analyze(spec, X[keep], out[o][keep]) for o in spec.outputs}
    t_analysis = time.perf_counter() - t1
    t2 = time.perf_counter()
    gsa.compare(cfg, spec, indices)
    t_local = time.perf_counter() - t2
    total = t_sample + time.perf_counter() - t0
    rate = spec.jumps / t_jumps
    print(f"  sampling {t_sample:.1f} s, jumps {t_jumps:.1f} s ({1e6 / rate:.0f} us per jump), analysis "
          f"{t_analysis:.1f} s, local comparison {t_local:.1f} s")
    print(f"  whole analysis: {total:.1f} s for {spec.jumps} jumps ({total / 60:.2f} min); "
          f"{int((~finite).sum())} jumps without take-off, {int(keep.sum())} analysed")
    print(f"  jumps per second: {rate:.0f}; the first {ref.shape[0]} rows in one batch: {ref_rate:.0f} "
          f"(chunk by chunk / one batch: {rate / ref_rate:.2f}; above 1, running in chunks costs nothing)")
    print(f"  peak resident memory: {peak_mb():.0f} MB (after the sample and the reference batch: "
          f"{base_mb:.0f} MB)")
    for o in spec.outputs:
        st = indices[o]["ST"]
        top = sorted(st, key=st.get, reverse=True)
        print(f"  {o}: ST " + ", ".join(f"{k} {st[k]:.3f} +- {indices[o]['ST_conf'][k]:.3f}" for k in top))


if __name__ == "__main__":
    main()
