"""Several scenarios sharing decisions have what a single problem has: one result class and folder
format, and a continuation. Checked against independent truth: each continued optimum against the
same scenarios solved cold at that value, the folder against its loader and its config.yaml."""

from __future__ import annotations

import json

import pytest
from scenario_configs import SMALL, design_of

import longjump_ocp as lj
from longjump_ocp import plausibility
from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError
from longjump_ocp.folders import read_manifest
from longjump_ocp.ocp import ContinuationResult, OptimizationResult, continuation, optimize
from longjump_ocp.ocp.design import load_scenarios

ALPHA, R_A, MASS = "touchdown.angle_of_attack", "muscle.area_ratio", "body.mass"

#: Two speeds, R_A shared, alpha0 per speed, continued over the body mass.
CONTINUED = SMALL.replace("  refine_check: false\n",
                          "  refine_check: false\n  continuation: {key: body.mass, values: [80, 84]}\n")


def _design(text: str = CONTINUED):
    return design_of(text)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    root = tmp_path_factory.mktemp("continued")
    (root / "design.yaml").write_text(CONTINUED)
    code = main(["optimize", str(root / "design.yaml"), "--json", "--out", str(root / "out"),
                 "--no-figures"])
    return root, code


@pytest.mark.slow
def test_each_continued_optimum_is_the_cold_optimum_at_its_value(written, capsys):
    root, code = written
    assert code == 0
    res = ContinuationResult.load(root / "out")
    assert type(lj.load_result(root / "out")) is ContinuationResult
    cfg, design = _design()
    assert res.key == MASS and res.values == (80.0, 84.0)
    assert [run.single for run in res.runs] == [False, False]
    for run, mass in zip(res.runs, res.values, strict=True):
        # the same scenarios solved from their own guess, no warm start: the same optimum
        cold = optimize(cfg.replace(**{MASS: mass}), design.with_settings(multistart=()))
        assert run.ok and cold.ok
        assert run.objective == pytest.approx(cold.objective, rel=1e-6)
        for a, b in zip(run.decisions, cold.decisions, strict=True):
            assert a[ALPHA] == pytest.approx(b[ALPHA], abs=1e-3)
            assert a[R_A] == pytest.approx(b[R_A], rel=1e-4)
        assert len(run.trajectories) == 2
    rows = res.rows()
    assert set(rows[0]["decision"]) == {R_A, f"{ALPHA} (slow)", f"{ALPHA} (fast)"}
    assert rows[1]["decision"][f"{ALPHA} (fast)"] == res.runs[1].decisions[1][ALPHA]
    assert rows[0]["distance"] == res.runs[0].objective
    # its config.yaml re-runs the same continuation over the same scenarios
    assert load_scenarios(root / "out" / "config.yaml") == (cfg, design)


def test_the_continuation_api_takes_scenarios():
    cfg, design = _design()
    runs = continuation(cfg, design, MASS, [80.0])
    assert len(runs) == 1 and runs[0].ok and not runs[0].single
    assert runs[0].headline()["distance"] == runs[0].objective


def test_a_continuation_over_a_key_a_scenario_sets_is_refused(tmp_path, capsys):
    text = CONTINUED.replace("key: body.mass, values: [80, 84]", "key: touchdown.speed, values: [8, 9]")
    (tmp_path / "bad.yaml").write_text(text)
    assert main(["optimize", str(tmp_path / "bad.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "optimize.continuation.key" in err and "touchdown.speed" in err and "scenarios.cases[0]" in err
    cfg, design = _design()
    with pytest.raises(ConfigError, match="touchdown.speed.*set by scenario 1"):
        continuation(cfg, design, "touchdown.speed", [8.0])


def test_a_single_problem_and_several_scenarios_write_one_folder_kind(tmp_path):
    """A failed solve of each (two IPOPT iterations: quick) saves as an optimisation folder that the
    one loader reads back with its problem."""
    cfg, design = _design(SMALL)
    design = design.with_settings(max_iter=2, global_points=0)
    for problem in (design, design.problem_of(0)):
        res = optimize(cfg, problem)
        assert res.status == "failed" and res.single == (problem is not design)
        folder = res.save(tmp_path / ("single" if res.single else "scenarios"))
        assert read_manifest(folder)["kind"] == "optimization"
        again = OptimizationResult.load(folder)
        assert type(lj.load_result(folder)) is OptimizationResult
        assert again.problem == problem and again.summary["reason"] == res.summary["reason"]
        assert json.loads((folder / "optimum.json").read_text())["status"] == "failed"


def test_merged_verdict_breaks_where_any_scenario_breaks():
    ok = {"plausible": True, "limits": {"knee_angle": {"value": 95.0, "limit": 90.0, "ok": True}},
          "flags": {}}
    broken = {"plausible": False, "limits": {"knee_angle": {"value": 48.0, "limit": 90.0, "ok": False},
                                             "mtc_force": {"value": 1.0, "limit": 2.0, "ok": True}},
              "flags": {}}
    both = plausibility.merged([ok, broken])
    assert not both["plausible"] and both["limits"]["knee_angle"]["value"] == 48.0
    assert set(both["limits"]) == {"knee_angle", "mtc_force"}
    assert plausibility.merged([ok, ok])["plausible"]
