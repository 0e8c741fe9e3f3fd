"""A fit notices a wrong model or wrong data, against independent truth (synthetic take-offs made by
the IDAS simulation from known parameters, then shifted, rescaled, swapped or sign-flipped as real
data go wrong): the goodness-of-fit tests call a fit to wrong data a misfit and pass correct data;
the touch-down instant fitted recovers data 10 ms late or early; the data checked against physics
name the likely cause; a parameter the data do not determine has no number."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp import cli
from longjump_ocp.config import ConfigError, load_config
from longjump_ocp.fit import DataError, Measured, estimate, goodness, load_fit, synthesize, write_measured
from longjump_ocp.fit.athlete import NOT_DETERMINED, compare_bootstrap, fit_athlete
from longjump_ocp.fit.residuals import OFFSET_KEY
from longjump_ocp.fit.sanity import check_takeoff
from longjump_ocp.fit.section import parse_fit
from longjump_ocp.fit.text import summary_text

SHIPPED = Path(__file__).resolve().parents[1] / "configs"
TRUTH = load_config(SHIPPED / "athlete_truth.yaml")
CFG = load_config(SHIPPED / "athlete.yaml")  # the measured body and touch-down, default muscle
TRUE = {"muscle.max_stress": 2.6e5, "muscle.area_ratio": 140.0}
PARAMS = {"muscle.max_stress": {"min": 1e5, "max": 6e5, "guess": 3e5},
          "muscle.area_ratio": {"min": 20, "max": 300, "guess": 100}}
ALL = ("Fx", "Fy", "x", "y")


@pytest.fixture(scope="module")
def clean():
    return synthesize(TRUTH, noise=0.0, position_noise=0.0, channels=ALL)


def noisy(t, channels, seed=1, force=0.02, position=0.002, peak=3537.38):
    """Independent Gaussian noise: ``force`` x the peak force on Fx, Fy, ``position`` [m] on x, y."""
    rng = np.random.default_rng(seed)
    sd = {"Fx": force * peak, "Fy": force * peak, "x": position, "y": position}
    values = {c: v + sd[c] * rng.standard_normal(len(v)) for c, v in channels.items()}
    return Measured(path="", t=t, channels=values,
                    comments=("SYNTHETIC take-off data (simulated, not measured)",))


def shifted(clean, samples: int, rate=1000.0):
    """The clean take-off with its touch-down ``samples`` samples after the file's t = 0 (data late:
    no force before it, the hip flying to its touch-down state) or, for a negative count, before it
    (data early: the first samples of the contact missing)."""
    ch = dict(clean.channels)
    if samples > 0:
        tau = -np.arange(samples, 0, -1) / rate  # model time before touch-down
        td = TRUTH.touchdown
        g = TRUTH.body.gravity
        pre = {"Fx": np.zeros(samples), "Fy": np.zeros(samples), "x": ch["x"][0] + td.speed * tau,
               "y": ch["y"][0] + td.vertical_speed * tau - 0.5 * g * tau ** 2}
        ch = {c: np.r_[pre[c], v] for c, v in ch.items()}
    else:
        ch = {c: v[-samples:] for c, v in ch.items()}
    return np.arange(len(ch["Fx"])) / rate, ch


def spec(names=("Fx", "Fy"), **extra):
    return parse_fit({"data": "x.csv", "parameters": PARAMS, "channels": list(names), "starts": 1,
                      "optimum": False, **extra}, CFG, Path("."))


def run(measured, **extra):
    """fit_athlete on ``measured`` (no optimum), the API path that reads no file."""
    s = spec(**extra)
    return fit_athlete(CFG, s, _problem(s), measured)


def _problem(s):
    from longjump_ocp.fit.section import parse_optimum

    return parse_optimum({}, CFG, s)


# --------------------------------------------------------------------------- goodness of fit

def test_white_noise_passes_the_structure_tests_at_the_stated_rate():
    """The statistics themselves: 4000 Gaussian residual vectors (n = 125, a take-off at 1 kHz) fail
    the runs test or the lag-1 test (|z| beyond 4, one-sided) about 2 x 3e-5 of the time; a slow
    sine under the noise (a model that misses a wave) fails every time."""
    rng = np.random.default_rng(5)
    fails = sum(not goodness.channel("Fx", rng.standard_normal(125), 1.0, True, 1.0)["passed"]
                for _ in range(4000))
    assert fails <= 3, fails
    t = np.arange(125) / 1000
    wave = 1.5 * np.sin(2 * np.pi * 12 * t)
    assert all(not goodness.channel("Fx", wave + rng.standard_normal(125), 1.0, True, 1.0)["passed"]
               for _ in range(20))


@pytest.mark.parametrize("force, position, seed, given_noise", [
    (0.01, 0.001, 11, False), (0.03, 0.002, 12, True), (0.10, 0.005, 13, False)])
def test_correct_data_with_noise_pass_the_goodness_of_fit_tests(clean, force, position, seed, given_noise):
    """The right model on its own data plus noise (1 %, 3 %, 10 % of the peak force; the noise given
    or estimated): every channel passes, the fit converges with an estimate."""
    data = noisy(clean.t, dict(clean.channels), seed=seed, force=force, position=position)
    extra = {"noise": {"Fx": force * 3537.38, "Fy": force * 3537.38, "x": position, "y": position}} \
        if given_noise else {}
    at_truth = tuple(replace(p, guess=TRUE[p.key]) for p in spec().parameters)
    s = replace(spec(ALL, **extra), parameters=at_truth)
    res = fit_athlete(CFG, s, _problem(s), data)
    assert res.status == "converged", res.reason
    assert all(g["passed"] for g in res.goodness.values()), res.goodness
    assert set(res.estimate) == set(TRUE)


@pytest.fixture(scope="module")
def late(clean):
    return noisy(*shifted(clean, 10))


def test_a_stated_noise_far_below_the_residuals_is_a_misfit(clean):
    """Correct data with 2 % noise (~70 N) but fit.noise 1e-3 N: reduced chi^2 ~ 5e9, a misfit by the
    chi^2 test (the structure tests pass: the residuals are white)."""
    data = noisy(clean.t, dict(clean.channels), seed=3)
    res = run(data, noise={"Fx": 1e-3, "Fy": 1e-3})
    assert res.status == "misfit"
    assert "larger than its given noise" in res.reason and "reduced chi^2" in res.reason
    assert min(g["reduced_chi2"] for g in res.goodness.values()) > 1e8


def test_a_sign_flipped_force_fitted_anyway_is_a_misfit(clean):
    """The goodness of fit does not rest on the data checks: Fx with its sign flipped, fitted without
    them (the search converges), fails the structure tests of Fx."""
    data = noisy(clean.t, {**clean.channels, "Fx": -clean.channels["Fx"]}, seed=4)
    s = spec()
    f = estimate.fit_channels(CFG, s, data.t, {c: data.channels[c] for c in ("Fx", "Fy")})
    assert f.ok
    tests = goodness.goodness({c: f.evaluation.values[c] - data.channels[c] for c in ("Fx", "Fy")}, f.sigma,
                              f.estimated_noise, 2)
    assert not tests["Fx"]["passed"] and "Fx" in goodness.misfit_reason(tests)


def test_data_10_ms_late_are_a_misfit_not_an_answer(late, tmp_path, capsys):
    """The touch-down 10 ms after the file's t = 0: before, the fit "converged" at R_A = 202 +- 1.6
    (truth 140). Now the command says misfit, naming the channel and the statistic, exits 3, and the
    summary has no estimate; the folder keeps the model's channels to show how they miss the data."""
    from longjump_ocp.fit import FitFailed, FitResult

    write_measured(tmp_path / "late.csv", late)
    text = (SHIPPED / "athlete.yaml").read_text(encoding="utf-8").replace("data: athlete.csv",
                                                                          "data: late.csv")
    config = str(tmp_path / "late.yaml")
    Path(config).write_text(text.replace("  starts: 3", "  starts: 1\n  optimum: false"))
    assert cli.main(["fit", config, "--out", str(tmp_path / "out")]) == cli.EXIT_NO_TAKEOFF
    out = capsys.readouterr().out
    assert out.startswith("status: misfit\n  misfit: the residuals of F") and "FAILS" in out, out
    doc = json.loads((tmp_path / "out" / "fit.json").read_text())
    assert doc["status"] == "misfit" and "estimate" not in doc and "std_error" not in doc
    assert "z = " in doc["reason"] and doc["goodness"]["Fy"]["lag1_z"] > goodness.STRUCTURE_Z
    loaded = FitResult.load(tmp_path / "out")
    assert loaded.fitted_channels is not None and "## Goodness of fit" in loaded.report()
    with pytest.raises(FitFailed, match="misfit"):
        _ = loaded.estimate


