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
                    "plausibility: {constrain: false}\n"  # (the PE of this reading outgrows the limits)
                    "optimize:\n  decision:\n    touchdown.angle_of_attack: {min: 50, max: 75, guess: 68}\n"
                    "  multistart: [{touchdown.angle_of_attack: 55}]\n  refine_check: false\n"
                    "  global_points: 0\n")  # (the multistart alone; the global check would add starts)
    cfg, problem = load_problem(path)
    res = optimize(cfg, problem)
    found = sorted(a.decision[ALPHA] for a in res.attempts if a.success)
    assert len(found) == 2 and found[1] - found[0] > 5
    assert res.summary["decision"][ALPHA] == pytest.approx(found[0], abs=1e-6)  # lower angle: further
    assert res.summary["distance"] == max(a.distance for a in res.attempts if a.success)
    scan = {a: simulate(cfg.replace(**{ALPHA: a})).summary["distance"] for a in (found[0], found[1])}
    assert scan[found[0]] > scan[found[1]]


@pytest.mark.slow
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


# --------------------------------------------------------------------------- the layout

def _all_indices(blocks: dict) -> np.ndarray:
    return np.sort(np.concatenate([np.ravel(v) for v in blocks.values()]))


@pytest.mark.parametrize("n_u, d, n_x", [(0, 3, 5), (1, 3, 6), (2, 1, 6), (2, 3, 5), (0, 1, 5)])
def test_the_layout_blocks_are_disjoint_and_tile_w_and_g(n_u, d, n_x):
    from longjump_ocp.ocp import Layout

    N, n_theta = 4, 2
    lay = Layout(n_theta, n_u, N, d, n_x, 1, 4)
    for blocks, n in ((lay.w, lay.nw), (lay.g, lay.ng)):
        assert np.array_equal(_all_indices(blocks), np.arange(n))  # disjoint and nothing left out
    assert lay.nw == n_theta + 1 + N * n_u + N * (n_x + d * (n_x + 1)) + n_x
    assert lay.ng == n_x + N * (d * (n_x + 1 + 4) + n_x) + 1
    assert lay.w["Xc"].shape == (N, d, n_x) and lay.w["controls"].shape == (N, n_u)
    assert lay.g["path"].shape == (N, d, 4) and lay.w["XN"].shape == (n_x,)


