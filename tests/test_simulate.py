"""The IDAS simulation against independent truth: MODEL.md's reference figures, a second integrator
(scipy over the exact laws, tests/reference_impl.py), energy conservation and the event definitions."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import reference_impl  # tests/ is on sys.path (pytest's default rootdir-relative import)
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp import SimulationResult, load_config, simulate
from longjump_ocp.config import PARAM_KEYS, ConfigError, bounds
from longjump_ocp.simulate import CHECK_REL, RETRIED

SIM = sys.modules["longjump_ocp.simulate"]  # the module (the package exports the function)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

# MODEL.md, "Defaults": an independent implementation of the exact laws.
MODEL_MD = {"distance": 6.194, "takeoff_angle_deg": 12.83, "energy_ratio": 0.9292, "peak_grf": 4640.0,
            "contact_time": 0.1081, "peak_mtc_force": 22900.0, "min_knee_angle": 125.4,
            "max_tendon_strain": 0.0504, "max_fibre_strain": 0.153}


@pytest.fixture(scope="module")
def fig2():
    return simulate(load_config(CONFIGS / "fig2.yaml"))


@pytest.fixture(scope="module")
def fig2_exact():
    return simulate(load_config(CONFIGS / "fig2.yaml", ["smoothing.exact=true"]))


def _issue_tolerances(s):
    """The acceptance bands of issue 2 around MODEL.md's figures."""
    assert s["distance"] == pytest.approx(MODEL_MD["distance"], rel=0.005)
    assert s["takeoff_angle_deg"] == pytest.approx(MODEL_MD["takeoff_angle_deg"], abs=0.2)
    assert s["energy_ratio"] == pytest.approx(MODEL_MD["energy_ratio"], abs=0.002)
    assert s["peak_grf"] == pytest.approx(MODEL_MD["peak_grf"], rel=0.01)
    assert s["contact_time"] == pytest.approx(MODEL_MD["contact_time"], abs=1e-3)


def test_fig2_matches_model_md_with_default_smoothing(fig2):
    assert fig2.status == "takeoff" and fig2.ending == "tendon_slack"
    _issue_tolerances(fig2.summary)


def test_fig2_exact_laws_match_model_md_more_closely(fig2, fig2_exact):
    s, e = fig2.summary, fig2_exact.summary
    _issue_tolerances(e)
    # MODEL.md's numbers are rounded; compare against the full-precision independent integrator.
    ref = reference_impl.reference_jump()
    assert abs(e["distance"] - ref["distance"]) <= abs(s["distance"] - ref["distance"]) + 1e-9
    assert e["distance"] == pytest.approx(ref["distance"], rel=2e-6)
    for key in ("peak_mtc_force", "min_knee_angle", "max_tendon_strain", "max_fibre_strain"):
        assert e[key] == pytest.approx(MODEL_MD[key], rel=0.005), key
    assert e["peak_mtc_force_time"] == pytest.approx(0.0156, abs=2e-4)
    assert e["fibre_shortening_until"] == pytest.approx(0.0067, abs=2e-4)
    assert e["fibre_lengthening_until"] == pytest.approx(0.0768, abs=2e-4)


# A spread of touch-down conditions and muscle designs; some end by full knee extension.
SPREAD = [
    {"touchdown.angle_of_attack": a, "touchdown.speed": v, "touchdown.vertical_speed": vy}
    for a, v, vy in [(50, 9, -0.4), (55, 11, 0.0), (65, 7, 0.0), (70, 5, -0.4), (72, 12, 0.0),
                     (75, 6, -0.4), (78, 4, 0.0), (80, 9, 0.0), (62, 3, 0.0)]
] + [
    {"muscle.area_ratio": 40, "touchdown.angle_of_attack": 65},
    {"muscle.area_ratio": 150, "touchdown.angle_of_attack": 55},
    {"muscle.fibre_length_ratio": 0.08},
    {"muscle.fibre_length_ratio": 0.25, "touchdown.angle_of_attack": 68},
    {"muscle.mass": 2.0}, {"muscle.mass": 8.0, "touchdown.angle_of_attack": 65},
    {"muscle.max_stress": 6e5}, {"muscle.eccentric_enhancement": 1.4},
    {"muscle.tendon_compliance": 2.0}, {"muscle.max_strain_rate": 7.0},
    {"muscle.pe_slack_length": 1.0}, {"touchdown.knee_angle": 150},
]