# --------------------------------------------------------------------------- the touch-down instant

@pytest.mark.parametrize("samples", [10, -10], ids=["10-ms-late", "10-ms-early"])
def test_the_fitted_touchdown_instant_recovers_shifted_data(clean, late, samples):
    """fit.time_offset {min: -0.03, max: 0.03}: data 10 ms late (t0 = +10 ms) or early (the first
    10 ms missing, t0 = -10 ms) give back the true muscle and the offset, each within three standard
    errors, and pass the goodness of fit."""
    data = late if samples > 0 else noisy(*shifted(clean, samples), seed=2)
    res = run(data, time_offset={"min": -0.03, "max": 0.03})
    assert res.status == "converged", res.reason
    s = res.summary
    for k, v in {**TRUE, OFFSET_KEY: samples / 1000}.items():
        assert abs(s["estimate"][k] - v) <= 3 * s["std_error"][k], (k, s["estimate"][k], s["std_error"][k])
    assert s["time_offset"] == {"value": s["estimate"][OFFSET_KEY], "fitted": True}
    # the data's contact end, from the fitted touch-down: the threshold cuts the force's tail short
    assert s["contact_time"]["data"] == pytest.approx(s["contact_time"]["model"], abs=6e-3)


def test_the_touchdown_instants_derivatives_are_the_finite_differences(monkeypatch):
    """d channels / d t0 exact (the time-scaled first step of the integration), against central
    differences of tightly integrated channels, with the touch-down between samples and samples
    before it."""
    from longjump_ocp.fit import residuals

    monkeypatch.setattr(residuals, "RTOL", 1e-10)
    monkeypatch.setattr(residuals, "ATOL", 1e-12)
    residuals._grid_function.cache_clear()
    t = np.arange(0, 150) * 1e-3
    ch = residuals.Channels(CFG, ("muscle.area_ratio", OFFSET_KEY), t)
    th = np.array([120.0, 0.0105])
    ev = ch.evaluate(th)
    h = 1e-6
    a, b = ch.evaluate(th + [0, h], False), ch.evaluate(th - [0, h], False)
    keep = (np.abs(t - th[1] - ev.contact_time) > 2e-3) & (np.abs(t - th[1]) > 2e-3)
    for c in ALL:
        fd, ad = (a.values[c] - b.values[c]) / (2 * h), ev.jacobian[c][:, 1]
        assert np.max(np.abs(fd - ad)[keep]) <= 2e-3 * np.max(np.abs(ad)), c
    residuals._grid_function.cache_clear()


