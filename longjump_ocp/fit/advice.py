"""From a fit to advice: the fitted athlete's optimal technique, with error bars.

The optimum is solved by the optimal-control layer for the config with the fitted parameters. Its
uncertainty is propagated from the parameter covariance C by the optimum's exact sensitivities
(:func:`longjump_ocp.sensitivity.optimum_sensitivities`: the envelope theorem for the distance
D*, the KKT sensitivity for the decisions): with G = d(decisions, D*)/d theta,

    Cov(decisions, D*) = G C G'

which holds while the changes are small against the curvature of the optimum. A parametric bootstrap
checks it: new data = the fitted channels plus noise drawn with the fit's sigma, refitted and
re-optimised; the spread of those answers is compared with the propagated standard errors.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import Config
from ..ocp import Problem, optimize
from ..sensitivity import NothingToDifferentiate, optimum_sensitivities

#: a bootstrap standard deviation more than this factor above or below the propagated standard error
#: says that the linearisation does not hold (from 10 replicates a standard deviation is within a
#: factor 2 of the truth with 98.7 % probability)
BOOTSTRAP_FACTOR = 2.0


def propagate(G: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """G C G' where C may hold inf for undetermined parameters: an output that depends on one
    (a nonzero row entry) gets an infinite variance, the others the finite product."""
    finite = np.isfinite(cov).all(axis=0)
    out = G[:, finite] @ cov[np.ix_(finite, finite)] @ G[:, finite].T
    touched = (np.abs(G[:, ~finite]) > 0).any(axis=1)
    out[touched, :] = np.inf
    out[:, touched] = np.inf
    return out


def optimum_with_errors(cfg: Config, problem: Problem, keys: tuple[str, ...], cov: np.ndarray,
                        progress=None) -> dict:
    """The optimum of ``problem`` at ``cfg`` (the fitted athlete) and the standard errors of its
    decisions and distance from the covariance ``cov`` of the fitted ``keys``."""
    res = optimize(cfg, problem, progress=progress)
    verdicts = {k: res.summary[k] for k in ("plausibility", "global_check", "on_bound") if k in res.summary}
    if not res.ok:
        return {"status": res.summary["status"], "reason": res.summary["reason"], **verdicts}
    try:
        sens = optimum_sensitivities(cfg, problem, result=res)
    except NothingToDifferentiate as exc:
        return {"status": "failed", "reason": str(exc)}
    names = list(res.problem.keys)
    G = np.array([[sens["decision"][d]["gradient"][k] for k in keys] for d in names]
                 + [[sens["distance"]["gradient"][k] for k in keys]])
    C = propagate(G, cov)
    se = np.sqrt(np.diag(C))
    ranges = {d.key: (d.lower, d.upper) for d in res.problem.decisions}
    return {
        "status": "converged",
        "decision": {d: float(res.decision[d]) for d in names},
        "at_bound": {d: bool(min(abs(res.decision[d] - b) for b in ranges[d])
                             <= 1e-6 * (ranges[d][1] - ranges[d][0])) for d in names},
        "distance": float(res.distance),
        "resimulated_distance": float(res.summary["resimulated_distance"]),
        "ending": res.summary["ending"],
        "std_error": {**{d: _finite(se[i]) for i, d in enumerate(names)}, "distance": _finite(se[-1])},
        **verdicts,
        "gradient": {**{d: dict(zip(keys, map(float, G[i]), strict=True)) for i, d in enumerate(names)},
                     "distance": dict(zip(keys, map(float, G[-1]), strict=True))},
    }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def bootstrap(fit_again, optimum_at, fitted: dict[str, np.ndarray], sigma: dict[str, float], n: int,
              seed: int, keys: tuple[str, ...], decisions: tuple[str, ...], progress=None) -> dict:
    """``n`` parametric bootstrap replicates: ``fit_again(data)`` -> theta or None (failed) on the
    fitted channels plus N(0, sigma_c) noise, then ``optimum_at(theta)`` -> (decisions, distance) or
    None. The standard deviation of each answer over the replicates that succeeded."""
    rng = np.random.default_rng(seed)
    thetas, optima, failed = [], [], 0
    for b in range(n):
        data = {c: v + rng.normal(0.0, sigma[c], len(v)) for c, v in fitted.items()}
        theta = fit_again(data)
        opt = None if theta is None else optimum_at(theta)
        if opt is None:
            failed += 1
        else:
            thetas.append(theta)
            optima.append(opt)
        if progress:
            progress(b + 1, n, "bootstrap replicates")
    out = {"replicates": n, "failed": failed}
    if len(thetas) >= 2:
        th = np.array(thetas)
        ops = np.array([[*o[0], o[1]] for o in optima])
        out["std"] = {**dict(zip(keys, map(float, th.std(axis=0, ddof=1)), strict=True)),
                      **dict(zip((*decisions, "distance"), map(float, ops.std(axis=0, ddof=1)), strict=True))}
        out["mean"] = {**dict(zip(keys, map(float, th.mean(axis=0)), strict=True)),
                       **dict(zip((*decisions, "distance"), map(float, ops.mean(axis=0)), strict=True))}
    return out


def problem_from(problem: Problem, decision: dict[str, float]) -> Problem:
    """``problem`` started at ``decision`` (a warm start for a replicate near the first optimum), one
    start, no refinement check (the first optimum had it)."""
    return problem.with_guess(decision).with_settings(multistart=(), refine_check=False)
