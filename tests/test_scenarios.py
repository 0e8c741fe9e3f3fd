"""Multi-scenario design problems (shared decisions over several touch-down speeds) against
independent checks: each scenario's own single-speed optimum bounds it, the shared design is a local
optimum under perturbation with the technique re-optimised, a one-scenario problem is the
single-scenario problem, every optimum re-simulates with IDAS, bad sections and failed solves."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from scenario_configs import SMALL, design_of, read

from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError
from longjump_ocp.ocp import OptimizationFailed, OptimizationResult, optimize
from longjump_ocp.ocp.scenarios import (
    load_scenarios,
    optimize_scenarios,
    parse_scenarios,
    per_scenario_optima,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
ALPHA, R_A = "touchdown.angle_of_attack", "muscle.area_ratio"

_read, _design = read, design_of


@pytest.fixture(scope="module")
def small():
    cfg, design = _design()
    res = optimize_scenarios(cfg, design)
    assert res.ok, res.summary.get("reason")
    return cfg, design, res


def test_every_scenario_is_reproduced_by_idas(small):
    _, design, res = small
    s = res.summary
    assert [r["name"] for r in s["scenarios"]] == ["slow", "fast"]
    for row, traj in zip(s["scenarios"], res.trajectories, strict=True):
        assert abs(row["resimulation_difference"]) <= design.settings.verify_tolerance
        assert row["resimulated_distance"] == pytest.approx(traj.summary["distance"])
        assert traj.summary["max_tendon_strain"] <= 0.08 + 1e-3
    w = np.array([1.0, 3.0]) / 4
    assert s["objective"] == pytest.approx(float(w @ [r["distance"] for r in s["scenarios"]]), rel=1e-12)
    assert res.decisions[0][R_A] == res.decisions[1][R_A] == s["shared"][R_A]  # one value for all


def test_no_scenario_beats_its_own_single_speed_optimum(small):
    cfg, design, res = small
    singles = per_scenario_optima(cfg, design)
    for row, single in zip(res.summary["scenarios"], singles, strict=True):
        assert single.ok
        assert row["distance"] <= single.distance * (1 + 1e-6)
    # and the shared design is no worse in the weighted mean than any one speed's design used at both
    for single in singles:
        shared = {R_A: single.decision[R_A]}
        again = [optimize(design.config_of(cfg, i).replace(**shared), _technique(design, i, res))
                 for i in range(2)]
        assert all(a.ok for a in again)
        mean = float(design.weights @ [a.distance for a in again])
        assert mean <= res.objective * (1 + 1e-6)


def _technique(design, i, res):
    """Scenario i's technique-only problem (alpha0 free, the design held), started at its optimum."""
    prob = design.problem_of(i)
    alpha = next(d for d in prob.decisions if d.key == ALPHA)
    guess = res.decisions[i][ALPHA]
    return dataclasses.replace(prob, decisions=(dataclasses.replace(alpha, guess=guess),))


def test_the_shared_design_is_a_local_optimum_under_perturbation(small):
    """R_A moved by +-2 % of its range, each speed's alpha0 re-optimised (collocation, verified by
    IDAS): the weighted mean distance does not improve, on the collocation or on IDAS."""
    cfg, design, res = small
    base_idas = res.summary["resimulated_objective"]
    r_a = res.summary["shared"][R_A]
    for step in (-19.6, 19.6):
        again = [optimize(design.config_of(cfg, i).replace(**{R_A: r_a + step}), _technique(design, i, res))
                 for i in range(2)]
        assert all(a.ok for a in again)
        colloc = float(design.weights @ [a.distance for a in again])
        idas = float(design.weights @ [a.summary["resimulated_distance"] for a in again])
        assert colloc <= res.objective * (1 + 1e-7), step
        assert idas <= base_idas * (1 + 2e-4), step


def test_one_scenario_is_the_single_scenario_problem():
    text = SMALL.split("  cases:")[0] + "  cases:\n    - {name: nine, set: {touchdown.speed: 9}}\n"
    cfg, design = _design(text)
    res = optimize_scenarios(cfg, design)
    single = optimize(cfg, design.problem_of(0))
    assert res.ok and single.ok
    assert res.objective == pytest.approx(single.distance, rel=1e-6)
    for k in (ALPHA, R_A):
        assert res.decisions[0][k] == pytest.approx(single.decision[k], rel=1e-4, abs=1e-3)