@pytest.mark.parametrize("overrides, controls, degree", [
    ({}, {}, 3),
    ({"activation.dynamics": True}, {"activation.excitation": {"min": 0.2, "max": 1.0}}, 1),
    ({"activation.dynamics": True}, {"activation.excitation": {"min": 0.2, "max": 1.0},
                                     "muscle.max_stress": {"min": 2.0e5, "max": 4.0e5}}, 3),
])
def test_the_nlp_is_laid_out_as_its_layout_says(overrides, controls, degree):
    """The transcription's w and g have the layout's sizes, and the blocks of g read through the
    layout are what they are named: the touch-down residual X_0 - x0(p), the ending's event at X_N,
    the path constraints at a collocation point, the continuity at an interval's end."""
    import casadi as ca

    from longjump_ocp.config import PARAM_KEYS, load_config
    from longjump_ocp.model import EVENT_NAMES
    from longjump_ocp.ocp import nlp_bounds, problem_solvers

    cfg = load_config(None, overrides)
    problem = parse_problem({"decision": {ALPHA: {"min": 55, "max": 75}}, "controls": controls,
                             "intervals": 5, "degree": degree}, cfg)
    tr = problem_solvers(cfg, problem, "tendon_slack")[0]
    lay = tr.layout
    assert tr.w.shape[0] == lay.nw and tr.g.shape[0] == lay.ng
    sim = simulate(cfg)
    w = tr.guess_from([cfg.get(ALPHA)], sim.summary["contact_time"], sim.series,
                      [np.linspace(0.1, 0.9, len(sim.series["t"]))], [c.guess for c in problem.controls])
    w = w + 1e-3 * np.sin(np.arange(lay.nw))  # off the guess: every residual is nonzero
    p = np.asarray(cfg.vector())
    g = np.asarray(ca.Function("g", [tr.w, tr.p_nlp], [tr.g])(w, p)).ravel()
    model = tr.model
    p_theta = p.copy()
    p_theta[PARAM_KEYS.index(ALPHA)] = tr.unscaled(w[lay.w["theta"]])[0]
    x0 = np.asarray(model.initial(p_theta)[0]).ravel()
    assert np.allclose(g[lay.g["initial"]], w[lay.w["X"][0]] - x0, atol=1e-12)
    ev = np.asarray(model.events(w[lay.w["XN"]], 0, p_theta)).ravel()
    assert g[lay.g["ending"]][0] == pytest.approx(ev[EVENT_NAMES.index("tendon_slack")], abs=1e-12)
    k, j = 2, degree - 1
    p_k = p_theta.copy()
    for c, key in enumerate(problem.control_keys):
        p_k[PARAM_KEYS.index(key)] = w[lay.w["controls"][k, c]]
    ev = np.asarray(model.events(w[lay.w["Xc"][k, j]], w[lay.w["Z"][k, j]], p_k)).ravel()
    assert g[lay.g["path"][k, j, 0]] == pytest.approx(ev[0], abs=1e-12)  # tendon strain
    assert g[lay.g["path"][k, j, 1]] == pytest.approx(ev[1], abs=1e-12)  # knee gap
    _, D, _ = ca.collocation_coeff(ca.collocation_points(degree, "radau"))
    end = np.column_stack([w[lay.w["X"][k]], *w[lay.w["Xc"][k]]]) @ np.asarray(D).ravel()
    assert np.allclose(g[lay.g["continuity"][k]], w[lay.w["X"][k + 1]] - end, atol=1e-12)
    # every bound reads back where it was put, through the layout's reader
    lbw, ubw, lbg, ubg = nlp_bounds(tr, cfg, problem)
    lo, hi = tr.unpack(lbw), tr.unpack(ubw)
    assert np.allclose(tr.scaled(lo["theta"]), 0.0) and np.allclose(tr.scaled(hi["theta"]), 1.0)
    # the contact time within the transcription's range and the plausibility limit on it
    assert (lo["T"], hi["T"]) == (0.005, min(0.6, cfg.plausibility.contact_time))
    for c in problem.controls:
        assert np.all(lo["controls"][c.key] == c.lower) and np.all(hi["controls"][c.key] == c.upper)
    G = cfg.muscle.hill_constant
    f_lo = lo["f_CE"].reshape(5, degree + 1)
    assert np.all(np.isnan(f_lo[:, 0])) and np.allclose(f_lo[:, 1:], -1 / G + 1e-6)
    assert np.all(np.isinf(lo["X"])) and np.all(np.isinf(lo["XN"]))
    assert np.all(lbg[lay.g["path"]][..., 3] == problem.min_fibre_strain)
    assert np.all(ubg[lay.g["collocation"]] == 0) and np.all(lbg[lay.g["continuity"]] == 0)


def test_the_layout_text_in_the_docstring_is_the_layout():
    from longjump_ocp.ocp import Layout, transcription

    text = Layout.describe()
    assert text in transcription.__doc__
    lay = Layout(2, 1, 3, 2, 5, 1, 4)
    for vector, blocks in (("w (decisions):", lay.w), ("g (constraints):", lay.g)):
        part = text.split("g (constraints):")[0 if vector.startswith("w") else 1]
        named = [line.split()[0] for line in part.splitlines() if line.strip()
                 and not line.strip().startswith("for ") and "(" in line]
        named = [n for n in named if n in blocks]
        by_start = sorted(blocks, key=lambda n: np.min(blocks[n]) if blocks[n].size else -1)
        assert named == by_start, vector  # the text lists the blocks in the order they sit in


def test_no_offset_arithmetic_on_the_nlp_vectors_outside_the_layout():
    import re

    root = Path(__file__).resolve().parents[1] / "longjump_ocp"
    readers = [*(root / "ocp").glob("*.py"), root / "sensitivity.py"]  # every reader of the NLP vectors
    pattern = re.compile(r"\b(w|g|lbw|ubw|lbg|ubg|lam_x|lam_g|best\.w)\[[^\]]*(\d|n_th|offset|:)")
    found = [f"{p.name}:{i + 1}: {line.strip()}" for p in readers
             for i, line in enumerate(p.read_text().splitlines()) if pattern.search(line)]
    assert not found, found


