"""The leg with a foot (``model: with_foot``): its tie to the paper's model, its geometry and its
mechanics checked against independent truth (the two-segment model, forward kinematics written
here, the moment balance of massless segments, the energy balance), and its refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import longjump_ocp as lj
from longjump_ocp.config import ConfigError


def _locked(cfg2):
    """A with_foot config whose ankle cannot move (a stiff Achilles tendon on a 1 m moment arm and
    a strong, slow ankle extensor) and whose foot and shank form a lower segment of the paper's
    length l: D = l when cos(beta0) = l_F / (2 l). Its knee angle is the two-segment one less the
    constant angle theta = 180 - 2 beta0 at the knee between shank and ball."""
    l_s, l_f = cfg2.body.segment_length, 0.15
    beta0 = math.degrees(math.acos(l_f / (2 * l_s)))
    theta = 180 - 2 * beta0
    return cfg2.replace(**{
        "model": "with_foot", "foot.length": l_f, "foot.ankle_angle": beta0,
        "touchdown.knee_angle": cfg2.touchdown.knee_angle - theta,
        "ankle_muscle.moment_arm": 1.0, "ankle_muscle.tendon_compliance": 0.01, "ankle_muscle.mass": 100.0,
        "ankle_muscle.max_stress": 1e8, "ankle_muscle.length": 1.0, "ankle_muscle.max_strain_rate": 0.1,
        "ankle_muscle.fibre_length_ratio": 0.001}), beta0, theta


def test_locked_ankle_reproduces_the_two_segment_jump():
    cfg2 = lj.load_config("fig2")
    foot, beta0, theta = _locked(cfg2)
    a, b = lj.simulate(cfg2), lj.simulate(foot)
    sa, sb = a.summary, b.summary
    assert sa["status"] == sb["status"] == "takeoff" and sb["ending"] == "tendon_slack"
    assert sb["distance"] == pytest.approx(sa["distance"], abs=1e-5)
    assert sb["peak_grf"] == pytest.approx(sa["peak_grf"], rel=1e-4)
    assert sb["peak_mtc_force"] == pytest.approx(sa["peak_mtc_force"], rel=1e-4)
    assert sb["work_CE"] == pytest.approx(sa["work_CE"], rel=1e-4)
    # the knee angle is the two-segment one less theta all along
    assert sb["min_knee_angle"] + theta == pytest.approx(sa["min_knee_angle"], abs=1e-3)
    # the ankle stays put while the leg is loaded (it turns freely only once both tendons unload,
    # which moves the take-off event, where the sum of the strains returns to zero, by < 1 ms)
    loaded = b.series["F_G"] > 0.01 * sb["peak_grf"]
    assert np.max(np.abs(b.series["ankle_angle"][loaded] - beta0)) < 0.05
    assert sb["contact_time"] == pytest.approx(sa["contact_time"], abs=1e-3)


def _foot_jump():
    return lj.simulate(lj.load_config("foot_fig2"))


def test_fig2_with_a_foot_takes_off_with_the_ankle_outputs():
    r = _foot_jump()
    s = r.summary
    assert s["status"] == "takeoff" and s["ending"] == "tendon_slack"
    assert s["exact_distance"] == pytest.approx(s["distance"], abs=1e-3)
    for key in ("peak_ankle_force", "min_ankle_angle", "max_achilles_strain", "work_CE_A"):
        assert s[key] is not None and np.isfinite(s[key])
    for name in ("ankle_angle", "F_SE_A", "eps_SE_A", "eps_CE_A", "foot_angle"):
        assert np.all(np.isfinite(r.series[name]))


def test_forward_kinematics_and_moment_balance_along_the_jump():
    """The hip rebuilt segment by segment from the output angles is the state's hip; each muscle's
    moment is F_G times its joint's distance from the ball-hip line (massless segments)."""
    cfg = lj.load_config("foot_fig2")
    r = _foot_jump()
    se = r.series
    l_s, l_f = cfg.body.segment_length, cfg.foot.length
    f, beta, phi = (np.radians(se[k]) for k in ("foot_angle", "ankle_angle", "knee_angle"))
    ankle = np.stack([-l_f * np.cos(f), l_f * np.sin(f)])
    to_ball = -f  # direction of ankle -> ball
    shank = to_ball + beta  # ankle -> knee: the ball direction turned by beta
    knee = ankle + l_s * np.stack([np.cos(shank), np.sin(shank)])
    thigh = shank + math.pi - phi  # knee -> hip: knee -> ankle turned back by phi
    hip = knee + l_s * np.stack([np.cos(thigh), np.sin(thigh)])
    np.testing.assert_allclose(hip[0], se["x"], atol=1e-9)
    np.testing.assert_allclose(hip[1], se["y"], atol=1e-9)
    u = np.stack([se["x"], se["y"]]) / np.hypot(se["x"], se["y"])  # unit ball -> hip

    def distance(p):  # of point p from the ball-hip line, + ahead of it
        return u[1] * p[0] - u[0] * p[1]

    loaded = se["F_G"] > 0.05 * np.max(se["F_G"])
    d_k, d_a = distance(knee), -distance(ankle)
    np.testing.assert_allclose((se["F_G"] * d_k)[loaded], (cfg.muscle.moment_arm * se["F_SE"])[loaded],
                               rtol=1e-6)
    np.testing.assert_allclose((se["F_G"] * d_a)[loaded],
                               (cfg.ankle_muscle.moment_arm * se["F_SE_A"])[loaded], rtol=1e-6)


