"""Synthetic take-off data: sampled at exactly k / rate, the forces those that accelerate the
simulated hip (Newton's second law on IDAS's own velocities, not the force formula), ballistic after
take-off, noise of the asked-for size, marked synthetic; the command line writes the same file, and
the shipped sample data are exactly what their command makes."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import longjump_ocp as lj
from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError
from longjump_ocp.fit.data import read_measured, write_measured
from longjump_ocp.fit.synthetic import NoTakeoff, synthesize

ROOT = Path(__file__).parent.parent
TRUTH = ROOT / "configs" / "athlete_truth.yaml"
ALL = ("Fx", "Fy", "x", "y")


@pytest.fixture(scope="module")
def cfg():
    return lj.load_config(TRUTH)


@pytest.fixture(scope="module")
def clean(cfg):
    return synthesize(cfg, noise=0.0, position_noise=0.0, channels=ALL)


@pytest.fixture(scope="module")
def fine(cfg):
    """The same jump stored every 0.1 ms: an independent sampling of IDAS's states."""
    return lj.simulate(cfg.replace(**{"simulation.output_step": 1e-4}))


def test_samples_are_at_exactly_k_over_rate(cfg, clean, fine):
    T = fine.summary["contact_time"]
    for data, rate, after in ((clean, 1000.0, 0.02), (synthesize(cfg, rate=2500.0, after=0.0), 2500.0, 0.0)):
        n = len(data.t)
        assert np.array_equal(data.t, np.arange(n) / rate)
        assert data.t[-1] <= T + after < data.t[-1] + 1 / rate  # up to T + after, the take-off not a sample
        assert not np.any(np.isclose(data.t, T, rtol=0, atol=1e-9))


def test_noise_free_forces_are_mass_times_the_hips_acceleration(cfg, clean, fine):
    """F = m (dv/dt + g y^) with dv/dt the central difference (step h = 0.1 ms) of IDAS's hip
    velocity. Its truncation error is m h^2 |v'''| / 6; with the rounding of the file (0.5 mN) and a
    factor 2 for the estimate of v''' (differences of the same series) that bounds the difference."""
    s, h = fine.series, 1e-4
    mass, g = cfg.body.mass, cfg.body.gravity
    n = int(np.sum(clean.t < s["t"][-1]))  # samples in contact
    rows = np.arange(1, n) * 10  # the fine series' rows at t = k / 1000
    assert np.allclose(s["t"][rows], clean.t[1:n], rtol=0, atol=1e-12)
    for v, f, lift in (("vx", "Fx", 0.0), ("vy", "Fy", g)):
        accel = (s[v][rows + 1] - s[v][rows - 1]) / (2 * h)
        jerk2 = np.diff(s[v][: rows[-1] + 2], 3) / h**3  # v''' on the fine series
        bound = 5e-4 + 2 * mass * h**2 * np.max(np.abs(jerk2)) / 6
        assert bound < 1e-3 * fine.summary["peak_grf"]  # [N]: ~1.4 N, steepest at touch-down
        np.testing.assert_allclose(clean.channels[f][1:n], mass * (accel + lift), rtol=0, atol=bound)
    # braking, then pushing forward; pushing up throughout
    fx = clean.channels["Fx"][:n]
    assert fx[5] < 0 < fx[n - 5] and np.all(clean.channels["Fy"][1:n] > 0)
    for c in ("x", "y"):
        np.testing.assert_allclose(clean.channels[c][:n], s[c][np.arange(n) * 10], rtol=0, atol=5.1e-8)


def test_after_take_off_no_force_and_a_ballistic_flight(cfg, clean, fine):
    """After take-off Fx = Fy = 0 and the hip flies a parabola of curvature -g from the take-off state
    the simulation reports (x_E, y_E, v_Ex, v_Ey): a quadratic fitted to the samples recovers them."""
    T, su = fine.summary["contact_time"], fine.summary
    after = clean.t > T
    assert after.sum() == 20
    assert np.all(clean.channels["Fx"][after] == 0) and np.all(clean.channels["Fy"][after] == 0)
    s = clean.t[after] - T
    cx = np.polyfit(s, clean.channels["x"][after], 2)
    cy = np.polyfit(s, clean.channels["y"][after], 2)
    assert cx[0] == pytest.approx(0, abs=1e-3) and cy[0] == pytest.approx(-cfg.body.gravity / 2, rel=1e-3)
    assert cx[1] == pytest.approx(su["takeoff_vx"], rel=1e-5)
    assert cy[1] == pytest.approx(su["takeoff_vy"], rel=1e-4)
    assert cx[2] == pytest.approx(su["x_E"], abs=2e-7) and cy[2] == pytest.approx(su["y_E"], abs=2e-7)