def _case_id(case):
    return ",".join(f"{k.split('.')[1]}={v}" for k, v in case.items())


@pytest.mark.parametrize("case", SPREAD, ids=_case_id)
def test_agrees_with_independent_scipy_integrator(case):
    ours = simulate(load_config(None, case)).summary
    ref = reference_impl.reference_jump(case)
    assert ours["status"] == ref["status"] == "takeoff"
    assert ours["ending"] == ref["ending"]
    assert ours["distance"] == pytest.approx(ref["distance"], rel=2e-3)  # issue: 0.2 %
    assert ours["distance"] == pytest.approx(ref["distance"], rel=1e-4)  # what we actually achieve
    # take-off located to better than 0.01 ms
    assert abs(ours["contact_time"] - ref["contact_time"]) < 1e-5
    assert ours["takeoff_angle_deg"] == pytest.approx(ref["takeoff_angle_deg"], abs=0.02)
    assert ours["energy_ratio"] == pytest.approx(ref["energy_ratio"], abs=2e-4)


def test_knee_extension_ending_at_low_speed_steep_angle():
    # MODEL.md: at 4 m/s near alpha0 = 78 deg the knee straightens before the tendon unloads.
    res = simulate(load_config(None, {"touchdown.speed": 4.0, "touchdown.vertical_speed": 0.0,
                                      "touchdown.angle_of_attack": 78}))
    assert res.status == "takeoff" and res.ending == "knee_extension"
    assert res.series["knee_angle"][-1] == pytest.approx(180.0, abs=0.01)
    assert res.series["eps_SE"][-1] > 0  # the tendon had not unloaded yet
    # the reported peak excludes the integrable spike of F_G as d -> 0: it is an interior maximum
    assert res.summary["peak_grf"] < 2e4


def test_tendon_slack_event_is_located_on_zero_strain(fig2):
    assert abs(fig2.series["eps_SE"][-1]) < 1e-9
    assert np.all(fig2.series["eps_SE"][1:-1] > 0)  # loaded throughout the contact
    assert np.all(np.diff(fig2.series["t"]) > 0)


def test_energy_balance_holds_along_the_whole_contact(fig2):
    """E(t) - E(0) equals the work delivered by CE, SE and PE (quadratures of their powers)."""
    s = fig2.series
    gained = s["energy"] - s["energy"][0]
    work = s["W_CE"] + s["W_SE"] + s["W_PE"]
    assert np.max(np.abs(gained - work)) < 1e-6 * s["energy"][0]
    # the tendon gives back what it stored: its net work at take-off is ~0; the PE stays slack
    assert abs(fig2.summary["work_SE"]) < 1e-3
    assert fig2.summary["energy_lost"] == pytest.approx(-fig2.summary["work_CE"], rel=1e-6)


def test_tendon_work_equals_closed_form_elastic_energy(fig2_exact):
    """-W_SE(t) = U_SE(t) = A_t l_t kappa * integral of sigma, from A4 integrated by hand."""
    cfg = fig2_exact.config
    g = cfg.geometry
    c2, c3, ec = cfg.elastic.exponent, cfg.elastic.modulus, cfg.elastic.tendon_critical_strain
    c1, c4 = c3 / (c2 * ec ** (c2 - 1)), -c3 * ec * (c2 - 1) / c2
    e = np.clip(fig2_exact.series["eps_SE"], 0, None)
    toe = c1 * np.minimum(e, ec) ** (c2 + 1) / (c2 + 1)
    lin = np.where(e > ec, 0.5 * c3 * (e**2 - ec**2) + c4 * (e - ec), 0.0)
    u_se = g.A_t * g.l_t * (toe + lin)  # kappa = 1
    assert np.max(np.abs(u_se + fig2_exact.series["W_SE"])) < 1e-4 * np.max(u_se)


