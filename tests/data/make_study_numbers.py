"""Write study_numbers.npz: the numbers of every shipped study config, computed by the code this
script runs on (the expected numbers of tests/test_study_numbers.py).

The stored file was made by the code of commit 6a012e7 (before the studies became one package),
taken whole out of git and run on its own, not through the package installed in the checkout::

    git archive 6a012e7 | tar -x -C /tmp/before
    python tests/data/make_study_numbers.py /tmp/before tests/data/study_numbers.npz

It uses only the public API that both the code before and after that change have (load_study,
run_study for grids and one-at-a-time studies, run_design for designs).
"""

from __future__ import annotations

import sys

import numpy as np

#: The shipped configs with a study section, and what each stores.
CONFIGS = ("fig5", "fig6a_muscle_mass", "fig6b_area_ratio", "fig6c_fibre_length", "alpha_opt_vs_speed",
           "knee_angle", "one_at_a_time", "factorial_4d", "latin_hypercube", "monte_carlo",
           "population_alpha_opt")
#: The outputs kept (x_E and flight_distance add up to the distance, checked by every study result).
OUTPUTS = ("distance", "takeoff_angle_deg", "energy_ratio", "contact_time")


def numbers(name: str) -> dict[str, np.ndarray]:
    """The arrays of shipped study ``name``: ``name/variable`` -> values (flat, in the study's order)."""
    import longjump_ocp as lj

    cfg, study = lj.load_study(name)
    out = {}
    if study.kind in ("grid", "one_at_a_time"):
        res = lj.run_study(cfg, study)
        for k in OUTPUTS:
            out[k] = np.ravel(res.results[k])
        out["status"], out["method"] = np.ravel(res.status), np.ravel(res.method)
        out["plausible"] = np.ravel(res.plausible)
        if res.alpha_opt:
            for k in ("alpha_opt", "distance", "alpha_opt_se"):
                out[f"ridge_{k}"] = np.array([e[k] for e in res.alpha_opt], dtype=float)
    else:
        try:
            from longjump_ocp.studies import run_design  # the studies package
        except ImportError:
            from longjump_ocp.study_store import run_design  # the flat modules before it

        ds = run_design(cfg, study)
        for k in (*OUTPUTS, "status", "method", "plausible", "alpha_opt", "distance_opt",
                  "alpha_opt_at_edge"):
            if k in ds:
                out[k] = np.ravel(ds[k].values)
        for k in study.keys if study.sampled else ():
            out[f"point_{k}"] = np.ravel(ds[k].values)
    return {f"{name}/{k}": v for k, v in out.items()}


def main(source: str, target: str) -> None:
    # the code in ``source``, not an installed (editable) longjump_ocp
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__name__.lower()]
    sys.path.insert(0, source)
    import longjump_ocp

    assert longjump_ocp.__file__.startswith(source), longjump_ocp.__file__
    arrays = {}
    for name in CONFIGS:
        arrays.update(numbers(name))
    np.savez_compressed(target, **arrays)


if __name__ == "__main__":
    main(*sys.argv[1:3])
