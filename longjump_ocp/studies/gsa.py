"""Global (variance-based) sensitivity analysis of the jump, and its comparison with the gradients.

A config with a ``gsa`` section::

    gsa:
      method: sobol              # or morris (screening: mu*, sigma)
      keys:                      # the uncertain keys and their ranges (uniform over each range)
        muscle.area_ratio: {min: 50, max: 150}           # absolute, config units
        muscle.max_strain_rate: {factor: [0.8, 1.2]}    # relative to the config's value
      samples: 256               # Sobol: N base samples (a power of 2); Morris: trajectories
      outputs: [distance, takeoff_angle_deg]

The keys are sampled with SALib (Saltelli's scheme on a scrambled Sobol' sequence: N (k + 2) jumps for k
keys, N (2k + 2) with ``second_order``; Morris: N (k + 1) jumps on a grid of ``levels`` levels), every
jump runs on the checked batch engine (:func:`~longjump_ocp.batch.run_checked`, one batch), and SALib
estimates the indices: first-order S1 and total ST with bootstrap confidence intervals (Sobol'), the
mean absolute elementary effect mu* with its interval and the spread sigma (Morris).

Jumps that do not take off have no outputs (NaN), and the estimators need every jump of a block
(one base sample's k + 2 jumps, one Morris trajectory). ``failed: drop`` (the default) drops the
blocks that hold such a jump, with a warning and the count in the report: the indices are then those of
the take-offs only (conditional on taking off). ``failed: refuse`` raises :class:`GsaFailed` instead.

The comparison with the local view (:func:`compare`): the AD gradient g_i = dy/dp_i at the config's
base point (:func:`~longjump_ocp.sensitivity.jump_sensitivities`) times the width w_i of the key's
range is the change of y the gradient predicts across the range; for a model linear in the keys,
S1_i = ST_i = (g_i w_i)^2 / sum_j (g_j w_j)^2 (uniform inputs have variance w^2 / 12) and mu*_i =
|g_i| w_i. Where the global indices part from these, the local view misleads: the response is
non-linear over the range, or the key acts through interactions (ST - S1 large).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from statistics import NormalDist
from typing import Any

import numpy as np

from .. import arguments as check
from ..arguments import checked
from ..batch import METHODS as INTEGRATIONS
from ..batch import OUTPUTS, TAKEOFF_CODES, refuse_smoothing, run_checked
from ..budget import JUMP_SECONDS
from ..config import (
    Bounds,
    Config,
    ConfigError,
    Entry,
    check_entries,
    key_value,
    label,
    load_with_section,
    model_key,
    read_bool,
    read_choice,
    read_int,
    read_list,
    read_number,
    register_section,
    short,
    warnings_held,
)
from ..model import from_code
from ..sensitivity import QUANTITIES, NothingToDifferentiate, jump_sensitivities

# the studies' budget (MAX_STORE_JUMPS batch jumps, ~JUMP_SECONDS each) and their alpha_opt per
# jump: an analysis runs on the same batch engine
from .alpha import ALPHA, ALPHA_JUMPS, ALPHA_RANGE, best_alpha, read_alpha_range
from .design import MAX_STORE_JUMPS

METHODS = ("sobol", "morris")  #: the estimators
FAILED = ("drop", "refuse")  #: what to do with the blocks that hold a jump without take-off
MAX_SAMPLES = 2 ** 20  #: base samples (Sobol) or trajectories (Morris)
#: Rows of a sample (jumps before alpha_opt): the sample and the analysed outputs are held in memory,
#: about rows x (keys + outputs) x 8 bytes, and SALib's estimators copy them; the jumps themselves run
#: CHUNK rows at a time (memory flat), so time is the other limit (MAX_STORE_JUMPS batch jumps).
MAX_ROWS = 4_000_000
CHUNK = 8192  #: rows run on the batch engine at a time
MAX_LEVELS = 16  #: levels of the Morris grid
#: The fewest base samples (Sobol) and trajectories (Morris) an analysis takes: below, the bootstrap
#: intervals (measured on the Ishigami function and linear functions of 3 to 32 keys) are wider than
#: the indices' whole range (Sobol: half-widths of 1.2 to 3 at N = 2 and 4) or cover the truth in
#: about 60 % of the draws at a nominal 95 % (Morris: 2 trajectories), and say nothing.
MIN_SAMPLES = {"sobol": 8, "morris": 4}
#: Findings need at least this many (Sobol: and PER_KEY per key, the next power of 2): below, the
#: bootstrap intervals cover the truth less often than they state (75-90 % at a nominal 95 % for
#: N = 8 to 32), and the interaction verdict named a key of a linear function (no interactions) in up
#: to 21 % of the seeds (8 keys at N = 32, 32 keys at N = 64); from 64 (and 4 per key) on, the
#: intervals cover at or above their level and no such verdict came in 100-200 seeds per case.
RELIABLE_SAMPLES = {"sobol": 64, "morris": 8}
PER_KEY = 4  #: Sobol: the base samples per key that findings need (see RELIABLE_SAMPLES)
#: A confidence half-width above this (Sobol: of an S1 or ST; Morris: relative to the largest mu*)
#: leaves the output without findings: "too wide to conclude" (an interval over half the range of an
#: index says little, whatever the sample count).
MAX_HALF_WIDTH = 0.25
#: A key whose S1 and ST (Morris: mu*, relative to the largest) lie below this with their whole
#: intervals has no effect over these ranges.
NEGLIGIBLE = 0.01
#: A global index this far from its local-linear prediction, with its whole interval, makes the
#: comparison say that the local view misleads for that key (Morris: relative to the largest mu*).
DISAGREE = 0.05
#: The lower end of the interval of ST - S1 (bootstrapped as one difference) above this: the key acts
#: through interactions; the same margin for the share of the variance that interactions carry.
INTERACTION = 0.05
FACTOR_BOUNDS = Bounds(1e-3, 1e3)  #: allowed relative range factors
CONFIDENCE_BOUNDS = Bounds(0.5, 1.0, hi_open=True)
RESAMPLES = 100  #: bootstrap resamples of the confidence intervals
#: The outputs: the batch engine's, and alpha_opt, the angle of attack of the longest jump per sample.
OUTPUT_NAMES = (*OUTPUTS, "alpha_opt")
# alpha_opt per sample: :func:`~longjump_ocp.studies.alpha.best_alpha` (ALPHA_JUMPS batch jumps per sample)

DEFAULTS = {"method": "sobol", "samples": 256, "levels": 4, "second_order": False,
            "outputs": ("distance",), "failed": "drop", "seed": 1, "confidence": 0.95,
            "alpha_range": list(ALPHA_RANGE)}
ENTRIES = ("method", "keys", "samples", "levels", "second_order", "outputs", "alpha_range", "failed", "seed",
           "confidence")
SECTION = register_section("gsa", "configs/global_sensitivity.yaml", entries={
    "method": Entry("choice", "sobol: first-order and total Sobol' indices with confidence intervals; "
                    "morris: screening by elementary effects (mu*, sigma)", choices=METHODS),
    "keys": "the uncertain numeric model keys, each {min, max} (config units) or {factor: [lo, hi]} "
            "(relative to the config's value); each sampled uniformly over its range",
    "samples": Entry("int", f"Sobol: N base samples, a power of 2, N (k + 2) jumps for k keys, at "
                     f"least {MIN_SAMPLES['sobol']}; findings need {RELIABLE_SAMPLES['sobol']} and "
                     f"{PER_KEY} per key; Morris: trajectories, N (k + 1) jumps, findings need "
                     f"{RELIABLE_SAMPLES['morris']}", lo=MIN_SAMPLES["morris"], hi=MAX_SAMPLES),
    "levels": Entry("int", "Morris only: levels of the grid (even)", lo=2, hi=MAX_LEVELS),
    "second_order": Entry("bool", "Sobol only: also the second-order indices S2 (N (2k + 2) jumps)"),
    "outputs": f"outputs analysed: a list of {', '.join(OUTPUT_NAMES)} (alpha_opt: the angle of attack of "
               f"the longest jump per sample, {ALPHA_JUMPS} batch jumps each)",
    "alpha_range": "[lo, hi]: the angles of attack [deg] searched for alpha_opt (its maximum inside)",
    "failed": Entry("choice", "jumps without take-off: drop their blocks (base samples or trajectories) "
                    "with a warning, or refuse the analysis", choices=FAILED),
    "seed": Entry("int", "seed of the sampling and of the bootstrap", lo=0, hi=2 ** 31 - 1),
    "confidence": Entry("number", "level of the confidence intervals [-]", bounds=CONFIDENCE_BOUNDS),
}, defaults={**DEFAULTS, "outputs": list(DEFAULTS["outputs"])},
   check=lambda data, cfg, path: parse_gsa(data["gsa"], cfg))


class GsaFailed(ValueError):
    """No analysis: jumps without take-off under ``failed: refuse``, too few blocks left after
    dropping, or an output that is constant over the ranges (the message says which)."""


@dataclass(frozen=True)
class Factor:
    """One uncertain key: its range [lo, hi] in config units; ``factor`` the relative range it came
    from, if it was given so."""

    key: str
    lo: float
    hi: float
    factor: tuple[float, float] | None = None

    @property
    def width(self) -> float:
        return self.hi - self.lo

    def to_dict(self) -> dict:
        return {"factor": list(self.factor)} if self.factor else {"min": self.lo, "max": self.hi}


@dataclass(frozen=True)
class GsaSpec:
    """A validated ``gsa`` section (see the module docstring); built by :func:`parse_gsa`. The
    sampling and analysis functions take any names, so a spec of synthetic factors can test them."""

    factors: tuple[Factor, ...]
    method: str = "sobol"
    samples: int = 256
    levels: int = 4
    second_order: bool = False
    outputs: tuple[str, ...] = ("distance",)
    failed: str = "drop"
    seed: int = 1
    confidence: float = 0.95
    alpha_range: tuple[float, float] = ALPHA_RANGE
    base: dict = field(default_factory=dict, compare=False)  # the config values the factors came from

    def __post_init__(self):
        """Every entry's type and range (one-line ConfigError), for Python callers; the keys are
        checked as model keys where jumps run (:func:`run_gsa`), as sampling and analysis take any."""
        factors = self.factors
        if not (isinstance(factors, tuple | list) and factors and all(isinstance(f, Factor)
                                                                      for f in factors)):
            raise ConfigError(f"GsaSpec: factors = {short(factors)}: must be a non-empty tuple of "
                              "Factor(key, lo, hi)")
        object.__setattr__(self, "factors", tuple(factors))
        anything = Bounds(-math.inf, math.inf)
        for f in self.factors:
            where = f"GsaSpec: factor {label(f.key)}"
            if not read_number(f"{where} lo", f.lo, anything) < read_number(f"{where} hi", f.hi, anything):
                raise ConfigError(f"{where}: lo = {f.lo:g} must be below hi = {f.hi:g}")
        if len(set(self.keys)) != len(self.keys):
            raise ConfigError(f"GsaSpec: factors: a key appears twice ({', '.join(map(label, self.keys))})")
        read_choice("GsaSpec: method", self.method, METHODS)
        object.__setattr__(self, "samples", read_int("GsaSpec: samples", self.samples, 1, MAX_SAMPLES))
        check_samples("GsaSpec: samples", self.method, self.samples)
        object.__setattr__(self, "levels", read_int("GsaSpec: levels", self.levels, 2, MAX_LEVELS))
        object.__setattr__(self, "second_order", read_bool("GsaSpec: second_order", self.second_order))
        outputs = read_list("GsaSpec: outputs", self.outputs, len(OUTPUT_NAMES), "output names")
        object.__setattr__(self, "outputs", tuple(read_choice("GsaSpec: outputs", o, OUTPUT_NAMES)
                                                  for o in outputs))
        read_choice("GsaSpec: failed", self.failed, FAILED)
        object.__setattr__(self, "seed", read_int("GsaSpec: seed", self.seed, 0, 2 ** 31 - 1))
        object.__setattr__(self, "confidence", read_number("GsaSpec: confidence", self.confidence,
                                                           CONFIDENCE_BOUNDS))
        object.__setattr__(self, "alpha_range", read_alpha_range("GsaSpec: alpha_range", self.alpha_range))

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(f.key for f in self.factors)

    @property
    def block(self) -> int:
        """Jumps per block: one base sample (Sobol) or one trajectory (Morris)."""
        k = len(self.factors)
        if self.method == "morris":
            return k + 1
        return 2 * k + 2 if self.second_order else k + 2

    @property
    def jumps(self) -> int:
        """Rows of the sample (one jump each, and :data:`ALPHA_JUMPS` more each for alpha_opt)."""
        return self.samples * self.block

    @property
    def cost(self) -> int:
        """Batch jumps the analysis runs."""
        return self.jumps * (1 + (ALPHA_JUMPS if "alpha_opt" in self.outputs else 0))

    def problem(self) -> dict:
        """The SALib problem."""
        return {"num_vars": len(self.factors), "names": list(self.keys),
                "bounds": [[f.lo, f.hi] for f in self.factors]}

    def to_dict(self) -> dict:
        """The ``gsa`` section that re-runs this analysis."""
        d = {"method": self.method, "keys": {f.key: f.to_dict() for f in self.factors},
             "samples": self.samples, "outputs": list(self.outputs), "failed": self.failed,
             "seed": self.seed, "confidence": self.confidence}
        if "alpha_opt" in self.outputs:
            d["alpha_range"] = list(self.alpha_range)
        if self.method == "morris":
            d["levels"] = self.levels
        else:
            d["second_order"] = self.second_order
        return d


def _cost(jumps: int) -> str:
    return f"would need about {jumps * JUMP_SECONDS / 60:.3g} min (at ~{JUMP_SECONDS * 1e6:.0f} us per jump)"


def _factor(cfg: Config, key: Any, spec: Any) -> Factor:
    where = f"gsa.keys.{label(key)}"
    key = model_key("gsa.keys", key)
    if not isinstance(spec, dict):
        raise ConfigError(f"{where} = {short(spec)}: must be {{min: LO, max: HI}} or {{factor: [LO, HI]}}")
    if "factor" in spec:
        check_entries(where, spec, ("factor",))
        lohi = read_list(f"{where}.factor", spec["factor"], 2)
        if len(lohi) != 2:
            raise ConfigError(f"{where}.factor = {short(lohi)}: must be two numbers [LO, HI]")
        flo, fhi = (read_number(f"{where}.factor", v, FACTOR_BOUNDS) for v in lohi)
        v = cfg.get(key)
        lo, hi = sorted((flo * v, fhi * v))
        if not flo < fhi or lo == hi:
            raise ConfigError(f"{where}.factor = {short(lohi)}: must give a range LO < HI about "
                              f"{key} = {v:g}")
        key_value(f"{where}.factor", key, lo)
        key_value(f"{where}.factor", key, hi)
        return Factor(key, lo, hi, (flo, fhi))
    check_entries(where, spec, ("min", "max", "factor"), ("min", "max"))
    lo, hi = key_value(f"{where}.min", key, spec["min"]), key_value(f"{where}.max", key, spec["max"])
    if not lo < hi:
        raise ConfigError(f"{where}: min = {lo:g} must be below max = {hi:g}")
    return Factor(key, lo, hi)


def parse_gsa(data: Any, cfg: Config) -> GsaSpec:
    """The validated ``gsa`` section (one-line :class:`ConfigError` for anything wrong)."""
    data = check_entries("gsa", data, ENTRIES, ("keys",), what="with 'keys' (and 'method', 'samples', ...)")
    d = {**DEFAULTS, **{k: v for k, v in data.items() if k != "keys"}}
    method = read_choice("gsa.method", d["method"], METHODS)
    keys = data["keys"]
    if not isinstance(keys, dict) or not keys:
        raise ConfigError(f"gsa.keys = {short(keys)}: must be a non-empty mapping of model keys to "
                          "{min, max} or {factor: [lo, hi]}")
    factors = tuple(_factor(cfg, k, v) for k, v in keys.items())
    k = len(factors)
    if method == "morris" and "second_order" in data:
        raise ConfigError("gsa.second_order: Sobol only (method: morris has no second-order indices)")
    if method == "sobol" and "levels" in data:
        raise ConfigError("gsa.levels: Morris only (method: sobol samples a Sobol' sequence)")
    second = read_bool("gsa.second_order", d["second_order"])
    outs = read_list("gsa.outputs", d["outputs"], len(OUTPUT_NAMES), "output names")
    outputs = tuple(read_choice("gsa.outputs", o, OUTPUT_NAMES) for o in outs)
    if len(set(outputs)) != len(outputs):
        raise ConfigError(f"gsa.outputs = {short(outs)}: an output is listed twice")
    alpha_range = ALPHA_RANGE
    if "alpha_range" in data:
        if "alpha_opt" not in outputs:
            raise ConfigError("gsa.alpha_range: only with alpha_opt among the outputs")
        alpha_range = read_alpha_range("gsa.alpha_range", data["alpha_range"])
    if "alpha_opt" in outputs and ALPHA in {f.key for f in factors}:
        raise ConfigError(f"gsa.keys.{ALPHA}: alpha_opt is the best angle of attack, which cannot also be "
                          "an uncertain key")
    block = (k + 1) if method == "morris" else (2 * k + 2 if second else k + 2)
    per_row = block * (1 + (ALPHA_JUMPS if "alpha_opt" in outputs else 0))
    cap = min(MAX_SAMPLES, MAX_ROWS // block, MAX_STORE_JUMPS // per_row)
    samples = read_int("gsa.samples", d["samples"], 1, max(MIN_SAMPLES[method], cap),
                       "base samples" if method == "sobol" else "trajectories",
                       why=lambda n: f"{n} x {per_row} = {n * per_row} batch jumps {_cost(n * per_row)}")
    if method == "sobol" and samples & (samples - 1):
        raise ConfigError(f"gsa.samples = {samples}: must be a power of 2 for Sobol' sampling "
                          f"(e.g. {1 << (samples.bit_length() - 1)} or {1 << samples.bit_length()})")
    check_samples("gsa.samples", method, samples)
    levels = read_int("gsa.levels", d["levels"], 2, MAX_LEVELS, "levels of the Morris grid")
    if levels % 2:
        raise ConfigError(f"gsa.levels = {levels}: must be even (SALib's Morris step needs it)")
    seed = read_int("gsa.seed", d["seed"], 0, 2 ** 31 - 1, "seed")
    conf = read_number("gsa.confidence", d["confidence"], CONFIDENCE_BOUNDS, "confidence level")
    failed = read_choice("gsa.failed", d["failed"], FAILED)
    return GsaSpec(factors, method, samples, levels, second, outputs, failed, seed, conf, alpha_range,
                   base={f.key: cfg.get(f.key) for f in factors})


def reliable_samples(method: str, keys: int) -> int:
    """The base samples (Sobol) or trajectories (Morris) that findings need for ``keys`` keys
    (:data:`RELIABLE_SAMPLES`, :data:`PER_KEY`)."""
    if method == "morris":
        return RELIABLE_SAMPLES["morris"]
    return max(RELIABLE_SAMPLES["sobol"], 1 << max(PER_KEY * keys - 1, 0).bit_length())


def check_samples(where: str, method: str, samples: int) -> None:
    """Refuse fewer samples than :data:`MIN_SAMPLES` (one line naming the entry, the value and the
    minimum)."""
    least = MIN_SAMPLES[method]
    if samples < least:
        what = "base samples for Sobol' indices" if method == "sobol" else "trajectories for a Morris screen"
        raise ConfigError(f"{where} = {samples}: at least {least} {what} (fewer give bootstrap intervals "
                          "that say nothing)")


def check_factors(spec: GsaSpec) -> None:
    """Refuse a factor that is not a model key, or whose range leaves the key's allowed range (one
    line), before any jump runs."""
    for f in spec.factors:
        where = f"gsa.keys.{label(f.key)}"
        model_key(where, f.key)
        key_value(f"{where} lo", f.key, f.lo)
        key_value(f"{where} hi", f.key, f.hi)


@checked(path=check.config_file, overrides=check.overrides)
def load_gsa(path, overrides=None) -> tuple[Config, GsaSpec]:
    """The model config (``--set`` overrides applied) and its validated ``gsa`` section; relative
    ranges are taken about the overridden values."""
    with warnings_held():  # a refusal is the one line printed
        cfg, section = load_with_section(path, SECTION, overrides)
        refuse_smoothing(cfg, "a global sensitivity analysis")
    return cfg, parse_gsa(section, cfg)


# --------------------------------------------------------------------------- sampling and analysis

def sample(spec: GsaSpec) -> np.ndarray:
    """The sample (jumps x keys, config units), in blocks of :attr:`GsaSpec.block` rows."""
    if spec.method == "sobol":
        from SALib.sample import sobol

        return sobol.sample(spec.problem(), spec.samples, calc_second_order=spec.second_order,
                            seed=spec.seed)
    from SALib.sample import morris

    return morris.sample(spec.problem(), spec.samples, num_levels=spec.levels, seed=spec.seed)


def complete_blocks(spec: GsaSpec, ok: np.ndarray) -> np.ndarray:
    """Per row: whether every row of its block is ``ok`` (rows come in blocks of ``spec.block``)."""
    blocks = np.asarray(ok, dtype=bool).reshape(-1, spec.block).all(axis=1)
    return np.repeat(blocks, spec.block)


def analyze(spec: GsaSpec, X: np.ndarray, y: np.ndarray) -> dict:
    """The indices of one output ``y`` (one value per row of ``X``, every value finite, whole blocks),
    each with the half-width of its ``spec.confidence`` interval (``_conf``): Sobol: ``S1``, ``ST``
    and ``ST_S1`` (ST - S1) per key, ``S1_sum``, and ``S2`` per pair ``"a x b"`` with second order;
    Morris: ``mu``, ``mu_star`` and ``sigma`` per key (``mu`` without interval). The intervals are
    normal bootstrap intervals from :data:`RESAMPLES` resamples of the blocks (base samples or
    trajectories), the same resamples for every index, so a difference (ST - S1, a sum) is
    bootstrapped as one number. Raises :class:`GsaFailed` if ``y`` is constant."""
    y = np.asarray(y, dtype=float)
    if not np.all(np.isfinite(y)):
        raise ValueError("analyze: every output must be finite (drop or refuse the failed blocks first)")
    if y.size < 2 * spec.block:
        raise GsaFailed(f"{y.size // spec.block} block(s) of jumps: too few for an analysis")
    if np.ptp(y) == 0:
        raise GsaFailed("the output is the same at every sample: nothing to apportion")
    rng = np.random.default_rng(spec.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # SALib's own divisions at tiny variance
        if spec.method == "sobol":
            est, draws, labels = _sobol_draws(spec, y, rng)
        else:
            est, draws, labels = _morris_draws(spec, np.asarray(X, dtype=float), y, rng)
    z = NormalDist().inv_cdf(0.5 + spec.confidence / 2)
    out = {}
    for name, est_value in est.items():
        half = z * np.std(draws[name], axis=0, ddof=1) if name in draws else None
        if labels.get(name) is None:  # a single number
            out[name] = float(est_value)
            out[f"{name}_conf"] = float(half)
            continue
        out[name] = dict(zip(labels[name], map(float, est_value), strict=True))
        if half is not None:
            out[f"{name}_conf"] = dict(zip(labels[name], map(float, half), strict=True))
    return out


def _sobol_draws(spec: GsaSpec, y: np.ndarray, rng: np.random.Generator) -> tuple[dict, dict, dict]:
    """SALib's estimators (S1: Saltelli et al. 2010, ST: Jansen, S2: Saltelli 2002) on the output
    standardised as SALib does, and on each bootstrap resample of the base samples (drawn as SALib
    draws them: the same intervals as ``SALib.analyze.sobol`` for a seed above 0)."""
    from SALib.analyze.sobol import first_order, second_order, separate_output_values, total_order

    keys, k = list(spec.keys), len(spec.factors)
    n = y.size // spec.block
    y = (y - y.mean()) / y.std()
    A, B, AB, BA = separate_output_values(y, k, n, spec.second_order)
    r = rng.integers(n, size=(n, RESAMPLES))
    Ar, Br = A[r], B[r]
    est = {"S1": np.array([first_order(A, AB[:, j], B) for j in range(k)]),
           "ST": np.array([total_order(A, AB[:, j], B) for j in range(k)])}
    draws = {"S1": np.stack([first_order(Ar, AB[r, j], Br) for j in range(k)], axis=1),
             "ST": np.stack([total_order(Ar, AB[r, j], Br) for j in range(k)], axis=1)}
    for d in (est, draws):
        d["ST_S1"] = d["ST"] - d["S1"]
        d["S1_sum"] = d["S1"].sum(axis=-1)
    labels = {"S1": keys, "ST": keys, "ST_S1": keys, "S1_sum": None}
    if spec.second_order:
        pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
        est["S2"] = np.array([second_order(A, AB[:, i], AB[:, j], BA[:, i], B) for i, j in pairs])
        draws["S2"] = np.stack([second_order(Ar, AB[r, i], AB[r, j], BA[r, i], Br) for i, j in pairs], axis=1)
        labels["S2"] = [f"{keys[i]} x {keys[j]}" for i, j in pairs]
    return est, draws, labels


def elementary_effects(spec: GsaSpec, X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Morris' elementary effects (trajectories x keys) as SALib defines them: the change of y per
    step of a key, the step measured in units of the key's range (so for a linear key, its slope
    times the width of its range). Each step of a trajectory moves one key."""
    k = len(spec.factors)
    lo = np.array([f.lo for f in spec.factors])
    width = np.array([f.width for f in spec.factors])
    du = np.diff(((X - lo) / width).reshape(-1, k + 1, k), axis=1)  # trajectories x steps x keys
    dy = np.diff(y.reshape(-1, k + 1), axis=1)
    moved = np.abs(du).argmax(axis=2)[..., None]  # the key each step moves
    effects = np.empty_like(dy)
    np.put_along_axis(effects, moved[..., 0], dy / np.take_along_axis(du, moved, axis=2)[..., 0], axis=1)
    return effects


