"""Parameter studies: study configs, grid layout, alpha_opt refinement, NaN cells, save/load, CLI."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from longjump_ocp import load_config, simulate
from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError
from longjump_ocp.studies import Axis, Change, Study, StudyResult, load_study, parse_study, run_study

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
BASE = load_config(None, ["touchdown.vertical_speed=0"])
ALPHA = "touchdown.angle_of_attack"


@pytest.fixture(scope="module")
def small_grid():
    study = Study("grid", Axis(ALPHA, tuple(np.linspace(58, 76, 10))),
                  Axis("touchdown.speed", (6.0, 9.0, 11.0)))
    return run_study(BASE, study)


def test_grid_cells_are_the_jumps_of_their_axis_values(small_grid):
    xs, ys = small_grid.study.x.values, small_grid.study.y.values
    assert small_grid.results["distance"].shape == (3, 10)
    for j, i in [(0, 0), (1, 4), (2, 9)]:
        ref = simulate(BASE.replace(**{ALPHA: xs[i], "touchdown.speed": ys[j]})).summary
        assert small_grid.results["distance"][j, i] == pytest.approx(ref["distance"], rel=1e-3)
        assert small_grid.results["energy_ratio"][j, i] == pytest.approx(ref["energy_ratio"], abs=1e-3)


def test_alpha_opt_is_refined_between_grid_points_and_is_a_true_maximum(small_grid):
    """The refined alpha_opt beats the grid's best cell and its IDAS neighbours at +-0.25 deg."""
    for entry, row in zip(small_grid.alpha_opt, small_grid.results["distance"], strict=True):
        assert entry["distance"] >= np.nanmax(row) - 1e-3  # the kernel's noise: VERTEX_HALF_WIDTH
        a = entry["alpha_opt"]
        assert abs(a - entry["grid_alpha"]) <= 2.0 + 1e-9  # within a grid cell of the best cell
        cfg = BASE.replace(**{"touchdown.speed": entry["y"]})
        d = [simulate(cfg.replace(**{ALPHA: a + da})).summary["distance"] for da in (-0.25, 0.0, 0.25)]
        assert d[1] >= max(d[0], d[2]) - 2e-4 * d[1]


def _golden_on_idas(cfg, lo: float, hi: float) -> float:
    """alpha_opt of ``cfg`` by a golden section on IDAS jumps to 0.005 deg (an independent search:
    the benchmarks' baseline)."""
    path = CONFIGS.parent / "benchmarks" / "bench_optimize.py"
    spec = importlib.util.spec_from_file_location("bench_optimize", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench.golden(cfg, lo, hi, tol=0.005)[0]


def test_the_alpha_opt_ridge_agrees_with_idas_and_is_smooth_in_speed():
    """Was: a golden section, then a parabola's vertex over +-0.75 deg, on the kernel at its 1 ms step:
    the parabola is biased by the distance's skew about its maximum and the kernel's maximum by its
    step, 0.021 deg below IDAS at 8 and 9 m/s. Truth: a golden section on exact-law IDAS jumps (to
    0.005 deg). The fit's standard error is reported, and the ridge's second differences over
    0.1 m/s steps stay at the level of the kernel's sawtooth (a search by comparisons: 0.23 deg)."""
    speeds = tuple(np.round(np.arange(7.0, 12.001, 0.1), 6))
    study = Study("grid", Axis(ALPHA, tuple(np.linspace(50, 85, 100))), Axis("touchdown.speed", speeds))
    entries = run_study(BASE, study).alpha_opt
    ridge = np.array([e["alpha_opt"] for e in entries])
    assert np.abs(np.diff(ridge, 2)).max() < 0.02
    exact = BASE.replace(**{"smoothing.exact": True, "simulation.output_step": 1e-3})
    for v in (7.0, 9.0, 11.0):
        idas = _golden_on_idas(exact.replace(**{"touchdown.speed": v}), 66.0, 68.0)
        assert ridge[speeds.index(v)] == pytest.approx(idas, abs=0.015)
        assert 0 < entries[speeds.index(v)]["alpha_opt_se"] < 0.005


def test_alpha_opt_at_9_m_s_is_67_deg(small_grid):
    entry = next(e for e in small_grid.alpha_opt if e["y"] == 9.0)
    assert entry["alpha_opt"] == pytest.approx(67.0, abs=1.0)  # issue 3; MODEL.md's readings


def test_cells_without_take_off_are_nan_with_a_reason_count():
    cfg = BASE.replace(**{"simulation.min_knee_angle": 130.0})
    study = Study("grid", Axis(ALPHA, (50.0, 55.0, 70.0, 75.0)), Axis("touchdown.speed", (9.0,)))
    res = run_study(cfg, study)
    d = res.results["distance"][0]
    assert np.isnan(d[0]) and np.isfinite(d[-1])  # flat attack collapses the knee, steep one jumps
    counts = res.reason_counts()
    assert counts.get("knee_collapse", 0) == int(np.sum(np.isnan(d)))
    assert simulate(cfg.replace(**{ALPHA: 50.0})).status == "knee_collapse"


def test_one_at_a_time_applies_each_change_to_the_baseline():
    study = Study("one_at_a_time", changes=(Change("muscle.mass", factor=2.0),
                                            Change("muscle.eccentric_enhancement", value=1.4)))
    res = run_study(load_config(None), study)
    d = res.results["distance"]
    assert d[0] == pytest.approx(simulate(load_config(None)).summary["distance"], rel=1e-3)
    assert d[1] == pytest.approx(simulate(load_config(None, ["muscle.mass=8"])).summary["distance"], rel=1e-3)
    assert d[2] == pytest.approx(
        simulate(load_config(None, ["muscle.eccentric_enhancement=1.4"])).summary["distance"], rel=1e-3)


def test_a_one_at_a_time_study_renders_each_change_against_its_own_simulation():
    """The result's text (what sweep prints): per change its distance and the change from the
    baseline, read here from IDAS jumps of the changed configs, not from the result."""
    study = Study("one_at_a_time", changes=(Change("muscle.mass", factor=2.0),))
    res = run_study(load_config(None), study)
    base = simulate(load_config(None)).summary["distance"]
    heavy = simulate(load_config(None, ["muscle.mass=8"])).summary["distance"]
    lines = res.text().splitlines()
    assert lines[0].startswith("one_at_a_time study: 2")
    row = next(line for line in lines if "muscle.mass" in line).split()
    assert float(row[-4]) == pytest.approx(heavy, abs=2e-3)  # "<label> 6.123 m +4.5 %"
    assert float(row[-2]) == pytest.approx(100 * (heavy / base - 1), abs=0.1)
    assert res.text(table=False).splitlines() == [lines[0]] + [line for line in lines[1:] if "cells" in line]


def _same_result(a, b) -> None:
    """Every field of two StudyResults equal (NaN equal to NaN), dtypes included."""
    assert a.config == b.config and a.study == b.study and sorted(a.results) == sorted(b.results)
    for k in a.results:
        np.testing.assert_array_equal(a.results[k], b.results[k], err_msg=k)
    for k in ("status", "method", "plausible"):
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None) == (y is None), k
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=k)
            assert x.dtype == y.dtype, k
    assert a.reasons == b.reasons
    assert json.dumps(a.to_json_dict()) == json.dumps(b.to_json_dict())  # the ridge too, NaN as null