def test_output_step_does_not_change_the_answer():
    a = simulate(load_config(None, ["simulation.output_step=1e-4"])).summary
    b = simulate(load_config(None, ["simulation.output_step=3e-5"])).summary
    assert b["distance"] == pytest.approx(a["distance"], rel=1e-7)
    assert b["contact_time"] == pytest.approx(a["contact_time"], abs=1e-8)


def test_distance_is_flight_plus_x_e_and_uses_a10(fig2):
    s = fig2.summary
    g = fig2.config.body.gravity
    flight = s["takeoff_vx"] / g * (s["takeoff_vy"] + math.sqrt(s["takeoff_vy"] ** 2 + 2 * g * s["y_E"]))
    assert s["flight_distance"] == pytest.approx(flight, rel=1e-12)
    assert s["distance"] == pytest.approx(flight + s["x_E"], rel=1e-12)
    assert s["takeoff_angle_deg"] == pytest.approx(math.degrees(math.atan2(s["takeoff_vy"], s["takeoff_vx"])))


@pytest.mark.parametrize("overrides, status, words", [
    (["simulation.t_max=0.01"], "no_takeoff", "t_max"),
    (["simulation.min_knee_angle=130"], "knee_collapse", "min_knee_angle"),
    (["body.mass=2000", "muscle.mass=0.5", "simulation.min_knee_angle=0", "touchdown.speed=0.2",
      "touchdown.vertical_speed=-5", "touchdown.angle_of_attack=89"], "hip_on_ground", "ground"),
])
def test_jumps_that_do_not_take_off_say_why(overrides, status, words):
    res = simulate(load_config(None, overrides))
    assert res.status == status and not res.ok
    assert words in res.reason and "\n" not in res.reason
    assert res.summary["distance"] is None and res.summary["contact_time"] is None


def test_save_and_load_round_trip(tmp_path, fig2):
    fig2.save(tmp_path / "r")
    back = SimulationResult.load(tmp_path / "r")
    assert back.summary == fig2.summary
    assert back.config == fig2.config
    for k, v in fig2.series.items():
        np.testing.assert_array_equal(back.series[k], v)
    csv = np.genfromtxt(tmp_path / "r" / "timeseries.csv", delimiter=",", names=True)
    assert len(csv) == len(fig2.series["t"])
    assert set(back.meta) >= {"longjump_ocp", "casadi"}


def test_parameter_vector_feeds_the_model_in_config_units():
    cfg = load_config(None, ["touchdown.angle_of_attack=65"])
    assert cfg.vector()[PARAM_KEYS.index("touchdown.angle_of_attack")] == 65.0
    res = simulate(cfg)
    assert res.series["leg_angle"][0] == pytest.approx(65.0)
    assert res.series["knee_angle"][0] == pytest.approx(170.0)


# An in-range design on which IDAS fails at its default tolerances: the error test cannot pass where
# the vertical hip velocity crosses zero (at 5 ms) with an absolute tolerance of 1e-11 m/s.
HARD = {"muscle.density": 770, "muscle.mass": 7.13, "muscle.fibre_length_ratio": 0.044}


def test_a_jump_idas_fails_on_is_retried_and_agrees_with_the_independent_integrator():
    # was: integrator_failure, where the batch engine and the scipy reference give 8.534 m
    res = simulate(load_config(None, HARD))
    ref = reference_impl.reference_jump(HARD)
    assert res.status == ref["status"] == "takeoff" and res.ending == ref["ending"]
    assert RETRIED in res.reason and "IDA_ERR_FAIL" in res.reason and "\n" not in res.reason
    assert ref["distance"] == pytest.approx(8.534, abs=1e-3)
    assert res.summary["distance"] == pytest.approx(ref["distance"], rel=1e-5)  # the check's bound
    assert res.summary["distance"] == pytest.approx(ref["distance"], rel=1e-6)  # what it achieves
    assert abs(res.summary["contact_time"] - ref["contact_time"]) < 1e-6
    assert res.config == load_config(None, HARD)  # the config asked for: it re-runs to the same answer


