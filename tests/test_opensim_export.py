"""Results out: a simulated or optimal take-off as OpenSim files (``.sto`` states, ``.mot`` ground
reaction), read back here by a reader of this test (not the package's), checked against the result
number for number and against the impulse-momentum law."""

from __future__ import annotations

import json

import numpy as np
import pytest

import longjump_ocp as lj
from longjump_ocp.cli import main


def _read(path):
    """(header lines, labels, data) of a storage file: the lines up to ``endheader``, then the
    tab-separated labels and rows (read by numpy, not by longjump_ocp.opensim_files)."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    labels = lines[end + 1].split("\t")
    data = np.loadtxt(path, skiprows=end + 2, delimiter="\t", ndmin=2)
    return lines[:end + 1], labels, data


def _check_header(header, rows: int, columns: int, degrees: bool) -> None:
    """OpenSim's Storage header: the name, version=1, nRows, nColumns, inDegrees, endheader."""
    assert header[1:5] == ["version=1", f"nRows={rows}", f"nColumns={columns}",
                           f"inDegrees={'yes' if degrees else 'no'}"]
    assert header[-1] == "endheader" and header[0] and "=" not in header[0]


@pytest.fixture(scope="module")
def fig2():
    return lj.simulate("fig2")


def test_a_simulated_take_off_reads_back_equal(tmp_path, fig2):
    states, grf = fig2.export_opensim(tmp_path)
    header, labels, data = _read(states)
    s = fig2.series
    _check_header(header, len(s["t"]), len(s), degrees=True)
    assert labels == ["time", *[k for k in s if k != "t"]]
    for j, label in enumerate(labels):
        np.testing.assert_array_equal(data[:, j], s["t" if label == "time" else label], err_msg=label)
    header, labels, data = _read(grf)
    _check_header(header, len(s["t"]), 10, degrees=False)
    assert labels[:7] == ["time", "ground_force_vx", "ground_force_vy", "ground_force_vz", "ground_force_px",
                          "ground_force_py", "ground_force_pz"]
    col = {k: data[:, j] for j, k in enumerate(labels)}
    # the force on the jumper along the leg, from the foot (the origin) to the hip, of size F_G
    np.testing.assert_allclose(np.hypot(col["ground_force_vx"], col["ground_force_vy"]), s["F_G"], rtol=1e-12,
                               atol=1e-9)
    np.testing.assert_allclose(col["ground_force_vx"] * s["y"], col["ground_force_vy"] * s["x"], atol=1e-6)
    assert not np.any(col["ground_force_px"]) and not np.any(col["ground_force_vz"])


def test_the_ground_reaction_gives_the_jumps_change_of_momentum(tmp_path, fig2):
    """Impulse-momentum over the contact: the integral of the exported forces equals m (v_E - v_0),
    the vertical one with the body weight m g T added."""
    _, grf = fig2.export_opensim(tmp_path)
    _, labels, data = _read(grf)
    t, fx, fy = data[:, 0], data[:, 1], data[:, 2]
    m, g = fig2.config.body.mass, fig2.config.body.gravity
    s = fig2.series
    area = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))  # noqa: E731
    assert area(fx) == pytest.approx(m * (s["vx"][-1] - s["vx"][0]), rel=2e-3)
    assert area(fy) - m * g * t[-1] == pytest.approx(m * (s["vy"][-1] - s["vy"][0]), rel=2e-3, abs=0.05)


def test_an_optimum_exports_its_re_simulation_from_the_command_line(tmp_path):
    cfg, problem = lj.load_problem("optimal_technique")
    res = lj.optimize(cfg, problem.with_settings(refine_check=False, global_points=0, multistart=()))
    assert res.ok
    folder = res.save(tmp_path / "opt")
    assert main(["export", str(folder), "--to", str(tmp_path / "osim"), "--json"]) == 0
    states = tmp_path / "osim" / "optimum_states.sto"
    _, labels, data = _read(states)
    np.testing.assert_array_equal(data[:, labels.index("x")], res.trajectory.series["x"])
    assert (tmp_path / "osim" / "optimum_grf.mot").exists()


def test_a_result_without_a_take_off_is_refused_in_one_line(tmp_path, capsys):
    from longjump_ocp.studies import Axis, Study

    study = Study("grid", Axis("touchdown.speed", (8.0, 9.0)))
    lj.run_study(lj.load_config(None), study).save(tmp_path / "s")
    assert main(["export", str(tmp_path / "s"), "--to", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err
    assert "a study result holds no simulated take-off" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # refused before anything is made


def test_export_never_writes_into_a_result_folder(tmp_path, fig2, capsys):
    folder = fig2.save(tmp_path / "r")
    before = sorted(p.name for p in folder.iterdir())
    assert main(["export", str(folder), "--to", str(folder)]) == 2
    assert sorted(p.name for p in folder.iterdir()) == before
    assert "is a result folder; give another folder" in capsys.readouterr().err
    (tmp_path / "afile").write_text("x")
    assert main(["export", str(folder), "--to", str(tmp_path / "afile")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert main(["export", str(folder), "--to", str(tmp_path / "x"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [p.rsplit("/", 1)[1] for p in doc["files"]] == ["takeoff_states.sto", "takeoff_grf.mot"]