def test_the_noise_has_the_asked_for_standard_deviation(cfg, clean):
    """With a fixed seed the test is deterministic; the bound (15 % on ~1,100 samples, whose sample
    standard deviation scatters by ~2 %) would hold for almost any seed too."""
    noisy = synthesize(cfg, noise=0.05, position_noise=0.003, channels=ALL, after=1.0, seed=7)
    base = synthesize(cfg, noise=0.0, position_noise=0.0, channels=ALL, after=1.0)
    peak = lj.simulate(cfg).summary["peak_grf"]
    residual = {c: noisy.channels[c] - base.channels[c] for c in ALL}
    for c, sigma in (("Fx", 0.05 * peak), ("Fy", 0.05 * peak), ("x", 0.003), ("y", 0.003)):
        r = residual[c]
        assert len(r) > 1000
        assert np.std(r) == pytest.approx(sigma, rel=0.15)
        assert abs(np.mean(r)) < 4 * sigma / np.sqrt(len(r))
    assert abs(np.corrcoef(residual["Fx"], residual["Fy"])[0, 1]) < 0.15  # independent channels
    again = synthesize(cfg, noise=0.05, position_noise=0.003, channels=ALL, after=1.0, seed=7)
    assert all(np.array_equal(again.channels[c], noisy.channels[c]) for c in ALL)
    other = synthesize(cfg, noise=0.05, position_noise=0.003, channels=ALL, after=1.0, seed=8)
    assert not np.array_equal(other.channels["Fx"], noisy.channels["Fx"])
    assert f"Fx {0.05 * peak:.6g} N" in " ".join(noisy.comments) and "seed 7" in " ".join(noisy.comments)


def test_the_header_says_synthetic_and_how_it_was_made(cfg, clean, tmp_path):
    assert clean.synthetic and clean.comments[0].startswith("SYNTHETIC")
    text = " ".join(clean.comments)
    for part in ("body.mass=72", "muscle.max_stress=260000", "muscle.area_ratio=140", "touchdown.speed=8.5",
                 f"longjump-ocp {lj.__version__}", "angle of attack 62 deg", "k / 1000 Hz", "seed 0"):
        assert part in text, part
    assert "segment_length" not in text  # only the keys that differ from the defaults
    write_measured(tmp_path / "s.csv", clean)
    assert (tmp_path / "s.csv").read_text().startswith("# SYNTHETIC take-off data (simulated, not measured)")
    assert read_measured(tmp_path / "s.csv", body_weight=72 * 9.81).synthetic


def test_the_data_read_back_as_a_whole_take_off(cfg, fine, tmp_path):
    data = synthesize(cfg, noise=0.02, channels=ALL, seed=1)
    write_measured(tmp_path / "a.csv", data)
    m = read_measured(tmp_path / "a.csv", body_weight=cfg.body.mass * cfg.body.gravity)
    assert m.contact_end() == pytest.approx(fine.summary["contact_time"], abs=0.005)


def test_the_command_line_writes_what_the_function_makes(cfg, tmp_path, capsys):
    out = tmp_path / "synth.csv"
    assert main(["synth", str(TRUTH), "--out", str(out), "--rate", "2000", "--noise", "0.01", "--channels",
                 "Fx,Fy,x", "--after", "0.01", "--seed", "4", "--set", "muscle.area_ratio=120"]) == 0
    said = capsys.readouterr().out
    assert said.count("\n") == 1 and str(out) in said and "synthetic" in said
    data = synthesize(cfg.replace(**{"muscle.area_ratio": 120}), rate=2000, noise=0.01,
                      channels=("Fx", "Fy", "x"), after=0.01, seed=4)
    m = read_measured(out)
    assert np.array_equal(m.t, data.t) and list(m.channels) == ["Fx", "Fy", "x"]
    assert all(np.array_equal(m.channels[c], data.channels[c]) for c in data.channels)
    assert m.comments[:-1] == data.comments
    assert m.comments[-1] == (f"made with: longjump-ocp synth {TRUTH} --out {out} --set "
                              "muscle.area_ratio=120 --rate 2000 --noise 0.01 --channels Fx,Fy,x "
                              "--after 0.01 --seed 4")
    assert not [p for p in tmp_path.iterdir() if p != out]  # written by rename: no temporary file left


