"""The pieces of the fast batch kernel, each against an independent evaluation: the power rewrite
against CasADi's own ``pow`` and numpy, the buffer calls against CasADi's own calls, the compiled
touch-down Newton iteration against the model's rootfinder, the state handed from step to step
(first same as last) against the model's mechanics evaluated afresh, and the kernel as a whole
against IDAS on the Fig. 5 plane."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from longjump_ocp import batch, load_config, simulate
from longjump_ocp.batch import BatchEngine, _evaluate, cheap_powers, run_checked
from longjump_ocp.config import PARAM_KEYS

BASE = load_config(None, ["touchdown.vertical_speed=0", "smoothing.exact=true"])


@pytest.fixture(scope="module")
def engine():
    return BatchEngine.for_config(BASE)


def _ops(f: ca.Function) -> set:
    return {f.instruction_id(k) for k in range(f.n_instructions())}


def test_powers_with_a_variable_exponent_become_exp_log_with_the_same_values_and_slopes():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    expr = ca.vertcat(ca.fmax(x, 1e-200) ** y * ca.sin(x), x ** 2.5 + y, ca.if_else(x > 1, x ** y, -x))
    f = ca.Function("f", [x, y], [expr, ca.jacobian(expr, x)])
    rewritten = cheap_powers(ca.Function("g", [x, y], [expr]))(x, y)
    g = ca.Function("g", [x, y], [rewritten, ca.jacobian(rewritten, x)])
    assert ca.OP_POW not in _ops(g) and ca.OP_CONSTPOW in _ops(g)  # x^2.5 is left as it is
    rng = np.random.default_rng(3)
    for xv, yv in zip(rng.uniform(1e-3, 3, 40), rng.uniform(1.1, 4, 40), strict=True):
        (v1, j1), (v2, j2) = [[np.asarray(a).ravel() for a in h(xv, yv)] for h in (f, g)]
        np.testing.assert_allclose(v2, v1, rtol=1e-13, atol=0)
        np.testing.assert_allclose(j2, j1, rtol=1e-12, atol=0)
        assert v2[0] == pytest.approx(xv ** yv * np.sin(xv), rel=1e-13)  # numpy's power
    # the floored base of the elastic laws: (1e-200)^y underflows to 0 both ways
    floor = ca.Function("floor", [x, y], [ca.fmax(x, 1e-200) ** y])
    assert float(cheap_powers(floor)(0.0, 2.0)) == 0.0 == float(floor(0.0, 2.0))


def test_the_kernel_step_evaluates_no_general_power(engine):
    assert ca.OP_POW not in _ops(engine._step_sx)
    assert ca.OP_POW in _ops(engine.model.dae_function)  # the model's own laws do (c2 is a parameter)


@pytest.mark.parametrize("n", [1, 5])
def test_buffer_calls_give_casadi_s_own_results(n):
    s, c = ca.SX.sym("s", 3), ca.SX.sym("c", 2)
    f = ca.Function("f", [s, c], [ca.vertcat(s[0] * c[0], s[1] + c[1], s[2] ** 2, s[0] - s[2])])
    rng = np.random.default_rng(n)
    S = rng.normal(size=(3, 2 * n))[:, ::2]  # not contiguous
    C = rng.normal(size=2)  # the same for every jump
    want = np.asarray(f.map(n)(S, np.tile(C[:, None], (1, n)))) if n > 1 else np.asarray(f(S, C))
    got = _evaluate(f, S, C)
    assert got.shape == (4, n)
    np.testing.assert_array_equal(got, want)


def _designs(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cfgs = [BASE.replace(**{"touchdown.angle_of_attack": float(a), "touchdown.speed": float(v),
                            "muscle.area_ratio": float(r), "muscle.fibre_length_ratio": float(q)})
            for a, v, r, q in zip(rng.uniform(50, 85, n), rng.uniform(3, 12, n), rng.uniform(30, 300, n),
                                  rng.uniform(0.05, 0.4, n), strict=True)]
    return np.array([c.vector() for c in cfgs]).T


def test_touchdown_unknowns_are_the_rootfinder_s(engine, monkeypatch):
    P = _designs(12, 1)
    fast = engine.initial_states(P)
    m = engine.model
    for j in range(P.shape[1]):
        x0, z_guess = m.initial(P[:, j])
        z = float(m.consistent_z(z_guess, x0, P[:, j]))
        assert fast[engine.iz, j] == pytest.approx(z, rel=1e-12, abs=1e-12)
    # where the Newton iteration is not trusted, the rootfinder answers: the same states
    monkeypatch.setattr(batch, "TOUCHDOWN_TOL", -1.0)
    np.testing.assert_allclose(engine.initial_states(P), fast, rtol=1e-12, atol=1e-12)


def test_each_step_hands_on_the_mechanics_at_its_end(engine):
    """First same as last: the explicit derivative carried in the state is the model's mechanics
    at the state, evaluated afresh, at touch-down and wherever a jump stands or froze."""
    P = _designs(8, 2)
    S = engine.initial_states(P)
    C = np.array([engine.h, *engine.model.event_floors(BASE.simulation)])
    for _ in range(4):
        for j in range(P.shape[1]):
            g = np.asarray(engine.mechanics(S[batch._X:engine.iz, j], S[engine.iz:engine.ig, j],
                                            P[:, j])).ravel()
            np.testing.assert_array_equal(S[engine.ig:engine.im, j], g)
        S = _evaluate(engine._chunk, S, P, C)


def test_a_jump_is_the_same_alone_or_among_jumps_that_end_at_other_times(engine):
    """Ended jumps skip their steps (a branch in the compiled chunk): a jump's numbers do not
    depend on when its neighbours end."""
    P = _designs(6, 4)
    P[PARAM_KEYS.index("touchdown.speed"), 0] = 3.0  # long contact
    P[PARAM_KEYS.index("touchdown.speed"), 1] = 12.0  # short
    together = engine.run(P, t_max=0.5, min_knee_angle=30.0)
    for j in (0, 1, 5):
        alone = engine.run(P[:, [j]], t_max=0.5, min_knee_angle=30.0)
        for key in ("distance", "contact_time", "energy_error", "local_error", "status"):
            a, b = alone[key][0], together[key][j]
            assert a == b or (np.isnan(a) and np.isnan(b)), (key, j)


def test_checked_distances_on_the_fig5_plane_agree_with_idas():
    """The kernel as a whole, where the paper's studies run: the checked distance within 5e-4 of
    a tight IDAS run (relative to max(|d|, 1 m)), and within 2.5e-4 at the median (the scheme is
    second order at h = 1 ms; measured ~1e-4 typical, ~3e-4 at most)."""
    rng = np.random.default_rng(11)
    cfgs = [BASE.replace(**{"touchdown.angle_of_attack": float(a), "touchdown.speed": float(v)})
            for a, v in zip(rng.uniform(55, 80, 14), rng.uniform(4, 12, 14), strict=True)]
    P = np.array([c.vector() for c in cfgs]).T
    out = run_checked(BASE, P)
    tight = {"simulation.rtol": 1e-9, "simulation.atol": 1e-11}
    ref = np.array([simulate(c.replace(**tight)).summary["distance"] for c in cfgs])
    err = np.abs(out["distance"] - ref) / np.maximum(np.abs(ref), 1.0)
    assert np.all(err < 5e-4), err
    assert np.median(err) < 2.5e-4, err