@pytest.mark.parametrize("study", [
    Study("grid", Axis(ALPHA, tuple(np.linspace(60, 76, 5))), Axis("touchdown.speed", (6.0, 9.0))),
    Study("grid", Axis(ALPHA, tuple(np.linspace(60, 76, 5)))),
    Study("grid", Axis("touchdown.speed", (6.0, 9.0))),
    Study("one_at_a_time", changes=(Change("muscle.mass", factor=2.0),)),
], ids=["grid-ridge", "1d-ridge", "1d", "one-at-a-time"])
def test_run_study_is_the_view_of_its_dataset(study):
    """run_study builds the result from the gathered jumps without the Dataset: the same numbers,
    flags, reasons and ridge as the Dataset's view."""
    from longjump_ocp.studies import run_design

    _same_result(run_study(BASE, study), StudyResult.from_xarray(run_design(BASE, study)))


def test_a_grid_sweep_without_out_does_not_import_xarray(tmp_path):
    """The labelled Dataset is built where it is written (--out) or asked for (to_xarray): a grid's
    --json alone never imports xarray or pandas, most of a small study's time."""
    import subprocess
    import sys

    text = (Path(__file__).resolve().parents[1] / "configs" / "fig5.yaml").read_text()
    (tmp_path / "small.yaml").write_text(text.replace("num: 100}", "num: 6}"))
    code = ("import sys, json; from longjump_ocp.cli import main; "
            "rc = main(['sweep', 'small.yaml', '--json']); "
            "print(json.dumps([rc, 'xarray' in sys.modules, 'pandas' in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          cwd=tmp_path)
    assert json.loads(done.stdout.strip().splitlines()[-1]) == [0, False, False]


def test_save_and_load_round_trip(tmp_path, small_grid):
    small_grid.save(tmp_path / "s")
    back = StudyResult.load(tmp_path / "s")
    np.testing.assert_array_equal(back.results["distance"], small_grid.results["distance"])
    np.testing.assert_array_equal(back.status, small_grid.status)
    assert back.study == small_grid.study and back.config == small_grid.config
    assert back.alpha_opt == small_grid.alpha_opt
    cfg, study = load_study(tmp_path / "s" / "config.yaml")  # the saved config re-runs the study
    assert study == small_grid.study and cfg == small_grid.config


@pytest.mark.parametrize("section, words", [
    ({"kind": "contour"}, "study.kind"),
    ({"kind": "grid"}, "study.x"),
    ({"x": {"key": "muscle.area_ratoi", "values": [1]}}, "study.x.key"),
    ({"x": {"key": ALPHA, "start": 50, "stop": 60}}, "num"),
    ({"x": {"key": ALPHA, "start": 50, "stop": 60, "num": 0}}, "study.x.num"),
    ({"x": {"key": ALPHA, "values": []}}, "study.x.values"),
    ({"x": {"key": ALPHA, "values": ["a"]}}, "study.x.values"),
    ({"x": {"key": ALPHA, "values": [60], "step": 1}}, "study.x.step"),
    ({"kind": "one_at_a_time", "changes": [{"key": "muscle.mass"}]}, "study.changes[0]"),
    ({"kind": "grid", "x": {"key": ALPHA, "values": [60]}, "z": 1}, "study.z"),
])
def test_bad_study_sections_give_one_line_errors(section, words):
    with pytest.raises(ConfigError) as err:
        parse_study(section)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_a_value_outside_its_range_in_a_sweep_names_the_key():
    with pytest.raises(ConfigError, match="touchdown.angle_of_attack = 95"):  # refused when built
        run_study(BASE, Study("grid", Axis(ALPHA, (60.0, 95.0))))


def test_every_named_config_is_a_valid_study():
    for name in ("fig5", "fig6a_muscle_mass", "fig6b_area_ratio", "fig6c_fibre_length", "knee_angle",
                 "one_at_a_time", "alpha_opt_vs_speed"):
        cfg, study = load_study(CONFIGS / f"{name}.yaml")
        assert study.kind in ("grid", "one_at_a_time")
    cfg, study = load_study(CONFIGS / "fig5.yaml")
    assert (len(study.x.values), len(study.y.values)) == (100, 100)
    assert (study.x.values[0], study.x.values[-1], study.y.values[0], study.y.values[-1]) == (50, 85, 3, 12)
    assert cfg.touchdown.vertical_speed == 0.0


def test_sweep_cli_json_and_set_overrides_apply_to_every_jump(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text("touchdown: {vertical_speed: 0.0}\nstudy:\n  kind: grid\n"
                    "  x: {key: touchdown.angle_of_attack, values: [60, 66, 72]}\n"
                    "  y: {key: touchdown.speed, values: [9]}\n")
    assert main(["sweep", str(path), "--json", "--set", "muscle.mass=6"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["axes"]["x"]["key"] == ALPHA and doc["axes"]["y"]["values"] == [9.0]
    ref = simulate(BASE.replace(**{"muscle.mass": 6.0, ALPHA: 66.0})).summary["distance"]
    assert doc["results"]["distance"][0][1] == pytest.approx(ref, rel=1e-3)
    assert len(doc["alpha_opt"]) == 1 and doc["alpha_opt"][0]["alpha_opt"] > 60
    assert main(["sweep", str(path), "--set", "muscle.mass=-1"]) == 2
    assert "muscle.mass = -1" in capsys.readouterr().err


@pytest.mark.parametrize("config", ["knee_angle.yaml", "one_at_a_time.yaml", "factorial_4d.yaml",
                                    "monte_carlo.yaml"])  # grid, one at a time, factorial, sampled
@pytest.mark.parametrize("setting", ["smoothing.strain_width=1e-3", "smoothing.velocity_width=2e-4",
                                     "smoothing.tolerance=0.01"])
def test_a_sweep_refuses_smoothing_it_cannot_honour_in_one_line(capsys, config, setting):
    # was: run on the exact laws as if the key were not there
    code = main(["sweep", str(CONFIGS / config), "--set", setting, "--json"])
    err = capsys.readouterr().err.strip()
    key, value = setting.split("=")
    assert code == 2 and len(err.splitlines()) == 1
    assert f"{key} = {float(value):g}" in err and "exact piecewise laws" in err


def test_studies_refuse_smoothing_in_the_python_api_too(capsys):
    from longjump_ocp import studies

    wide = load_config(None, ["smoothing.strain_width=1e-3"])
    with pytest.raises(ConfigError, match="smoothing.strain_width"):
        run_study(wide, Study("grid", Axis("touchdown.angle_of_attack", (60.0,))))
    _, design = load_study(CONFIGS / "monte_carlo.yaml")
    with pytest.raises(ConfigError, match="smoothing.strain_width"):
        studies.run_design(wide, design)
    code = main(["gsa", str(CONFIGS / "global_sensitivity.yaml"), "--set", "smoothing.strain_width=1e-3"])
    assert code == 2
    # the exact laws are what the kernel integrates: honoured
    exact = load_config(None, ["smoothing.exact=true"])
    grid = Study("grid", Axis("touchdown.angle_of_attack", (60.0,)))
    assert run_study(exact, grid).results["distance"][0] > 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "smoothing.strain_width = 0.001: a global sensitivity" in err


def test_a_refused_sweep_prints_its_refusal_alone(capsys):
    # found by tests/test_guarantees.py: the note on an inactive activation value came first (two lines)
    code = main(["sweep", str(CONFIGS / "knee_angle.yaml"), "--set", "activation.activation_time=0.001",
                 "--set", "smoothing.strain_width=1e-9"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "smoothing.strain_width = 1e-09" in err[0]
    assert main(["sweep", str(CONFIGS / "knee_angle.yaml"), "--set", "activation.activation_time=0.001",
                 "--json"]) == 0
    assert "warning: activation.activation_time" in capsys.readouterr().err  # kept where nothing is refused