def test_an_answer_that_fails_its_check_is_not_returned(monkeypatch):
    monkeypatch.setattr(SIM, "check_tolerance", lambda rtol, atol: 0.0)  # no two runs agree that well
    res = simulate(load_config(None, HARD))
    assert res.status == "integrator_failure" and res.summary["distance"] is None
    assert "failed its check" in res.reason and "distance differs" in res.reason
    assert RETRIED not in res.reason


def test_a_retry_that_fails_again_reports_both_failures(monkeypatch):
    monkeypatch.setattr(SIM, "RETRY_ATOL_FACTOR", 1 + 1e-9)  # the retry (almost) repeats the failing settings
    res = simulate(load_config(None, HARD))
    assert res.status == "integrator_failure" and res.summary["distance"] is None
    assert res.reason.count("IDA_ERR_FAIL") == 2 and "again with simulation.atol" in res.reason


# --- the tolerance ranges: every allowed simulation.rtol, simulation.atol answers on the Fig. 2 jump
RTOL, ATOL = bounds("simulation.rtol").closed(), bounds("simulation.atol").closed()


@pytest.fixture(scope="module")
def fig2_reference():
    return reference_impl.reference_jump()  # the exact laws, scipy's LSODA at rtol 1e-10


def _assert_fig2_answers(rtol: float, atol: float, ref: dict) -> None:
    """A take-off on the exact-law Fig. 2 jump, its distance within the accuracy the tolerances
    give: 1000 max(rtol, atol) relative (1e-8 at the tightest, the reference's own accuracy), or the
    check's CHECK_REL where the answer came from the retry."""
    res = simulate(load_config(CONFIGS / "fig2.yaml", {"smoothing.exact": True, "simulation.rtol": rtol,
                                                       "simulation.atol": atol}))
    assert res.status == "takeoff" and res.ending == ref["ending"], (rtol, atol, res.reason)
    tol = CHECK_REL if RETRIED in res.reason else 1e-8 + 1e3 * max(rtol, atol)
    assert res.summary["distance"] == pytest.approx(ref["distance"], rel=tol), (rtol, atol, res.reason)
    assert res.summary["contact_time"] == pytest.approx(ref["contact_time"], rel=tol), (rtol, atol)


@pytest.mark.parametrize("rtol", [RTOL[0], 1e-9, RTOL[1]])
@pytest.mark.parametrize("atol", [ATOL[0], 1e-11, 1e-9, ATOL[1]])
def test_fig2_takes_off_at_the_corners_of_the_tolerance_ranges(rtol, atol, fig2_reference):
    # was: integrator_failure at rtol <= 1e-11 with atol <= 1e-12 (and atol 1e-13 .. 1e-15 were allowed)
    _assert_fig2_answers(rtol, atol, fig2_reference)


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda u: min(max(10.0**u, lo), hi))


@settings(max_examples=10, deadline=None, derandomize=True)
@given(rtol=_log_uniform(*RTOL), atol=_log_uniform(*ATOL))
def test_fig2_takes_off_across_the_tolerance_ranges(rtol, atol, fig2_reference):
    _assert_fig2_answers(rtol, atol, fig2_reference)


@pytest.mark.parametrize("key, value", [("simulation.rtol", 1e-12), ("simulation.rtol", 1e-4),
                                        ("simulation.atol", 1e-13), ("simulation.atol", 1e-4)])
def test_tolerances_where_idas_fails_at_some_designs_are_refused(key, value):
    # was: allowed, and integrator_failure (rtol 1e-12 with atol 1e-12 on an activation design,
    # atol 1e-13 on the Fig. 2 jump with rtol 1e-11, rtol or atol 1e-4 on random designs)
    with pytest.raises(ConfigError, match=rf"^{key} = .*must be in .*fails at some designs"):
        load_config(None, {key: value})


# --- the exact check: a jump on smoothed laws is evaluated again on the exact piecewise laws
WIDEST = {"smoothing.strain_width": bounds("smoothing.strain_width").closed()[1]}


