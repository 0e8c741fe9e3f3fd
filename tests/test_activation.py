"""Activation dynamics (issue 6, first part): the plain model as its limit, the first-order law,
preactivation, AD sensitivities, and clear refusals where a layer does not support it yet."""

from __future__ import annotations

import numpy as np
import pytest

from longjump_ocp import load_config, simulate
from longjump_ocp.batch import BatchEngine
from longjump_ocp.sensitivity import jump_sensitivities

ON = ["activation.dynamics=true"]


def test_full_excitation_and_activation_reproduce_the_plain_model():
    plain = simulate(load_config(None)).summary
    act = simulate(load_config(None, ON)).summary
    for key in ("distance", "takeoff_angle_deg", "energy_ratio", "contact_time", "peak_grf"):
        assert act[key] == pytest.approx(plain[key], rel=1e-7), key


def test_activation_follows_the_first_order_law_while_it_rises():
    """u = 1 from a(0) = 0.6: a(t) = 1 - 0.4 exp(-t / tau_act) while u - a >> the switch width."""
    cfg = load_config(None, ON + ["activation.preactivation=0.6"])
    s = simulate(cfg).series
    tau = cfg.activation.activation_time
    rising = (1 - s["a"]) > 0.05
    expected = 1 - 0.4 * np.exp(-s["t"][rising] / tau)
    assert np.max(np.abs(s["a"][rising] - expected)) < 2e-3
    a_min = cfg.activation.min_activation
    np.testing.assert_allclose(s["activation"], a_min + (1 - a_min) * s["a"], rtol=1e-12)


def test_preactivation_weakens_the_first_force_peak():
    """The paper: a realistic 60 % preactivation does not reproduce the measured 7-8 kN first peak."""
    full = simulate(load_config(None, ON)).summary
    pre = simulate(load_config(None, ON + ["activation.preactivation=0.6"])).summary
    assert pre["peak_grf"] < full["peak_grf"] < 7000
    assert pre["distance"] < full["distance"]


@pytest.mark.parametrize("key", ["activation.preactivation", "activation.activation_time",
                                 "activation.excitation"])
def test_activation_sensitivities_match_central_differences(key):
    cfg = load_config(None, ON + ["activation.preactivation=0.6", "activation.excitation=0.9"])
    sens = jump_sensitivities(cfg)
    v = cfg.get(key)
    h = 1e-3 * v
    tight = cfg.replace(**{"simulation.rtol": 1e-10, "simulation.atol": 1e-11})
    a = simulate(tight.replace(**{key: v + h})).summary
    b = simulate(tight.replace(**{key: v - h})).summary
    for q in ("distance", "contact_time"):
        fd = (a[q] - b[q]) / (2 * h)
        ad = sens[q]["gradient"][key]
        assert abs(ad - fd) <= max(1e-2 * abs(fd), 1e-6), (q, ad, fd)


def test_the_batch_engine_with_activation_agrees_with_idas():
    base = load_config(None, ON + ["touchdown.vertical_speed=0", "activation.preactivation=0.4",
                                   "activation.excitation=0.9"])
    cfgs = [base.replace(**{"touchdown.angle_of_attack": a, "touchdown.speed": v})
            for a in (55, 67, 80) for v in (5, 9, 12)]
    out = BatchEngine.for_config(base).run(np.array([c.vector() for c in cfgs]).T, 0.5, 30.0)
    for c, d in zip(cfgs, out["distance"], strict=True):
        assert d == pytest.approx(simulate(c).summary["distance"], rel=1e-3)


def test_optimum_with_full_excitation_reproduces_the_plain_optimum_and_preactivation_costs():
    """Issue 6: with excitation 1 and no preactivation lag the activation variant's optimum equals
    the plain model's within 0.1 %; 60 % preactivation jumps shorter, and IDAS confirms it."""
    from pathlib import Path

    from longjump_ocp.ocp import load_problem, optimize

    cfg, problem = load_problem(Path(__file__).resolve().parents[1] / "configs" / "optimal_technique.yaml")
    problem = problem.with_settings(multistart=(), refine_check=False)
    plain = optimize(cfg, problem).summary
    act = optimize(cfg.replace(**{"activation.dynamics": True}), problem).summary
    assert act["status"] == "optimal"
    assert act["distance"] == pytest.approx(plain["distance"], rel=1e-3)
    alpha = "touchdown.angle_of_attack"
    assert act["decision"][alpha] == pytest.approx(plain["decision"][alpha], abs=0.05)
    pre = optimize(cfg.replace(**{"activation.dynamics": True, "activation.preactivation": 0.6}), problem)
    assert pre.ok and pre.summary["distance"] < plain["distance"]
    assert abs(pre.summary["resimulation_difference"]) < 2e-3


def test_piecewise_constant_controls_in_simulate():
    """A constant profile equals the constant parameter; a knot changes the excitation exactly there."""
    cfg = load_config(None, ON)
    const = simulate(cfg.replace(**{"activation.excitation": 0.7}))
    prof = simulate(cfg, controls={"activation.excitation": ([0.0, 0.05], [0.7])})
    assert prof.summary["distance"] == pytest.approx(const.summary["distance"], rel=1e-6)
    switch = simulate(cfg, controls={"activation.excitation": ([0.0, 0.03, 0.06], [1.0, 0.5])})
    s = switch.series
    assert 0.03 in np.round(s["t"], 12)  # a sample lands on the knot
    before, after = s["a"][s["t"] <= 0.03], s["a"][s["t"] > 0.0301]
    assert np.all(before > 0.999) and after[-1] < 0.9  # full until the knot, decaying after it


def test_free_excitation_is_at_least_as_long_and_verified_by_idas():
    """Issue 6: the optimiser chooses u(t) per interval; its optimum is at least as long as with the
    excitation fixed, its control re-simulates with IDAS, and here it is full excitation throughout
    (the paper's assumption) -- consistent with d distance / d excitation > 0 from IDAS AD."""
    import dataclasses
    from pathlib import Path

    from longjump_ocp.ocp import load_problem, optimize

    cfgs = Path(__file__).resolve().parents[1] / "configs"
    cfg, problem = load_problem(cfgs / "optimal_excitation.yaml")
    problem = problem.with_settings(refine_check=False)
    free = optimize(cfg, problem)
    assert free.ok
    fixed = optimize(cfg, dataclasses.replace(problem, controls=()))  # u held at its 0.8 guess
    assert free.summary["distance"] >= fixed.summary["distance"] - 1e-9
    assert abs(free.summary["resimulation_difference"]) < 2e-3  # IDAS with the optimal u(t) profile
    u = np.array(free.summary["controls"]["activation.excitation"])
    assert len(u) == problem.settings.intervals and u.min() > 0.99
    at = free.config.replace(**{"activation.excitation": 1.0})
    assert jump_sensitivities(at)["distance"]["gradient"]["activation.excitation"] > 0
