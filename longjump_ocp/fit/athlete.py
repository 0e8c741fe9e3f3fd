"""One athlete's fit, end to end: the measured take-off, the estimate with its uncertainty and
identifiability, the fitted athlete's optimum with error bars, and (optionally) a parametric
bootstrap that checks them. :func:`fit_athlete` runs it; :class:`FitResult` holds it, is *sealed*
when the fit failed (asking for an estimate raises :class:`FitFailed`), and writes the summary that
``longjump-ocp fit --json`` prints.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import arguments as check
from ..arguments import checked
from ..config import Config, ConfigError
from ..ocp import Problem, optimize
from ..simulate import simulate
from .advice import BOOTSTRAP_FACTOR, bootstrap, optimum_with_errors, problem_from, propagate
from .data import Measured
from .estimate import Fit, FitFailed, Uncertainty, fit_channels, silent, symbol, uncertainty
from .goodness import goodness, misfit_reason
from .lab import read_fit_data
from .residuals import OFFSET_KEY
from .sanity import check_takeoff
from .section import CHANNELS, FitSpec, check_bootstrap_cost, load_fit, replicate_seconds
from .text import summary_text


@dataclass
class FitResult:
    """A fit of ``spec``'s parameters to ``measured`` at ``cfg`` (the measured touch-down and body),
    and what follows from it."""

    cfg: Config
    spec: FitSpec
    problem: Problem
    measured: Measured
    names: tuple[str, ...]  #: the channels that entered the fit
    fit: Fit
    uncertainty: Uncertainty | None = None
    optimum: dict | None = None
    bootstrap: dict | None = None
    #: the goodness-of-fit tests per channel (:mod:`.goodness`), when the search converged
    goodness: dict | None = None
    #: what the checks of the data against physics found suspicious (:mod:`.sanity`), one line each
    data_warnings: tuple[str, ...] = ()
    #: the plausibility verdict on the fitted athlete's jump (:mod:`longjump_ocp.plausibility`)
    plausibility: dict | None = None

    def __post_init__(self):
        check.attributes(self, cfg=check.instance(Config, "load_config(...)"),
                         spec=check.instance(FitSpec, "the second item of load_fit(path)"),
                         problem=check.instance(Problem, "the third item of load_fit(path)"),
                         measured=check.instance(Measured, "read_measured(path)"), fit=check.instance(Fit))

    @property
    def status(self) -> str:
        """``converged`` (an answer), ``misfit`` (the search converged, but the residuals say that the
        model does not describe the data: :mod:`.goodness`) or ``failed``."""
        if not self.fit.ok:
            return "failed"
        return "misfit" if self.misfit else "converged"

    @property
    def misfit(self) -> str | None:
        """Why the fit is a misfit (one line), or None."""
        return misfit_reason(self.goodness) if self.goodness and self.fit.ok else None

    @property
    def reason(self) -> str:
        return self.misfit or self.fit.reason

    @property
    def ok(self) -> bool:
        return self.status == "converged"

    def _sealed(self):
        if not self.ok:
            what = "is a misfit" if self.status == "misfit" else "failed"
            raise FitFailed(f"the fit {what} ({self.reason}): it has no estimate")

    def _offset(self) -> float:
        """The touch-down instant [s] in the data's time: fitted, or as the fit section holds it."""
        return self._point()[OFFSET_KEY] if self.spec.fits_offset else self.spec.fixed_offset

    def summary_errors(self) -> dict[str, float | None]:
        """The propagated standard error of every fitted parameter and (with an optimum) of its
        decisions and distance, None where undetermined; parameters the data do not determine are
        marked by :data:`NOT_DETERMINED`."""
        u = self.uncertainty
        out = {k: (_num(u.std_error[i]) if u.determined[i] else NOT_DETERMINED)
               for i, k in enumerate(self.fit.keys)}
        if self.optimum and self.optimum.get("status") == "converged":
            out.update(self.optimum["std_error"])
        return out

    def model_channels(self) -> dict[str, np.ndarray] | None:
        """The model's channels where the search ended (also for a misfit, to show how it misses the
        data; None when no search converged). Not an answer: :meth:`fitted` is."""
        if not self.fit.ok:
            return None
        return {c: self.fit.evaluation.values[c] for c in self.names}

    @property
    def estimate(self) -> dict[str, float | None]:
        """The fitted parameters [config units; the touch-down instant, when fitted, in s], None for a
        parameter the data do not determine (FitFailed if the fit failed or is a misfit)."""
        self._sealed()
        ok = self.uncertainty.determined
        return {k: (v if ok[i] else None) for i, (k, v) in enumerate(self._point().items())}

    def _point(self) -> dict[str, float]:
        """Where the search ended, every fitted parameter (also those the data do not determine)."""
        return {k: float(v) for k, v in zip(self.fit.keys, self.fit.theta, strict=True)}

    @property
    def base(self) -> Config:
        """``cfg`` with the fixed parameters at their values (what the fit varied the others in)."""
        return self.cfg.replace(**self.spec.fixed) if self.spec.fix else self.cfg

    def fitted_config(self) -> Config:
        """The config of the fitted athlete: ``cfg`` with the fixed and the fitted values (a parameter
        the data do not determine where the search left it: what follows from it is undetermined)."""
        self._sealed()
        return self.base.replace(**_model_part(self._point()))

    @property
    def t(self) -> np.ndarray:
        return self.measured.t

    def fitted(self) -> dict[str, np.ndarray]:
        """The model's channels at the sample times, at the estimate."""
        self._sealed()
        return {c: self.fit.evaluation.values[c] for c in self.names}

    def residuals(self) -> dict[str, np.ndarray]:
        """Fitted minus measured, per channel [N or m]."""
        f = self.fitted()
        return {c: f[c] - self.measured.channels[c] for c in self.names}

    def text(self) -> str:
        """The fit on the terminal (:func:`.text.summary_text` of its summary)."""
        return summary_text(self.summary)

    @property
    def summary(self) -> dict:
        """Everything ``--json`` prints: plain JSON types, null where a value is undetermined."""
        s: dict = {"status": self.status, "reason": self.reason,
                   "data": {"file": self.spec.data, "samples": int(len(self.t)), "channels": list(self.names),
                            "synthetic": bool(self.measured.synthetic),
                            "contact_end": float(self.measured.contact_end()),
                            "warnings": list(self.data_warnings)},
                   "parameters": list(self.fit.keys),
                   "fixed": self.spec.fixed,
                   "starts": [vars(st) for st in self.fit.starts],
                   "minima": [{"estimate": e, "chi2": c} for e, c in self.fit.minima],
                   "evaluations": self.fit.evaluations, "seconds": self.fit.seconds}
        if self.goodness is not None and self.fit.ok:
            s["goodness"] = self.goodness
            model = self.model_channels()
            s["residual_rms"] = {c: float(np.sqrt(np.mean((model[c] - self.measured.channels[c]) ** 2)))
                                 for c in self.names}
        if not self.ok:
            return s
        u, ev = self.uncertainty, self.fit.evaluation
        keys = self.fit.keys
        res = self.residuals()
        n = sum(len(v) for v in res.values())
        chi2 = float(sum(np.sum((res[c] / self.fit.sigma[c]) ** 2) for c in self.names))
        cov = u.answer_covariance()
        se_T = math.sqrt(float(propagate(ev.dT[None, :], cov)[0, 0])) if ev.dT is not None else None
        ok = u.determined

        def given(i, x):  # a number only for a parameter the data determine
            return _num(x) if ok[i] else None

        s.update({
            "estimate": self.estimate,
            "not_determined": {k: w for k, w in zip(keys, u.undetermined, strict=True) if w},
            "std_error": {k: given(i, u.std_error[i]) for i, k in enumerate(keys)},
            "relative_std_error": {k: given(i, u.std_error[i] / abs(self.fit.theta[i]))
                                   if self.fit.theta[i] else None for i, k in enumerate(keys)},
            "ci95": {k: [given(i, u.ci95[i, 0]), given(i, u.ci95[i, 1])] for i, k in enumerate(keys)},
            "correlation": {k: {m: _num(u.correlation[i, j]) if ok[i] and ok[j] else None
                                for j, m in enumerate(keys)} for i, k in enumerate(keys)},
            "identifiable": {k: bool(u.identifiable[i]) for i, k in enumerate(keys)},
            "at_bound": {k: bool(u.at_bound[i]) for i, k in enumerate(keys)},
            "identifiability": {"statements": [*u.statements, *_minima_statement(self.fit)],
                                "singular_values": [float(x) for x in u.singular_values],
                                "directions": [[float(x) for x in u.directions[:, j]]
                                               for j in range(len(keys))],
                                "max_relative_error": self.spec.max_relative_error},
            "symbols": {k: symbol(k) for k in keys},
            "noise": {c: {"sigma": float(self.fit.sigma[c]), "estimated": c in self.fit.estimated_noise}
                      for c in self.names},
            "chi2": chi2, "dof": int(u.dof), "reduced_chi2": chi2 / u.dof, "n_residuals": n,
            "contact_time": {"model": float(ev.contact_time), "std_error": _num(se_T),
                             "data": float(self.measured.contact_end()) - self._offset()},
            "time_offset": {"value": self._offset(), "fitted": self.spec.fits_offset},
            "ending": ev.ending,
        })
        if self.plausibility is not None:
            s["plausibility"] = self.plausibility
        if self.optimum is not None:
            s["optimum"] = self.optimum
        if self.bootstrap is not None:
            s["bootstrap"] = self.bootstrap
        return s

    def save(self, folder: str | Path, figures: bool = True) -> Path:
        """Write the fit's result folder atomically (see :mod:`.folder`): the summary, the channels,
        the data, the config that re-runs the fit, the report and its figures (unless ``figures``
        is False)."""
        from .folder import save

        return save(self, folder, figures)

    @classmethod
    def load(cls, folder: str | Path):
        """A fit's folder read back, verified against its manifest: a :class:`.folder.LoadedFit`
        (sealed like a failed FitResult when the fit failed). Raises ResultFolderError."""
        from .folder import load

        return load(folder)


