"""AD sensitivities against central finite differences of independent IDAS simulations."""

from __future__ import annotations

import math

import pytest

from longjump_ocp import load_config, simulate
from longjump_ocp.config import PARAM_KEYS
from longjump_ocp.sensitivity import QUANTITIES, jump_sensitivities, ranking

POINTS = {
    "fig2": [],
    "steep_slow_knee_ending": ["touchdown.vertical_speed=0", "touchdown.speed=4",
                               "touchdown.angle_of_attack=83"],
    "thick_tendon_fast": ["touchdown.vertical_speed=0", "touchdown.speed=11", "muscle.area_ratio=50",
                          "touchdown.angle_of_attack=66"],
    "literal_pe": ["muscle.pe_slack_length=1.0", "touchdown.angle_of_attack=55"],
}
KEYS = ["touchdown.angle_of_attack", "touchdown.knee_angle", "touchdown.speed", "touchdown.vertical_speed",
        "muscle.mass", "muscle.area_ratio", "muscle.fibre_length_ratio", "muscle.max_stress",
        "muscle.eccentric_enhancement", "muscle.max_strain_rate", "muscle.tendon_compliance",
        "muscle.moment_arm", "body.mass", "elastic.exponent", "elastic.tendon_critical_strain"]


def _central(cfg, key, rel=1e-3):
    """Central difference of each quantity. A relative step of 1e-3 keeps the truncation error
    near 1e-6 and stays above the simulation's own noise (event located to 1e-9 s; steps of 1e-4
    and below were seen to be noisy at knee-extension endings); the simulations run at tightened
    tolerances, since a weak dependence (d distance / d eps_C) divides their noise by a small h."""
    v = cfg.get(key)
    h = rel * max(abs(v), 1e-2)
    tight = cfg.replace(**{"simulation.rtol": 1e-10, "simulation.atol": 1e-11})  # less noise / h
    a = simulate(tight.replace(**{key: v + h})).summary
    b = simulate(tight.replace(**{key: v - h})).summary
    return {q: (a[q] - b[q]) / (2 * h) for q in QUANTITIES}


@pytest.mark.parametrize("name", list(POINTS))
def test_ad_gradients_match_central_differences(name):
    cfg = load_config(None, POINTS[name])
    sens = jump_sensitivities(cfg)
    assert abs(sens["event_residual"]) < 1e-7
    for q in QUANTITIES:
        # one IDAS call over the whole contact against the chunked simulation: at knee-extension
        # endings, where F_G spikes in the last microseconds, they differ by ~1e-5
        assert sens[q]["value"] == pytest.approx(sens["simulated"][q], rel=1e-4)
    # At the knee-extension ending F_G = r F_SE / d spikes as d -> 0 and the simulated distance
    # carries ~1e-7 of noise from it: there a 1e-2 step (truncation still ~1e-4) is what resolves
    # the derivative; 3e-2, 1e-2 and 3e-3 agree with AD to 1e-3, 1e-3 was seen 3 % off.
    rel = 1e-2 if sens["ending"] == "knee_extension" else 1e-3
    for key in (KEYS if name == "fig2" else KEYS[::2]):
        fd = _central(cfg, key, rel)
        for q in QUANTITIES:
            ad = sens[q]["gradient"][key]
            assert abs(ad - fd[q]) <= max(1e-2 * abs(fd[q]), 1e-6), (key, q, ad, fd[q])


def test_every_numeric_key_has_a_gradient_and_unused_ones_are_zero():
    sens = jump_sensitivities(load_config(None))
    for q in QUANTITIES:
        assert set(sens[q]["gradient"]) == set(PARAM_KEYS)
    # the spring-mass stiffness is not part of the two-segment model
    assert sens["distance"]["gradient"]["spring_mass.stiffness"] == 0.0
    # the PE stays slack at the default slack length: its law matters only through the smoothed
    # law's tail (~c3 w^2 / 4|eps - eps_C|), orders below the tendon's own critical strain
    pe = abs(sens["distance"]["gradient"]["elastic.pe_critical_strain"])
    assert pe < 1e-3 * abs(sens["distance"]["gradient"]["elastic.tendon_critical_strain"])