@pytest.mark.parametrize("value, message", [
    (0.2, "fit.time_offset = 0.2: must be in [-0.05, 0.05]"),
    ({"min": 0.01, "max": -0.01}, "fit.time_offset.min = 0.01: must be below max"),
    ({"min": -0.01, "max": 0.01, "guess": 0.02}, "fit.time_offset.guess = 0.02: must lie in"),
    ({"min": -0.01}, "fit.time_offset"),
    ("fit", "fit.time_offset = 'fit': must be a number [s] or {min, max, guess}"),
])
def test_a_bad_time_offset_is_one_line(value, message):
    with pytest.raises(ConfigError) as err:
        spec(time_offset=value)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_time_offset_is_written_back_to_the_same_spec():
    for value in (0.004, {"min": -0.02, "max": 0.01, "guess": 0.0}):
        s = spec(time_offset=value)
        again = parse_fit(s.to_dict(), CFG, Path("."))
        assert again == replace(s, data_path=again.data_path)
    assert spec(time_offset={"min": -0.02, "max": 0.01}).keys[-1] == OFFSET_KEY


# --------------------------------------------------------------------------- data against physics

def test_the_models_take_off_brakes_and_lifts(clean):
    """What the checks expect, on the model: the horizontal impulse is backward (braking), Fx is
    negative while the foot is ahead of the hip, the vertical impulse lifts the body."""
    t, fx, fy = clean.t, clean.channels["Fx"], clean.channels["Fy"]
    dt = np.diff(t)
    assert np.sum(0.5 * (fx[1:] + fx[:-1]) * dt) < 0
    assert np.all(fx[1:20] < 0)
    assert np.sum(0.5 * (fy[1:] + fy[:-1]) * dt) > TRUTH.body.mass * TRUTH.body.gravity * 0.1


