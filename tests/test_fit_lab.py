"""Lab files in: force platforms in C3D (through ezc3d) and OpenSim ground-reaction .mot files, read
into the model's frame and fitted back.

The files are written here (tests/lab_files.py) from a known take-off, the jump of
configs/athlete_truth.yaml simulated by IDAS: plates rotated and offset in the lab, forces in N and
kN, analog rates from 500 Hz to 2 kHz, several plates, runs along any horizontal direction. The
truth is the take-off itself (its samples) and the truth config's muscle (the fit).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from lab_files import write_c3d, write_grf_mot

import longjump_ocp as lj
from longjump_ocp.fit.data import DataError, Measured
from longjump_ocp.fit.lab import read_c3d, read_grf_storage, read_take_off, touchdown_state

REPO = Path(__file__).resolve().parents[1]
TRUTH = lj.load_config("athlete_truth")
#: float32 (the C3D's analog samples) resolves a force of ~3 kN to ~2e-4 N; a touch-down read at
#: the 20 N threshold lies after the model's t = 0 by less than a sample
F_TOL = 1e-3


@pytest.fixture(scope="module")
def clean():
    """The truth's take-off at 1 kHz, without noise, with the centre of mass."""
    return lj.synthesize(TRUTH, noise=0.0, position_noise=0.0, channels=("Fx", "Fy", "x", "y"))


def _at(rate: float, com: bool = False):
    return lj.synthesize(TRUTH, rate=rate, noise=0.0, position_noise=0.0,
                         channels=("Fx", "Fy", "x", "y") if com else ("Fx", "Fy"))


def _same_take_off(got, want, rate: float) -> None:
    """``got`` (read from a lab file) holds ``want``'s samples from the first one past touch-down,
    with its time shifted by the touch-down read at the threshold (less than one sample)."""
    first = 1  # want's sample 0 (t = 0) carries ~0 N: below the threshold
    n = min(len(got.t), len(want.t) - first)  # (a C3D's analogs fill whole frames: zeros after)
    shift = want.t[first] - got.t[0]
    assert abs(shift) < 1.0 / rate
    np.testing.assert_allclose(got.t[:n], want.t[first:first + n] - shift, atol=1e-12)
    for c in got.channels:
        tol = F_TOL if c[0] == "F" else 1e-3  # the points at a fifth of the analog rate: within 1 mm
        want_c = want.channels[c][first:first + n]
        np.testing.assert_allclose(got.channels[c][:n], want_c, atol=tol, err_msg=c)


@pytest.mark.parametrize("rate, unit, rotated, plates, forward", [
    (1000.0, "N", False, 1, (0.0, -1.0)),
    (1000.0, "N", True, 1, (0.0, -1.0)),
    (500.0, "kN", False, 3, (1.0, 0.0)),
    (2000.0, "N", True, 2, (0.6, 0.8)),
])
def test_a_c3d_take_off_reads_back_as_the_model_saw_it(tmp_path, rate, unit, rotated, plates, forward):
    """Whatever the plate's orientation, units, rate, number of plates and running direction: the
    forces on the jumper along and across the run, from the first sample past touch-down."""
    want = _at(rate)
    path = write_c3d(tmp_path / "t.c3d", want, rate=rate, unit=unit, rotated=rotated, plates=plates,
                     forward=forward)
    got = read_c3d(path)
    _same_take_off(got, want, rate)
    assert sorted(got.channels) == ["Fx", "Fy"]
    assert any(f"forces in {unit}" in c for c in got.comments)
    assert any(f"({plates} in the file)" in c for c in got.comments)


def test_a_plate_turned_by_180_degrees_gives_the_same_take_off(tmp_path, clean):
    a = read_c3d(write_c3d(tmp_path / "a.c3d", clean, rate=1000.0, com=True))
    b = read_c3d(write_c3d(tmp_path / "b.c3d", clean, rate=1000.0, com=True, rotated=True))
    np.testing.assert_array_equal(a.t, b.t)
    for c in a.channels:
        np.testing.assert_allclose(a.channels[c], b.channels[c], atol=F_TOL, err_msg=c)


