"""Weighted least squares of the model's channels against a measured take-off, with the parameter
covariance, confidence intervals and an identifiability analysis.

The fit minimises

    chi^2(theta) = sum over channels c and samples i of ((y_c(t_i; theta) - y_c,i) / sigma_c)^2

over the box of each parameter's [min, max] (scipy's trust-region reflective least squares on the
box scaled to [0, 1]), with the exact Jacobian of :mod:`.residuals`. Channels without a given noise
sigma_c have it estimated from the residuals, sigma_c^2 = RSS_c / (n_c (1 - k/n)), and the fit is
repeated with those weights until they settle.

At the estimate, with J the weighted Jacobian (rows scaled by 1/sigma_c), the covariance is the
inverse Fisher information (J' J)^-1 (scaled by the residual variance where the noise was
estimated, which the weights already are); the 95 % intervals use Student's t with n - k degrees of
freedom. The identifiability analysis takes the singular values s_k and right singular vectors v_k
of J diag(theta), the Jacobian with respect to ln theta: along v_k the data pin ln theta to a
standard error 1/s_k, so a direction with 1/s_k above ``max_relative_error`` (or s_k at rounding
level, a structural confounding) is a combination of parameters the data cannot separate, and the
parameters that make it up are named.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Config, ConfigError, bounds, key_reference
from .data import second_difference_noise
from .residuals import OFFSET_KEY, Channels, Evaluation, NoTakeoff
from .section import OFFSET_BOUNDS, FitSpec

#: singular values below this fraction of the largest are rounding: a structural confounding
RCOND = 1e-9
#: a parameter "takes part" in an undetermined direction when its share of the unit vector is this
INVOLVED = 0.2
#: a parameter whose standard error is above this fraction of its estimate (of its range for the
#: touch-down instant) is not determined by the data: its estimate is not given (null), whatever
#: fit.max_relative_error says (which only sets where "identifiable" ends)
UNDETERMINED = 0.5
#: noise re-estimations (each a warm-started refit) at most
NOISE_ROUNDS = 4
MAX_EVALUATIONS = 60  #: per start
#: the search stops when chi^2 changes by less than this fraction (chi^2 ~ n, so ~1e-3 in chi^2 at
#: 1 kHz: a change of 1 is what is significant) or the scaled step is below XTOL (a parameter's
#: standard error is ~1e-3 of its range at such data)
FTOL, XTOL = 1e-6, 1e-5


class FitFailed(RuntimeError):
    """Asking a failed fit for an estimate (the message says why it failed)."""


def symbol(key: str) -> str:
    """The paper's symbol of a config key (the part of its documentation before the colon)."""
    doc = next((r.doc for r in key_reference(key) if r.key == key), "")
    head = doc.split(":", 1)[0].strip()
    return head if head and len(head) < 20 and ":" in doc else key


@dataclass
class Start:
    """One least-squares search."""

    guess: dict
    estimate: dict | None
    cost: float | None  #: chi^2 at the end
    status: str  #: converged, or why not
    evaluations: int = 0


@dataclass
class Fit:
    """The outcome of :func:`fit_channels` (the summary's fit part, and what the report draws)."""

    ok: bool
    reason: str
    keys: tuple[str, ...]
    theta: np.ndarray | None = None
    evaluation: Evaluation | None = None
    sigma: dict[str, float] = field(default_factory=dict)
    estimated_noise: tuple[str, ...] = ()
    jacobian: np.ndarray | None = None  #: weighted, d r / d theta (config units)
    starts: list[Start] = field(default_factory=list)
    #: the distinct minima the converged starts ended at, best first: (estimate by key, chi^2)
    minima: list[tuple[dict, float]] = field(default_factory=list)
    seconds: float = 0.0
    evaluations: int = 0