#: marks a parameter the data do not determine in :meth:`FitResult.summary_errors`
NOT_DETERMINED = "not determined"


def compare_bootstrap(out: dict, errors: dict) -> dict:
    """The bootstrap ``out`` with its spread set against the propagated standard errors ``errors``:
    a parameter the data do not determine has no bootstrap number either (its replicates start at a
    point the data do not pin); a spread that differs from the propagated standard error by more than
    :data:`~.advice.BOOTSTRAP_FACTOR` either way is listed under ``disagreement``, with a statement."""
    std, mean = out.get("std"), out.get("mean")
    if std is None:
        return out
    out["not_determined"] = [k for k in std if errors.get(k) == NOT_DETERMINED]
    for k in out["not_determined"]:
        std[k] = mean[k] = None
    out["disagreement"], out["statements"] = {}, []
    for k, b in std.items():
        se = errors.get(k)
        if b is None or isinstance(se, str):
            continue
        ratio = None if not se else b / se
        if ratio is not None and 1 / BOOTSTRAP_FACTOR <= ratio <= BOOTSTRAP_FACTOR:
            continue
        out["disagreement"][k] = {"std_error": se, "bootstrap_std": b, "ratio": ratio}
        out["statements"].append(
            f"{k}: the bootstrap's standard deviation {b:.3g} " + (
                f"is {ratio:.3g} times the propagated standard error {se:.3g} (more than "
                f"{BOOTSTRAP_FACTOR:g}x apart): the linearisation does not hold there, and neither "
                "number is a reliable error bar" if ratio is not None else
                "stands beside a propagated standard error that is undetermined: the bootstrap's "
                "replicates start at the estimate and do not determine it"))
    for k in out["not_determined"]:
        out["statements"].append(f"{k}: not determined by these data, so the bootstrap gives no spread "
                                 "for it (its replicates would only measure how far the search moves "
                                 "from where it started)")
    return out