def test_the_centre_of_mass_gives_the_positions_and_the_touch_down_state(tmp_path, clean):
    """A C3D point CentreOfMass (at a fifth of the analog rate) gives x, y relative to the foot (the
    centre of pressure) and the touch-down state of the truth config."""
    got = read_c3d(write_c3d(tmp_path / "c.c3d", clean, rate=1000.0, com=True, forward=(-0.8, 0.6)))
    _same_take_off(got, clean, 1000.0)
    state = touchdown_state(got)
    # (from the centre of mass's flight before touch-down: a parabola, gravity its only force)
    assert state["touchdown.speed"] == pytest.approx(TRUTH.touchdown.speed, abs=1e-3)
    assert state["touchdown.vertical_speed"] == pytest.approx(TRUTH.touchdown.vertical_speed, abs=1e-3)
    assert state["touchdown.angle_of_attack"] == pytest.approx(TRUTH.touchdown.angle_of_attack, abs=0.01)
    assert any("centre of mass's velocity" in c for c in got.comments)


def test_an_opensim_mot_take_off_reads_back(tmp_path, clean):
    path = write_grf_mot(tmp_path / "grf.mot", clean, forward=(0.0, -1.0))
    got = read_grf_storage(path)
    _same_take_off(got, clean, 1000.0)
    assert any("ground_force, 1_ground_force" in c for c in got.comments)


@pytest.mark.parametrize("write, words", [
    (lambda p, m: write_c3d(p, _negated(m), rate=1000.0), "force on the plate; read it with force: on_plate"),
    (lambda p, m: write_c3d(p, _late(m), rate=1000.0, pre=0.0), "the data begin during the contact"),
    (lambda p, m: write_c3d(p, _cut(m), rate=1000.0), "the data end during the contact"),
    (lambda p, m: write_c3d(p, _scaled(m, 0.0), rate=1000.0), "no plate's vertical force exceeds 20 N"),
])
def test_a_lab_file_that_cannot_be_a_take_off_is_refused_in_one_line(tmp_path, clean, write, words):
    with pytest.raises(DataError, match=words) as info:
        read_c3d(write(tmp_path / "bad.c3d", clean))
    assert "\n" not in str(info.value)


def test_the_forces_on_the_plate_are_read_when_said(tmp_path, clean):
    path = write_c3d(tmp_path / "on_plate.c3d", _negated(clean), rate=1000.0)
    _same_take_off(read_c3d(path, force="on_plate"), clean, 1000.0)


def test_a_running_direction_given_as_the_vertical_is_refused(tmp_path, clean):
    path = write_c3d(tmp_path / "t.c3d", clean, rate=1000.0)
    with pytest.raises(DataError, match="the lab's vertical axis"):
        read_c3d(path, forward="+z")
    _same_take_off(read_c3d(path, forward="-y"), clean, 1000.0)  # the run is along -y


def test_lab_settings_for_a_csv_file_are_refused(tmp_path):
    """(Was: lab.touchdown with a CSV's x, y was taken, and its touch-down state was wrong: v0,y
    +0.83 m/s for -0.3, a misfit.)"""
    with pytest.raises(DataError, match=r"lab settings \(forward\)"):
        read_take_off(REPO / "configs" / "athlete.csv", forward="+x")
    config = tmp_path / "fit.yaml"
    config.write_text(FIT.replace("data: athlete.csv", f"data: {REPO / 'configs' / 'athlete.csv'}")
                      .replace("  optimum: false", "  optimum: false\n  lab: {touchdown: true}"))
    with pytest.raises(lj.ConfigError, match="fit.lab.touchdown: read for C3D and OpenSim files"):
        lj.load_fit(config)


def test_a_file_without_a_centre_of_mass_flight_gives_no_touch_down_state(tmp_path, clean):
    with pytest.raises(DataError, match="no centre-of-mass flight before touch-down"):
        touchdown_state(read_c3d(write_c3d(tmp_path / "t.c3d", clean, rate=1000.0)))


def _negated(m):
    return Measured(m.path, m.t, {c: -v if c[0] == "F" else v for c, v in m.channels.items()})


def _scaled(m, k):
    return Measured(m.path, m.t, {c: k * v if c[0] == "F" else v for c, v in m.channels.items()})


def _late(m):
    keep = m.t >= 0.003
    return Measured(m.path, m.t[keep] - m.t[keep][0], {c: v[keep] for c, v in m.channels.items()})


def _cut(m):
    keep = m.t < 0.06
    return Measured(m.path, m.t[keep], {c: v[keep] for c, v in m.channels.items()})


# --------------------------------------------------------------------------- fitted back

FIT = (REPO / "configs" / "athlete.yaml").read_text().replace("starts: 3", "starts: 1\n  optimum: false\n"
                                                             "  time_offset: {min: -0.005, max: 0.005}")


