"""Optima that are global in their box and plausible, against independent truth: a scan of the box
by IDAS (not the batch kernel that the global check uses), each scanned jump judged by the same
limits. A weak muscle's longest jump folds the leg flat (alpha0 = 20 deg); with the default limits
the optimum is the plausible one and says what the limits excluded, without limits the scan finds
the flat one, and a solver kept from the better basin says "local_optimum" with exit code 3."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import longjump_ocp as lj
from longjump_ocp.config import load_config
from longjump_ocp.ocp import load_problem, optimize

CONFIGS = Path(__file__).parent.parent / "configs"
ALPHA = "touchdown.angle_of_attack"
WEAK = ["body.mass=90", "muscle.max_stress=2.7e5"]
OFF = [f"plausibility.{k}=null" for k in ("knee_angle", "fibre_strain", "tendon_strain", "mtc_force",
                                          "grf", "contact_time")] + ["plausibility.constrain=false"]


def idas_scan(cfg, lo: float, hi: float, step: float) -> list[tuple[float, float, bool]]:
    """(alpha0, IDAS distance, plausible) over [lo, hi]; jumps without a distance are left out."""
    out = []
    for a in np.arange(lo, hi + 1e-9, step):
        res = lj.simulate(cfg.replace(**{ALPHA: float(a)}))
        if res.summary["distance"] is not None:
            out.append((float(a), res.summary["distance"], res.plausibility["plausible"]))
    return out


def _problem(overrides, **settings_changes):
    cfg, problem = load_problem("optimal_technique", overrides)
    return cfg, problem.with_settings(refine_check=False, **settings_changes)


def test_the_weak_athletes_optimum_is_the_plausible_one_and_says_what_the_limits_exclude():
    cfg, problem = _problem(WEAK)
    res = optimize(cfg, problem)
    s = res.summary
    assert res.status == "optimal" and s["plausibility"]["plausible"]
    check = s["global_check"]
    assert check["points"] == problem.settings.global_points and not check["beaten"]
    un = check["unconstrained"]
    assert un["decision"][ALPHA] == pytest.approx(20.0)
    assert {"knee_angle", "tendon_strain"} <= set(un["excluded_by"])
    scan = idas_scan(cfg, 20.0, 89.0, 3.0)
    best_plausible = max(d for _, d, ok in scan if ok)
    assert best_plausible <= s["resimulated_distance"] * (1 + problem.settings.global_tolerance)
    assert max(d for _, d, _ in scan) > s["resimulated_distance"] + 0.3  # the flat leg, excluded


def test_without_limits_the_scan_finds_the_flat_leg_and_a_blocked_solver_says_local_optimum(tmp_path, capsys):
    from longjump_ocp.cli import main

    cfg, problem = _problem([*WEAK, *OFF])
    res = optimize(cfg, problem)
    assert res.status == "optimal" and res.decision[ALPHA] == pytest.approx(20.0, abs=1e-6)
    assert res.summary["on_bound"] == [{"key": ALPHA, "bound": "lower", "value": 20.0}]
    from longjump_ocp.ocp import global_check

    lines = global_check.text_lines(res.summary["global_check"], res.summary["on_bound"])
    assert f"on its lower bound: {ALPHA} = 20" in lines
    assert res.summary["plausibility"]["limits"] == {}  # every limit off: nothing is judged
    truth = lj.simulate(cfg.replace(**{ALPHA: 20.0})).summary["distance"]
    assert res.summary["resimulated_distance"] == pytest.approx(truth, rel=1e-6)

    blocked = optimize(cfg, problem.with_settings(global_starts=0))
    assert blocked.status == "local_optimum" and blocked.answered and not blocked.ok
    assert blocked.decision[ALPHA] > 60  # IPOPT from the guess (62 deg) stays in its basin
    better = blocked.summary["global_check"]
    assert better["beaten"] and better["best_decision"][ALPHA] == pytest.approx(20.0)
    assert "a local optimum" in blocked.summary["reason"]
    blocked.save(tmp_path / "opt")
    again = lj.OptimizationResult.load(tmp_path / "opt")
    assert again.status == "local_optimum" and again.distance == blocked.distance

    path = tmp_path / "blocked.yaml"
    body = (CONFIGS / "optimal_technique.yaml").read_text(encoding="utf-8")
    assert "\n  fast_start: true" in body
    path.write_text(body.replace("\n  fast_start: true", "\n  global_starts: 0\n  refine_check: false\n"
                                 "  fast_start: true"), encoding="utf-8")
    code = main(["optimize", str(path), *sum((["--set", o] for o in [*WEAK, *OFF]), [])])
    out = capsys.readouterr().out
    assert code == 3 and "status: local_optimum" in out and "global check: BEATEN" in out


@pytest.mark.slow
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mass=st.floats(60, 100), stress=st.floats(2.2e5, 4.0e5), speed=st.floats(7.0, 11.0))
def test_an_optimum_is_never_beaten_by_a_plausible_idas_point_unless_it_says_so(mass, stress, speed):
    over = [f"body.mass={mass}", f"muscle.max_stress={stress}", f"touchdown.speed={speed}"]
    cfg, problem = _problem(over, intervals=30)
    res = optimize(cfg, problem)
    if not res.answered:
        return  # no answer is never a wrong one (it is reported as failed, with its reason)
    scan = [(a, d) for a, d, ok in idas_scan(cfg, 20.0, 89.0, 3.0) if ok]
    best = max((d for _, d in scan), default=-np.inf)
    beaten = best > res.summary["resimulated_distance"] * (1 + 2 * problem.settings.global_tolerance)
    assert not beaten or res.status == "local_optimum", (over, best, res.summary["resimulated_distance"])
    if res.status == "optimal":
        assert res.summary["plausibility"]["plausible"]


def test_a_sweep_guess_starts_inside_the_limits():
    from longjump_ocp.ocp import sweep_start

    cfg, problem = _problem(WEAK)
    guess = sweep_start(cfg, problem, 15)
    res = lj.simulate(load_config("optimal_technique", WEAK).replace(**guess))
    assert res.plausibility["plausible"]
