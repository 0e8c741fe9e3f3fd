"""Cost of fitting an athlete, against the finite-difference baseline, in one process.

    python benchmarks/bench_fit.py

Synthetic 1 kHz force-plate take-offs (Fx, Fy, 3 % noise, made by ``synthesize`` from parameters
away from the defaults) are fitted for 2, 3 and 4 parameters with the shipped settings (three
starts, noise estimated), then the fitted athlete's optimum (angle of attack and knee angle) with
its propagated error bars. Baseline: the same least-squares search with a forward-difference
Jacobian (scipy's 2-point, one extra simulation per parameter per Jacobian) instead of the exact
IDAS sensitivities. Reports seconds, model evaluations and the ratio.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from longjump_ocp.config import load_config
from longjump_ocp.fit import estimate, synthesize
from longjump_ocp.fit.athlete import fit_athlete
from longjump_ocp.fit.residuals import Channels
from longjump_ocp.fit.section import parse_fit, parse_optimum

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/fit",
    "longjump_ocp/ocp",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

TRUTH = {"muscle.max_stress": 2.6e5, "muscle.area_ratio": 140.0, "muscle.max_strain_rate": 12.0,
         "muscle.tendon_compliance": 1.2}
RANGES = {"muscle.max_stress": (1e5, 6e5, 3e5), "muscle.area_ratio": (20, 300, 100),
          "muscle.max_strain_rate": (5, 30, 14), "muscle.tendon_compliance": (0.5, 2.0, 1.0)}


def case(k: int):
    keys = list(TRUTH)[:k]
    cfg = load_config(None)
    data = synthesize(cfg.replace(**{key: TRUTH[key] for key in keys}), noise=0.03, channels=("Fx", "Fy"),
                      seed=k)
    spec = parse_fit({"data": "synthetic.csv", "parameters": {
        key: dict(zip(("min", "max", "guess"), RANGES[key], strict=True)) for key in keys}}, cfg, Path("."))
    return cfg, spec, data


def fd_fit(cfg, spec, data) -> tuple[float, int]:
    """The same search with a forward-difference Jacobian: (seconds, model evaluations)."""
    from scipy import optimize

    names = ("Fx", "Fy")
    sigma = {c: estimate._provisional(data.channels[c]) for c in names}
    obj = estimate._Objective(Channels(cfg, spec.keys, data.t), spec, {c: data.channels[c] for c in names},
                              names, sigma)
    t0 = time.perf_counter()
    optimize.least_squares(obj.residuals, obj.scaled([p.guess for p in spec.free]), jac="2-point",
                           bounds=(0.0, 1.0), method="trf", x_scale="jac", ftol=estimate.FTOL,
                           xtol=estimate.XTOL, gtol=1e-10, max_nfev=estimate.MAX_EVALUATIONS)
    return time.perf_counter() - t0, obj.count


def main() -> None:
    cfg, spec, data = case(2)
    estimate.fit_channels(cfg, replace(spec, starts=1), data.t, {c: data.channels[c] for c in ("Fx", "Fy")})
    print("synthetic 1 kHz take-offs (Fx, Fy, 3 % noise); fit: 3 starts (stops once two agree), "
          "noise estimated")
    for k in (2, 3, 4):
        cfg, spec, data = case(k)
        problem = parse_optimum({}, cfg, spec)
        t0 = time.perf_counter()
        res = fit_athlete(cfg, spec, problem, data)
        total = time.perf_counter() - t0
        s = res.summary
        one = replace(spec, starts=1)
        t_one, t_fd = [], []
        for _ in range(3):  # the best of three: single runs on a shared machine scatter by ~30 %
            t0 = time.perf_counter()
            single = estimate.fit_channels(cfg, one, data.t, {c: data.channels[c] for c in ("Fx", "Fy")})
            t_one.append(time.perf_counter() - t0)
            seconds, n_fd = fd_fit(cfg, one, data)
            t_fd.append(seconds)
        t_one, t_fd = min(t_one), min(t_fd)
        z = max(abs(s["estimate"][key] - TRUTH[key]) / s["std_error"][key] for key in spec.keys)
        print(f"{k} parameters: fit {s['seconds']:.2f} s ({s['evaluations']} evaluations, "
              f"{sum(1 for st in s['starts'] if st['status'] == 'converged')} starts), fit + optimum "
              f"with error bars {total:.2f} s; largest |estimate - truth| / standard error {z:.2f}")
        print(f"  one start (best of 3): exact Jacobian {t_one:.2f} s ({single.evaluations} evaluations), "
              f"forward differences {t_fd:.2f} s ({n_fd} evaluations): {t_fd / t_one:.2f}x")
    ch = Channels(cfg, spec.keys, data.t)
    theta = np.array([TRUTH[k] for k in spec.keys])
    ch.evaluate(theta)
    reps = 10
    t0 = time.perf_counter()
    for i in range(reps):  # a new theta each time: no cached take-off
        ch.evaluate(theta * (1 + 1e-6 * (i + 1)), jacobian=False)
    t_val = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for i in range(reps):
        ch.evaluate(theta * (1 + 1e-6 * (i + 1) + 2e-9))
    t_jac = (time.perf_counter() - t0) / reps
    print(f"one evaluation at {len(data.t)} samples, 4 parameters (each with its take-off simulation): "
          f"channels {1e3 * t_val:.1f} ms, channels and the exact Jacobian {1e3 * t_jac:.1f} ms")


if __name__ == "__main__":
    main()