def _fit(tmp_path: Path, data: str):
    """The athlete config's fit (sigma_max and R_A, the touch-down instant fitted in +-5 ms) of
    ``data``; (estimate, standard errors) by key."""
    config = tmp_path / "fit.yaml"
    config.write_text(FIT.replace("data: athlete.csv", f"data: {data}"))
    res = lj.fit_athlete(*lj.load_fit(config))
    assert res.ok, res.summary["reason"]
    se = res.uncertainty.std_error
    return dict(zip(res.fit.keys, res.fit.theta, strict=True)), dict(zip(res.fit.keys, se, strict=True))


def _noisy(rate: float = 1000.0, com: bool = False):
    """The truth's take-off with a plate's noise (3 N) in the forces: a lab's data, not the model's
    (``com``: with the centre of mass)."""
    return lj.synthesize(TRUTH, rate=rate, noise=3.0 / 3000.0, position_noise=0.0, seed=4,
                         channels=("Fx", "Fy", "x", "y") if com else ("Fx", "Fy"))


@pytest.mark.parametrize("kind", ["c3d", "c3d rotated", "mot"])
def test_a_lab_file_is_fitted_back_within_the_fits_own_error_bars(tmp_path, kind):
    """sigma_max and R_A of the truth config within three of the fit's standard errors, from a C3D
    file (one plate, or the plate turned by 180 degrees among three) and a .mot file."""
    measured = _noisy()
    if kind == "mot":
        write_grf_mot(tmp_path / "trial.mot", measured)
        name = "trial.mot"
    else:
        write_c3d(tmp_path / "trial.c3d", measured, rate=1000.0, rotated="rotated" in kind,
                  plates=3 if "rotated" in kind else 1)
        name = "trial.c3d"
    estimate, se = _fit(tmp_path, name)
    truth = {"muscle.max_stress": TRUTH.muscle.max_stress, "muscle.area_ratio": TRUTH.muscle.area_ratio}
    for key, true in truth.items():
        assert abs(estimate[key] - true) <= 3 * se[key], (key, estimate[key], se[key], true)


def test_the_rotated_plate_gives_the_same_fit(tmp_path):
    measured = _noisy()
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    write_c3d(tmp_path / "a" / "trial.c3d", measured, rate=1000.0)
    write_c3d(tmp_path / "b" / "trial.c3d", measured, rate=1000.0, rotated=True)
    a, _ = _fit(tmp_path / "a", "trial.c3d")
    b, se = _fit(tmp_path / "b", "trial.c3d")
    for key in a:
        assert abs(a[key] - b[key]) <= 1e-3 * se[key], key  # float32 samples: the same fit


def test_fit_takes_a_c3d_file_from_the_command_line(tmp_path, clean):
    """``longjump-ocp fit CONFIG --data trial.c3d --out DIR``: the folder's data copy is the take-off
    in the model's frame, its comments say how the lab file was read."""
    from longjump_ocp.cli import main

    write_c3d(tmp_path / "trial.c3d", _noisy(), rate=1000.0)
    (tmp_path / "fit.yaml").write_text(FIT)  # (its own data file is replaced by --data)
    out = tmp_path / "out"
    code = main(["fit", str(tmp_path / "fit.yaml"), "--data", str(tmp_path / "trial.c3d"), "--out", str(out),
                 "--no-figures"])
    assert code == 0
    text = (out / "data.csv").read_text()
    assert "take-off step: plate 1" in text and "read from C3D by ezc3d" in text
    again = lj.load_result(out)
    assert again.spec.data == "data.csv"


def test_a_lab_fits_folder_re_runs_to_the_same_estimate(tmp_path):
    """The folder's config.yaml reads its data copy (the take-off as read) with the touch-down state
    the lab file gave, without the lab settings: it re-runs. (Was: it kept lab.touchdown beside
    data.csv and the re-run was a misfit.)"""
    from longjump_ocp.cli import main

    write_c3d(tmp_path / "trial.c3d", _noisy(com=True), rate=1000.0, com=True)
    text = FIT.replace("data: athlete.csv", "data: trial.c3d")
    text = text.replace("  optimum: false", "  optimum: false\n  lab: {touchdown: true}")
    (tmp_path / "fit.yaml").write_text(text)
    assert main(["fit", str(tmp_path / "fit.yaml"), "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    assert "lab" not in (tmp_path / "a" / "config.yaml").read_text()
    again = ["fit", str(tmp_path / "a" / "config.yaml"), "--out", str(tmp_path / "b"), "--no-figures"]
    assert main(again) == 0
    a, b = lj.load_result(tmp_path / "a"), lj.load_result(tmp_path / "b")
    assert a.summary["estimate"] == pytest.approx(b.summary["estimate"], rel=1e-9)
