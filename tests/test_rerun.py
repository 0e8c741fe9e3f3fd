"""Every result folder reloads, and its ``config.yaml`` re-runs the command that made it with the same
numbers (simulate and sweep here; the optimisation, sensitivity, replication and Fig. 7 folders have
their own tests beside their layers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

import longjump_ocp as lj
from longjump_ocp.cli import main

CONFIGS = Path(__file__).parent.parent / "configs"


def test_a_simulate_folder_reloads_and_its_config_re_runs_the_same_jump(tmp_path, capsys):
    first, second = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", str(CONFIGS / "fig2.yaml"), "--set", "touchdown.angle_of_attack=63",
                 "--out", str(first)]) == 0
    assert main(["simulate", str(first / "config.yaml"), "--out", str(second)]) == 0
    a, b = lj.SimulationResult.load(first), lj.SimulationResult.load(second)
    assert a.config.touchdown.angle_of_attack == 63.0 and b.config == a.config
    assert b.summary == a.summary
    for key, series in a.series.items():
        np.testing.assert_array_equal(b.series[key], series)


def test_a_sweep_folder_reloads_and_its_config_re_runs_the_same_study(tmp_path, capsys):
    source = tmp_path / "study.yaml"
    source.write_text(yaml.safe_dump({
        "muscle": {"area_ratio": 80},
        "study": {"kind": "grid",
                  "x": {"key": "touchdown.angle_of_attack", "start": 55, "stop": 75, "num": 6},
                  "y": {"key": "touchdown.speed", "start": 7, "stop": 10, "num": 3}}}))
    first, second = tmp_path / "a", tmp_path / "b"
    assert main(["sweep", str(source), "--out", str(first)]) == 0
    assert main(["sweep", str(first / "config.yaml"), "--out", str(second)]) == 0
    a, b = lj.StudyResult.load(first), lj.StudyResult.load(second)
    assert a.config.muscle.area_ratio == 80.0 and b.config == a.config and b.study == a.study
    np.testing.assert_array_equal(b.status, a.status)
    for key, values in a.results.items():
        np.testing.assert_array_equal(b.results[key], values)
    np.testing.assert_array_equal(b.alpha_opt, a.alpha_opt)