def test_the_shipped_sample_data_are_exactly_what_their_command_makes(tmp_path, monkeypatch, capsys):
    shipped = ROOT / "configs" / "athlete.csv"
    command = ("longjump-ocp synth configs/athlete_truth.yaml --out configs/athlete.csv --rate 1000 "
               "--noise 0.02 --channels Fx,Fy,x,y --seed 1")
    assert f"# made with: {command}\n" in shipped.read_text()
    (tmp_path / "configs").mkdir()
    shutil.copy(TRUTH, tmp_path / "configs")
    monkeypatch.chdir(tmp_path)
    assert main(command.split()[1:]) == 0
    remade = (tmp_path / "configs" / "athlete.csv").read_bytes()
    assert remade == shipped.read_bytes(), f"configs/athlete.csv is stale: run `{command}` in the repository"
    assert lj.shipped.purpose("athlete_truth").startswith("The truth behind the synthetic sample data")


def test_bad_arguments_and_a_jump_without_take_off(cfg, tmp_path, capsys):
    for kw, match in (({"rate": 0}, "rate = 0"), ({"noise": -0.1}, "noise"), ({"seed": -1}, "seed"),
                      ({"channels": ("Fx",)}, "Fx and Fy"), ({"channels": ("Fx", "Fy", "z")}, "channel 'z'"),
                      ({"after": float("nan")}, "after")):
        with pytest.raises(ConfigError, match=match):
            synthesize(cfg, **kw)
    with pytest.raises(NoTakeoff, match="does not take off.*not_long_jump") as info:
        synthesize(cfg.replace(**{"touchdown.speed": 0.5}))
    assert "\n" not in str(info.value)
    out = tmp_path / "none.csv"
    assert main(["synth", "fig2", "--out", str(out), "--set", "touchdown.speed=0.5"]) == 3
    assert main(["synth", "fig2", "--out", str(out), "--channels", "Fx,Fz"]) == 2
    assert main(["synth", "fig2", "--out", str(tmp_path)]) == 2
    assert main(["synth", "fig2", "--out", str(tmp_path / "no" / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 4 and "a folder" in err and "does not exist" in err
    assert not out.exists()


def test_the_help_says_what_synth_does(capsys):
    with pytest.raises(SystemExit):
        main(["synth", "--help"])
    text = capsys.readouterr().out
    assert "usage: longjump-ocp synth" in text and "--position-noise" in text and "synthetic" in text
    from test_self_contained import OUTSIDE

    assert not OUTSIDE.search(text)  # (as every other command's help: nothing outside the repository)


def test_the_docs_and_the_help_state_the_defaults_and_limits_the_code_has(capsys):
    """The `synth` section of docs/commands.md and `synth --help` state numbers: each is the code's."""
    import inspect
    import re

    from longjump_ocp.fit import data, synthetic

    page = (ROOT / "docs" / "commands.md").read_text()
    section = page[page.index("## Synthetic take-off data: `synth`"):page.index("## Python API")]
    with pytest.raises(SystemExit):
        main(["synth", "--help"])
    helptext = " ".join(capsys.readouterr().out.split("options:")[1].split())
    for name, p in inspect.signature(synthesize).parameters.items():
        if p.default is inspect.Parameter.empty:
            continue
        value = ",".join(p.default) if isinstance(p.default, tuple) else f"{p.default:g}"
        flag = "--" + name.replace("_", "-")
        assert f"`{flag} {value}`" in section, flag
        said = re.search(re.escape(flag) + r" \S+ [^()]*\(default: ([^)]+)\)", helptext)
        assert said and said.group(1) == value, (flag, said and said.group(1))
    stated = {f"fewer than {data.MIN_CONTACT_SAMPLES} samples", f"{data.END_FRACTION:.0%}".replace("%", " %"),
              f"{data.NOISE_MULTIPLE:g} times the force noise", f"more than {data.MAX_SAMPLES} samples",
              f"{data.MAX_BYTES / 2**20:g} MB", "{:g}–{:g} body weights".format(*data.PLAUSIBLE_PEAK),
              f"rounded to {10.0 ** -synthetic.DECIMALS['Fx'] * 1e3:g} mN and "
              f"{10.0 ** -synthetic.DECIMALS['x'] * 1e6:g} µm", "exit code 3"}
    flat = " ".join(section.split())
    for text in stated:
        assert text in flat, text
    truth = lj.load_config(TRUTH)
    td = truth.touchdown
    for text in (f"body mass {truth.body.mass:g} kg", f"σ_max = {truth.muscle.max_stress:.1e}",
                 f"R_A = {truth.muscle.area_ratio:g}", f"{td.speed:g} m/s", f"−{-td.vertical_speed:g} m/s",
                 f"α0 = {td.angle_of_attack:g}°", f"φ0 = {td.knee_angle:g}°"):
        assert text.replace("e+0", "e") in flat, text
