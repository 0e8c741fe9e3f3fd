"""Warm starts of the one solve path: a continuation's solves and a sensitivity report's finite
changes start on a neighbouring optimum's trajectory instead of an IDAS simulation of the guess,
and reach the optima that cold solves reach."""

from __future__ import annotations

from pathlib import Path

import pytest

from longjump_ocp.config import ConfigError
from longjump_ocp.ocp import continuation, load_problem, optimize
from longjump_ocp.ocp import solver as solver_module

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
ALPHA, SPEED = "touchdown.angle_of_attack", "touchdown.speed"


@pytest.fixture(scope="module")
def technique():
    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml")
    return cfg, problem.with_settings(intervals=16, refine_check=False, multistart=(), global_points=64)


def _counting(monkeypatch) -> list:
    """Record every IDAS simulation of a guess that solve_start makes."""
    calls: list = []
    real = solver_module.simulate_without_check
    monkeypatch.setattr(solver_module, "simulate_without_check", lambda c: calls.append(c) or real(c))
    return calls


def test_a_continuation_starts_each_solve_on_its_neighbours_trajectory(technique, monkeypatch):
    cfg, problem = technique
    speeds = [8.0, 8.5, 9.0]
    calls = _counting(monkeypatch)
    runs = continuation(cfg, problem, SPEED, speeds)
    assert all(r.ok for r in runs)
    # the first value simulates its guess; the others start on the previous optimum's trajectory
    # (a scan basin or the other ending may still simulate a guess of its own: none does here)
    first = sum(1 for c in calls if c.get(SPEED) == speeds[0])
    assert first >= 1 and all(c.get(SPEED) == speeds[0] for c in calls), [c.get(SPEED) for c in calls]
    for v, warm in zip(speeds, runs, strict=True):  # the same optima as cold, independent solves
        cold = optimize(cfg.replace(**{SPEED: v}), problem)
        assert warm.distance == pytest.approx(cold.distance, abs=1e-7)
        assert warm.decision[ALPHA] == pytest.approx(cold.decision[ALPHA], abs=1e-5)


def test_a_warm_optimum_is_the_cold_one_and_a_bad_warm_start_is_refused(technique, monkeypatch):
    cfg, problem = technique
    base = optimize(cfg, problem)
    changed = cfg.replace(**{"muscle.max_stress": 1.1 * cfg.get("muscle.max_stress")})
    calls = _counting(monkeypatch)
    warm = optimize(changed, problem, warm=base.best)
    assert not calls  # no guess simulated: the start was the base optimum's trajectory
    cold = optimize(changed, problem)
    assert warm.ok and cold.ok
    assert warm.distance == pytest.approx(cold.distance, abs=1e-7)
    assert warm.decision[ALPHA] == pytest.approx(cold.decision[ALPHA], abs=1e-5)
    assert warm.distance > base.distance  # a stronger muscle jumps further
    with pytest.raises(ConfigError, match="optimize: warm = .*must be a"):
        optimize(changed, problem, warm={"w": [0.0]})
