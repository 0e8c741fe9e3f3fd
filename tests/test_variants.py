"""Model variants: the spring-mass model in every layer, Fig. 7, the literal PE reading."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from longjump_ocp import load_config, simulate
from longjump_ocp.batch import BatchEngine
from longjump_ocp.model import NOT_LONG_JUMP
from longjump_ocp.ocp import load_problem, optimize

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SM = ["model=spring_mass", "touchdown.vertical_speed=0"]


def _spring_mass_scipy(a0_deg, v0, k=16000.0, m=80.0, l_seg=0.6, phi0_deg=170.0, g=9.81):
    """The spring-mass jump written out from MODEL.md, integrated by scipy (independent of the package)."""
    l0 = 2 * l_seg * math.sin(math.radians(phi0_deg) / 2)
    a0 = math.radians(a0_deg)

    def rhs(t, s):
        x, y, vx, vy = s
        ll = math.hypot(x, y)
        f = k * (l0 - ll)
        return [vx, vy, f * x / (m * ll), f * y / (m * ll) - g]

    def release(t, s):
        return l0 - math.hypot(s[0], s[1]) if t > 1e-6 else 1.0

    release.terminal, release.direction = True, -1
    sol = solve_ivp(rhs, (0, 1), [-l0 * math.cos(a0), l0 * math.sin(a0), v0, 0.0], events=release,
                    rtol=1e-11, atol=1e-12, method="DOP853")
    x, y, vx, vy = sol.y_events[0][0]
    return x + vx / g * (vy + math.sqrt(vy * vy + 2 * g * y)), float(sol.t_events[0][0])


@pytest.mark.parametrize("a0, v0", [(30, 9), (40, 9), (55, 6), (70, 11)])
def test_spring_mass_agrees_with_an_independent_integration(a0, v0):
    res = simulate(load_config(None, SM + [f"touchdown.angle_of_attack={a0}", f"touchdown.speed={v0}"]))
    d, t = _spring_mass_scipy(a0, v0)
    assert res.ok and res.ending == "spring_release"
    assert res.summary["distance"] == pytest.approx(d, rel=1e-6)
    assert res.summary["contact_time"] == pytest.approx(t, abs=1e-7)


def test_spring_mass_conserves_energy():
    """E(t) + 1/2 k (l0 - l_leg)^2 = E(0) along the contact; the take-off energy equals the touch-down one."""
    res = simulate(load_config(None, SM + ["touchdown.angle_of_attack=45"]))
    s, k = res.series, res.config.spring_mass.stiffness
    l0 = s["leg_length"][0]
    total = s["energy"] + 0.5 * k * (l0 - s["leg_length"]) ** 2
    assert np.max(np.abs(total - total[0])) < 1e-7 * total[0]
    assert res.summary["energy_ratio"] == pytest.approx(1.0, abs=1e-7)
    assert np.allclose(s["W_leg"], s["energy"] - s["energy"][0], atol=1e-6 * total[0])


def test_spring_mass_batch_agrees_with_idas():
    base = load_config(None, SM)
    cfgs = [base.replace(**{"touchdown.angle_of_attack": a, "touchdown.speed": v})
            for a in (30, 45, 60) for v in (5, 9, 12)]
    out = BatchEngine.for_config(base).run(np.array([c.vector() for c in cfgs]).T, 0.5, 30.0)
    for c, d in zip(cfgs, out["distance"], strict=True):
        ref = simulate(c).summary
        if ref["status"] == NOT_LONG_JUMP:  # backward: no distance, in every layer
            assert np.isnan(d)
            continue
        assert d == pytest.approx(ref["distance"], rel=1e-3)


def test_spring_mass_optimum_falls_below_40_deg_at_9_m_s_unclipped():
    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml", ["model=spring_mass"])
    res = optimize(cfg, problem)
    a = res.summary["decision"]["touchdown.angle_of_attack"]
    assert res.ok and a < 40 and a > problem.decisions[0].lower + 1  # not on a bound
    scan = [(x, _spring_mass_scipy(x, 9.0)[0]) for x in np.arange(a - 1, a + 1.01, 0.25)]
    best = max(scan, key=lambda s: s[1])
    assert abs(a - best[0]) <= 0.25 and res.summary["distance"] == pytest.approx(best[1], rel=1e-4)


def test_fig7_spring_mass_falls_and_the_muscle_stays_put():
    from longjump_ocp.paper.fig7 import load_fig7, run_fig7

    cfg, problem, variants = load_fig7(CONFIGS / "fig7.yaml")
    import dataclasses

    problem = dataclasses.replace(problem, continuation_values=(12.0, 10.0, 8.0, 6.0))
    data = run_fig7(cfg, problem, {k: variants[k] for k in ("spring_mass", "muscle")}, alpha_step=1.0)
    sm, mu = data["spring_mass"]["optimisation"], data["muscle"]["optimisation"]
    assert all(b > a for a, b in zip(sm, sm[1:], strict=False))  # falls with speed (speeds descend)
    assert all(65 <= a <= 70 for a in mu)
    for d in data.values():
        for a, b in zip(d["optimisation"], d["sweep"], strict=True):
            assert a == pytest.approx(b, abs=0.3)


def test_literal_pe_equals_the_default_where_the_pe_stays_slack():
    """With fibres never stretched beyond l_f the PE is slack in both readings (lambda = 1 and 1.4)."""
    base = ["touchdown.vertical_speed=0", "touchdown.speed=4", "touchdown.angle_of_attack=70"]
    a = simulate(load_config(None, base)).summary
    b = simulate(load_config(None, base + ["muscle.pe_slack_length=1.0"])).summary
    assert a["max_fibre_strain"] <= 1e-12  # the fibres only shorten (0 at touch-down)
    assert b["distance"] == pytest.approx(a["distance"], rel=1e-6)  # up to the smoothed PE tail
    c = simulate(load_config(None, ["muscle.pe_slack_length=1.0"])).summary  # Fig. 2: fibres stretch
    assert c["distance"] == pytest.approx(7.49, abs=0.02)  # MODEL.md: 7.5 m with the literal reading
