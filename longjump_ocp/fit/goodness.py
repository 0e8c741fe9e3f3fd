"""Does the fitted model describe the data? Goodness-of-fit tests of the residuals, channel by channel,
at the estimate: a fit whose residuals fail them is a **misfit** (a wrong model or wrong data), and
its estimate is not an answer.

For each channel c with residuals r_i = y_c(t_i; theta) - y_c,i (n_c of them):

- **size** (only where the noise sigma_c is given in ``fit.noise``): chi^2_c = sum (r_i / sigma_c)^2
  against the chi^2 distribution with its share of the degrees of freedom, nu_c = n_c (1 - k / n).
  It fails when the upper-tail probability is below :data:`CHI2_ALPHA` *and* the reduced chi^2_c / nu_c
  is above :data:`CHI2_FACTOR` (residuals larger than the stated noise, by more than chance allows and
  by a margin that matters: the residual rms more than sqrt(1.5) = 1.22 x sigma_c). With an estimated
  noise chi^2_c = nu_c by construction, so the size cannot fail and the structure tests carry it.
- **structure** (every channel): white noise leaves residuals whose signs change at random and whose
  neighbours are uncorrelated; a model that misses something leaves runs of one sign.

  * the Wald-Wolfowitz runs test on the signs of the residuals (zeros left out): R runs among n+
    positive and n- negative residuals has mean mu = 2 n+ n- / n + 1 and variance
    (mu - 1)(mu - 2) / (n - 1) for random signs; z = (R - mu) / sd fails below -:data:`STRUCTURE_Z`
    (too few runs; residuals of one sign only fail outright);
  * the lag-1 autocorrelation rho_1 = sum r_i r_(i+1) / sum r_i^2 (not centred: an offset is a
    structure too), about N(0, 1/n) for white noise; z = rho_1 sqrt(n) fails above :data:`STRUCTURE_Z`.
    It sees what the runs test can miss: residuals of one sign in the contact and noise after it.

:data:`STRUCTURE_Z` = 4 is a one-sided probability of 3e-5 per test for white noise: with up to four
channels and two tests, a correct model with independent Gaussian noise is called a misfit about
once in 4,000 fits. Noise that is not independent (a force plate filtered at a low cut-off) has
correlated neighbours and fails the structure tests too: its standard errors would be too small.
"""

from __future__ import annotations

import math

import numpy as np

#: one-sided z beyond which the runs test or the lag-1 autocorrelation calls residuals structured
STRUCTURE_Z = 4.0
#: the chi^2 size test of a channel with given noise fails below this upper-tail probability ...
CHI2_ALPHA = 1e-3
#: ... when its reduced chi^2 is also above this (a stated noise a little small is not a misfit)
CHI2_FACTOR = 1.5
#: fewest nonzero residuals a structure test is made on
MIN_RESIDUALS = 10


def runs_test(r: np.ndarray) -> dict:
    """The Wald-Wolfowitz runs test on the signs of ``r`` (zeros left out): runs, expected runs, z."""
    s = np.sign(np.asarray(r, dtype=float))
    s = s[s != 0]
    pos, neg = int(np.sum(s > 0)), int(np.sum(s < 0))
    n = pos + neg
    runs = 1 + int(np.sum(s[1:] != s[:-1])) if n else 0
    if n < MIN_RESIDUALS:
        return {"runs": runs, "expected": None, "z": None, "one_sign": False}
    if pos == 0 or neg == 0:  # one sign throughout: as structured as residuals can be (no z: sd 0)
        return {"runs": runs, "expected": None, "z": None, "one_sign": True}
    mu = 2.0 * pos * neg / n + 1.0
    var = (mu - 1.0) * (mu - 2.0) / (n - 1.0)
    return {"runs": runs, "expected": mu, "z": (runs - mu) / math.sqrt(var), "one_sign": False}


def lag1(r: np.ndarray) -> dict:
    """The lag-1 autocorrelation of ``r`` (not centred) and its z = rho_1 sqrt(n)."""
    r = np.asarray(r, dtype=float)
    ss = float(np.sum(r * r))
    if len(r) < MIN_RESIDUALS or ss == 0:
        return {"rho": None, "z": None}
    rho = float(np.sum(r[1:] * r[:-1]) / ss)
    return {"rho": rho, "z": rho * math.sqrt(len(r))}


def channel(name: str, r: np.ndarray, sigma: float, estimated: bool, dof_share: float) -> dict:
    """The tests of one channel: its statistics and, when one fails, ``failure`` (a phrase)."""
    from scipy import stats

    r = np.asarray(r, dtype=float)
    chi2 = float(np.sum((r / sigma) ** 2))
    nu = max(len(r) * dof_share, 1.0)
    p = None if estimated else float(stats.chi2.sf(chi2, nu))
    runs, ac = runs_test(r), lag1(r)
    failure = None
    if p is not None and p < CHI2_ALPHA and chi2 / nu > CHI2_FACTOR:
        failure = (f"the residuals of {name} are larger than its given noise (reduced chi^2 {chi2 / nu:.3g}, "
                   f"p = {p:.2g}; rms {math.sqrt(chi2 / len(r)) * sigma:.4g} against sigma {sigma:.4g})")
    elif runs["one_sign"]:
        failure = f"every residual of {name} has the same sign (runs test: 1 run)"
    elif runs["z"] is not None and runs["z"] < -STRUCTURE_Z:
        failure = (f"the residuals of {name} run in long stretches of one sign (runs test: {runs['runs']} "
                   f"runs, {runs['expected']:.4g} expected, z = {runs['z']:.3g}, below -{STRUCTURE_Z:g})")
    elif ac["z"] is not None and ac["z"] > STRUCTURE_Z:
        failure = (f"the residuals of {name} are correlated from sample to sample (lag-1 "
                   f"autocorrelation {ac['rho']:.3g}, z = {ac['z']:.3g}, above {STRUCTURE_Z:g})")
    return {"chi2": chi2, "dof": nu, "reduced_chi2": chi2 / nu, "p_chi2": p, "noise_estimated": estimated,
            "runs": runs["runs"], "runs_expected": runs["expected"], "runs_z": runs["z"],
            "one_sign": runs["one_sign"],
            "lag1_autocorrelation": ac["rho"], "lag1_z": ac["z"], "passed": failure is None,
            "failure": failure}


def goodness(residuals: dict[str, np.ndarray], sigma: dict[str, float], estimated, k: int) -> dict:
    """Every channel's tests (:func:`channel`), k fitted parameters; ``estimated``: the channels whose
    noise was estimated from these residuals."""
    n = sum(len(r) for r in residuals.values())
    share = 1.0 - k / n if n > k else 1.0 / max(n, 1)
    return {c: channel(c, r, sigma[c], c in estimated, share) for c, r in residuals.items()}


def misfit_reason(tests: dict) -> str | None:
    """One line saying why the fit is a misfit (the first failing channel), or None when all pass."""
    failed = [t["failure"] for t in tests.values() if t["failure"]]
    if not failed:
        return None
    more = f" (and {len(failed) - 1} more channel{'s' * (len(failed) > 2)})" if len(failed) > 1 else ""
    return (f"misfit: {failed[0]}{more}: the model does not describe these data (a shifted touch-down, "
            "a wrong unit, swapped or sign-flipped channels, correlated noise, or a model that lacks what "
            "the data show)")


__all__ = ["CHI2_ALPHA", "CHI2_FACTOR", "STRUCTURE_Z", "goodness", "lag1", "misfit_reason", "runs_test"]
