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
    solver_module._solvers.cache_clear()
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
    assert s["refinement_iterations"] < 20
    assert s["phases"]["refinement"] > 0 and s["phases"]["ipopt"] > 0


@pytest.fixture(scope="module")
def design():
    cfg, problem = load_problem(CONFIGS / "optimal_design.yaml")
    return cfg, problem, optimize(cfg, problem.with_settings(refine_check=False))


def test_the_design_optimum_is_the_one_found_before_in_far_fewer_iterations(design):
    _, problem, res = design
    assert problem.settings.hessian == "limited-memory"
    assert res.ok and res.summary["iterations"] < 100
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