def test_a_failed_solve_is_sealed_and_saves_as_failed(tmp_path):
    cfg, design = _design()
    design = dataclasses.replace(design, problem=design.problem.with_settings(max_iter=2))
    res = optimize_scenarios(cfg, design)
    assert not res.ok and res.summary["status"] == "failed"
    assert res.summary["objective"] is None and res.summary["shared"] is None
    assert "Maximum_Iterations_Exceeded" in res.summary["reason"]
    for ask in ("objective", "shared", "decisions", "distances"):
        with pytest.raises(OptimizationFailed):
            getattr(res, ask)
    res.save(tmp_path / "failed")
    again = OptimizationResult.load(tmp_path / "failed")
    assert not again.ok and again.summary["reason"] == res.summary["reason"]


def test_command_line_saves_a_folder_that_loads_and_reruns(tmp_path, capsys):
    config = tmp_path / "small.yaml"
    config.write_text(SMALL)
    out = tmp_path / "run"
    assert main(["optimize", str(config), "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    loaded = OptimizationResult.load(out)
    assert loaded.ok and loaded.summary["objective"] == pytest.approx(printed["objective"])
    assert [r["name"] for r in printed["scenarios"]] == ["slow", "fast"]
    assert len(loaded.trajectories) == 2 and loaded.best.w is not None
    cfg, design = _design()
    assert load_scenarios(out / "config.yaml") == (cfg, design)  # re-runs the same problem
    assert main(["optimize", str(config)]) == 0
    text = capsys.readouterr().out
    assert "shared decisions" in text and "weighted mean distance" in text and "fast" in text


def test_the_shipped_config_parses_and_round_trips():
    cfg, design = load_scenarios(CONFIGS / "design_across_speeds.yaml")
    assert design.shared == (R_A, "muscle.fibre_length_ratio") and design.own == (ALPHA,)
    assert [dict(s.values)["touchdown.speed"] for s in design.scenarios] == [6, 8, 10, 12]
    assert np.allclose(design.weights, 0.25) and design.problem.max_tendon_strain == 0.08
    sections = yaml.safe_load(yaml.safe_dump(design.sections(), sort_keys=False))
    assert parse_scenarios(sections["scenarios"], sections["optimize"], cfg) == design


BAD = [
    ({"shared": [R_A], "cases": []}, "scenarios.cases"),
    ({"shared": ["muscle.mass"], "cases": [{"set": {"touchdown.speed": 8}}]}, "scenarios.shared"),
    ({"shared": R_A, "cases": [{}]}, "scenarios.shared"),
    ({"cases": [{"set": {"touchdown.sped": 8}}]}, "scenarios.cases[0].set.touchdown.sped"),
    ({"cases": [{"set": {"touchdown.speed": 0}}]}, "scenarios.cases[0].set.touchdown.speed"),
    ({"cases": [{"set": {ALPHA: 60}}]}, "a decision of optimize.decision"),
    ({"cases": [{"weight": 0}]}, "scenarios.cases[0].weight = 0"),
    ({"cases": [{"weight": "heavy"}]}, "scenarios.cases[0].weight"),
    ({"cases": [{"name": "a"}, {"name": "a"}]}, "two scenarios are named 'a'"),
    ({"shared": [R_A], "cases": [{"guess": {R_A: 50}}]}, "a shared decision has one guess"),
    ({"cases": [{"guess": {ALPHA: 95}}]}, "scenarios.cases[0].guess.touchdown.angle_of_attack"),
    ({"cases": [{"guess": {ALPHA: 30}}]}, "must lie in [min, max]"),
    ({"cases": [{"max_tendon_strain": -1}]}, "scenarios.cases[0].max_tendon_strain"),
    ({"cases": [{"ending": "landing"}]}, "scenarios.cases[0].ending"),
    ({"cases": [{"speed": 8}]}, "scenarios.cases[0].speed"),
    ({"cases": [{}], "weights": [1]}, "scenarios.weights"),
    ({"cases": [{}] * 17}, "at most 16"),
    ([1, 2], "scenarios = [1, 2]"),
]


@pytest.mark.parametrize("section, words", BAD)
def test_bad_scenario_sections_give_one_line_errors(section, words):
    cfg, doc = _read(SMALL)
    with pytest.raises(ConfigError) as err:
        parse_scenarios(section, doc["optimize"], cfg)
    assert words in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_one_scenario_is_the_single_problem_to_the_last_digit():
    """One solve path: a one-scenario design (its decisions declared shared, so it goes through the
    stacked layout with a shared block and the scenarios' result) gives the single problem's answer
    bit for bit, and the single problem is the same NLP as before (its optimum against the
    golden-section search of IDAS within the collocation's accuracy)."""
    from longjump_ocp.ocp import load_problem
    from longjump_ocp.ocp.design import Scenario, ScenarioProblem

    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml")
    problem = problem.with_settings(intervals=16, refine_check=False, multistart=())
    alone = optimize(cfg.replace(**{"touchdown.speed": 8.0}), problem)
    design = ScenarioProblem(problem, problem.keys, (Scenario("8 m/s", (("touchdown.speed", 8.0),)),))
    stacked = optimize(cfg, design)
    assert isinstance(stacked, OptimizationResult) and not stacked.single and alone.ok and stacked.ok
    assert stacked.objective == alone.distance and stacked.distances == [alone.distance]
    assert stacked.decisions[0] == alone.decision
    assert np.array_equal(stacked.best.w, alone.best.w)
    assert stacked.summary["scenarios"][0]["resimulated_distance"] == alone.summary["resimulated_distance"]


def test_scenarios_take_controls_as_the_single_problem_does():
    """Controls (one excitation value per interval) in every scenario: each scenario's optimal
    profile, re-simulated by IDAS within the verify tolerance; the faster scenario jumps further."""
    cfg, doc = _read(SMALL)
    opt = {**doc["optimize"], "decision": {ALPHA: {"min": 40, "max": 89, "guess": 62}},
           "controls": {"activation.excitation": {"min": 0.2, "max": 1.0, "guess": 1.0}}, "intervals": 8,
           "sweep_guess": 0, "global_points": 0}
    cfg = cfg.replace(**{"activation.dynamics": True})
    design = parse_scenarios({"shared": [], "cases": doc["scenarios"]["cases"]}, opt, cfg)
    res = optimize(cfg, design)
    assert res.ok, res.summary.get("reason")
    controls = res.best.scenario_controls
    assert len(controls) == 2 and all(len(c["activation.excitation"]) == 8 for c in controls)
    assert all(0.2 - 1e-9 <= u <= 1.0 + 1e-9 for c in controls for u in c["activation.excitation"])
    rows = res.summary["scenarios"]
    assert all(abs(r["resimulation_difference"]) <= 0.005 for r in rows)
    assert rows[1]["resimulated_distance"] > rows[0]["resimulated_distance"]


# --------------------------------------------------------------------------- the docs page

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _answer() -> dict:
    return json.loads((DOCS / "design_across_speeds.json").read_text())


def test_the_docs_page_shows_the_generated_answer_and_the_shipped_problem():
    import re

    from longjump_ocp.ocp.scenarios import answer_table

    page = (DOCS / "design_across_speeds.md").read_text(encoding="utf-8")
    table = page.split("<!-- table -->\n", 1)[1].split("\n<!-- /table -->", 1)[0]
    assert table == answer_table(_answer())
    assert (DOCS / "img" / "design_across_speeds.png").stat().st_size > 10_000
    block = yaml.safe_load(re.findall(r"^```yaml\n(.*?)^```$", page, re.S | re.M)[0])
    shipped = yaml.safe_load((CONFIGS / "design_across_speeds.yaml").read_text())
    assert block["scenarios"] == shipped["scenarios"]
    assert {k: v for k, v in block["optimize"].items() if k != "intervals"} == \
        {k: v for k, v in shipped["optimize"].items() if k != "intervals"}
    cfg, design = load_scenarios(CONFIGS / "design_across_speeds.yaml")
    assert f"m_MTC = {cfg.muscle.mass:g} kg" in page and "ε_SE ≤ 8 %" in page
    assert _answer()["speeds"] == [dict(s.values)["touchdown.speed"] for s in design.scenarios]


def test_the_docs_numbers_are_this_models_and_consistent():
    """The stored optima re-simulate with IDAS to the stored distances; no speed beats its own best
    design; the all-round design's mean beats every speed's own design used at all speeds."""
    from longjump_ocp import simulate

    cfg, design = load_scenarios(CONFIGS / "design_across_speeds.yaml")
    data = _answer()
    ar = data["all_round"]
    for i in range(len(data["speeds"])):
        c = design.config_of(cfg, i)
        shared = c.replace(**ar["shared"], **{ALPHA: ar["alpha"][i]})
        assert simulate(shared).summary["distance"] == pytest.approx(ar["resimulated"][i], rel=1e-6)
        own = data["per_speed"][i]
        assert simulate(c.replace(**own["decision"])).summary["distance"] == \
            pytest.approx(own["resimulated"], rel=1e-6)
        assert ar["distance"][i] <= own["distance"] * (1 + 1e-6)
    slow = design.config_of(cfg, 0).replace(**data["per_speed"][0]["decision"])
    assert simulate(slow).ending == "knee_extension"  # (the page: it ends by full knee extension)
    for i, a in enumerate(ar["alpha"]):  # the all-round design ends by the tendon going slack
        jump = simulate(design.config_of(cfg, i).replace(**ar["shared"], **{ALPHA: a}))
        assert jump.ending == "tendon_slack"
    for row in data["cross"]:
        if None not in row:
            assert float(np.dot(data["weights"], row)) <= ar["resimulated_objective"] * (1 + 2e-4)


def test_the_docs_findings_are_what_the_numbers_say():
    data = _answer()
    ar, own, speeds = data["all_round"], data["per_speed"], data["speeds"]
    page = " ".join((DOCS / "design_across_speeds.md").read_text(encoding="utf-8").split())
    fastest = int(np.argmax(speeds))
    assert abs(ar["shared"][R_A] / own[fastest]["decision"][R_A] - 1) < 0.01
    assert all(abs(o["decision"]["muscle.fibre_length_ratio"] - 0.05) < 1e-4 for o in own)
    assert abs(ar["shared"]["muscle.fibre_length_ratio"] - 0.05) < 1e-4
    assert ar["max_tendon_strain"][fastest] == pytest.approx(0.08, abs=2e-4)
    lost = [o["resimulated"] - d for o, d in zip(own, ar["resimulated"], strict=True)]
    assert all(a > b for a, b in zip(lost, lost[1:], strict=False)) and abs(lost[fastest]) < 1e-3
    r_a = [o["decision"][R_A] for o in own]
    assert all(a > b for a, b in zip(r_a, r_a[1:], strict=False))
    assert all(a >= o["decision"][ALPHA] for a, o in zip(ar["alpha"], own, strict=True))
    for j, row in enumerate(data["cross"]):
        if j != fastest and row[fastest] is not None:
            assert own[fastest]["resimulated"] - row[fastest] > max(lost)
    assert all(o["method"] == "collocation" or o["method"].startswith("Nelder-Mead on IDAS") for o in own)
    assert own[int(np.argmin(speeds))]["method"].startswith("Nelder-Mead")  # (the knee-extension ending)
    assert "At 6 m/s the own best design ends differently" in page


def test_a_shared_design_on_wide_smoothing_is_inexact_and_keeps_its_numbers(tmp_path, capsys):
    # was: "optimal", each scenario's IDAS check passing on the same smoothed laws it was solved on
    from longjump_ocp.batch import run_checked

    config = tmp_path / "wide.yaml"
    config.write_text(SMALL + "smoothing: {strain_width: 3.0e-3}\n")
    out = tmp_path / "run"
    assert main(["optimize", str(config), "--out", str(out)]) == 3
    text = capsys.readouterr().out
    assert text.startswith("status: inexact") and "exact [m]" in text
    assert len([line for line in text.splitlines() if line.startswith("warning:")]) == 1
    res = OptimizationResult.load(out)
    assert res.status == "inexact" and not res.ok and "exact piecewise laws" in res.summary["reason"]
    assert len(res.decisions) == 2  # not sealed
    for i, row in enumerate(res.summary["scenarios"]):
        fine = res.config_of(i).replace(**{"smoothing.exact": True, "batch.step": 2e-5})
        truth = run_checked(fine, np.asarray(fine.vector(), dtype=float)[:, None])["distance"][0]
        assert row["exact_distance"] == pytest.approx(truth, abs=1e-5)  # an independent integrator
        assert row["smoothing_error"] == pytest.approx(row["resimulated_distance"] - row["exact_distance"])
    w = np.array([1.0, 3.0]) / 4
    assert res.summary["exact_objective"] == pytest.approx(
        float(w @ [r["exact_distance"] for r in res.summary["scenarios"]]), rel=1e-12)


def test_the_default_shared_design_is_confirmed_by_the_exact_laws(small):
    _, _, res = small
    for row in res.summary["scenarios"]:
        assert row["smoothing_check"] == "agrees" and abs(row["smoothing_error"]) < 1e-4