def _model_part(values: dict[str, float]) -> dict[str, float]:
    """The config keys of ``values`` (without the touch-down instant)."""
    return {k: v for k, v in values.items() if k != OFFSET_KEY}


def _minima_statement(fit: Fit) -> list[str]:
    if len(fit.minima) < 2:
        return []
    (_, best), others = fit.minima[0], fit.minima[1:]
    return [f"the starts ended at {len(fit.minima)} distinct minima; the best (chi^2 {best:.6g}) is the "
            f"estimate, the others are worse by chi^2 "
            + ", ".join(f"{c - best:.4g}" for _, c in others)
            + " (a difference below ~4 means the data hardly prefer the best)"]


def _num(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def channels_of(measured: Measured, spec: FitSpec) -> tuple[str, ...]:
    """The channels the fit uses: ``fit.channels``, or every channel the data have."""
    have = tuple(c for c in CHANNELS if c in measured.channels)
    if spec.channels is None:
        return have
    for c in spec.channels:
        if c not in measured.channels:
            raise ConfigError(f"fit.channels: {c!r} is not a column of {measured.path or 'the data'} "
                              f"(its channels: {', '.join(have)})")
    return spec.channels


@checked(cfg=check.config, spec=check.instance(FitSpec, "the second item of load_fit(path)"),
         problem=check.instance(Problem, "the third item of load_fit(path)"),
         measured=check.optional(check.instance(Measured, "read_measured(path) or synthesize(cfg)")),
         progress=check.progress)
def fit_athlete(cfg: Config, spec: FitSpec, problem: Problem, measured: Measured | None = None,
                progress=None) -> FitResult:
    """Fit, then (``spec.optimum``) the athlete's optimum with error bars, then (``spec.bootstrap``)
    the bootstrap check. ``measured`` defaults to reading ``spec.data_path`` (any take-off file, with
    the section's lab settings: :func:`~longjump_ocp.fit.lab.read_fit_data`, which also takes the
    touch-down state from the data with ``lab.touchdown``)."""
    tell = progress or silent
    check_bootstrap_cost(spec, problem)  # before anything is read or computed
    if measured is None:
        cfg, measured = read_fit_data(cfg, spec)
    names = channels_of(measured, spec)
    notes = check_takeoff(measured, cfg, names)  # DataError when the data cannot be a take-off
    for note in notes:
        warnings.warn(note, stacklevel=2)
    data = {c: measured.channels[c] for c in names}
    fit = fit_channels(cfg, spec, measured.t, data, progress=tell)  # it holds spec.fix at their guesses
    result = FitResult(cfg=cfg, spec=spec, problem=problem, measured=measured, names=names, fit=fit,
                       data_warnings=tuple(notes))
    if not fit.ok:
        return result
    result.goodness = goodness({c: fit.evaluation.values[c] - data[c] for c in names}, fit.sigma,
                               fit.estimated_noise, len(fit.keys))
    if result.misfit:
        return result  # no estimate, so no optimum and no bootstrap of it
    result.uncertainty = uncertainty(fit, spec)
    # the fitted athlete's own jump, judged by the limits: an estimate can fit and still be no human
    result.plausibility = simulate(result.fitted_config()).plausibility
    if spec.optimum:
        tell(0, 1, "the fitted athlete's optimum")
        model = [i for i, k in enumerate(fit.keys) if k != OFFSET_KEY]  # the optimum does not depend on t0
        cov = result.uncertainty.answer_covariance()[np.ix_(model, model)]
        result.optimum = optimum_with_errors(result.fitted_config(), problem, spec.model_keys, cov,
                                             progress=progress)
    if spec.bootstrap:
        result.bootstrap = _bootstrap(result, tell)
    return result


def _bootstrap(result: FitResult, tell) -> dict:
    spec, fit = result.spec, result.fit
    start = result._point()
    offset = replace(spec.time_offset, guess=start[OFFSET_KEY]) if spec.fits_offset else spec.time_offset
    one = replace(spec, starts=1, noise=tuple(fit.sigma.items()), time_offset=offset, parameters=tuple(
        replace(p, guess=start.get(p.key, p.guess)) for p in spec.parameters))
    base = result.base
    opt = result.optimum if result.optimum and result.optimum.get("status") == "converged" else None
    decisions = tuple(opt["decision"]) if opt else ()

    def fit_again(data):
        f = fit_channels(base, one, result.t, data)
        return f.theta if f.ok else None

    def optimum_at(theta):
        if not opt:
            return ((), 0.0)
        cfg = base.replace(**_model_part(dict(zip(fit.keys, map(float, theta), strict=True))))
        res = optimize(cfg, problem_from(result.problem, opt["decision"]))
        if not res.ok:
            return None
        return [res.decision[d] for d in decisions], float(res.distance)

    each = replicate_seconds(replace(spec, optimum=bool(opt)), result.problem)
    tell(0, spec.bootstrap, f"bootstrap replicates (about {each:.2g} s each)")
    out = bootstrap(fit_again, optimum_at, result.fitted(), fit.sigma, spec.bootstrap, spec.seed + 1,
                    fit.keys, decisions, progress=tell)
    if not opt:
        for part in ("std", "mean"):
            out.get(part, {}).pop("distance", None)
    return compare_bootstrap(out, result.summary_errors())


@checked(path=check.config_file, overrides=check.overrides, progress=check.progress)
def run_fit(path: str | Path, overrides: list[str] | None = None, progress=None) -> FitResult:
    """Read a fit config (and its data) and fit: what ``longjump-ocp fit CONFIG`` runs."""
    cfg, spec, problem = load_fit(path, overrides)
    return fit_athlete(cfg, spec, problem, progress=progress)


__all__ = ["FitFailed", "FitResult", "fit_athlete", "run_fit"]