def _morris_draws(spec: GsaSpec, X: np.ndarray, y: np.ndarray,
                  rng: np.random.Generator) -> tuple[dict, dict, dict]:
    """mu, mu* and sigma of the elementary effects, and mu* and sigma of each bootstrap resample of
    the trajectories (one resample at a time: a screen of many trajectories stays in memory)."""
    ee = elementary_effects(spec, X, y)
    keys = list(spec.keys)
    est = {"mu": ee.mean(axis=0), "mu_star": np.abs(ee).mean(axis=0), "sigma": ee.std(axis=0, ddof=1)}
    draws = {"mu_star": np.empty((RESAMPLES, ee.shape[1])), "sigma": np.empty((RESAMPLES, ee.shape[1]))}
    for i in range(RESAMPLES):
        e = ee[rng.integers(ee.shape[0], size=ee.shape[0])]
        draws["mu_star"][i], draws["sigma"][i] = np.abs(e).mean(axis=0), e.std(axis=0, ddof=1)
    return est, draws, dict.fromkeys(est, keys)


# --------------------------------------------------------------------------- what the indices support

#: An index this far outside [0, 1] (beyond its interval) counts as outside (rounding).
_ROUNDING = 1e-9


def rank_ranges(values: dict[str, float], half: dict[str, float]) -> dict[str, list[int]]:
    """Per key, [best, worst] rank that the intervals value +- half allow: a key is certainly above
    another only where their intervals do not overlap."""
    lo = {k: values[k] - half[k] for k in values}
    hi = {k: values[k] + half[k] for k in values}
    n = len(values)
    return {k: [1 + sum(lo[j] > hi[k] for j in values), n - sum(hi[j] < lo[k] for j in values)]
            for k in values}