def test_elasticities_are_scaled_gradients_and_rank_what_matters():
    cfg = load_config(None)
    sens = jump_sensitivities(cfg)
    d = sens["distance"]
    for key in ("muscle.mass", "muscle.max_stress", "touchdown.speed"):
        assert d["elasticity"][key] == pytest.approx(d["gradient"][key] * cfg.get(key) / d["value"])
    assert d["elasticity"]["touchdown.vertical_speed"] is not None
    sixth = abs(ranking(d, 6)[-1][1])
    # strength matters, muscle speed hardly (paper: sigma_max and m_MTC strong, v_max < 1 %);
    # m_MTC ties with rho_MTC and the body mass (|elasticity| equal), so compare magnitudes
    for key in ("muscle.max_stress", "muscle.mass"):
        assert abs(d["elasticity"][key]) >= sixth - 1e-6
    assert abs(d["elasticity"]["muscle.max_strain_rate"]) < 0.1 * abs(d["elasticity"]["muscle.max_stress"])


def test_a_jump_that_does_not_take_off_has_no_sensitivities():
    with pytest.raises(ValueError, match="does not take off"):
        jump_sensitivities(load_config(None, ["simulation.t_max=0.01"]))


@pytest.mark.slow
def test_optimum_sensitivities_match_re_solved_optima():
    """dD*/dp and d alpha_opt/dp against central differences of optima re-solved at p +- 1 %."""
    from pathlib import Path

    from longjump_ocp.ocp import load_problem, optimize
    from longjump_ocp.sensitivity import optimum_sensitivities

    cfg, problem = load_problem(Path(__file__).resolve().parents[1] / "configs" / "optimal_technique.yaml")
    problem = problem.with_settings(multistart=(), refine_check=False)
    res = optimize(cfg, problem)
    sens = optimum_sensitivities(cfg, problem, res)
    alpha = "touchdown.angle_of_attack"
    assert sens["distance"]["value"] == pytest.approx(res.summary["distance"])
    assert sens["distance"]["gradient"][alpha] == 0.0  # alpha is chosen: no envelope term
    for key in ("muscle.mass", "touchdown.speed", "muscle.fibre_length_ratio",
                "muscle.eccentric_enhancement"):
        v = cfg.get(key)
        h = 1e-2 * v
        up = optimize(cfg.replace(**{key: v + h}), problem)
        down = optimize(cfg.replace(**{key: v - h}), problem)
        fd_d = (up.summary["distance"] - down.summary["distance"]) / (2 * h)
        fd_a = (up.summary["decision"][alpha] - down.summary["decision"][alpha]) / (2 * h)
        assert sens["distance"]["gradient"][key] == pytest.approx(fd_d, rel=0.02), key
        assert sens["decision"][alpha]["gradient"][key] == pytest.approx(fd_a, rel=0.02, abs=1e-4), key