# --------------------------------------------------------------------------- round trips

OPTIMIZE_CONFIGS = sorted(p.name for p in CONFIGS.glob("*.yaml") if "\noptimize:" in "\n" + p.read_text())


@pytest.mark.parametrize("name", OPTIMIZE_CONFIGS)
def test_problem_and_settings_round_trip_through_yaml_for_every_shipped_config(name):
    import yaml

    from longjump_ocp.ocp import Settings

    cfg, problem = load_problem(CONFIGS / name)
    text = yaml.safe_dump(problem.to_dict(), sort_keys=False)
    again = parse_problem(yaml.safe_load(text), cfg)
    assert again == problem and again.settings == problem.settings
    assert Settings(**{**problem.settings.to_dict(), "multistart": problem.settings.multistart}) == \
        problem.settings


def test_generated_problems_round_trip_through_yaml():
    import yaml
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from longjump_ocp.config import Config

    cfg = Config()
    keys = {ALPHA: (20.0, 89.0), "touchdown.knee_angle": (120.0, 179.0), "muscle.area_ratio": (40.0, 400.0)}

    @st.composite
    def sections(draw):
        chosen = draw(st.lists(st.sampled_from(sorted(keys)), min_size=1, max_size=3, unique=True))
        dec = {}
        for k in chosen:
            lo, hi = sorted(draw(st.floats(*keys[k])) for _ in range(2))
            if hi - lo < 1e-3:
                hi = lo + 1e-3
            dec[k] = {"min": lo, "max": hi, "guess": draw(st.floats(lo, hi))}
        sec = {"decision": dec, "ending": draw(st.sampled_from(["auto", "tendon_slack", "knee_extension"])),
               "intervals": draw(st.integers(1, 400)), "degree": draw(st.integers(1, 3)),
               "tol": draw(st.floats(1e-12, 1e-3)), "trust_region": draw(st.floats(1e-3, 1.0)),
               "refine_check": draw(st.booleans()), "max_tendon_strain": draw(st.floats(0.01, 10.0)),
               "min_knee_angle": draw(st.one_of(st.none(), st.floats(0.0, 179.0))),
               "multistart": [{chosen[0]: dec[chosen[0]]["min"]}] * draw(st.integers(0, 3))}
        if draw(st.booleans()):
            sec["continuation"] = {"key": "touchdown.speed",
                                   "values": draw(st.lists(st.floats(1.0, 12.0), min_size=1, max_size=5))}
        return sec

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(sections())
    def check(section):
        problem = parse_problem(section, cfg)
        text = yaml.safe_dump(problem.to_dict(), sort_keys=False)
        assert parse_problem(yaml.safe_load(text), cfg) == problem

    check()


def _same_result(a, b):
    assert a.status == b.status and a.problem == b.problem and a.settings == b.settings
    assert a.config == b.config and a.summary == json.loads(json.dumps(b.summary, default=float))
    assert a.decision == b.decision and a.distance == b.distance
    for k in ("w", "lam_x", "lam_g"):
        assert np.array_equal(getattr(a.best, k), getattr(b.best, k))
    assert set(a.collocation) == set(b.collocation) == {"t", "X", "f_CE", "T"}
    for k, v in a.collocation.items():
        assert np.array_equal(v, b.collocation[k], equal_nan=True)
    for k, v in a.trajectory.series.items():
        assert np.array_equal(v, b.trajectory.series[k])
    assert [x.summary() for x in a.attempts] == [json.loads(json.dumps(x.summary(), default=float))
                                                 for x in b.attempts]


def test_an_optimum_saves_and_loads_back_equal(technique, tmp_path):
    from longjump_ocp.ocp import OptimizationResult

    _, _, res = technique
    loaded = OptimizationResult.load(res.save(tmp_path / "opt"))
    _same_result(loaded, res)


