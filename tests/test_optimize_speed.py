"""The fast paths of the collocation give the answers of the slow ones: the expanded (SX) interval
equations the same NLP as MX, a reused NLP re-solved at other parameters the answer of a fresh
build, the 2N check warm-started from the coarse optimum a converged refinement, and the muscle
design problem with the quasi-Newton Hessian (< 100 iterations) the optimum the exact Hessian
found in 454 iterations, which IDAS perturbations of each decision cannot improve."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from longjump_ocp import simulate
from longjump_ocp.ocp import load_problem, optimize, problem_solvers
from longjump_ocp.ocp import nlp as nlp_module
from longjump_ocp.ocp import solver as solver_module

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
ALPHA = "touchdown.angle_of_attack"
RA, RL = "muscle.area_ratio", "muscle.fibre_length_ratio"
#: The design optimum of configs/optimal_design.yaml as solved before the fast paths (MX, exact
#: Hessian, 454 IPOPT iterations): distance [m], alpha0 [deg], R_A, R_l.
DESIGN_BEFORE = {"distance": 8.921992172761316, ALPHA: 50.87871934720265, RA: 277.70972905697886, RL: 0.05}


def _single(problem, **changes):
    return problem.with_settings(multistart=(), refine_check=False, **changes)


@pytest.fixture(scope="module")
def technique():
    return load_problem(CONFIGS / "optimal_technique.yaml")


def test_expanded_intervals_evaluate_the_same_nlp_as_mx(technique):
    cfg, problem = technique
    p = np.asarray(cfg.vector())
    out = []
    for expand in (False, True):
        tr = problem_solvers(cfg, _single(problem, expand=expand), "tendon_slack", 6)[0]
        w = 0.5 + 0.1 * np.sin(np.arange(tr.layout.nw))
        f = ca.Function("f", [tr.w, tr.p_nlp],
                        [tr.g, ca.jacobian(tr.g, tr.w), ca.gradient(tr.distance, tr.w)])
        out.append([np.asarray(ca.DM(v).full()) for v in f(w, p)])
    for mx, sx in zip(*out, strict=True):
        assert np.allclose(sx, mx, rtol=1e-12, atol=1e-12)


def test_expanded_nlp_finds_the_mx_optimum(technique):
    cfg, problem = technique
    mx = optimize(cfg, _single(problem, expand=False))
    sx = optimize(cfg, _single(problem, expand=True))
    assert mx.ok and sx.ok
    assert sx.distance == pytest.approx(mx.distance, rel=1e-9)
    assert sx.decision[ALPHA] == pytest.approx(mx.decision[ALPHA], abs=1e-5)


def test_a_reused_nlp_resolved_at_other_parameters_gives_the_fresh_answer(technique):
    cfg, problem = technique
    single = _single(problem)
    optimize(cfg, single)  # builds the NLP at v0 = 9 m/s
    slow = cfg.replace(**{"touchdown.speed": 7.0})
    reused = optimize(slow, single)
    nlp_module._nlp.cache_clear()
    fresh = optimize(slow, single)
    assert reused.ok and fresh.ok
    assert reused.distance == pytest.approx(fresh.distance, rel=1e-9)
    assert reused.decision[ALPHA] == pytest.approx(fresh.decision[ALPHA], abs=1e-6)
    assert reused.distance < 0.9 * optimize(cfg, single).distance  # another parameter, another answer


def test_the_refinement_from_the_coarse_optimum_converges_near_it(technique):
    cfg, problem = technique
    res = optimize(cfg, problem.with_settings(multistart=()))
    s = res.summary
    assert s["refinement_status"] == "Solve_Succeeded"
    assert abs(s["refinement_change"]) < 1e-4
    assert s["refined_decision"][ALPHA] == pytest.approx(s["decision"][ALPHA], abs=0.05)
    assert s["phases"]["refinement"] > 0 and s["phases"]["ipopt"] > 0


@pytest.fixture(scope="module")
def design():
    cfg, problem = load_problem(CONFIGS / "optimal_design.yaml")
    return cfg, problem, optimize(cfg, problem.with_settings(refine_check=False))


def test_the_design_optimum_is_the_one_found_before_in_far_fewer_iterations(design):
    _, problem, res = design
    assert problem.settings.hessian == "limited-memory"
    assert res.ok
    # the same optimum: on the flat alpha0-R_A ridge the tolerance 1e-8 leaves R_A within ~0.2
    assert res.distance == pytest.approx(DESIGN_BEFORE["distance"], rel=2e-7)
    assert res.decision[ALPHA] == pytest.approx(DESIGN_BEFORE[ALPHA], abs=0.02)
    assert res.decision[RA] == pytest.approx(DESIGN_BEFORE[RA], abs=0.5)
    assert res.decision[RL] == pytest.approx(DESIGN_BEFORE[RL], abs=1e-6)


def _on_the_strain_limit(cfg, limit, lo, hi):
    """R_A in [lo, hi] at which the IDAS jump of ``cfg`` reaches the tendon strain ``limit``
    (bisection; the strain grows with R_A, a thinner tendon), and its distance."""
    def strain(ra):
        return simulate(cfg.replace(**{RA: ra})).summary["max_tendon_strain"]

    assert strain(lo) < limit < strain(hi)
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if strain(mid) < limit else (lo, mid)
    return lo, simulate(cfg.replace(**{RA: lo})).summary["distance"]


def test_no_idas_perturbation_of_a_design_decision_improves_the_distance(design):
    """Independent check on IDAS. The optimum sits on the tendon strain limit (8 %) with R_l at its
    lower bound: a thinner tendon (larger R_A) breaks the limit, a thicker one jumps shorter, and
    moving alpha0 or R_l while R_A follows the limit (bisection on IDAS) jumps no further, beyond
    the size of the collocation error (1e-5 of the distance)."""
    cfg, problem, res = design
    at = cfg.replace(**res.decision)
    base = simulate(at).summary
    assert base["distance"] == pytest.approx(res.distance, rel=1e-5)
    assert base["max_tendon_strain"] == pytest.approx(problem.max_tendon_strain, abs=2e-4)  # active
    ra = res.decision[RA]
    assert simulate(at.replace(**{RA: ra + 5})).summary["max_tendon_strain"] > problem.max_tendon_strain
    assert simulate(at.replace(**{RA: ra - 5})).summary["distance"] < base["distance"]
    for key, x in ((ALPHA, res.decision[ALPHA] - 0.3), (ALPHA, res.decision[ALPHA] + 0.3),
                   (RL, res.decision[RL] + 0.005)):
        moved = at.replace(**{key: x})
        _, d = _on_the_strain_limit(moved, problem.max_tendon_strain, ra - 60, ra + 60)
        assert d <= base["distance"] * (1 + 1e-5), (key, x, d, base["distance"])


# ----------------------------------------------------------------- one free solve first (fast_start)

def _both_ways(cfg, problem):
    """The optimum with fast_start off and on (one start, no 2N check), what the fast one logged about
    its one solve, and every line it logged."""
    msgs = []
    tr = optimize(cfg, _single(problem, fast_start=False))
    one = optimize(cfg, _single(problem, fast_start=True), progress=lambda d, t, m: msgs.append(m))
    _both_ways.logged = msgs
    return tr, one, [m for m in msgs if "one solve" in m]


@pytest.mark.parametrize("name, overrides", [("optimal_technique", None), ("technique_and_knee", None),
                                             ("optimal_technique", ["model=spring_mass"])],
                         ids=["technique", "technique_and_knee", "spring_mass"])
def test_one_free_solve_finds_the_trust_region_optimum(name, overrides):
    cfg, problem = load_problem(CONFIGS / f"{name}.yaml", overrides)
    tr, one, msgs = _both_ways(cfg, problem)
    assert tr.ok and one.ok
    assert msgs and msgs[0].startswith("start 1: one solve: Solve_Succeeded")  # the fast path was taken
    assert one.distance == pytest.approx(tr.distance, abs=1e-7)
    for key, value in tr.decision.items():
        assert one.decision[key] == pytest.approx(value, abs=1e-6)
    # the one solve is the answer: no square problem, no trust-region round after it (how many
    # iterations either path takes depends on the BLAS build and the processor; the benchmark counts)
    assert not [m for m in _both_ways.logged if "round " in m or "square problem" in m]


def test_a_one_solve_optimum_in_another_basin_falls_back_to_the_trust_region(technique, monkeypatch):
    # a one solve that converges to an optimum shorter than the guess's own jump, as IPOPT's default
    # barrier start did in the peer benchmark (the local optimum near 24 deg, 6.29 m): here IPOPT's
    # real solve of the same NLP at v0 = 7 m/s, a converged optimum 1.5 m shorter than the guess
    cfg, problem = technique
    real, slower = solver_module.fast_solver, np.append(cfg.replace(**{"touchdown.speed": 7.0}).vector(), 1.0)

    class OtherBasin:
        def __init__(self, *args):
            self.solver = real(*args)

        def __call__(self, **kw):
            self.result = self.solver(**{**kw, "p": slower})
            return self.result

        def stats(self):
            return self.solver.stats()

    made = []
    monkeypatch.setattr(solver_module, "fast_solver", lambda *a: made.append(OtherBasin(*a)) or made[-1])
    tr, one, msgs = _both_ways(cfg, problem)
    guess = simulate(cfg.replace(**{ALPHA: problem.decisions[0].guess})).summary["distance"]
    assert made[0].stats()["success"] and -float(made[0].result["f"]) < guess - 0.1
    assert msgs and "not taken" in msgs[0] and "below the guess" in msgs[0]
    assert one.ok and one.distance == pytest.approx(tr.distance, abs=1e-9)
    assert one.decision[ALPHA] == pytest.approx(tr.decision[ALPHA], abs=1e-7) and one.decision[ALPHA] > 60


def test_a_failed_one_solve_never_becomes_the_answer(technique, monkeypatch):
    cfg, problem = technique
    monkeypatch.setattr(solver_module, "FAST_START", {"mu_init": 1e-3, "max_iter": 3})
    tr, one, msgs = _both_ways(cfg, problem)
    assert msgs and "not taken (IPOPT: Maximum_Iterations_Exceeded)" in msgs[0]
    assert one.ok and one.distance == pytest.approx(tr.distance, abs=1e-9)
    assert one.decision[ALPHA] == pytest.approx(tr.decision[ALPHA], abs=1e-7)
    assert one.summary["iterations"] == tr.summary["iterations"] + 3  # the failed solve is counted


def test_the_distance_guard_refuses_an_answer_shorter_than_the_guess():
    ok, failed = {"success": True}, {"success": False, "return_status": "Maximum_Iterations_Exceeded"}
    assert solver_module._fast_rejected(ok, 6.69, 6.60, 0.005) is None
    assert solver_module._fast_rejected(ok, 6.59, 6.60, 0.005) is None  # within the tolerance
    assert "below the guess" in solver_module._fast_rejected(ok, 6.29, 6.60, 0.005)
    assert "no forward distance" in solver_module._fast_rejected(ok, 6.69, None, 0.005)
    assert "Maximum_Iterations" in solver_module._fast_rejected(failed, 6.69, 6.60, 0.005)


def test_the_bound_guard_refuses_a_jump_to_the_bound_the_distance_falls_towards():
    s0 = np.array([0.5, 0.3, 0.0])
    new = np.array([1.0, 0.0, 0.0])  # decision 0 onto its upper bound, 1 onto its lower, 2 stays
    landed = solver_module._new_bounds(s0, new)
    assert list(landed) == [1, -1, 0]
    th = slice(0, 3)
    ok = {"success": True}

    def square(slope):  # the square problem's multipliers of the fixed decisions: d distance / d s
        return {"lam_x": np.array(slope)}, ok

    assert solver_module._bound_rejected(square([2.0, -1.0, 5.0]), th, new, landed) is None
    assert "decision 0" in solver_module._bound_rejected(square([-2.0, -1.0, 5.0]), th, new, landed)
    assert "decision 1" in solver_module._bound_rejected(square([2.0, 1.0, 5.0]), th, new, landed)
    assert "square problem" in solver_module._bound_rejected(({}, {"success": False, "return_status": "x"}),
                                                             th, new, landed)


def test_the_square_problem_multiplier_is_the_slope_of_the_distance(technique):
    """The sign the bound guard reads: the square problem's multiplier of the fixed alpha0 against a
    finite difference of the square problem's distance (the trajectory feasible at each alpha0)."""
    cfg, problem = technique
    single = _single(problem)
    tr, cold, _ = problem_solvers(cfg, single, "tendon_slack")
    lbw, ubw, lbg, ubg = solver_module.nlp_bounds(tr, cfg, single)
    th, p = tr.layout.w["theta"], np.append(cfg.vector(), 1.0)  # (the model parameters, weight 1)

    def square(alpha):
        sim = simulate(cfg.replace(**{ALPHA: alpha}))
        w0 = tr.guess_from([alpha], sim.summary["contact_time"], sim.series,
                           tr.model.algebraic_series(sim.series, cfg))
        lo, hi = lbw.copy(), ubw.copy()
        lo[th] = hi[th] = tr.scaled(np.array([alpha]))
        r = cold(x0=w0, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg, p=p)
        assert cold.stats()["success"]
        return -float(r["f"]), float(np.asarray(r["lam_x"]).ravel()[th][0])

    for alpha in (55.0, 75.0):  # below and above alpha_opt (66.8 deg)
        h = 1e-3
        slope = (square(alpha + h)[0] - square(alpha - h)[0]) / (2 * h) * (problem.decisions[0].upper
                                                                           - problem.decisions[0].lower)
        lam = square(alpha)[1]
        assert np.sign(lam) == np.sign(slope) == (1 if alpha < 66.8 else -1)
        assert lam == pytest.approx(slope, rel=1e-3)


def test_the_optimisation_page_names_the_configs_that_solve_once_first():
    """docs/optimisation.md says which shipped configs set fast_start (the default is off)."""
    from longjump_ocp.ocp.settings import Settings

    assert Settings().fast_start is False
    page = (CONFIGS.parent / "docs" / "optimisation.md").read_text()
    said = page[page.index("is therefore off by default and on in"):].split("Where it loses")[0]
    named = {n for n in (p.stem for p in CONFIGS.glob("*.yaml")) if f"configs/{n}.yaml" in said}
    on = set()
    for path in CONFIGS.glob("*.yaml"):
        try:
            _, problem = load_problem(path)
        except Exception:  # not an optimisation config
            continue
        if problem.settings.fast_start:
            on.add(path.stem)
    assert on and named == on


def test_the_key_reference_states_the_one_solve_barrier_the_solver_uses():
    import re

    from longjump_ocp.ocp.settings import ENTRIES

    said = re.search(r"barrier from ([\d.e+-]+)\)", ENTRIES["fast_start"].doc)
    assert said and float(said.group(1)) == solver_module.FAST_START["mu_init"]