def _status(spec: GsaSpec, idx: dict, blocks: int) -> tuple[str, str]:
    """``resolved``, or why the indices support no findings (the first reason that applies)."""
    k = len(spec.factors)
    needed = reliable_samples(spec.method, k)
    what = "base samples" if spec.method == "sobol" else "trajectories"
    if blocks < needed:
        return "too few samples", (f"{blocks} {what} analysed; findings need {needed} for {k} keys "
                                   "(raise gsa.samples)")
    if spec.method == "sobol":
        checked_indices = [(f"{name} of {key}", idx[name][key], idx[f"{name}_conf"][key])
                           for name in ("S1", "ST") for key in spec.keys]
        checked_indices.append(("the sum of S1", idx["S1_sum"], idx["S1_sum_conf"]))
        for what_index, v, c in checked_indices:
            if v - c > 1 + _ROUNDING or v + c < -_ROUNDING:
                return "unreliable", (f"{what_index} = {v:.2f} ± {c:.2f} lies outside [0, 1], which exact "
                                      f"indices cannot: a sign of too few samples (raise gsa.samples)")
        widest = max(max(idx[f"{name}_conf"].values()) for name in ("S1", "ST"))
    else:
        top = max(idx["mu_star"].values())
        widest = max(idx["mu_star_conf"].values()) / top if top > 0 else 0.0
    if widest > MAX_HALF_WIDTH:
        of = "" if spec.method == "sobol" else " of the largest mu*"
        return "too wide to conclude", (f"intervals up to ±{widest:.2f}{of}, above ±{MAX_HALF_WIDTH:g} "
                                        "(raise gsa.samples)")
    return "resolved", ""


