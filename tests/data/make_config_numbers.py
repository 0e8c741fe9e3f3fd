"""Write config_numbers.npz: what every shipped config gives, computed by the code this script runs
on (the expected numbers of tests/test_config_numbers.py).

Every shipped config is a model config (its task sections aside), so each one is simulated by IDAS
as ``longjump-ocp simulate NAME`` would; each config with a single optimisation problem is also
optimised as ``longjump-ocp optimize NAME`` would. (The study configs are covered bit for bit by
tests/test_study_numbers.py; the scenario problem by the digest and answers of its docs page.)

The stored file was made by the code of commit 6a012e7 (before the studies became one package and
the config, results and plotting were split), taken whole out of git and run on its own::

    git archive 6a012e7 | tar -x -C /tmp/before
    python tests/data/make_config_numbers.py /tmp/before tests/data/config_numbers.npz

It uses only the public API that the code before and after has (load_config, simulate,
load_problem, optimize).
"""

from __future__ import annotations

import sys

import numpy as np

#: The summary entries kept of each config's simulated jump (NaN where the model has none).
SIMULATED = ("distance", "contact_time", "takeoff_angle_deg", "energy_ratio", "peak_grf", "peak_mtc_force",
             "min_knee_angle", "max_tendon_strain", "exact_distance")
#: The shipped configs with one optimisation problem (no continuation, no scenarios).
OPTIMISED = ("optimal_technique", "technique_and_knee", "optimal_design", "optimal_excitation",
             "sensitivity_optimum")


#: Shipped configs of models that commit 6a012e7 did not have (their numbers are checked against
#: independent truth in their own tests: tests/test_with_foot.py).
NEWER = ("foot_fig2",)


def names() -> list[str]:
    from longjump_ocp import shipped

    return sorted(n for n in shipped.names() if n not in NEWER)


def simulated(name: str) -> dict[str, np.ndarray]:
    """``name/sim_<entry>`` -> the summary entry of the config's simulated jump, and its status."""
    import longjump_ocp as lj

    s = lj.simulate(lj.load_config(name)).summary
    out = {f"{name}/sim_{k}": np.array(np.nan if s.get(k) is None else float(s[k])) for k in SIMULATED}
    out[f"{name}/sim_status"] = np.array(str(s["status"]))
    return out


def optimised(name: str) -> dict[str, np.ndarray]:
    """``name/opt_distance``, ``name/opt_<decision>`` and ``name/opt_status`` of the config's optimum."""
    import longjump_ocp as lj

    cfg, problem = lj.load_problem(name)
    s = lj.optimize(cfg, problem).summary
    out = {f"{name}/opt_distance": np.array(np.nan if s.get("distance") is None else float(s["distance"])),
           f"{name}/opt_status": np.array(str(s["status"]))}
    out.update({f"{name}/opt_{k}": np.array(float(v)) for k, v in (s.get("decision") or {}).items()})
    return out


def main(source: str, target: str) -> None:
    # the code in ``source``, not an installed (editable) longjump_ocp
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__name__.lower()]
    sys.path.insert(0, source)
    import longjump_ocp

    assert longjump_ocp.__file__.startswith(source), longjump_ocp.__file__
    arrays = {}
    for name in names():
        arrays.update(simulated(name))
    for name in OPTIMISED:
        arrays.update(optimised(name))
    np.savez_compressed(target, **arrays)


if __name__ == "__main__":
    main(*sys.argv[1:3])