def test_energy_balance_of_the_jump():
    """The point mass gains what both fibres deliver, less what the tendons and PEs still hold
    (zero at take-off, both slack)."""
    s = _foot_jump().summary
    gained = s["energy_takeoff"] - s["energy_touchdown"]
    assert gained == pytest.approx(s["work_CE"] + s["work_CE_A"], abs=1e-3 * s["energy_touchdown"])


@settings(max_examples=25, deadline=None)
@given(beta0=st.floats(95, 170), flexion=st.floats(15, 60), alpha0=st.floats(45, 80),
       l_f=st.floats(0.05, 0.2))
def test_touchdown_posture_is_the_configured_one(beta0, flexion, alpha0, l_f):
    """The touch-down state puts the joints at the configured angles (forward and back through the
    model's geometry), for any posture with the knee ahead of the force line."""
    b = math.radians(beta0)  # the angle at the knee between shank and ball (law of sines)
    assume(flexion > math.degrees(math.atan2(l_f * math.sin(b), 0.6 - l_f * math.cos(b))) + 2.5)
    cfg = lj.load_config("foot_fig2").replace(**{"foot.ankle_angle": beta0,
                                                 "touchdown.knee_angle": 180 - flexion,
                                                   "touchdown.angle_of_attack": alpha0, "foot.length": l_f})
    from longjump_ocp.model import ModelStructure, build_model

    m = build_model(ModelStructure.from_config(cfg))
    x0, z0 = m.initial(cfg.vector())
    y = dict(zip(m.output_names, np.asarray(m.outputs(x0, z0, cfg.vector())).ravel(), strict=True))
    assert y["knee_angle"] == pytest.approx(180 - flexion, abs=1e-6)
    assert y["ankle_angle"] == pytest.approx(beta0, abs=1e-9)
    assert y["leg_angle"] == pytest.approx(alpha0, abs=1e-9)
    assert abs(y["eps_SE"]) < 1e-12 and abs(y["eps_SE_A"]) < 1e-12


def test_a_knee_on_the_force_line_at_touchdown_is_refused():
    with pytest.raises(ConfigError, match=r"touchdown.knee_angle = 170: .* must be below .* deg"):
        lj.load_config("fig2").replace(model="with_foot")


@pytest.mark.slow
def test_the_optimal_technique_with_a_foot_is_verified_like_every_other():
    """optimize optimal_technique with the foot: an optimum that IDAS, the exact laws and the batch
    kernel's scan of its box confirm, and that a neighbouring angle of attack does not beat."""
    cfg, problem = lj.load_problem("optimal_technique", ["model=with_foot", "touchdown.knee_angle=155"])
    opt = lj.optimize(cfg, problem)
    assert opt.status == "optimal", opt.summary.get("reason")
    a = float(opt.decision["touchdown.angle_of_attack"])
    best = opt.distance
    for da in (-0.5, 0.5):  # IDAS at the neighbours: none further (or none taking off)
        s = lj.simulate(cfg.replace(**{"touchdown.angle_of_attack": a + da})).summary
        assert s["distance"] is None or s["distance"] <= best + 1e-4


def test_the_exact_check_sees_a_brief_ending_near_the_edge_of_take_off():
    """Was: the knee touched the force line for less than the exact check's 0.5 ms grid, and the
    check reported a take-off the exact laws do not give (found in a trial at 9 m/s, 62.5 deg)."""
    s = lj.simulate(lj.load_config("foot_fig2").replace(**{
        "touchdown.vertical_speed": 0.0, "touchdown.angle_of_attack": 62.5})).summary
    assert s["status"] == "knee_on_force_line"
    assert s["exact_status"] == s["status"]


def test_foot_keys_on_a_leg_without_a_foot_are_said_to_do_nothing():
    with pytest.warns(UserWarning, match=r"foot.length = 0.2: no effect with model = two_segment"):
        lj.load_config("fig2", ["foot.length=0.2"])


def test_the_force_length_relation_is_refused_as_bad_input():
    with pytest.raises(ConfigError, match="muscle.force_length = true: the with_foot model"):
        lj.simulate(lj.load_config("foot_fig2", ["muscle.force_length=true"]))


def test_the_opensim_states_are_in_degrees_as_their_header_says(tmp_path):
    r = _foot_jump()
    sto = r.export_opensim(tmp_path)[0]
    lines = sto.read_text().splitlines()
    assert "inDegrees=yes" in lines
    head = lines.index("endheader") + 1
    labels = lines[head].split("\t")
    table = np.loadtxt(lines[head + 1:], delimiter="\t")
    np.testing.assert_allclose(table[:, labels.index("beta")], table[:, labels.index("ankle_angle")],
                               rtol=1e-12)