def findings(spec: GsaSpec, idx: dict, blocks: int) -> dict:
    """What the indices of one output (:func:`analyze`, from ``blocks`` analysed base samples or
    trajectories) support, from their intervals alone; no jump is needed, so analytic functions
    test it. ``status`` is ``resolved``, or ``too few samples`` (fewer blocks than
    :func:`reliable_samples`), ``unreliable`` (an index outside [0, 1] by more than its interval) or
    ``too wide to conclude`` (a half-width above :data:`MAX_HALF_WIDTH`), with ``why``; then nothing
    is found: every rank spans [1, k] and the lists are empty. Otherwise: ``rank`` per key (best,
    worst: :func:`rank_ranges` of ST or mu*), ``above`` (the keys each is certainly above),
    ``no_effect`` (S1 and ST, or mu* relative to the largest, below :data:`NEGLIGIBLE` with their
    intervals), and for Sobol ``interactions`` (the interval of ST - S1 above :data:`INTERACTION`),
    ``unresolved_interactions`` (ST - S1 above it, its interval not) and ``interaction_share``
    (1 - sum of S1: ``interactions``, ``one by one`` or ``not resolved``)."""
    status, why = _status(spec, idx, blocks)
    keys, k = list(spec.keys), len(spec.factors)
    found = {"status": status, "why": why, "samples": blocks,
             "needed": reliable_samples(spec.method, k), "rank": {key: [1, k] for key in keys},
             "above": {key: [] for key in keys}, "no_effect": []}
    if spec.method == "sobol":
        found.update(interactions=[], unresolved_interactions=[], interaction_share="not resolved")
    if status != "resolved":
        return found
    gi = global_index(spec)
    value, half = idx[gi], idx[f"{gi}_conf"]
    found["rank"] = rank_ranges(value, half)
    found["above"] = {a: [b for b in keys if value[a] - half[a] > value[b] + half[b]] for a in keys}
    if spec.method == "sobol":
        found["no_effect"] = [key for key in keys if max(idx[n][key] + idx[f"{n}_conf"][key]
                                                         for n in ("S1", "ST")) <= NEGLIGIBLE]
        d, dc = idx["ST_S1"], idx["ST_S1_conf"]
        found["interactions"] = [key for key in keys if d[key] - dc[key] > INTERACTION]
        found["unresolved_interactions"] = [key for key in keys if d[key] > INTERACTION
                                            and key not in found["interactions"]]
        share, c = 1 - idx["S1_sum"], idx["S1_sum_conf"]
        found["interaction_share"] = ("interactions" if share - c > INTERACTION else
                                      "one by one" if share + c < INTERACTION else "not resolved")
    else:
        top = max(value.values())
        found["no_effect"] = [key for key in keys if value[key] + half[key] <= NEGLIGIBLE * top]
    return found


