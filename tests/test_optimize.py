"""Direct-collocation optimum against independent checks: an IDAS scan of the same model, IDAS
re-simulation, mesh refinement, multistart agreement, failure reporting, problem validation, CLI."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from longjump_ocp import SimulationResult, simulate
from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError
from longjump_ocp.ocp import load_problem, optimize, parse_problem

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
ALPHA = "touchdown.angle_of_attack"


@pytest.fixture(scope="module")
def technique():
    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml")
    return cfg, problem, optimize(cfg, problem)


def test_optimal_angle_of_attack_at_9_m_s(technique):
    _, _, res = technique
    assert res.ok and res.summary["status"] == "optimal"
    assert res.summary["decision"][ALPHA] == pytest.approx(66.8, abs=0.5)  # issue 4


def test_optimum_matches_a_fine_idas_scan_of_the_same_model(technique):
    cfg, _, res = technique
    alphas = np.arange(65.8, 67.81, 0.1)
    scan = [simulate(cfg.replace(**{ALPHA: float(a)})).summary["distance"] for a in alphas]
    assert res.summary["distance"] == pytest.approx(max(scan), rel=2e-3)
    assert res.summary["distance"] >= max(scan) - 2e-4 * max(scan)  # it is the maximum, not just near
    assert abs(res.summary["decision"][ALPHA] - alphas[int(np.argmax(scan))]) <= 0.15


def test_optimum_is_verified_by_resimulation_and_refinement(technique):
    _, _, res = technique
    s = res.summary
    assert abs(s["resimulation_difference"]) < 2e-3
    assert abs(s["refinement_change"]) < 1e-3
    assert s["resimulated_distance"] == pytest.approx(res.trajectory.summary["distance"])


def test_starts_on_both_sides_agree_on_a_single_maximum(technique):
    _, _, res = technique
    found = [a.decision[ALPHA] for a in res.attempts if a.success]
    assert len(found) >= 2
    assert max(found) - min(found) < 0.1


def test_a_failed_solve_reports_its_status_and_is_not_an_answer(technique):
    cfg, problem, _ = technique
    res = optimize(cfg, problem.with_settings(max_iter=2, multistart=(), refine_check=False))
    assert not res.ok and res.summary["status"] == "failed"
    assert res.summary["distance"] is None and res.summary["decision"] is None
    assert "Maximum_Iterations_Exceeded" in res.summary["reason"] and "iterations" in res.summary["reason"]


@pytest.mark.parametrize("section, words", [
    ({"decision": {"touchdown.angle": {"min": 1, "max": 2}}}, "optimize.decision.touchdown.angle"),
    ({"decision": {ALPHA: {"min": 70, "max": 60}}}, "must be below max"),
    ({"decision": {ALPHA: {"min": 50, "max": 60, "guess": 65}}}, "guess = 65"),
    ({"decision": {ALPHA: {"min": 50, "max": 95}}}, "touchdown.angle_of_attack = 95"),
    ({"decision": {ALPHA: {"min": 50, "max": 80}}, "ending": "landing"}, "optimize.ending"),
    ({"decision": {ALPHA: {"min": 50, "max": 80}}, "intervals": 0}, "optimize.intervals"),
    ({"decision": {ALPHA: {"min": 50, "max": 80}}, "solver": 1}, "optimize.solver"),
])
def test_bad_problems_give_one_line_errors(section, words):
    cfg, _ = load_problem(CONFIGS / "optimal_technique.yaml")
    with pytest.raises(ConfigError) as err:
        parse_problem(section, cfg)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_optimize_cli_json_and_output_folder(tmp_path, capsys):
    out = tmp_path / "opt"
    assert main(["optimize", str(CONFIGS / "optimal_technique.yaml"), "--json", "--out", str(out),
                 "--set", "touchdown.speed=8"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("distance", "decision", "contact_time", "resimulated_distance", "status", "iterations",
                "solve_time"):
        assert key in doc
    assert doc["status"] == "optimal" and ALPHA in doc["decision"]
    traj = SimulationResult.load(out)  # the optimal trajectory loads like a simulation result
    assert traj.config.touchdown.speed == 8.0
    assert traj.summary["distance"] == pytest.approx(doc["resimulated_distance"])
    assert (out / "optimum.json").is_file() and (out / "fig2a.png").is_file()


def test_multistart_keeps_the_best_of_two_local_optima(tmp_path):
    """Literal PE reading at 7 m/s: distance over alpha0 has two maxima, near 56.5 and 67 deg
    (a 0.25 deg batch scan shows them); the start at 68 finds the lower one, the start at 55 the
    higher, and the result keeps the higher and reports both."""
    path = tmp_path / "two.yaml"
    path.write_text("muscle: {pe_slack_length: 1.0}\ntouchdown: {speed: 7.0, vertical_speed: 0.0}\n"
                    "optimize:\n  decision:\n    touchdown.angle_of_attack: {min: 50, max: 75, guess: 68}\n"
                    "  multistart: [{touchdown.angle_of_attack: 55}]\n  refine_check: false\n")
    cfg, problem = load_problem(path)
    res = optimize(cfg, problem)
    found = sorted(a.decision[ALPHA] for a in res.attempts if a.success)
    assert len(found) == 2 and found[1] - found[0] > 5
    assert res.summary["decision"][ALPHA] == pytest.approx(found[0], abs=1e-6)  # lower angle: further
    assert res.summary["distance"] == max(a.distance for a in res.attempts if a.success)
    scan = {a: simulate(cfg.replace(**{ALPHA: a})).summary["distance"] for a in (found[0], found[1])}
    assert scan[found[0]] > scan[found[1]]


def test_continuation_over_speed_crosses_the_endings_and_matches_the_sweep():
    from longjump_ocp.ocp import continuation
    from longjump_ocp.studies import Axis, Study, run_study

    cfg, problem = load_problem(CONFIGS / "optimal_speed_continuation.yaml")
    speeds = problem.continuation_values
    runs = continuation(cfg, problem, problem.continuation_key, speeds)
    assert len(runs) >= 10 and all(r.ok for r in runs)
    endings = {r.config.touchdown.speed: r.summary["ending"] for r in runs}
    assert endings[9.0] == "tendon_slack" and endings[4.0] == "knee_extension"
    alpha4 = next(r for r in runs if r.config.touchdown.speed == 4.0).summary["decision"][ALPHA]
    assert alpha4 == pytest.approx(78.0, abs=1.0)  # MODEL.md: at 4 m/s near alpha0 = 78 deg
    sweep = run_study(cfg, Study("grid", Axis(ALPHA, tuple(np.arange(60.0, 89.01, 0.5))),
                                 Axis("touchdown.speed", tuple(speeds))))
    for r, entry in zip(runs, sweep.alpha_opt, strict=True):
        # knee-extension optima (v0 <= 5) sit on a very flat ridge: at 3 m/s IDAS puts 85.1 and
        # 85.4 deg within 5e-5 of each other, so their angle is held to 0.5 deg, the rest to 0.2 deg
        tol = 0.5 if r.summary["ending"] == "knee_extension" else 0.2
        assert r.summary["decision"][ALPHA] == pytest.approx(entry["alpha_opt"], abs=tol)
        assert r.summary["resimulated_distance"] == pytest.approx(entry["distance"], rel=1e-3)


def test_a_muscle_design_decision_stops_where_the_tendon_strain_limit_binds(tmp_path):
    """R_A free at alpha0 = 60 deg: a thinner tendon (larger R_A) jumps further, so the optimum is
    where the tendon strain reaches its limit; IDAS locates that R_A independently by bisection."""
    path = tmp_path / "ra.yaml"
    path.write_text("touchdown: {speed: 9.0, vertical_speed: 0.0, angle_of_attack: 60}\noptimize:\n"
                    "  decision:\n    muscle.area_ratio: {min: 40, max: 400, guess: 80}\n"
                    "  max_tendon_strain: 0.05\n  refine_check: false\n")
    cfg, problem = load_problem(path)
    res = optimize(cfg, problem)
    assert res.ok
    ra = res.summary["decision"]["muscle.area_ratio"]

    def strain(x):
        return simulate(cfg.replace(**{"muscle.area_ratio": x})).summary["max_tendon_strain"]

    lo, hi = 40.0, 400.0
    while hi - lo > 0.05:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if strain(mid) < 0.05 else (lo, mid)
    assert ra == pytest.approx(0.5 * (lo + hi), abs=0.5)
    d = [simulate(cfg.replace(**{"muscle.area_ratio": x})).summary["distance"] for x in (ra - 5, ra)]
    assert d[1] > d[0]  # the limit, not a maximum of the distance, stops the design


def test_sweep_guess_starts_near_the_optimum_within_the_limits():
    from longjump_ocp.ocp import sweep_start

    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml")
    start = sweep_start(cfg, problem, 15)
    assert abs(start[ALPHA] - 66.8) < 0.5 * (problem.decisions[0].upper - problem.decisions[0].lower) / 16
    limited = dataclasses.replace(problem, decisions=(dataclasses.replace(
        problem.decisions[0], lower=40.0, upper=89.0),), max_tendon_strain=0.045)
    s = sweep_start(cfg, limited, 15)
    assert simulate(cfg.replace(**s)).summary["max_tendon_strain"] <= 0.045 + 1e-3


def test_every_control_gets_its_own_bounds_in_the_nlp():
    # two controls with different ranges; read back through unpack, the other reader of the layout
    from longjump_ocp.config import load_config
    from longjump_ocp.ocp import nlp_bounds, problem_solvers

    cfg = load_config(None, {"activation.dynamics": True})
    problem = parse_problem({"decision": {"touchdown.angle_of_attack": {"min": 55, "max": 75}},
                             "controls": {"activation.excitation": {"min": 0.2, "max": 1.0},
                                          "muscle.max_stress": {"min": 2.0e5, "max": 4.0e5}},
                             "intervals": 6}, cfg)
    tr = problem_solvers(cfg, problem, "tendon_slack")[0]
    lbw, ubw, _, _ = nlp_bounds(tr, cfg, problem)
    lo, hi = tr.unpack(lbw)["controls"], tr.unpack(ubw)["controls"]
    assert np.all(lo["activation.excitation"] == 0.2) and np.all(hi["activation.excitation"] == 1.0)
    assert np.all(lo["muscle.max_stress"] == 2.0e5) and np.all(hi["muscle.max_stress"] == 4.0e5)
