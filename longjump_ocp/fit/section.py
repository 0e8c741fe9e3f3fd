"""The ``fit`` section of a config: which measured take-off, which parameters with which bounds, which
channels, how noisy, and how the fit is searched and checked. User input only, validated like every
section (one-line errors naming the entry, the value and what is allowed) and written back exactly by
:meth:`FitSpec.to_dict`, so that a result folder's ``config.yaml`` re-runs the fit.

An optional ``optimize`` section beside it says which optimal technique to give the fitted athlete
(the same schema as for ``longjump-ocp optimize``); without one, the angle of attack and the knee
angle at touch-down (:data:`DEFAULT_OPTIMUM`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import arguments as check
from .. import shipped
from ..arguments import checked
from ..config import (
    Bounds,
    Config,
    ConfigError,
    Entry,
    check_entries,
    label,
    load_with_section,
    model_key,
    read_config_file,
    read_entries,
    read_list,
    register_section,
    short,
)
from ..ocp.problem import SECTION as OPTIMIZE_SECTION
from ..ocp.problem import Problem, parse_problem, read_range

CHANNELS = ("Fx", "Fy", "x", "y")  #: the data channels a fit can use
UNITS = {"Fx": "N", "Fy": "N", "x": "m", "y": "m"}
MAX_PARAMETERS = 10  #: each parameter adds one forward-sensitivity direction to every integration
MAX_STARTS = 50
MAX_BOOTSTRAP = 1000

#: The athlete's optimum when the config has no ``optimize`` section: the technique a jumper can
#: change at the same run-up (the measured touch-down speed), as in ``configs/technique_and_knee.yaml``.
DEFAULT_OPTIMUM = {
    "decision": {"touchdown.angle_of_attack": {"min": 40, "max": 89},
                 "touchdown.knee_angle": {"min": 150, "max": 175}},
    "intervals": 40,
    "fast_start": True,
}

ENTRIES = {
    "starts": Entry("int", "starts of the least-squares search: the guess, then scrambled Sobol' points "
                    "in the parameter box (the best minimum is kept; distinct minima are reported)",
                    lo=1, hi=MAX_STARTS, why="each start is a whole fit"),
    "bootstrap": Entry("int", "parametric bootstrap: refits (and re-optimisations) on the fitted "
                       "channels plus resampled noise, to check the propagated error bars; 0 = none",
                       lo=0, hi=MAX_BOOTSTRAP, why="each replicate is a fit and an optimisation"),
    "max_relative_error": Entry("number", "a parameter counts as identifiable when its standard error "
                                "is at most this fraction of its estimate [-]",
                                bounds=Bounds(0.0, 10.0, lo_open=True)),
    "seed": Entry("int", "seed of the Sobol' starts and of the bootstrap noise", lo=0, hi=2**31 - 1),
    "optimum": Entry("bool", "give the fitted athlete's optimal technique with propagated error bars"),
}

SECTION = register_section("fit", "configs/athlete.yaml", entries={
    "data": "the measured take-off: a CSV file (columns t [s], Fx, Fy [N], optional x, y [m]), "
            "relative to the config file",
    "parameters": f"the fitted parameters: a mapping of numeric model keys to {{min, max, guess}} in "
                  f"config units (guess defaults to the config's value); 1 to {MAX_PARAMETERS}",
    "channels": f"the data columns that enter the fit, of {', '.join(CHANNELS)} (default: all present)",
    "noise": "standard deviation of each channel's noise [N or m]: a mapping channel -> value; a channel "
             "without one has its noise estimated from the residuals",
    "fix": "parameters of 'parameters' held at their guess (to fit without a combination the data "
           "cannot separate)",
    **ENTRIES,
}, defaults={"starts": 3, "bootstrap": 0, "max_relative_error": 0.2, "seed": 0, "optimum": True},
   check=lambda data, cfg, path: parse_optimum(data, cfg, parse_fit(data["fit"], cfg, path.resolve().parent)))


@dataclass(frozen=True)
class Parameter:
    """A fitted model key with its search range and start (config units)."""

    key: str
    lower: float
    upper: float
    guess: float


@dataclass(frozen=True)
class FitSpec:
    """The validated ``fit`` section."""

    data: str  #: the data file as written in the config
    data_path: Path  #: the data file, resolved against the config's folder
    parameters: tuple[Parameter, ...]
    channels: tuple[str, ...] | None = None  #: None: every channel the data have
    noise: tuple[tuple[str, float], ...] = ()  #: (channel, sigma) given; others are estimated
    fix: tuple[str, ...] = ()
    starts: int = 3
    bootstrap: int = 0
    max_relative_error: float = 0.2
    seed: int = 0
    optimum: bool = True

    @property
    def free(self) -> tuple[Parameter, ...]:
        """The parameters that are fitted (not in ``fix``)."""
        return tuple(p for p in self.parameters if p.key not in self.fix)

    @property
    def fixed(self) -> dict[str, float]:
        """The parameters of ``fix`` at the values they are held at (their guesses)."""
        return {p.key: p.guess for p in self.parameters if p.key in self.fix}

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.key for p in self.free)

    def sigma(self) -> dict[str, float]:
        return dict(self.noise)

    def to_dict(self) -> dict:
        """The section as written in a config (re-read by :func:`parse_fit` to the same spec)."""
        d: dict = {"data": self.data,
                   "parameters": {p.key: {"min": p.lower, "max": p.upper, "guess": p.guess}
                                  for p in self.parameters}}
        if self.channels is not None:
            d["channels"] = list(self.channels)
        if self.noise:
            d["noise"] = dict(self.noise)
        if self.fix:
            d["fix"] = list(self.fix)
        d.update(starts=self.starts, bootstrap=self.bootstrap,
                 max_relative_error=self.max_relative_error, seed=self.seed, optimum=self.optimum)
        return d


def parse_fit(data, cfg: Config, base: Path) -> FitSpec:
    """Validate the ``fit`` section against ``cfg``; ``base`` is the folder the data path is relative to."""
    data = check_entries("fit", data, ("data", "parameters", "channels", "noise", "fix", *ENTRIES),
                         required=("data", "parameters"), what="with 'data' and 'parameters' entries")
    path = data["data"]
    if not isinstance(path, str) or not path.strip():
        raise ConfigError(f"fit.data = {short(path)}: must be the path of a CSV file")
    params = data["parameters"]
    if not isinstance(params, dict) or not params:
        raise ConfigError(f"fit.parameters = {short(params)}: must map model keys to {{min, max, guess}}")
    if len(params) > MAX_PARAMETERS:
        raise ConfigError(f"fit.parameters: {len(params)} keys; at most {MAX_PARAMETERS} allowed "
                          "(each is one more sensitivity direction of every integration)")
    parameters = []
    for key, spec in params.items():
        where = f"fit.parameters.{label(key)}"
        model_key(where, key)
        parameters.append(Parameter(key, *read_range(where, key, spec, cfg)))
    channels = None
    if "channels" in data:
        channels = tuple(read_list("fit.channels", data["channels"], len(CHANNELS), "channel names"))
        for c in channels:
            if c not in CHANNELS:
                raise ConfigError(f"fit.channels: {short(c)} is not a channel; "
                                  f"allowed: {', '.join(CHANNELS)}")
        if len(set(channels)) < len(channels):
            raise ConfigError(f"fit.channels = {short(list(channels))}: a channel is listed twice")
    noise = ()
    if "noise" in data:
        raw = check_entries("fit.noise", data["noise"], CHANNELS, what="of channels to standard deviations")
        noise = tuple((c, read_entries("fit.noise", raw, {c: Entry(
            "number", f"noise standard deviation of {c} [{UNITS[c]}]",
            bounds=Bounds(0.0, 1e9, lo_open=True))})[c]) for c in raw)
    fix = ()
    if "fix" in data and data["fix"] not in (None, []):
        fix = tuple(read_list("fit.fix", data["fix"], len(parameters), "parameter keys"))
        for k in fix:
            if k not in params:
                raise ConfigError(f"fit.fix: {short(k)} is not one of fit.parameters "
                                  f"({', '.join(params)})")
        if len(fix) == len(parameters):
            raise ConfigError("fit.fix: every parameter is fixed; at least one must be fitted")
    settings = read_entries("fit", data, ENTRIES)
    return FitSpec(data=path, data_path=(base / path), parameters=tuple(parameters), channels=channels,
                   noise=noise, fix=fix, **settings)


def parse_optimum(raw: dict, cfg: Config, spec: FitSpec) -> Problem:
    """The fitted athlete's optimal-control problem: the config's ``optimize`` section, or
    :data:`DEFAULT_OPTIMUM`; a fitted parameter cannot also be a decision."""
    problem = parse_problem(raw.get(OPTIMIZE_SECTION, DEFAULT_OPTIMUM), cfg)
    both = sorted(set(problem.keys) & {p.key for p in spec.parameters})
    if both:
        raise ConfigError(f"optimize.decision.{both[0]}: also a fitted parameter; a key is either "
                          "measured-and-fitted or optimised")
    return problem


@checked(path=check.config_file, overrides=check.overrides)
def load_fit(path: str | Path, overrides: list[str] | None = None) -> tuple[Config, FitSpec, Problem]:
    """Read a fit config: the model config (with ``--set``), its ``fit`` section and the problem of the
    athlete's optimum."""
    path = shipped.resolve(path)  # a shipped config by name: its data lie beside it
    cfg, section = load_with_section(path, SECTION, overrides)
    spec = parse_fit(section, cfg, Path(path).resolve().parent)
    return cfg, spec, parse_optimum(read_config_file(path), cfg, spec)
