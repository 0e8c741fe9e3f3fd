"""Derivatives of a jump with respect to every numeric parameter, by algorithmic differentiation.

At a fixed technique. The contact phase is one time-scaled IDAS integration from the touch-down
state x0(p) (with its consistent fibre velocity from the model's rootfinder, itself differentiable)
over the contact time T. Its take-off event g(x(T; p), p) = 0 defines T(p), so by the implicit
function theorem

    dT/dp = -(dg/dp) / (dg/dT),      dy/dp = dy/dp|_T + dy/dT * dT/dp

for every output y (distance, take-off angle, energy ratio, contact time). CasADi differentiates the
integration with IDAS's forward sensitivities; nothing here is a finite difference.

At the optimum (of an ``optimize`` problem): the optimal distance D*(p) has, by the envelope
theorem, the gradient of the NLP's Lagrangian with respect to p at the solution (the multipliers
carry how the constraints move); the optimal decisions theta*(p) come from differentiating the
KKT conditions (CasADi's parametric sensitivity of the IPOPT solution, with ``min_lam`` so that
inactive bounds are not read as active).
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from . import arguments as check
from .arguments import checked
from .config import PARAM_KEYS, Config
from .model import ModelStructure, build_model, takeoff_quantities
from .simulate import simulate

QUANTITIES = ("distance", "takeoff_angle_deg", "energy_ratio", "contact_time")


class NothingToDifferentiate(ValueError):
    """The jump does not take off, or the optimisation found no optimum: there is no answer to
    differentiate (the message says which, with the status's reason)."""


@lru_cache(maxsize=8)
def _jump_function(structure: ModelStructure, rtol: float, atol: float, ending: str) -> ca.Function:
    """(p, T) -> (y, g, dy/dp, dy/dT, dg/dp, dg/dT) for the model's take-off event ``ending``, g."""
    model = build_model(structure)
    P, T = ca.MX.sym("p", len(PARAM_KEYS)), ca.MX.sym("T")
    x0, zg = model.initial(P)
    z0 = model.consistent_z_function(zg, ca.vertcat(x0, P))
    # calc_ic on here (unlike simulate): the augmented sensitivity system needs consistent initial
    # derivatives, and without them IDAS's first steps fail at h ~ 1e-11.
    opts = {"abstol": atol, "reltol": rtol, "suppress_algebraic": True, "calc_ic": True,
            "max_num_steps": 100000}
    integ = ca.integrator("contact_sens", "idas", model.dae_dict(time_scaled=True), 0.0, 1.0, opts)
    out = integ(x0=x0, z0=z0, p=ca.vertcat(P, T))
    xe, ze = out["xf"], out["zf"]
    g = model.events(xe, ze, P)[model.event_names.index(ending)]
    tq = takeoff_quantities(xe, P)
    e0 = takeoff_quantities(x0, P)["energy"]
    y = ca.vertcat(tq["distance"], tq["takeoff_angle_deg"], tq["energy"] / e0, T)
    # Forward mode on purpose (directional derivatives along every parameter and T): CasADi would
    # pick adjoints for 4 outputs of 28 inputs, and IDAS's backward problem fails on the stiff
    # start of the contact (error test at h ~ 1e-11).
    # (only along the keys the model depends on: the others' derivatives are zero, and more
    # directions make CasADi switch to the adjoint mode that fails)
    PT = ca.vertcat(P, T)
    n = len(PARAM_KEYS)
    used = list(model.used_keys) + [n]
    seeds = ca.DM.zeros(n + 1, len(used))
    for j, i in enumerate(used):
        seeds[i, j] = 1
    spread = ca.DM.zeros(len(used), n + 1)  # the directional derivatives back into every column
    for j, i in enumerate(used):
        spread[j, i] = 1
    dy = ca.mtimes(ca.jtimes(y, PT, seeds), spread)
    dg = ca.mtimes(ca.jtimes(g, PT, seeds), spread)
    return ca.Function("jump_sens", [P, T], [y, g, dy[:, :n], dy[:, n], dg[:, :n], dg[:, n]])


@checked(cfg=check.config)
def jump_sensitivities(cfg: Config) -> dict:
    """Value, gradient (d y / d p, per config key) and elasticity (d ln y / d ln p) of each of
    :data:`QUANTITIES` at ``cfg``'s technique. Raises :class:`NothingToDifferentiate` if the jump
    does not take off."""
    res = simulate(cfg)
    if not res.ok:
        raise NothingToDifferentiate(f"no sensitivities: the jump does not take off ({res.reason})")
    structure = ModelStructure.from_config(cfg)
    p = np.asarray(cfg.vector(), dtype=float)
    out = _integrate_sensitivities(structure, cfg, res, p)
    y, g, yp, yT, gp, gT = (np.asarray(a) for a in out)
    dT = -gp.ravel() / float(gT.ravel()[0])
    grad = yp + yT.reshape(-1, 1) @ dT[None, :]
    out = {"at": "fixed_technique", "ending": res.ending, "event_residual": float(g.ravel()[0])}
    y = y.ravel()
    for i, q in enumerate(QUANTITIES):
        out[q] = _entry(float(y[i]), grad[i], p)
    out["simulated"] = {q: res.summary[q] for q in QUANTITIES}
    out["plausibility"] = res.plausibility
    return out


def _integrate_sensitivities(structure: ModelStructure, cfg: Config, res, p: np.ndarray):
    """The forward-sensitivity integration of the jump ``res``: at the config's tolerances, then ten
    times tighter, then ten times looser. IDAS's corrector can fail on the stiff start of the
    sensitivity system at isolated parameter values (seen: IDA_CONV_FAIL at alpha0 =
    66.1282673297028 deg, not 5e-13 deg away); other tolerances take other steps and pass. If none
    does, :class:`NothingToDifferentiate` with IDAS's message."""
    rtol, atol = cfg.simulation.rtol, cfg.simulation.atol
    failures = []
    for factor in (1.0, 0.1, 10.0):
        try:
            return _jump_function(structure, rtol * factor, atol * factor, res.ending)(
                p, res.summary["contact_time"])
        except RuntimeError as exc:
            failures.append(f"rtol {rtol * factor:.0e}, atol {atol * factor:.0e}: "
                            f"{str(exc).strip().splitlines()[-1][:120]}")
    raise NothingToDifferentiate("no sensitivities: IDAS's sensitivity integration failed at every "
                                 "tolerance tried (" + "; ".join(failures) + ")")


def _entry(value: float, grad: np.ndarray, p: np.ndarray) -> dict:
    g = {k: float(grad[j]) for j, k in enumerate(PARAM_KEYS)}
    e = {k: (float(grad[j] * p[j] / value) if p[j] != 0 and value != 0 else None)
         for j, k in enumerate(PARAM_KEYS)}
    return {"value": value, "gradient": g, "elasticity": e}


@checked(entry=check.mapping("elasticity", what="one quantity's entry of jump_sensitivities(cfg) or "
                                                "optimum_sensitivities(...)"),
         top=check.optional(check.integer(1, 10 ** 6, "how many keys")))
def ranking(entry: dict, top: int | None = None) -> list[tuple[str, float]]:
    """Keys by |elasticity|, largest first (keys without an elasticity are left out)."""
    items = [(k, v) for k, v in entry["elasticity"].items() if v is not None and math.isfinite(v)]
    items.sort(key=lambda kv: -abs(kv[1]))
    return items[:top] if top else items


@checked(cfg=check.config, problem=check.instance("longjump_ocp.ocp.problem:Problem", "the second item of "
                                                   "load_problem(path)"),
         result=check.optional(check.instance("longjump_ocp.ocp.solution:OptimizationResult",
                                              "optimize(...)")))
def optimum_sensitivities(cfg: Config, problem, result=None) -> dict:
    """Derivatives of the optimal distance D* and of the optimal decisions theta* with respect to
    every numeric parameter, at the optimum of ``problem`` (solved here unless ``result``, an
    :class:`~longjump_ocp.ocp.OptimizationResult`, is given: then its own problem and settings are
    used, whatever ``problem`` says).

    Taken in the NLP the optimum was solved in (``result.nlp``: the one builder, with the result's
    own problem and settings, controls included). D*: envelope theorem, dD*/dp = -d/dp (f + lam_g' g)
    at the solution (f = -distance). theta*: the parametric sensitivity of the IPOPT solution (KKT
    differentiation; see :func:`kkt_sensitivity`). A decision at a bound of its range has zero
    derivative (it stays there under small changes). Raises :class:`NothingToDifferentiate` without
    a converged optimum.
    """
    from .ocp import optimize

    res = result if result is not None else optimize(cfg, problem)
    if not res.ok:
        raise NothingToDifferentiate(f"no optimum sensitivities: the optimisation failed "
                                     f"({res.summary['reason']})")
    best = res.best
    tr, (lbw, ubw, lbg, ubg) = res.nlp(cfg)
    p = np.asarray(cfg.vector(), dtype=float)

    # envelope theorem
    W, LG, P = ca.MX.sym("w", tr.w.shape[0]), ca.MX.sym("lg", tr.g.shape[0]), tr.p_nlp
    lag = ca.Function("lag", [tr.w, tr.p_nlp], [-tr.distance, tr.g])
    f, g = lag(W, P)
    dL = ca.Function("dL", [W, LG, P], [ca.gradient(f + ca.dot(LG, g), P)])
    d_dist = -np.asarray(dL(best.w, best.lam_g, p)).ravel()

    # parametric sensitivity of the decisions: differentiate the KKT conditions on the active set.
    # (CasADi's own nlpsol derivative failed to evaluate on this NLP, without saying why; this is
    # the same computation, written out.)
    dw = kkt_sensitivity(tr, best, p, lbw, ubw, lbg, ubg)
    th = tr.layout.w["theta"]
    theta = tr.unscaled(best.w[th])
    dth = tr.span[:, None] * dw[th]
    return {"at": "optimum", "ending": best.ending,
            "distance": _entry(best.distance, d_dist, p),
            "decision": {k: _entry(float(theta[i]), dth[i], p) for i, k in enumerate(res.problem.keys)}}


@lru_cache(maxsize=8)
def _kkt_function(tr) -> ca.Function:
    W, P = tr.w, tr.p_nlp
    LG = ca.MX.sym("lg", tr.g.shape[0])
    grad = ca.gradient(-tr.distance + ca.dot(LG, tr.g), W)
    return ca.Function("kkt", [W, LG, P], [ca.jacobian(grad, W), ca.jacobian(grad, P),
                                           ca.jacobian(tr.g, W), ca.jacobian(tr.g, P), tr.g])


def kkt_sensitivity(tr, best, p, lbw, ubw, lbg, ubg, tol: float = 1e-6) -> np.ndarray:
    """dw*/dp (n_w x n_p) from the KKT system on the active set at the solution ``best`` (an
    ``ocp.Attempt`` with ``w``, ``lam_x``, ``lam_g``) of the transcription ``tr`` with its bounds.

    Active: every equality row, and inequality rows and variable bounds that sit on their bound
    (within ``tol``) with a nonzero multiplier. Multipliers alone mislead: IPOPT leaves ~1e-6 on
    constraints far from their bounds (seen: a knee-gap row 1e-3 above its 1e-5 bound with
    |lambda| 1e-6), which would pin a free decision. The decisions are free unless they sit on a
    bound of their range.
    """
    H, Hp, A, Ap, g = (np.asarray(ca.DM(m).full()) for m in _kkt_function(tr)(best.w, best.lam_g, p))
    g = g.ravel()
    lam_g, lam_x, w = best.lam_g, best.lam_x, best.w
    on_bound = (np.abs(g - lbg) < tol) | (np.abs(g - ubg) < tol)
    rows = (lbg == ubg) | (on_bound & (np.abs(lam_g) > 1e-12))
    fixed = ((np.abs(w - lbw) < tol) | (np.abs(w - ubw) < tol)) & (np.abs(lam_x) > 1e-12)
    th = tr.layout.w["theta"]
    fixed[th] = (w[th] <= lbw[th] + 1e-9) | (w[th] >= ubw[th] - 1e-9)
    free = ~fixed
    A_act, Ap_act = A[rows][:, free], Ap[rows]
    n_f, n_a = int(free.sum()), int(rows.sum())
    K = np.zeros((n_f + n_a, n_f + n_a))
    K[:n_f, :n_f] = H[free][:, free]
    K[:n_f, n_f:] = A_act.T
    K[n_f:, :n_f] = A_act
    rhs = -np.vstack([Hp[free], Ap_act])
    try:
        sol = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:  # degenerate active set: least squares keeps what is determined
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    dw = np.zeros((len(best.w), len(p)))
    dw[free] = sol[:n_f]
    return dw