def test_sensitivity_cli_json_and_report(tmp_path, capsys):
    import json
    from pathlib import Path

    from longjump_ocp.cli import main

    cfgs = Path(__file__).resolve().parents[1] / "configs"
    assert main(["sensitivity", str(cfgs / "sensitivity_fig2.yaml"), "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["quantity"] == "distance" and doc["at"] == "fixed_technique"
    assert set(doc["gradient"]) == set(PARAM_KEYS) and set(doc["elasticity"]) == set(PARAM_KEYS)
    ref = simulate(load_config(cfgs / "fig2.yaml")).summary["distance"]
    assert doc["value"] == pytest.approx(ref, rel=1e-5)
    rows = {(r["key"], r["change"]): r for r in doc["finite_changes"]}
    # a small change is predicted well by the gradient; the paper's changes are not small, but the
    # sign always agrees with the re-computed change
    for r in rows.values():
        assert r["linear_prediction_pct"] * r["recomputed_pct"] > 0 or abs(r["recomputed_pct"]) < 1.0
    md = (tmp_path / "sensitivity.md").read_text()
    assert "What matters" in md and "one-at-a-time" in md and (tmp_path / "tornado.png").stat().st_size > 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("sensitivity: {at: somewhere}\n")
    assert main(["sensitivity", str(bad)]) == 2
    assert "sensitivity.at = 'somewhere'" in capsys.readouterr().err


@pytest.mark.parametrize("overrides, keys", [
    (["model=spring_mass", "touchdown.vertical_speed=0", "touchdown.angle_of_attack=45"],
     ["spring_mass.stiffness", "touchdown.angle_of_attack", "touchdown.speed", "body.mass"]),
    (["muscle.force_length=true", "touchdown.angle_of_attack=58"],
     ["muscle.optimal_length_ratio", "muscle.force_length_width", "muscle.max_stress", "touchdown.speed"]),
])
def test_variant_sensitivities_match_central_differences(overrides, keys):
    """The spring-mass and force-length variants go through the same AD path."""
    cfg = load_config(None, overrides)
    sens = jump_sensitivities(cfg)
    for key in keys:
        fd = _central(cfg, key)
        for q in ("distance", "contact_time"):
            ad = sens[q]["gradient"][key]
            assert abs(ad - fd[q]) <= max(1e-2 * abs(fd[q]), 1e-6), (key, q, ad, fd[q])


@pytest.mark.slow
def test_optimum_sensitivities_with_a_control_match_re_solved_optima():
    """configs/optimal_excitation.yaml: alpha0 and the excitation profile u(t) free. The sensitivities
    must be taken in the NLP the optimum was solved in (controls included: that NLP failed to evaluate
    on a transcription rebuilt without them); against optima re-solved at p +- 1 %, within 1 %."""
    from pathlib import Path

    from longjump_ocp.ocp import load_problem, optimize
    from longjump_ocp.sensitivity import optimum_sensitivities

    cfg, problem = load_problem(Path(__file__).resolve().parents[1] / "configs" / "optimal_excitation.yaml")
    assert problem.controls
    problem = problem.with_settings(multistart=(), refine_check=False)
    res = optimize(cfg, problem)
    sens = optimum_sensitivities(cfg, problem, res)
    alpha = "touchdown.angle_of_attack"
    for key in ("muscle.mass", "touchdown.speed", "muscle.max_stress"):
        v = cfg.get(key)
        h = 1e-2 * v
        up = optimize(cfg.replace(**{key: v + h}), problem)
        down = optimize(cfg.replace(**{key: v - h}), problem)
        assert up.ok and down.ok, key
        fd_d = (up.summary["distance"] - down.summary["distance"]) / (2 * h)
        fd_a = (up.summary["decision"][alpha] - down.summary["decision"][alpha]) / (2 * h)
        assert sens["distance"]["gradient"][key] == pytest.approx(fd_d, rel=0.01), key
        assert sens["decision"][alpha]["gradient"][key] == pytest.approx(fd_a, rel=0.01), key


def test_the_report_sentences_stay_in_the_allowed_range_name_keys_readably_and_skip_what_does_not_act():
    """Was: "10 % more knee angle phi0 gives 36.7 cm" (170 -> 187 deg, past a straight leg),
    "10 % more muscle.density (muscle.density)", and muscle keys listed for a model without a muscle."""
    from longjump_ocp.config import PARAM_KEYS, Config
    from longjump_ocp.sensitivity_report import readable, sentences

    cfg = Config()
    grad = {k: 0.0 for k in PARAM_KEYS}
    grad.update({"touchdown.knee_angle": 0.02, "muscle.density": -0.002})
    entry = {"gradient": grad, "elasticity": {k: (g * cfg.get(k) or None) for k, g in grad.items()}}
    text = "\n".join(sentences(entry, cfg, "distance", muscle=None))
    # phi0 = 170 deg may rise to 180 deg only: (180/170 - 1) = 5.9 %, buying 0.02 m/deg x 10 deg = 20 cm
    assert "5.9 % more (170 -> 180 deg, the most it allows) **knee angle phi0**" in text
    assert "gives 20 cm more distance" in text
    assert "10 % more **mean MTC density rho_MTC** (muscle.density) gives 22 cm less" in text
    assert "muscle.mass" not in text  # gradient exactly 0: the quantity does not depend on it
    assert all(readable(k) != k and readable(k).strip() for k in PARAM_KEYS)


def test_a_sensitivity_integration_that_fails_at_every_tolerance_is_nothing_to_differentiate(monkeypatch):
    from longjump_ocp import sensitivity as sens

    real, tried = sens._jump_function, []

    def failing_at(bad):
        def make(structure, rtol, atol, ending):
            tried.append(rtol)
            if rtol in bad:
                def fail(*args):
                    raise RuntimeError("Error in Function::call for 'jump' [IdasInterface]\nIDA_CONV_FAIL")
                return fail
            return real(structure, rtol, atol, ending)
        return make

    cfg = load_config(None)
    r = cfg.simulation.rtol
    monkeypatch.setattr(sens, "_jump_function", failing_at({r}))
    got = sens.jump_sensitivities(cfg)  # the tighter tolerances answer
    assert tried == [r, r * 0.1] and math.isfinite(got["distance"]["value"])
    assert got["distance"]["value"] == pytest.approx(got["simulated"]["distance"], rel=1e-6)
    tried.clear()
    monkeypatch.setattr(sens, "_jump_function", failing_at({r, r * 0.1, r * 10}))
    with pytest.raises(sens.NothingToDifferentiate) as info:
        sens.jump_sensitivities(cfg)
    assert "IDA_CONV_FAIL" in str(info.value) and "\n" not in str(info.value)
