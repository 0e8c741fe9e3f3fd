"""Tests of the command line ``longjump-ocp simulate``: output, exit codes, result folders."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from longjump_ocp import SimulationResult, load_config
from longjump_ocp.cli import main

REPO = Path(__file__).parents[1]
FIG2 = str(REPO / "configs" / "fig2.yaml")
FIG2_DISTANCE = 6.194  # MODEL.md: an independent implementation of the exact laws [m]
SUMMARY_KEYS = ("distance", "flight_distance", "takeoff_angle_deg", "energy_ratio", "peak_grf",
                "contact_time", "status")
FIGURES = ("fig2a.png", "fig2b.png", "fig3a.png", "fig3b.png", "fig4.png")


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main(["simulate", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_json_prints_one_object_with_the_fig2_distance(capsys):
    code, out, _ = _run(capsys, FIG2, "--json")
    assert code == 0
    summary = json.loads(out)  # the whole of stdout is one JSON object
    assert isinstance(summary, dict)
    for key in SUMMARY_KEYS:
        assert key in summary
    assert summary["status"] == "takeoff"
    assert summary["distance"] == pytest.approx(FIG2_DISTANCE, rel=5e-3)


@pytest.mark.parametrize("args, key", [
    (["--set", "muscle.area_ratio=-1"], "muscle.area_ratio"),
    (["--set", "muscle.area_ratoi=50"], "muscle.area_ratoi"),
    (["--set", "touchdown.angle_of_attack=90"], "touchdown.angle_of_attack"),
])
def test_bad_override_exits_2_with_one_line_on_stderr(capsys, args, key):
    code, out, err = _run(capsys, FIG2, "--json", *args)
    assert code == 2
    assert out == ""
    assert len(err.splitlines()) == 1 and err.endswith("\n")
    assert key in err


def test_unknown_key_in_file_exits_2_naming_it(capsys, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("muscle:\n  area_ratoi: 50\n")
    code, out, err = _run(capsys, str(path))
    assert (code, out) == (2, "")
    assert len(err.splitlines()) == 1 and "muscle.area_ratoi" in err


def test_missing_config_file_exits_2_naming_it(capsys, tmp_path):
    path = tmp_path / "missing.yaml"
    code, out, err = _run(capsys, str(path), "--json")
    assert (code, out) == (2, "")
    assert len(err.splitlines()) == 1 and str(path) in err


def test_out_writes_a_folder_that_loads_back_and_reruns(capsys, tmp_path):
    folder = tmp_path / "fig2"
    code, out, _ = _run(capsys, FIG2, "--json", "--out", str(folder))
    assert code == 0
    printed = json.loads(out)
    for name in ("summary.json", "config.yaml", "timeseries.csv", "timeseries.npz", *FIGURES):
        assert (folder / name).is_file(), name
        assert (folder / name).stat().st_size > 0, name

    loaded = SimulationResult.load(folder)
    assert loaded.summary == printed
    assert loaded.config == load_config(FIG2)
    assert load_config(folder / "config.yaml") == loaded.config
    assert len(loaded.series["t"]) > 1

    code, out, _ = _run(capsys, str(folder / "config.yaml"), "--json")
    assert code == 0
    assert json.loads(out)["distance"] == pytest.approx(printed["distance"], rel=1e-9, abs=0)


def test_out_without_json_prints_a_readable_summary(capsys, tmp_path):
    code, out, err = _run(capsys, FIG2, "--set", "touchdown.angle_of_attack=65", "--out", str(tmp_path))
    assert code == 0 and err == ""
    assert out.startswith("status: takeoff")
    assert "distance" in out and str(tmp_path) in out
    assert load_config(tmp_path / "config.yaml").touchdown.angle_of_attack == 65


def test_no_takeoff_exits_3_and_reports_status_and_reason(capsys):
    code, out, _ = _run(capsys, FIG2, "--json", "--set", "simulation.t_max=0.01")
    assert code == 3
    summary = json.loads(out)
    assert summary["status"] == "no_takeoff"
    assert "t_max" in summary["reason"]
    assert summary["distance"] is None


def test_module_entry_point_real_streams_and_exit_code():
    done = subprocess.run([sys.executable, "-m", "longjump_ocp.cli", "simulate", FIG2, "--json"],
                          capture_output=True, text=True, cwd=REPO, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    summary = json.loads(done.stdout)  # no solver chatter on the real stdout either
    assert summary["status"] == "takeoff"
    assert summary["distance"] == pytest.approx(FIG2_DISTANCE, rel=5e-3)


def test_spring_mass_model_runs_from_the_command_line_and_bad_models_are_errors(capsys):
    assert main(["simulate", FIG2, "--set", "model=spring_mass", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "takeoff" and doc["ending"] == "spring_release"
    assert main(["simulate", FIG2, "--set", "model=three_segment"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and "three_segment" in captured.err


def test_replicate_with_a_bad_config_is_a_one_line_error(tmp_path, capsys):
    assert main(["replicate", "--out", str(tmp_path / "r"), "--set", "muscle.area_ratio=0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "muscle.area_ratio = 0" in err
    assert not (tmp_path / "r" / "replication.md").exists()