def test_a_failed_optimum_saves_and_loads_sealed(technique, tmp_path):
    from longjump_ocp.ocp import OptimizationFailed, OptimizationResult

    cfg, problem, _ = technique
    res = optimize(cfg, problem.with_settings(max_iter=2, multistart=(), refine_check=False))
    loaded = OptimizationResult.load(res.save(tmp_path / "failed"))
    for r in (res, loaded):
        assert r.status == "failed" and not r.ok and r.best is None and r.trajectory is None
        for name in ("decision", "distance"):
            with pytest.raises(OptimizationFailed, match="optimisation failed: no optimum .*Maximum_Iter"):
                getattr(r, name)
    assert loaded.problem == res.problem and loaded.summary["reason"] == res.summary["reason"]


def test_a_tampered_optimum_folder_is_refused(technique, tmp_path):
    from longjump_ocp.folders import ResultFolderError
    from longjump_ocp.ocp import OptimizationResult

    _, _, res = technique
    folder = res.save(tmp_path / "opt")
    text = (folder / "config.yaml").read_text()
    (folder / "config.yaml").write_text(text.replace("guess: 62.0", "guess: 63.0"))
    with pytest.raises(ResultFolderError, match="config.yaml"):
        OptimizationResult.load(folder)


def test_an_optimum_folder_re_runs_to_the_same_optimum(tmp_path, capsys):
    """``longjump-ocp optimize RESULT/config.yaml`` solves the same problem again: same decision and
    distance (a small mesh so that it is quick)."""
    from longjump_ocp.ocp import OptimizationResult

    path = tmp_path / "small.yaml"
    text = (CONFIGS / "optimal_technique.yaml").read_text().replace("intervals: 40", "intervals: 16")
    path.write_text(text + "  refine_check: false\n")
    assert main(["optimize", str(path), "--json", "--out", str(tmp_path / "a")]) == 0
    first = json.loads(capsys.readouterr().out)
    rerun = tmp_path / "a" / "config.yaml"
    assert main(["optimize", str(rerun), "--json", "--out", str(tmp_path / "b")]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["decision"][ALPHA] == pytest.approx(first["decision"][ALPHA], abs=1e-6)
    assert again["distance"] == pytest.approx(first["distance"], abs=1e-6)
    a, b = OptimizationResult.load(tmp_path / "a"), OptimizationResult.load(tmp_path / "b")
    assert a.problem == b.problem and a.problem.settings.intervals == 16


def test_sensitivities_of_a_loaded_optimum_equal_those_of_the_solved_one(technique, tmp_path):
    from longjump_ocp.ocp import OptimizationResult
    from longjump_ocp.sensitivity import optimum_sensitivities

    cfg, problem, res = technique
    loaded = OptimizationResult.load(res.save(tmp_path / "opt"))
    a, b = optimum_sensitivities(cfg, problem, res), optimum_sensitivities(cfg, loaded.problem, loaded)
    assert a == b


def test_the_layout_in_the_docs_is_the_layout():
    """docs/architecture.md shows the NLP layout; it must be the one the code builds."""
    import textwrap

    from longjump_ocp.ocp.transcription import Layout

    docs = (Path(__file__).parent.parent / "docs" / "architecture.md").read_text()
    assert textwrap.dedent(Layout.describe()) in docs


def test_a_stored_solution_that_does_not_fit_the_nlp_is_refused_with_a_reason(technique, tmp_path):
    """Was (found with a folder saved before a path constraint was added): sensitivities of such an
    optimum failed with a raw CasADi shape error."""
    import dataclasses

    from longjump_ocp.ocp import OptimizationFailed, OptimizationResult
    from longjump_ocp.sensitivity import optimum_sensitivities

    cfg, problem, res = technique
    loaded = OptimizationResult.load(res.save(tmp_path / "opt"))
    loaded.best = dataclasses.replace(loaded.best, lam_g=loaded.best.lam_g[:-7])
    with pytest.raises(OptimizationFailed, match="does not fit the NLP"):
        optimum_sensitivities(cfg, loaded.problem, loaded)


def test_a_start_that_ends_by_knee_extension_is_not_left_on_the_boundary_between_endings():
    """Was: from a steep guess (78 deg, whose simulation ends by full knee extension) ``ending: auto``
    fixed that ending, and IPOPT converged where the tendon would go slack first (74.57 deg,
    6.116 m), reported optimal although 0.35 deg lower jumps 43 mm further. Truth: IDAS jumps on
    either side of that corner, and the optimum from the usual start."""
    from longjump_ocp.ocp.solver import Run, boundary_endings, solve_start

    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml")
    steep = problem.with_settings(multistart=(), refine_check=False)
    run = Run.of(cfg, steep)
    corner = solve_start(run, run.guess_of([{ALPHA: 78.0}]))
    assert corner.success and corner.ending == "knee_extension"
    assert boundary_endings(run, corner) == ["tendon_slack"]
    a = corner.decision[ALPHA]
    d = {da: simulate(cfg.replace(**{ALPHA: a + da})).summary["distance"] for da in (-0.35, 0.0)}
    assert d[-0.35] > d[0.0] + 0.01  # the corner is not a maximum of the jump
    res = optimize(cfg, steep.with_guess({ALPHA: 78.0}))
    usual = optimize(cfg, steep)
    assert res.status == "optimal" and res.summary["ending"] == "tendon_slack"
    assert res.decision[ALPHA] == pytest.approx(usual.decision[ALPHA], abs=1e-5)
    assert boundary_endings(run, usual.best) == []


# --- the exact check of an optimum: IDAS on the exact piecewise laws at its decisions
def _kernel_exact(cfg) -> float:
    """The distance of ``cfg``'s jump by the batch kernel on the exact laws at a fine step (0.02 ms):
    an integrator independent of IDAS, within ~5e-7 m of it on these jumps."""
    from longjump_ocp.batch import run_checked

    fine = cfg.replace(**{"smoothing.exact": True, "batch.step": 2e-5})
    out = run_checked(fine, np.asarray(fine.vector(), dtype=float)[:, None])
    return float(out["distance"][0])


def test_the_default_optimum_is_confirmed_by_the_exact_laws(technique):
    _, _, res = technique
    s = res.summary
    assert res.ok and s["smoothing_check"] == "agrees"
    assert s["exact_distance"] == pytest.approx(_kernel_exact(res.config), abs=1e-5)
    assert s["smoothing_error"] == pytest.approx(s["resimulated_distance"] - s["exact_distance"], rel=1e-12)
    assert abs(s["smoothing_error"]) < res.config.smoothing.tolerance  # 8e-6 m measured


def test_an_optimum_of_wide_smoothing_is_inexact_kept_and_exits_3(tmp_path, capsys):
    # was: "optimal" at 6.704 m where the exact laws give 6.698 m at the same angle (strain width 3e-3)
    from longjump_ocp.ocp import OptimizationResult

    path = tmp_path / "small.yaml"
    text = (CONFIGS / "optimal_technique.yaml").read_text().replace("intervals: 40", "intervals: 16")
    path.write_text(text + "  refine_check: false\nsmoothing: {strain_width: 3.0e-3}\n")
    out = tmp_path / "wide"
    assert main(["optimize", str(path), "--out", str(out)]) == 3
    printed = capsys.readouterr().out
    assert printed.startswith("status: inexact") and "distance (IDAS, exact laws)" in printed
    warnings = [line for line in printed.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "beyond smoothing.tolerance = 0.001 m" in warnings[0]
    res = OptimizationResult.load(out)  # kept, with its numbers: not sealed
    s = res.summary
    assert res.status == s["status"] == "inexact" and not res.ok
    assert res.decision[ALPHA] == s["decision"][ALPHA] and res.distance == s["distance"]
    assert s["exact_distance"] == pytest.approx(_kernel_exact(res.config), abs=1e-5)
    assert s["smoothing_error"] > 5e-3 and s["smoothing_check"] == "beyond_tolerance"
    assert "exact piecewise laws do not confirm it" in s["reason"]
    assert res.trajectory.summary["exact_distance"] == s["exact_distance"]