def global_index(spec: GsaSpec) -> str:
    """The index the global ranking is by: ST (Sobol) or mu* (Morris)."""
    return "ST" if spec.method == "sobol" else "mu_star"


def ranks(values: dict[str, float]) -> dict[str, int]:
    """1 for the largest |value|, 2 for the next, ... (ties in the order given)."""
    order = sorted(values, key=lambda k: -abs(values[k]))
    return {k: i + 1 for i, k in enumerate(order)}


# --------------------------------------------------------------------------- the run

def _columns(cfg: Config, spec: GsaSpec, X: np.ndarray) -> np.ndarray:
    """The parameter vectors of the sample's rows ``X`` (rows x keys): ``cfg``'s with the keys set."""
    return cfg.columns(dict(zip(spec.keys, np.asarray(X, dtype=float).T, strict=True)), n=len(X))


@checked(cfg=check.config, spec=check.instance(GsaSpec, "the second item of load_gsa(path)"),
         progress=check.progress)
def run_gsa(cfg: Config, spec: GsaSpec, progress=None) -> dict:
    """Sample, run every jump (one checked batch), drop or refuse the failed blocks, analyse each
    output, and compare with the local gradients (:func:`compare`). Returns the JSON document of the
    report (without its markdown). ``progress(done, total, text)``, if given, is told of the jumps.
    ``cfg``: a Config, or the path or shipped name of a config file (its model sections); every
    factor of ``spec`` must be a model key with its range inside the key's allowed range."""
    refuse_smoothing(cfg, "a global sensitivity analysis")
    check_factors(spec)
    t0 = time.perf_counter()
    X = sample(spec)
    n = X.shape[0]

    def tell(text: str, done: int = n) -> None:
        if progress is not None:
            progress(done, n, text)

    out = run_rows(cfg, spec, X, None if progress is None else (lambda done: tell("jumps", done)))
    at_edge = out.pop("alpha_opt_at_edge", None)
    tell("analysis")
    t_jumps = time.perf_counter() - t0
    finite = np.all([np.isfinite(out[o]) for o in spec.outputs], axis=0)
    keep = complete_blocks(spec, finite)
    n_failed = int((~finite).sum())
    statuses: dict[str, int] = {}
    took = np.isin(out["status"], TAKEOFF_CODES)
    for j in np.nonzero(~finite)[0]:
        name = "alpha_opt: no take-off in alpha_range" if took[j] else from_code(int(out["status"][j])).value
        statuses[name] = statuses.get(name, 0) + 1
    dropped = int(X.shape[0] // spec.block - keep.sum() // spec.block)
    if n_failed:
        counts = ", ".join(f"{s} {n}" for s, n in sorted(statuses.items()))
        what = "base samples" if spec.method == "sobol" else "trajectories"
        if spec.failed == "refuse":
            raise GsaFailed(f"{n_failed} of {X.shape[0]} jumps do not take off ({counts}); "
                            "narrow the ranges or set gsa.failed: drop")
        warnings.warn(f"gsa: {n_failed} of {X.shape[0]} jumps do not take off ({counts}): "
                      f"{dropped} of {spec.samples} {what} dropped; the indices are those of the "
                      "take-offs", stacklevel=2)
    indices = {o: analyze(spec, X[keep], out[o][keep]) for o in spec.outputs}
    blocks = int(keep.sum()) // spec.block
    found = {o: findings(spec, indices[o], blocks) for o in spec.outputs}
    withheld = [o for o in spec.outputs if found[o]["status"] != "resolved"]
    if withheld:
        warnings.warn(f"gsa: no findings for {', '.join(withheld)}: " + "; ".join(
            f"{found[o]['status']}, {found[o]['why']}" for o in withheld), stacklevel=2)
    t_total = time.perf_counter() - t0
    doc = {"method": spec.method, "keys": {f.key: [f.lo, f.hi] for f in spec.factors},
           "base": {k: cfg.get(k) for k in spec.keys}, "samples": spec.samples,
           "jumps": int(X.shape[0]), "failed_jumps": n_failed, "failed_statuses": statuses,
           "dropped_blocks": dropped, "analysed_jumps": int(keep.sum()),
           "confidence": spec.confidence, "resamples": RESAMPLES, "outputs": list(spec.outputs),
           "indices": indices, "findings": found,
           "batch_jumps": spec.cost,
           "methods": {m: int((out["method"] == i).sum()) for i, m in enumerate(INTEGRATIONS)},
           "time": {"jumps": t_jumps, "analysis": t_total - t_jumps}}
    outside = [f.key for f in spec.factors if not f.lo <= cfg.get(f.key) <= f.hi]
    if outside:
        doc["base_outside"] = outside
        warnings.warn(f"gsa: the base point lies outside the range of {', '.join(outside)}: the gradients "
                      "compared with the global indices are taken outside the analysed region", stacklevel=2)
    if "alpha_opt" in spec.outputs:
        doc["alpha_range"] = list(spec.alpha_range)
        doc["alpha_opt_at_edge"] = int(at_edge[keep].sum())
        if doc["alpha_opt_at_edge"]:
            lo, hi = spec.alpha_range
            warnings.warn(f"gsa: alpha_opt of {doc['alpha_opt_at_edge']} of {int(keep.sum())} analysed jumps "
                          f"lies at an end of alpha_range [{lo:g}, {hi:g}] deg: the "
                          "optimum may lie beyond it, and its indices are those of a censored output; "
                          "widen gsa.alpha_range", stacklevel=2)
    t1 = time.perf_counter()
    doc["local"] = compare(cfg, spec, indices, found)
    doc["time"]["local"] = time.perf_counter() - t1
    return doc


def run_rows(cfg: Config, spec: GsaSpec, X: np.ndarray, progress=None) -> dict:
    """Every row of the sample ``X`` on the checked batch engine, :data:`CHUNK` rows at a time (the
    memory of one chunk's jumps; only the analysed outputs, status and method are kept), with
    alpha_opt per row (and ``alpha_opt_at_edge``) if it is an output. ``progress(done)`` after each
    chunk. Each row's numbers depend on that row only (any chunking gives the same)."""
    n = X.shape[0]
    keep = [o for o in spec.outputs if o != "alpha_opt"]
    out = {o: np.full(n, np.nan) for o in keep}
    out.update(status=np.zeros(n, dtype=np.int16), method=np.zeros(n, dtype=np.int8))
    if "alpha_opt" in spec.outputs:
        out.update(alpha_opt=np.full(n, np.nan), alpha_opt_at_edge=np.zeros(n, dtype=bool))
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        P = _columns(cfg, spec, X[start:stop])
        res = run_checked(cfg, P)
        for o in (*keep, "status", "method"):
            out[o][start:stop] = res[o]
        if "alpha_opt" in spec.outputs:
            a, _, edge = best_alpha(cfg, P, *spec.alpha_range)
            out["alpha_opt"][start:stop], out["alpha_opt_at_edge"][start:stop] = a, edge
        if progress is not None:
            progress(stop)
    return out


# --------------------------------------------------------------------------- global against local

def _verdict(spec: GsaSpec, key: str, idx: dict, lin: float, found: dict) -> str:
    """What the global index says beside its local-linear prediction ``lin``, in words, where the
    intervals support it (:func:`findings`): the key acts through interactions, or its interval lies
    beyond ``lin`` by more than :data:`DISAGREE` (Morris: relative to the largest mu*); nothing while
    the output has no findings."""
    if found["status"] != "resolved":
        return f"no verdict ({found['status']})"
    gi = global_index(spec)
    value, half = idx[gi][key], idx[f"{gi}_conf"][key]
    words = []
    if spec.method == "sobol":
        margin, more, less = DISAGREE, "matters more", "matters less"
        if key in found["interactions"]:
            words.append(f"acts through interactions (ST - S1 = {idx['ST_S1'][key]:.2f} ± "
                         f"{idx['ST_S1_conf'][key]:.2f}), which a gradient cannot see")
    else:
        margin = DISAGREE * max(abs(v) for v in idx["mu_star"].values())
        more, less = "has a larger effect", "has a smaller effect"
    if value - half - lin > margin:
        words.append(f"{more} over the range than its gradient at the base point says")
    elif lin - (value + half) > margin:
        words.append(f"{less} over the range than its gradient at the base point says")
    return "; ".join(words) or "agrees"


def compare(cfg: Config, spec: GsaSpec, indices: dict, found: dict) -> dict:
    """The local view beside the global one, per output that has AD gradients
    (:data:`~longjump_ocp.sensitivity.QUANTITIES`): for each key the gradient and elasticity at the
    config's base point, the gradient's prediction over the range (Sobol: the linear index
    (g w)^2 / sum (g w)^2; Morris: |g| w, comparable to mu*), both ranks (the global one by the point
    estimates, and the range its intervals allow) and a verdict in words where the output's
    :func:`findings` (``found[output]``) support one.
    ``{output: {"error": reason}}`` when the base jump does not take off."""
    outs = [o for o in spec.outputs if o in QUANTITIES]
    if not outs:
        return {}
    try:
        sens = jump_sensitivities(cfg)
    except NothingToDifferentiate as exc:
        return {o: {"error": str(exc)} for o in outs}
    result = {}
    gi = global_index(spec)
    for o in outs:
        entry, idx = sens[o], indices[o]
        effect = {f.key: entry["gradient"][f.key] * f.width for f in spec.factors}
        if spec.method == "sobol":
            total = sum(e * e for e in effect.values())
            lin = {k: (e * e / total if total else 0.0) for k, e in effect.items()}
        else:
            lin = {k: abs(e) for k, e in effect.items()}
        r_local, r_global = ranks(lin), ranks(idx[gi])
        rows = {k: {"gradient": entry["gradient"][k], "elasticity": entry["elasticity"][k],
                    "range_effect": effect[k], "linear": lin[k], "local_rank": r_local[k],
                    "global_rank": r_global[k], "global_rank_range": found[o]["rank"][k],
                    "verdict": _verdict(spec, k, idx, lin[k], found[o])}
                for k in spec.keys}
        el = {k: (v["elasticity"] or 0.0) for k, v in rows.items()}
        for k, r in ranks(el).items():
            rows[k]["elasticity_rank"] = r
        top = min(r_local, key=r_local.get)
        resolved = found[o]["status"] == "resolved"
        result[o] = {"value": entry["value"], "rows": rows,
                     "same_top": found[o]["rank"][top] == [1, 1] if resolved else None}
    return result


def spearman(a: dict[str, int], b: dict[str, int]) -> float:
    """Spearman's rank correlation of two rankings of the same keys (nan for fewer than 2 keys)."""
    n = len(a)
    if n < 2:
        return math.nan
    d2 = sum((a[k] - b[k]) ** 2 for k in a)
    return 1 - 6 * d2 / (n * (n * n - 1))
