"""Cost of the sensitivity reports, against the baselines a user would otherwise run, in one process.

    python benchmarks/bench_sensitivity.py

1. Fixed technique (configs/sensitivity_fig2.yaml): the derivatives of the four quantities with
   respect to every numeric parameter by AD through IDAS, against central finite differences
   (two IDAS simulations per parameter, each within the parameter's allowed range).
2. At the optimum (configs/sensitivity_optimum.yaml): the derivatives of D* and alpha_opt with
   respect to every parameter, in units of one optimum solve, against re-solving perturbed
   optima (two solves per parameter) as the finite-difference baseline.
"""

from __future__ import annotations

import time
from pathlib import Path

from longjump_ocp import simulate
from longjump_ocp.config import PARAM_KEYS, bounds
from longjump_ocp.ocp import optimize
from longjump_ocp.sensitivity import jump_sensitivities, optimum_sensitivities
from longjump_ocp.sensitivity_report import load_sensitivity

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/sensitivity.py",
    "longjump_ocp/ocp",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

ROOT = Path(__file__).resolve().parents[1] / "configs"


def main() -> None:
    cfg, _ = load_sensitivity(ROOT / "sensitivity_fig2.yaml")
    jump_sensitivities(cfg)  # build the differentiated integrator once
    t0 = time.perf_counter()
    jump_sensitivities(cfg)
    t_ad = time.perf_counter() - t0
    t0 = time.perf_counter()
    for key in PARAM_KEYS:
        v = cfg.get(key)
        h, b = 1e-3 * max(abs(v), 1e-2), bounds(key)
        for x in (v + h, v - h):  # one-sided where a bound is nearer than h (preactivation = 1)
            simulate(cfg.replace(**{key: x if b.contains(x) else 2 * v - x}))
    t_fd = time.perf_counter() - t0
    print(f"fixed technique, {len(PARAM_KEYS)} parameters x 4 quantities: AD {t_ad:.2f} s,"
          f" central differences {t_fd:.2f} s ({t_fd / t_ad:.1f}x)")

    cfg, spec = load_sensitivity(ROOT / "sensitivity_optimum.yaml")
    problem = spec["problem"]
    res = optimize(cfg, problem)  # builds the NLP
    t0 = time.perf_counter()
    res = optimize(cfg, problem)
    t_opt = time.perf_counter() - t0
    optimum_sensitivities(cfg, problem, res)  # builds the KKT derivatives
    t0 = time.perf_counter()
    optimum_sensitivities(cfg, problem, res)
    t_sens = time.perf_counter() - t0
    print(f"at the optimum: one optimum solve {t_opt:.2f} s; sensitivities of D* and alpha_opt to all"
          f" {len(PARAM_KEYS)} parameters {t_sens:.2f} s = {t_sens / t_opt:.2f} optimum solves"
          f" (finite differences would take {2 * len(PARAM_KEYS)} solves)")


if __name__ == "__main__":
    main()