def _kernel_exact(cfg) -> float:
    """The distance of ``cfg``'s jump by the batch kernel (the exact laws, an independent integrator)
    at a fine step, 0.02 ms: within ~5e-7 m of IDAS (at 0.1 ms, 2e-5 m on a thin tendon)."""
    from longjump_ocp.batch import run_checked

    fine = cfg.replace(**{"smoothing.exact": True, "smoothing.strain_width": 1e-4, "batch.step": 2e-5})
    out = run_checked(fine, np.asarray(fine.vector(), dtype=float)[:, None])
    return float(out["distance"][0])


@pytest.fixture(scope="module")
def fig2_wide():
    return simulate(load_config(CONFIGS / "fig2.yaml", WIDEST))


def test_a_jump_on_wide_smoothing_reports_its_exact_distance_and_is_flagged(fig2_wide):
    # was: 6.2009 m on strain width 3e-3 with no word that the exact laws give 6.1942 m
    s = fig2_wide.summary
    truth = _kernel_exact(fig2_wide.config)
    assert s["exact_distance"] == pytest.approx(truth, abs=1e-5)
    assert s["smoothing_error"] == pytest.approx(s["distance"] - s["exact_distance"], rel=1e-12)
    assert s["smoothing_error"] > 5e-3  # +6.7 mm measured, against smoothing.tolerance = 1 mm
    assert s["smoothing_check"] == "beyond_tolerance" and s["exact_status"] == "takeoff"


def test_the_default_smoothing_agrees_with_the_exact_laws(fig2):
    s = fig2.summary
    assert s["smoothing_check"] == "agrees"
    assert s["exact_distance"] == pytest.approx(_kernel_exact(fig2.config), abs=1e-5)
    assert abs(s["smoothing_error"]) < 1e-4 < fig2.config.smoothing.tolerance  # 9e-6 m measured


def test_exact_laws_need_no_exact_check(fig2_exact):
    s = fig2_exact.summary
    assert s["smoothing_check"] == "exact_laws"
    assert s["exact_distance"] is None and s["smoothing_error"] is None and s["exact_status"] is None


def test_simulate_text_warns_in_one_line_and_json_flags_it(capsys):
    from longjump_ocp.cli import main

    args = [str(CONFIGS / "fig2.yaml"), "--set", "smoothing.strain_width=3e-3"]
    assert main(["simulate", *args]) == 0
    text = capsys.readouterr().out
    warnings = [line for line in text.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "smoothing.strain_width = 0.003" in warnings[0]
    assert "beyond smoothing.tolerance = 0.001 m" in warnings[0] and "exact_distance" in text
    assert main(["simulate", *args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["smoothing_check"] == "beyond_tolerance" and doc["smoothing_error"] > 5e-3
    assert main(["simulate", str(CONFIGS / "fig2.yaml")]) == 0
    assert "warning" not in capsys.readouterr().out
    assert main(["simulate", str(CONFIGS / "fig2.yaml"), "--set", "smoothing.exact=true"]) == 0
    assert "uses the exact piecewise laws" in capsys.readouterr().out


def test_the_exact_check_is_saved_loaded_and_recomputed(tmp_path, fig2_wide):
    back = SimulationResult.load(fig2_wide.save(tmp_path / "wide"))
    for key in ("exact_distance", "smoothing_error", "smoothing_check", "exact_status"):
        assert back.summary[key] == fig2_wide.summary[key]
    assert json.loads((tmp_path / "wide" / "summary.json").read_text())["units"]["exact_distance"] == "m"
    for key, value in (("smoothing_error", 0.0), ("smoothing_check", "agrees"),
                       ("exact_distance", fig2_wide.summary["distance"])):
        bad = SimulationResult(fig2_wide.config, fig2_wide.series, {**fig2_wide.summary, key: value})
        with pytest.raises(ValueError, match="summary (smoothing_error|smoothing_check) = "):
            bad.save(tmp_path / key)


@pytest.mark.parametrize("key, value", [("smoothing.strain_width", 0.1), ("smoothing.velocity_width", 0.1),
                                        ("smoothing.tolerance", 1.0)])
def test_smoothing_beyond_where_its_error_is_bounded_is_refused(key, value):
    with pytest.raises(ConfigError) as err:
        load_config(CONFIGS / "fig2.yaml", {key: value})
    assert key in str(err.value) and "\n" not in str(err.value)
