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

from .config import PARAM_KEYS, Config
from .model import EVENT_NAMES, ModelStructure, build_model, takeoff_quantities
from .simulate import simulate

QUANTITIES = ("distance", "takeoff_angle_deg", "energy_ratio", "contact_time")


@lru_cache(maxsize=8)
def _jump_function(structure: ModelStructure, rtol: float, atol: float, ending: str) -> ca.Function:
    """(p, T) -> (y, g, dy/dp, dy/dT, dg/dp, dg/dT) for the given ending's event g."""
    model = build_model(structure)
    P, T = ca.MX.sym("p", len(PARAM_KEYS)), ca.MX.sym("T")
    x0, zg = model.initial(P)
    z0 = model._alg_solver(zg, ca.vertcat(x0, P))
    # calc_ic on here (unlike simulate): the augmented sensitivity system needs consistent initial
    # derivatives, and without them IDAS's first steps fail at h ~ 1e-11.
    opts = {"abstol": atol, "reltol": rtol, "suppress_algebraic": True, "calc_ic": True,
            "max_num_steps": 100000}
    integ = ca.integrator("contact_sens", "idas", model.dae_dict(time_scaled=True), 0.0, 1.0, opts)
    out = integ(x0=x0, z0=z0, p=ca.vertcat(P, T))
    xe, ze = out["xf"], out["zf"]
    g = model.events(xe, ze, P)[EVENT_NAMES.index(ending)]
    tq = takeoff_quantities(xe, P)
    e0 = takeoff_quantities(x0, P)["energy"]
    y = ca.vertcat(tq["distance"], tq["takeoff_angle_deg"], tq["energy"] / e0, T)
    # Forward mode on purpose (directional derivatives along every parameter and T): CasADi would
    # pick adjoints for 4 outputs of 28 inputs, and IDAS's backward problem fails on the stiff
    # start of the contact (error test at h ~ 1e-11).
    PT = ca.vertcat(P, T)
    eye = ca.DM.eye(len(PARAM_KEYS) + 1)
    dy = ca.jtimes(y, PT, eye)
    dg = ca.jtimes(g, PT, eye)
    n = len(PARAM_KEYS)
    return ca.Function("jump_sens", [P, T], [y, g, dy[:, :n], dy[:, n], dg[:, :n], dg[:, n]])


def jump_sensitivities(cfg: Config) -> dict:
    """Value, gradient (d y / d p, per config key) and elasticity (d ln y / d ln p) of each of
    :data:`QUANTITIES` at ``cfg``'s technique. Raises ValueError if the jump does not take off."""
    res = simulate(cfg)
    if not res.ok:
        raise ValueError(f"no sensitivities: the jump does not take off ({res.reason})")
    structure = ModelStructure.from_config(cfg)
    f = _jump_function(structure, cfg.simulation.rtol, cfg.simulation.atol, res.ending)
    p = np.asarray(cfg.vector(), dtype=float)
    y, g, yp, yT, gp, gT = (np.asarray(a) for a in f(p, res.summary["contact_time"]))
    dT = -gp.ravel() / float(gT.ravel()[0])
    grad = yp + yT.reshape(-1, 1) @ dT[None, :]
    out = {"at": "fixed_technique", "ending": res.ending, "event_residual": float(g.ravel()[0])}
    y = y.ravel()
    for i, q in enumerate(QUANTITIES):
        out[q] = _entry(float(y[i]), grad[i], p)
    out["simulated"] = {q: res.summary[q] for q in QUANTITIES}
    return out


def _entry(value: float, grad: np.ndarray, p: np.ndarray) -> dict:
    g = {k: float(grad[j]) for j, k in enumerate(PARAM_KEYS)}
    e = {k: (float(grad[j] * p[j] / value) if p[j] != 0 and value != 0 else None)
         for j, k in enumerate(PARAM_KEYS)}
    return {"value": value, "gradient": g, "elasticity": e}


def ranking(entry: dict, top: int | None = None) -> list[tuple[str, float]]:
    """Keys by |elasticity|, largest first (keys without an elasticity are left out)."""
    items = [(k, v) for k, v in entry["elasticity"].items() if v is not None and math.isfinite(v)]
    items.sort(key=lambda kv: -abs(kv[1]))
    return items[:top] if top else items