TRANSFORMS = {
    "kN": (lambda c: {**c, "Fx": c["Fx"] / 1000, "Fy": c["Fy"] / 1000}, "the forces look like kN"),
    "mN": (lambda c: {**c, "Fx": c["Fx"] * 1000, "Fy": c["Fy"] * 1000}, "a factor 1000 too large"),
    "swapped": (lambda c: {**c, "Fx": c["Fy"], "Fy": c["Fx"]}, "Fx and Fy look swapped"),
    "Fy-flipped": (lambda c: {**c, "Fy": -c["Fy"]}, "the sign of Fy looks flipped"),
    "Fx-flipped": (lambda c: {**c, "Fx": -c["Fx"]}, "the sign of Fx looks flipped"),
    "mm": (lambda c: {**c, "x": c["x"] * 1000, "y": c["y"] * 1000}, "the positions look like mm"),
    "xy-swapped": (lambda c: {**c, "x": c["y"], "y": c["x"]}, "x and y look swapped"),
}


@pytest.mark.parametrize("name", TRANSFORMS)
def test_wrong_data_are_refused_naming_the_likely_cause(clean, name):
    transform, cause = TRANSFORMS[name]
    data = noisy(clean.t, transform(dict(clean.channels)), seed=9)
    with pytest.raises(DataError) as err:
        check_takeoff(data, CFG, ALL)
    text = str(err.value)
    assert cause in text and "\n" not in text, text


def test_positions_that_do_not_enter_the_fit_are_only_warned_about(clean):
    transform, cause = TRANSFORMS["mm"]
    notes = check_takeoff(noisy(clean.t, transform(dict(clean.channels))), CFG, ("Fx", "Fy"))
    assert len(notes) == 1 and cause in notes[0] and "do not enter this fit" in notes[0]


def test_the_fit_command_refuses_swapped_forces_with_exit_2(clean, tmp_path, capsys):
    data = noisy(clean.t, TRANSFORMS["swapped"][0](dict(clean.channels)))
    write_measured(tmp_path / "swapped.csv", data)
    text = (SHIPPED / "athlete.yaml").read_text(encoding="utf-8").replace("data: athlete.csv",
                                                                          "data: swapped.csv")
    (tmp_path / "swapped.yaml").write_text(text)
    code = cli.main(["fit", str(tmp_path / "swapped.yaml"), "--out", str(tmp_path / "out")])
    assert code == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Fx and Fy look swapped" in err and "swapped.csv" in err
    assert not (tmp_path / "out").exists()


@settings(max_examples=8, deadline=None, derandomize=True)
@given(alpha=st.floats(50.0, 75.0), knee=st.floats(150.0, 175.0), speed=st.floats(6.0, 11.0),
       stress=st.floats(1.5e5, 5e5), ratio=st.floats(40.0, 250.0), seed=st.integers(0, 1000))
