"""The fit to measured data, against independent truth: finite differences of the channels, synthetic
take-offs made from known parameters (by the IDAS simulation with its event location, a different
code path from the fit's sensitivity integration), the coverage of the 95 % intervals over noisy
replicates, a pair the model confounds exactly, and a parametric bootstrap of the optimum."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp import cli
from longjump_ocp.config import ConfigError, load_config
from longjump_ocp.fit import FitFailed, estimate, load_fit, residuals, synthesize
from longjump_ocp.fit.athlete import fit_athlete
from longjump_ocp.fit.section import parse_fit, parse_optimum

BASE = load_config(None)
RANGES = {"muscle.max_stress": (1e5, 6e5, 3e5), "muscle.area_ratio": (20, 300, 100),
          "muscle.max_strain_rate": (5, 30, 14), "muscle.mass": (2, 8, 3.5),
          "muscle.density": (800, 1500, 1200)}
SHIPPED = Path(__file__).resolve().parents[1] / "configs"


def spec_of(keys, **extra):
    params = {k: dict(zip(("min", "max", "guess"), RANGES[k], strict=True)) for k in keys}
    return parse_fit({"data": "synthetic.csv", "parameters": params, **extra}, BASE, Path("."))


def fit(truth: dict, fraction: float, seed: int, channels=("Fx", "Fy"), **extra):
    data = synthesize(BASE.replace(**truth), noise=fraction, channels=channels, seed=seed)
    spec = spec_of(tuple(truth), **extra)
    f = estimate.fit_channels(BASE, spec, data.t, {c: data.channels[c] for c in channels})
    return data, spec, f


def test_the_channels_derivatives_are_the_finite_differences(monkeypatch):
    """Exact derivatives (IDAS forward sensitivities, the take-off event by the implicit function
    theorem, the ballistic flight after it) against central differences of tightly integrated
    channels, for a muscle property and the angle of attack (which moves the touch-down state)."""
    monkeypatch.setattr(residuals, "RTOL", 1e-10)
    monkeypatch.setattr(residuals, "ATOL", 1e-12)
    residuals._grid_function.cache_clear()
    keys = ("muscle.area_ratio", "touchdown.angle_of_attack")
    t = np.arange(0, 140) * 1e-3
    ch = residuals.Channels(BASE, keys, t)
    th = np.array([100.0, 60.0])
    ev = ch.evaluate(th)
    assert 0 < ev.in_contact < len(t)  # samples on both sides of the take-off
    for j in range(len(keys)):
        h = 1e-4 * th[j]
        up, down = th.copy(), th.copy()
        up[j] += h
        down[j] -= h
        a, b = ch.evaluate(up, False), ch.evaluate(down, False)
        assert ev.dT[j] == pytest.approx((a.contact_time - b.contact_time) / (2 * h), rel=1e-3)
        for c in ("Fx", "Fy", "x", "y"):
            fd = (a.values[c] - b.values[c]) / (2 * h)
            ad = ev.jacobian[c][:, j]
            # the sample next to T changes side between the two differences: left out
            keep = np.abs(t - ev.contact_time) > 2e-3
            assert np.max(np.abs(fd - ad)[keep]) <= 2e-3 * np.max(np.abs(ad)), (keys[j], c)
    residuals._grid_function.cache_clear()


@pytest.mark.parametrize("truth, noise, channels, extra", [
    ({"muscle.max_stress": 2.6e5, "muscle.area_ratio": 140.0}, 0.01, ("Fx", "Fy"), {}),
    ({"muscle.max_stress": 3.5e5, "muscle.area_ratio": 70.0}, 0.03, ("Fx", "Fy"), {"given": True}),
    ({"muscle.max_stress": 2.2e5, "muscle.area_ratio": 180.0, "muscle.max_strain_rate": 11.0}, 0.10,
     ("Fx", "Fy", "x", "y"), {}),
], ids=["2-params-1%", "2-params-3%-noise-given", "3-params-10%-with-positions"])
def test_parameters_are_recovered_within_three_standard_errors(truth, noise, channels, extra):
    clean = synthesize(BASE.replace(**truth), noise=0.0, position_noise=0.0, channels=channels)
    sigma = noise * float(np.max(np.hypot(clean.channels["Fx"], clean.channels["Fy"])))
    given = {"noise": {"Fx": sigma, "Fy": sigma}} if extra.get("given") else {}
    data, spec, f = fit(truth, noise, seed=7, channels=channels, starts=2, **given)
    assert f.ok, f.reason
    u = estimate.uncertainty(f, spec)
    for i, k in enumerate(spec.keys):
        assert abs(f.theta[i] - truth[k]) <= 3 * u.std_error[i], (k, f.theta[i], u.std_error[i])
    assert u.identifiable.all()
    if not given:  # the estimated noise is the noise that was added
        for c in ("Fx", "Fy"):
            assert f.sigma[c] == pytest.approx(sigma, rel=0.25)


@pytest.mark.slow
def test_the_95_percent_intervals_cover_the_truth_85_to_99_percent_of_the_time():
    """60 noisy replicates (3 % of the peak force, the noise given) of one take-off: how often the
    interval estimate ± t_0.975 se holds the true value. Each replicate starts at the truth: the
    search converges to the same minimum from any start here (the multistart tests), and starting
    close keeps 60 fits short."""
    truth = {"muscle.max_stress": 2.6e5, "muscle.area_ratio": 140.0}
    clean = synthesize(BASE.replace(**truth), noise=0.0, channels=("Fx", "Fy"))
    sigma = 0.03 * float(np.max(np.hypot(clean.channels["Fx"], clean.channels["Fy"])))
    params = {k: {"min": RANGES[k][0], "max": RANGES[k][1], "guess": v} for k, v in truth.items()}
    spec = parse_fit({"data": "x.csv", "parameters": params, "starts": 1,
                      "noise": {"Fx": sigma, "Fy": sigma}}, BASE, Path("."))
    rng = np.random.default_rng(2024)
    covered = []
    for _ in range(60):
        data = {c: clean.channels[c] + rng.normal(0, sigma, len(clean.t)) for c in ("Fx", "Fy")}
        f = estimate.fit_channels(BASE, spec, clean.t, data)
        assert f.ok, f.reason
        u = estimate.uncertainty(f, spec)
        covered.append([lo <= truth[k] <= hi for k, (lo, hi) in zip(spec.keys, u.ci95, strict=True)])
    covered = np.array(covered)
    assert (covered.mean(axis=0) >= 0.85).all(), covered.mean(axis=0)
    assert 0.85 <= covered.mean() <= 0.99, covered.mean()


def test_a_pair_the_model_confounds_is_not_identifiable_until_one_is_fixed():
    """m_MTC and rho_MTC enter the model only through m_MTC / rho_MTC (the cross-sections, A9):
    no data can separate them. Fixing rho_MTC at a wrong value leaves m_MTC identifiable, at the
    value that keeps the ratio."""
    truth = {"muscle.mass": 4.0, "muscle.density": 1100.0}
    data, spec, f = fit(truth, 0.02, seed=3, starts=1)
    assert f.ok, f.reason
    u = estimate.uncertainty(f, spec)
    assert not u.identifiable.any()
    text = " ".join(u.statements)
    assert "only through" in text and "m_MTC" in text and "rho_MTC" in text, text
    fixed = spec_of(tuple(truth), starts=1, fix=["muscle.density"])
    g = estimate.fit_channels(BASE.replace(**{"muscle.density": 1200.0}), fixed, data.t,
                              {c: data.channels[c] for c in ("Fx", "Fy")})
    v = estimate.uncertainty(g, fixed)
    assert g.ok and v.identifiable.all(), v.statements
    assert abs(g.theta[0] - 4.0 * 1200 / 1100) <= 3 * v.std_error[0]


def test_a_fit_that_cannot_take_off_fails_and_says_so(tmp_path, capsys):
    """A parameter range in which the model never takes off (touch-down so fast downwards that the
    knee collapses or the hip reaches the ground): no start converges, the result is sealed, and the
    command exits 3 with a JSON status and reason and no estimate."""
    cfg_file = tmp_path / "weak.yaml"
    cfg_file.write_text(
        "body: {mass: 72.0}\n"
        "touchdown: {speed: 8.5, angle_of_attack: 62, knee_angle: 168}\n"
        f"fit:\n  data: {SHIPPED / 'athlete.csv'}\n"
        "  parameters:\n    touchdown.vertical_speed: {min: -60, max: -30, guess: -40}\n"
        "  starts: 2\n  optimum: false\n")
    cfg, spec, problem = load_fit(cfg_file)
    res = fit_athlete(cfg, spec, problem)
    assert not res.ok and "no start converged" in res.fit.reason
    with pytest.raises(FitFailed):
        _ = res.estimate
    assert cli.main(["fit", str(cfg_file), "--json"]) == cli.EXIT_NO_TAKEOFF
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "failed" and doc["reason"] and "estimate" not in doc


@pytest.mark.parametrize("section, message", [
    ({"parameters": {"muscle.max_stres": {"min": 1, "max": 2}}}, "did you mean 'muscle.max_stress'"),
    ({"parameters": {"muscle.max_stress": {"min": 5e5, "max": 2e5}}}, "must be below max"),
    ({"parameters": {"muscle.max_stress": {"min": 1e5, "max": 2e5, "guess": 3e5}}}, "must lie in [min, max]"),
    ({"parameters": {"muscle.max_stress": {"min": 1e5, "max": 1e9}}}, "muscle.max_stress = 1e+09"),
    ({"parameters": {}}, "must map model keys"),
    ({"channels": ["Fz"]}, "not a channel; allowed: Fx, Fy, x, y"),
    ({"channels": ["Fx", "Fx"]}, "listed twice"),
    ({"noise": {"Fx": -1}}, "fit.noise.Fx"),
    ({"noise": {"Fx": 1e-300}}, "fit.noise.Fx = 1e-300: must be in [1e-06, 1e+09]"),
    ({"noise": {"Fq": 1}}, "unknown entry"),
    ({"fix": ["muscle.mass"]}, "not one of fit.parameters"),
    ({"fix": ["muscle.max_stress"]}, "every parameter is fixed"),
    ({"starts": 0}, "fit.starts"),
    ({"bootstrap": 5000}, "fit.bootstrap"),
    ({"bootstrap": 1}, "fit.bootstrap = 1: 0 (none) or at least 2"),
    ({"max_relative_error": 0}, "fit.max_relative_error"),
    ({"data": ""}, "fit.data"),
    ({"tolerance": 1}, "unknown entry"),
])
def test_a_bad_fit_section_is_one_line_naming_the_entry(section, message):
    raw = {"data": "a.csv", "parameters": {"muscle.max_stress": {"min": 1e5, "max": 6e5}}, **section}
    with pytest.raises(ConfigError) as err:
        parse_fit(raw, BASE, Path("."))
    text = str(err.value)
    assert message in text and "\n" not in text


def test_a_fitted_key_cannot_also_be_a_decision_of_the_optimum():
    spec = parse_fit({"data": "a.csv", "parameters": {"touchdown.angle_of_attack": {"min": 50, "max": 70}}},
                     BASE, Path("."))
    with pytest.raises(ConfigError, match="also a fitted parameter"):
        parse_optimum({}, BASE, spec)


def test_data_without_a_requested_channel_is_refused_before_fitting(tmp_path):
    cfg_file = tmp_path / "pos.yaml"
    data = tmp_path / "forces.csv"
    synth = synthesize(BASE, noise=0.01, channels=("Fx", "Fy"))
    from longjump_ocp.fit import write_measured
    write_measured(data, synth)
    cfg_file.write_text("fit:\n  data: forces.csv\n  channels: [Fx, x]\n"
                        "  parameters:\n    muscle.max_stress: {min: 1.0e5, max: 6.0e5}\n")
    cfg, spec, problem = load_fit(cfg_file)
    with pytest.raises(ConfigError, match="'x' is not a column of"):
        fit_athlete(cfg, spec, problem)


@pytest.mark.slow
def test_the_optimum_error_bars_agree_with_a_parametric_bootstrap():
    """The shipped athlete: the propagated standard errors of the fitted parameters, alpha_opt and
    D* against the spread of 8 refits and re-optimisations on resampled noise (a standard deviation
    from 8 samples is within a factor 2 of the truth with ~97 % probability)."""
    cfg, spec, problem = load_fit(SHIPPED / "athlete.yaml")
    from dataclasses import replace
    res = fit_athlete(cfg, replace(spec, bootstrap=8, starts=1), problem)
    s = res.summary
    assert s["status"] == "converged" and s["optimum"]["status"] == "converged"
    boot = s["bootstrap"]
    assert boot["failed"] == 0
    pairs = {**{k: s["std_error"][k] for k in spec.keys},
             "touchdown.angle_of_attack": s["optimum"]["std_error"]["touchdown.angle_of_attack"],
             "distance": s["optimum"]["std_error"]["distance"]}
    for k, se in pairs.items():
        assert 0.5 <= boot["std"][k] / se <= 2.0, (k, boot["std"][k], se)


@settings(max_examples=5, deadline=None, derandomize=True)
@given(stress=st.floats(1.5e5, 5.0e5), ratio=st.floats(40.0, 250.0), alpha=st.floats(55.0, 70.0))
def test_noise_free_data_give_back_the_parameters_they_were_made_from(stress, ratio, alpha):
    """Over the muscle range the paper studies and a span of angles of attack: with no noise the
    fit from the default start returns the truth (to the integration's accuracy), whatever ending
    the jump has."""
    cfg = BASE.replace(**{"touchdown.angle_of_attack": alpha})
    truth = {"muscle.max_stress": stress, "muscle.area_ratio": ratio}
    data = synthesize(cfg.replace(**truth), noise=0.0, channels=("Fx", "Fy"))
    spec = spec_of(tuple(truth), starts=1, noise={"Fx": 1.0, "Fy": 1.0})
    f = estimate.fit_channels(cfg, spec, data.t, {c: data.channels[c] for c in ("Fx", "Fy")})
    assert f.ok, f.reason
    for i, k in enumerate(spec.keys):
        assert f.theta[i] == pytest.approx(truth[k], rel=1e-3), (k, f.evaluation.ending)


def test_the_fit_command_refuses_bad_data_in_one_line_before_computing(tmp_path, capsys):
    """Forces written in kN: the plausibility check against body weight names the file and the
    likely cause; exit 2, nothing fitted, no folder written."""
    text = (SHIPPED / "athlete.csv").read_text(encoding="utf-8").splitlines()
    rows = [line for line in text if not line.startswith("#")]
    head, body = rows[0], rows[1:]
    kn = [",".join([f[0], *(f"{float(v) / 1000:.6f}" for v in f[1:3]), *f[3:]])
          for f in (r.split(",") for r in body)]
    (tmp_path / "kn.csv").write_text("\n".join([head, *kn]) + "\n", encoding="utf-8")
    cfg = (SHIPPED / "athlete.yaml").read_text(encoding="utf-8").replace("data: athlete.csv", "data: kn.csv")
    (tmp_path / "kn.yaml").write_text(cfg, encoding="utf-8")
    code = cli.main(["fit", str(tmp_path / "kn.yaml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == cli.EXIT_BAD_INPUT and "\n" not in err, err
    assert "kn.csv" in err and "kN" in err
    assert not (tmp_path / "out").exists()


def test_a_noise_too_small_to_weight_is_one_line_without_warnings(tmp_path, capfd):
    """fit.noise below 1e-6 (its weight overflowed the sums of squares, with numpy's overflow warnings
    and a failed fit) is refused in one line before anything is computed."""
    cfg = (SHIPPED / "athlete.yaml").read_text(encoding="utf-8")
    cfg = cfg.replace("data: athlete.csv", f"data: {SHIPPED / 'athlete.csv'}")
    (tmp_path / "tiny.yaml").write_text(cfg.replace("  # noise:", "  noise: {Fx: 1.0e-300}\n  #"))
    code = cli.main(["fit", str(tmp_path / "tiny.yaml"), "--json"])
    out, err = capfd.readouterr()
    assert code == cli.EXIT_BAD_INPUT and out == "", (code, out)
    assert err.count("\n") == 1 and "fit.noise.Fx = 1e-300" in err and "warning" not in err, err


def test_the_smallest_allowed_noise_fits_without_numerical_warnings():
    """At the lower end of fit.noise (1e-6 N, residuals ~50 N: weights ~1e7) the sums of squares, the
    Jacobian and the covariance stay finite: no numpy warning, a converged fit."""
    import warnings

    data = synthesize(BASE, noise=0.02, channels=("Fx", "Fy"))
    spec = spec_of(("muscle.max_stress",), starts=1, noise={"Fx": 1e-6, "Fy": 1e-6})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f = estimate.fit_channels(BASE, spec, data.t, {c: data.channels[c] for c in ("Fx", "Fy")})
        u = estimate.uncertainty(f, spec)
    assert f.ok and np.isfinite(u.std_error).all(), f.reason


def _athlete_config(tmp_path, extra: str, data: str | None = None) -> Path:
    """The shipped athlete's config with its data path made absolute and ``extra`` fit entries."""
    text = (SHIPPED / "athlete.yaml").read_text(encoding="utf-8")
    text = text.replace("data: athlete.csv", f"data: {data or SHIPPED / 'athlete.csv'}")
    path = tmp_path / "athlete.yaml"
    path.write_text(text.replace("  starts: 3", "  starts: 1\n" + extra))
    return path


def test_a_bootstrap_beyond_its_time_budget_is_refused_with_its_estimate(tmp_path, capsys):
    """fit.bootstrap: 1000 with the optimum: ~1.1 s a replicate on the shipped athlete (a refit from
    the estimate and one solve of 40 x 3 collocation points), ~19 min; refused in one line that says
    the estimate and the limit, before the data are read (they do not exist here)."""
    from dataclasses import replace

    from longjump_ocp.fit.section import BOOTSTRAP_MINUTES, replicate_seconds

    config = _athlete_config(tmp_path, "  bootstrap: 1000\n", data=str(tmp_path / "absent.csv"))
    assert cli.main(["fit", str(config)]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fit.bootstrap = 1000: 1000 replicates" in err, err
    cfg, spec, problem = load_fit(SHIPPED / "athlete.yaml")
    each = replicate_seconds(spec, problem)
    assert f"would need about {1000 * each / 60:.3g} min" in err
    assert f"at most {int(BOOTSTRAP_MINUTES * 60 / each)} allowed" in err and "absent.csv" not in err
    with pytest.raises(ConfigError, match="fit.bootstrap = 1000"):
        fit_athlete(cfg, replace(spec, bootstrap=1000), problem)  # the API checks it too
    assert replicate_seconds(replace(spec, optimum=False), problem) < each  # no re-optimisation
    page = " ".join((SHIPPED.parent / "docs" / "fitting.md").read_text(encoding="utf-8").split())
    assert f"about {each:.2g} s for the shipped athlete" in page
    assert f"({int(BOOTSTRAP_MINUTES * 60 / each)} for the shipped athlete with its optimum)" in page
    assert f"more than {BOOTSTRAP_MINUTES:g} minutes" in page


def test_the_bootstrap_shows_its_progress_on_a_terminal(tmp_path, capsys, monkeypatch):
    import io
    import sys

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    config = _athlete_config(tmp_path, "  bootstrap: 2\n  optimum: false\n")
    shown = Terminal()
    monkeypatch.setattr(sys, "stderr", shown)
    assert cli.main(["fit", str(config)]) == cli.EXIT_OK
    # the bar appears when the bootstrap starts (0 of 2, with the estimate), then counts
    text = shown.getvalue()
    assert "0/2" in text and "bootstrap replicates (about 0.54 s each)" in text and "2/2" in text, text
    assert "bootstrap (2 of 2 replicates)" in capsys.readouterr().out