class _Objective:
    """r(s) and J(s) on the scaled box s in [0, 1]^k, sharing one evaluation between both."""

    def __init__(self, channels: Channels, spec: FitSpec, data: dict[str, np.ndarray], names, sigma):
        self.ch, self.data, self.names, self.sigma = channels, data, tuple(names), dict(sigma)
        self.lo = np.array([p.lower for p in spec.free])
        self.span = np.array([p.upper - p.lower for p in spec.free])
        self._last: tuple[bytes, Evaluation | None, bool] | None = None
        self.count = 0

    def theta(self, s) -> np.ndarray:
        return self.lo + np.clip(s, 0.0, 1.0) * self.span

    def scaled(self, theta) -> np.ndarray:
        return (np.asarray(theta, dtype=float) - self.lo) / self.span

    def evaluation(self, s, jac: bool) -> Evaluation | None:
        key = np.asarray(s, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key and (self._last[2] or not jac):
            return self._last[1]
        self.count += 1
        try:
            ev = self.ch.evaluate(self.theta(s), jacobian=jac)
        except (NoTakeoff, ConfigError, RuntimeError):
            ev = None  # no take-off, or IDAS failed there: a point the search must leave
        self._last = (key, ev, jac)
        return ev

    def residuals(self, s) -> np.ndarray:
        ev = self.evaluation(s, jac=False)
        if ev is None:  # as if the model produced nothing: worse than any fit that takes off
            return np.concatenate([-self.data[c] / self.sigma[c] for c in self.names]) * 10.0
        return np.concatenate([(ev.values[c] - self.data[c]) / self.sigma[c] for c in self.names])

    def jacobian(self, s) -> np.ndarray:
        ev = self.evaluation(s, jac=True)
        k = len(self.span)
        if ev is None:
            return np.zeros((sum(len(self.data[c]) for c in self.names), k))
        return weighted_jacobian(ev, self.names, self.sigma) * self.span


def weighted_jacobian(ev: Evaluation, names, sigma) -> np.ndarray:
    """d r / d theta with the rows of channel c divided by sigma_c."""
    return np.vstack([ev.jacobian[c] / sigma[c] for c in names])


def _search(obj: _Objective, s0: np.ndarray) -> tuple[np.ndarray | None, float | None, str, int]:
    from scipy import optimize  # here, not at import: scipy.optimize and stats take ~1 s to import

    before = obj.count
    try:
        sol = optimize.least_squares(obj.residuals, s0, jac=obj.jacobian, bounds=(0.0, 1.0),
                                     method="trf", x_scale="jac", ftol=FTOL, xtol=XTOL, gtol=1e-10,
                                     max_nfev=MAX_EVALUATIONS)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return None, None, f"the search failed: {exc}", obj.count - before
    used = obj.count - before
    if sol.status <= 0:
        why = ("no convergence within the evaluation limit" if sol.status == 0 else sol.message)
        return sol.x, 2 * float(sol.cost), why, used
    if obj.evaluation(sol.x, jac=False) is None:
        return sol.x, None, "ended where the model does not take off", used
    return sol.x, 2 * float(sol.cost), "converged", used


def _starts(spec: FitSpec, obj: _Objective) -> list[np.ndarray]:
    first = obj.scaled([p.guess for p in spec.free])
    if spec.starts == 1:
        return [first]
    from scipy.stats import qmc

    sobol = qmc.Sobol(d=len(first), scramble=True, seed=spec.seed)
    # points well inside the box: a start on a face wastes the first steps
    return [first, *(0.05 + 0.9 * sobol.random(spec.starts - 1))]


def _named(keys, values) -> dict[str, float]:
    return {k: float(v) for k, v in zip(keys, values, strict=True)}


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Two searches ended at the same minimum: within 1e-3 of the box (a standard error is ~1e-3 of
    a range at 1 kHz data; distinct minima lie much further apart)."""
    return bool(np.max(np.abs(a - b)) < 1e-3)


def _round(obj: _Objective, spec: FitSpec, starts: list[np.ndarray],
           tell) -> tuple[list[Start], np.ndarray | None]:
    """Search from each start (stopping once two reach the same best minimum); the best converged."""
    found: list[tuple[np.ndarray, float]] = []
    records = []
    best = None
    for i, s0 in enumerate(starts):
        s, cost, status, used = _search(obj, s0)
        records.append(Start(guess=_named(spec.keys, obj.theta(s0)),
                             estimate=None if s is None else _named(spec.keys, obj.theta(s)),
                             cost=cost, status=status, evaluations=used))
        tell(i + 1, len(starts), f"starts (last: {status}" + (f", chi^2 {cost:.6g})" if cost is not None
                                                                else ")"))
        if status != "converged":
            continue
        if best is not None and _same(s, best[0]) and cost <= best[1] + 1e-2:
            break  # a second start reached the best minimum: more starts are unlikely to beat it
        found.append((s, cost))
        best = min(found, key=lambda sc: sc[1])
    return records, (None if best is None else best[0])


def fit_channels(cfg: Config, spec: FitSpec, t: np.ndarray, data: dict[str, np.ndarray],
                 progress=None) -> Fit:
    """Fit ``spec``'s free parameters to the measured ``data`` (channel -> samples at times ``t``);
    ``progress(done, total, what)`` is told after each start."""
    t0 = time.perf_counter()
    tell = progress or silent
    names = tuple(data)
    given = spec.sigma()
    estimated = tuple(c for c in names if c not in given)
    sigma = {c: given.get(c) or _provisional(data[c]) for c in names}
    base = cfg.replace(**spec.fixed) if spec.fix else cfg
    channels = Channels(base, spec.keys, t, offset=spec.fixed_offset)
    obj = _Objective(channels, spec, data, names, sigma)
    records, best = _round(obj, spec, _starts(spec, obj), tell)
    out = Fit(ok=False, reason="", keys=spec.keys, starts=records, minima=_minima(records, obj))
    if best is None:
        out.reason = "no start converged: " + "; ".join(sorted({r.status for r in records}))
        out.seconds, out.evaluations = time.perf_counter() - t0, obj.count
        return out
    for _ in range(NOISE_ROUNDS if estimated else 0):
        ev = obj.evaluation(best, jac=False)
        n, k = sum(len(data[c]) for c in names), len(spec.keys)
        new = dict(sigma)
        for c in estimated:
            rss = float(np.sum((ev.values[c] - data[c]) ** 2))
            new[c] = math.sqrt(rss / (len(data[c]) * (1 - k / n))) or sigma[c]
        change = max(abs(new[c] / sigma[c] - 1) for c in estimated)
        sigma = new
        obj.sigma = dict(sigma)
        obj._last = None
        if change < 1e-3:
            break
        s, cost, status, used = _search(obj, best)
        tell(1, 1, f"refit with the estimated noise: {status}")
        if status != "converged":
            out.reason = f"the refit with the estimated noise failed: {status}"
            out.seconds, out.evaluations = time.perf_counter() - t0, obj.count
            return out
        best = s
    ev = obj.evaluation(best, jac=True)
    out.ok, out.reason = True, "converged"
    out.theta, out.evaluation, out.sigma, out.estimated_noise = obj.theta(best), ev, sigma, estimated
    out.jacobian = weighted_jacobian(ev, names, sigma)
    out.seconds, out.evaluations = time.perf_counter() - t0, obj.count
    return out


def _minima(records: list[Start], obj: _Objective) -> list[tuple[dict, float]]:
    """The distinct end points of the converged starts (same minimum: :func:`_same`), best first."""
    found: list[tuple[np.ndarray, dict, float]] = []
    for r in sorted((r for r in records if r.status == "converged"), key=lambda r: r.cost):
        s = obj.scaled(list(r.estimate.values()))
        if not any(_same(s, f[0]) for f in found):
            found.append((s, r.estimate, r.cost))
    return [(e, c) for _, e, c in found]


def silent(done: int, total: int, what: str = "") -> None:
    """No progress shown (``progress(done, total, what)`` is the toolkit's progress signature)."""


def _provisional(y: np.ndarray) -> float:
    """A first weight for a channel without a given noise (replaced by the residuals' own estimate)."""
    s = second_difference_noise(y)
    floor = 1e-3 * float(np.max(np.abs(y))) or 1.0
    return max(s, floor)


# --------------------------------------------------------------------------- uncertainty

@dataclass
class Uncertainty:
    """Covariance, intervals, correlations and the identifiability of a converged fit."""

    covariance: np.ndarray  #: [config units^2]; inf where a parameter is not determined
    std_error: np.ndarray
    ci95: np.ndarray  #: (k, 2)
    correlation: np.ndarray
    singular_values: np.ndarray  #: of J diag(|theta|) (d r / d ln theta)
    directions: np.ndarray  #: right singular vectors, columns
    identifiable: np.ndarray  #: bool per parameter
    at_bound: np.ndarray  #: bool per parameter
    statements: list[str]
    dof: int
    #: why a parameter is not determined by the data (None where it is): its estimate is not given
    undetermined: list[str | None] = field(default_factory=list)

    @property
    def determined(self) -> np.ndarray:
        return np.array([u is None for u in self.undetermined], dtype=bool)

    def answer_covariance(self) -> np.ndarray:
        """The covariance with inf in the rows and columns of the parameters that are not determined,
        so that what is propagated from one of them is undetermined too (:func:`.advice.propagate`)."""
        cov = np.array(self.covariance, dtype=float)
        bad = ~self.determined
        cov[bad, :] = np.inf
        cov[:, bad] = np.inf
        return cov


def uncertainty(fit: Fit, spec: FitSpec) -> Uncertainty:
    """The covariance (J' J)^-1 of the weighted Jacobian at the estimate, and what it says."""
    theta, J = fit.theta, fit.jacobian
    n, k = J.shape
    lo = np.array([p.lower for p in spec.free])
    hi = np.array([p.upper for p in spec.free])
    # ln theta for the model's parameters; the touch-down instant (any sign, ~0) against its range
    scale = np.where((np.abs(theta) > 0) & (np.array(spec.keys) != OFFSET_KEY), np.abs(theta), hi - lo)
    U, s, Vt = np.linalg.svd(J * scale, full_matrices=False)
    singular = s < RCOND * (s[0] if len(s) and s[0] > 0 else 1.0)
    inv2 = np.where(singular, np.inf, 1.0 / np.where(singular, 1.0, s) ** 2)
    V = Vt.T
    # covariance of ln theta: V diag(1/s^2) V'; a structurally undetermined direction makes every
    # parameter in it undetermined (infinite variance), the others keep their finite part
    cov_ln = np.zeros((k, k))
    for j in range(k):
        vj = V[:, j]
        if singular[j]:
            involved = np.abs(vj) > 1e-8
            cov_ln[np.ix_(involved, involved)] = np.inf
        else:
            cov_ln += inv2[j] * np.outer(vj, vj)
    cov = cov_ln * np.outer(scale, scale)
    se = np.sqrt(np.diag(cov))
    dof = max(n - k, 1)
    from scipy import stats

    q = float(stats.t.ppf(0.975, dof))
    ci = np.column_stack([theta - q * se, theta + q * se])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    tol = 1e-6 * (hi - lo)
    at_bound = (theta <= lo + tol) | (theta >= hi - tol)
    rel = se / np.where(scale > 0, scale, 1.0)
    why = [_undetermined(spec.keys[i], se[i], rel[i], ci[i]) for i in range(k)]
    determined = np.array([w is None for w in why], dtype=bool)
    ident = np.isfinite(se) & (rel <= spec.max_relative_error) & ~at_bound & determined
    statements = _statements(spec, theta, s, V, singular, at_bound)
    statements += [f"{key} ({symbol(key)}) is not determined by these data: {w}; its estimate is not given"
                   for key, w in zip(spec.keys, why, strict=True) if w]
    return Uncertainty(covariance=cov, std_error=se, ci95=ci, correlation=corr, singular_values=s,
                       directions=V, identifiable=ident, at_bound=at_bound, statements=statements,
                       dof=dof, undetermined=why)


def _allowed(key: str):
    """The allowed range of a fitted key (the touch-down instant's is fit.time_offset's)."""
    return OFFSET_BOUNDS if key == OFFSET_KEY else bounds(key)


def _undetermined(key: str, se: float, rel: float, ci) -> str | None:
    """Why the data do not determine a parameter (one phrase), or None: no finite standard error, one
    above :data:`UNDETERMINED` of its estimate, or a 95 % interval beyond the key's allowed range."""
    what = "its range" if key == OFFSET_KEY else "its estimate"
    if not math.isfinite(se):
        return "no channel changes with it (no finite standard error)"
    if rel > UNDETERMINED:
        size = f"{100 * rel:.3g} % of {what}" if rel < 10 else f"{rel:.3g} times {what}"
        return f"its standard error is {size}, above {100 * UNDETERMINED:g} %"
    allowed = _allowed(key)
    if not (allowed.contains(float(ci[0])) and allowed.contains(float(ci[1]))):
        return (f"its 95 % interval [{ci[0]:.4g}, {ci[1]:.4g}] reaches beyond what the key allows "
                f"(the key {allowed.text()})")
    return None



def _combination(keys: list[str], weights: np.ndarray) -> str:
    """sigma_max·m_MTC, m_MTC/rho_MTC or a^0.62·b^1.00: the product of powers ``weights``."""
    w = weights / np.max(np.abs(weights))
    if w[0] < 0:
        w = -w
    if len(w) == 2 and np.allclose(np.abs(w), 1, atol=0.05):
        a, b = symbol(keys[0]), symbol(keys[1])
        return f"{a}·{b}" if w[1] > 0 else f"{a}/{b}"
    return "·".join(f"{symbol(kk)}^{x:.2f}" for kk, x in zip(keys, w, strict=True))


def _statements(spec, theta, s, V, singular, at_bound) -> list[str]:
    keys, limit = list(spec.keys), spec.max_relative_error
    out = []
    for j in range(len(s)):
        if not (singular[j] or 1.0 / s[j] > limit):
            continue
        v = V[:, j]
        inv = sorted(i for i in range(len(keys)) if abs(v[i]) >= INVOLVED)  # in the section's order
        names = [keys[i] for i in inv]
        size = "" if singular[j] else (f"±{100 / s[j]:.0f} %" if 1.0 / s[j] < 10 else "more than ±1000 %")
        if len(inv) == 1:
            how = ("exactly: no channel changes with it" if singular[j] else
                   f"a change of {size} (one standard error) stays within the noise")
            out.append(f"{names[0]} ({symbol(names[0])}) is not determined by these data ({how}); "
                       f"fix it (fit.fix: [{names[0]}]) or add data that it changes")
            continue
        listed = " and ".join(f"{symbol(n)} ({n})" for n in names) if len(inv) == 2 else \
            ", ".join(f"{symbol(n)} ({n})" for n in names)
        if len(inv) == 2:
            # the data determine the combination orthogonal to v: one product of powers
            a, b = inv
            comb = _combination(names, np.array([-v[b], v[a]]))
            how = (f"exactly: no channel changes while {comb} is held" if singular[j] else
                   f"with {comb} held, a change of {size} (one standard error) stays within the noise")
            text = f"{listed} enter these data only through {comb}"
        else:
            direction = ", ".join(f"{v[i]:+.2f}" for i in inv)
            how = ("exactly: no channel changes along it" if singular[j] else
                   f"a change of {size} along it (one standard error) stays within the noise")
            text = f"{listed} cannot be separated by these data along the direction ({direction}) of ln θ"
        out.append(f"{text} ({how}); fix one of them (fit.fix: [{names[-1]}]) or add data that "
                   "separate them")
    for i in np.flatnonzero(at_bound):
        out.append(f"{keys[i]} ({symbol(keys[i])}) ends at a bound of its range "
                   f"[{spec.free[i].lower:g}, {spec.free[i].upper:g}]: its standard error does not hold "
                   "there; widen the range if the bound is not physical")
    if not out:
        out.append("every fitted parameter is identifiable from these data (relative standard errors "
                   f"at most {100 * limit:g} %)")
    return out