def test_correct_take_offs_pass_the_data_checks(alpha, knee, speed, stress, ratio, seed):
    """Take-offs of the model over the range of touch-downs and muscles, with 3 % noise: never
    refused, never called sign-flipped or in the wrong unit."""
    cfg = CFG.replace(**{"touchdown.angle_of_attack": alpha, "touchdown.knee_angle": knee,
                         "touchdown.speed": speed, "muscle.max_stress": stress, "muscle.area_ratio": ratio})
    try:
        data = synthesize(cfg, noise=0.03, channels=ALL, seed=seed)
    except Exception:  # a jump that does not take off has no data to check
        return
    notes = check_takeoff(data, cfg, ALL)
    assert not [n for n in notes if "flipped" in n or "mm" in n or "unit" in n], notes


# --------------------------------------------------------------------------- not determined

@pytest.fixture(scope="module")
def four():
    """The four-parameter fit that printed sigma_max +- 1.49e10 Pa with an interval down to -2.9e10:
    sigma_max, R_A, R_l, m_MTC on Fx, Fy, x, y of the shipped athlete."""
    params = {**PARAMS, "muscle.fibre_length_ratio": {"min": 0.05, "max": 0.5, "guess": 0.16},
              "muscle.mass": {"min": 1, "max": 10, "guess": 3.5}}
    cfg, s, problem = load_fit(SHIPPED / "athlete.yaml")
    s = parse_fit({**s.to_dict(), "data": str(SHIPPED / "athlete.csv"), "parameters": params,
                   "channels": list(ALL), "starts": 1, "optimum": False}, cfg, Path("."))
    return fit_athlete(cfg, s, problem)


def test_an_undetermined_parameter_has_no_number(four):
    s = four.summary
    assert s["status"] == "converged"
    assert s["estimate"]["muscle.max_stress"] is None and s["std_error"]["muscle.max_stress"] is None
    assert s["ci95"]["muscle.max_stress"] == [None, None]
    assert "above 50 %" in s["not_determined"]["muscle.max_stress"]
    assert not s["identifiable"]["muscle.max_stress"]
    assert s["estimate"]["muscle.fibre_length_ratio"] is not None  # determined: a number
    assert all(v is None for v in s["correlation"]["muscle.max_stress"].values())
    text = summary_text(json.loads(json.dumps(cli._jsonable_tree(s), default=float)))
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("muscle.max_stress"))
    assert "not determined by these data" in line and "e+" not in line.split(":")[0], line


def test_an_interval_beyond_the_keys_range_is_not_determined():
    """R_l must be in [0.001, 1): 0.9 +- 0.1 (11 %) reaches 1.1, beyond it."""
    why = estimate._undetermined("muscle.fibre_length_ratio", 0.1, 0.11, (0.7, 1.1))
    assert why and "beyond what the key allows" in why
    assert estimate._undetermined("muscle.fibre_length_ratio", 0.01, 0.011, (0.88, 0.92)) is None
    assert "above 50 %" in estimate._undetermined("muscle.max_stress", 2e5, 0.8, (-1e5, 5e5))


def test_a_bootstrap_that_disagrees_with_the_standard_error_says_so():
    out = {"replicates": 10, "failed": 0,
           "std": {"a": 3.0, "b": 1.2, "c": 3.2e3, "distance": 0.01},
           "mean": {"a": 1.0, "b": 1.0, "c": 2e5, "distance": 6.0}}
    out = compare_bootstrap(out, {"a": 1.0, "b": 1.0, "c": NOT_DETERMINED, "distance": None})
    assert set(out["disagreement"]) == {"a", "distance"} and out["disagreement"]["a"]["ratio"] == 3.0
    assert out["std"]["c"] is None and out["mean"]["c"] is None and out["not_determined"] == ["c"]
    assert any("3 times the propagated" in t for t in out["statements"])
    assert any(t.startswith("c: not determined") for t in out["statements"])
