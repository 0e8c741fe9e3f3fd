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
    read_number,
    register_section,
    short,
)
from ..ocp.problem import SECTION as OPTIMIZE_SECTION
from ..ocp.problem import Problem, parse_problem, read_range
from ..ocp.settings import POINT_SECONDS
from .lab import DIRECTIONS, FORCES, READERS
from .residuals import OFFSET_KEY

CHANNELS = ("Fx", "Fy", "x", "y")  #: the data channels a fit can use
UNITS = {"Fx": "N", "Fy": "N", "x": "m", "y": "m"}
MAX_PARAMETERS = 10  #: each parameter adds one forward-sensitivity direction to every integration
MAX_STARTS = 50
MAX_BOOTSTRAP = 1000
#: One bootstrap replicate's cost [s], for the estimate that refuses a bootstrap beyond
#: BOOTSTRAP_MINUTES: the refit is one least-squares start from the estimate, START_SECONDS +
#: PARAMETER_SECONDS per fitted parameter (benchmarks/measured/bench_fit.txt, 2 cores: one start took
#: 0.53, 0.68 and 0.87 s with 2, 3 and 4 parameters at 1 kHz; the sample count hardly matters), and with
#: fit.optimum one warm-started solve of the optimum, POINT_SECONDS per collocation point (the
#: optimiser's own estimate).
START_SECONDS, PARAMETER_SECONDS = 0.2, 0.17
BOOTSTRAP_MINUTES = 10.0
#: A given noise standard deviation [N or m]: from a micronewton / micrometre (finer than any force
#: plate or camera resolves; the weights 1 / sigma of far smaller values overflow the sums of squares
#: and their derivatives) up to 1e9.
NOISE_BOUNDS = Bounds(1e-6, 1e9)
#: The touch-down instant t0 [s] in the data's time (``fit.time_offset``): within 50 ms of the file's
#: t = 0, a third of a contact; a touch-down read from video or a force threshold is off by a few ms.
OFFSET_BOUNDS = Bounds(-0.05, 0.05)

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
                       "channels plus resampled noise, to check the propagated error bars; 0 = none; "
                       f"refused when the replicates would take more than {BOOTSTRAP_MINUTES:g} min "
                       "(estimated)",
                       lo=0, hi=MAX_BOOTSTRAP, why="each replicate is a fit and an optimisation"),
    "max_relative_error": Entry("number", "a parameter counts as identifiable when its standard error "
                                "is at most this fraction of its estimate [-]",
                                bounds=Bounds(0.0, 10.0, lo_open=True)),
    "seed": Entry("int", "seed of the Sobol' starts and of the bootstrap noise", lo=0, hi=2**31 - 1),
    "optimum": Entry("bool", "give the fitted athlete's optimal technique with propagated error bars"),
}

#: How a lab file (C3D, OpenSim .mot/.sto) is read into the model's frame (longjump_ocp.fit.lab).
LAB_ENTRIES = {
    "forward": Entry("choice", "the running direction in the lab: auto (from the centre of mass's "
                     "velocity, or the braking impulse reversed) or a horizontal lab axis",
                     choices=DIRECTIONS),
    "threshold": Entry("number", "vertical force above which a plate counts as loaded: the contacts and "
                       "the touch-down instant [N]", bounds=Bounds(0.0, 1000.0, lo_open=True)),
    "force": Entry("choice", "what the file's forces are: on_jumper (the ground's reaction, upward in "
                   "the contact) or on_plate (negated when read)", choices=FORCES),
    "touchdown": Entry("bool", "take touchdown.speed, vertical_speed and angle_of_attack from the lab "
                       "file's centre-of-mass flight before touch-down instead of the config"),
}

SECTION = register_section("fit", "configs/athlete.yaml", entries={
    "data": "the measured take-off: a CSV file (columns t [s], Fx, Fy [N], optional x, y [m]), a C3D "
            "file with force platforms, or an OpenSim ground-reaction .mot/.sto file, relative to the "
            "config file (fit --data FILE or --set fit.data=FILE: relative to the current folder)",
    "parameters": f"the fitted parameters: a mapping of numeric model keys to {{min, max, guess}} in "
                  f"config units (guess defaults to the config's value); 1 to {MAX_PARAMETERS}",
    "channels": f"the data columns that enter the fit, of {', '.join(CHANNELS)} (default: all present)",
    "noise": f"standard deviation of each channel's noise [N or m]: a mapping channel -> value in "
             f"[{NOISE_BOUNDS.lo:g}, {NOISE_BOUNDS.hi:g}]; a channel without one has its noise estimated "
             "from the residuals",
    "fix": "parameters of 'parameters' held at their guess (to fit without a combination the data "
           "cannot separate)",
    "time_offset": f"t0: the touch-down instant in the data's time [s] (the model's time is t - t0): a "
                   f"number (held there; default 0, the file's t = 0) or {{min, max, guess}} to fit it, each "
                   f"in [{OFFSET_BOUNDS.lo:g}, {OFFSET_BOUNDS.hi:g}] (guess default 0)",
    "lab": "how a lab file is read: a mapping of forward (auto, +x, -x, +y, -y, +z, -z), threshold [N], "
           "force (on_jumper or on_plate) and touchdown (true: the touch-down state from the data's "
           "centre of mass); see the fit page",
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
    #: the touch-down instant t0 [s] in the data's time: held at a number, or fitted in a range
    time_offset: float | Parameter = 0.0
    starts: int = 3
    bootstrap: int = 0
    max_relative_error: float = 0.2
    seed: int = 0
    optimum: bool = True
    #: how a lab file is read (:data:`LAB_ENTRIES`): only the entries given, as (name, value)
    lab: tuple[tuple[str, object], ...] = ()

    @property
    def reader_options(self) -> dict:
        """The lab entries the file's reader takes (forward, threshold, force)."""
        return {k: v for k, v in self.lab if k != "touchdown"}

    @property
    def touchdown_from_data(self) -> bool:
        """Whether the touch-down state comes from the data's centre of mass."""
        return bool(dict(self.lab).get("touchdown", False))

    @property
    def free(self) -> tuple[Parameter, ...]:
        """The parameters that are fitted (not in ``fix``), and last the touch-down instant
        (:data:`~.residuals.OFFSET_KEY`) when it is fitted."""
        offset = (self.time_offset,) if self.fits_offset else ()
        return (*(p for p in self.parameters if p.key not in self.fix), *offset)

    @property
    def fits_offset(self) -> bool:
        """Whether the touch-down instant is fitted."""
        return isinstance(self.time_offset, Parameter)

    @property
    def fixed_offset(self) -> float:
        """The touch-down instant [s] when it is held (0 when it is fitted: not used then)."""
        return 0.0 if self.fits_offset else float(self.time_offset)

    @property
    def model_keys(self) -> tuple[str, ...]:
        """The fitted config keys (the touch-down instant is not one)."""
        return tuple(k for k in self.keys if k != OFFSET_KEY)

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
        if self.fits_offset:
            o = self.time_offset
            d["time_offset"] = {"min": o.lower, "max": o.upper, "guess": o.guess}
        elif self.time_offset:
            d["time_offset"] = float(self.time_offset)
        if self.lab:
            d["lab"] = dict(self.lab)
        d.update(starts=self.starts, bootstrap=self.bootstrap,
                 max_relative_error=self.max_relative_error, seed=self.seed, optimum=self.optimum)
        return d


def parse_fit(data, cfg: Config, base: Path) -> FitSpec:
    """Validate the ``fit`` section against ``cfg``; ``base`` is the folder the data path is relative to."""
    data = check_entries("fit", data, ("data", "parameters", "channels", "noise", "fix", "time_offset",
                                       "lab", *ENTRIES),
                         required=("data", "parameters"), what="with 'data' and 'parameters' entries")
    path = data["data"]
    if not isinstance(path, str) or not path.strip():
        raise ConfigError(f"fit.data = {short(path)}: must be the path of a CSV, C3D or OpenSim .mot/.sto "
                          "file")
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
            "number", f"noise standard deviation of {c} [{UNITS[c]}]; below {NOISE_BOUNDS.lo:g} is finer "
            "than any instrument resolves, and its weight overflows the fit's sums of squares",
            bounds=NOISE_BOUNDS)})[c]) for c in raw)
    fix = ()
    if "fix" in data and data["fix"] not in (None, []):
        fix = tuple(read_list("fit.fix", data["fix"], len(parameters), "parameter keys"))
        for k in fix:
            if k not in params:
                raise ConfigError(f"fit.fix: {short(k)} is not one of fit.parameters "
                                  f"({', '.join(params)})")
        if len(fix) == len(parameters):
            raise ConfigError("fit.fix: every parameter is fixed; at least one must be fitted")
    offset = read_offset(data.get("time_offset", 0.0))
    lab = ()
    if data.get("lab") is not None:
        raw = check_entries("fit.lab", data["lab"], tuple(LAB_ENTRIES), what="of lab-file settings")
        lab = tuple(read_entries("fit.lab", raw, LAB_ENTRIES).items())
        readers = sorted(k for k, _ in lab)
        if readers and Path(path).suffix.lower() not in READERS:
            raise ConfigError(f"fit.lab.{readers[0]}: read for C3D and OpenSim files "
                              f"({', '.join(READERS)}); fit.data = {short(path)} is not one")
    settings = read_entries("fit", data, ENTRIES)
    if settings.get("bootstrap") == 1:  # a standard deviation needs two replicates
        raise ConfigError("fit.bootstrap = 1: 0 (none) or at least 2 replicates (their spread is the check)")
    return FitSpec(data=path, data_path=(base / path), parameters=tuple(parameters), channels=channels,
                   noise=noise, fix=fix, time_offset=offset, lab=lab, **settings)


def read_offset(value) -> float | Parameter:
    """``fit.time_offset``: a number (the touch-down instant held there) or {min, max, guess} (fitted)."""
    where, doc = "fit.time_offset", "the touch-down instant in the data's time [s]"
    if not isinstance(value, dict):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where} = {short(value)}: must be a number [s] or {{min, max, guess}} "
                              f"(a range to fit it in), within [{OFFSET_BOUNDS.lo:g}, {OFFSET_BOUNDS.hi:g}]")
        return read_number(where, value, OFFSET_BOUNDS, doc)
    raw = check_entries(where, value, ("min", "max", "guess"), required=("min", "max"),
                        what="{min, max, guess}")
    lo, hi = (read_number(f"{where}.{n}", raw[n], OFFSET_BOUNDS, doc) for n in ("min", "max"))
    if not lo < hi:
        raise ConfigError(f"{where}.min = {lo:g}: must be below max = {hi:g}")
    guess = read_number(f"{where}.guess", raw["guess"], OFFSET_BOUNDS, doc) if "guess" in raw else \
        min(max(0.0, lo), hi)
    if not lo <= guess <= hi:
        raise ConfigError(f"{where}.guess = {guess:g}: must lie in [min, max] = [{lo:g}, {hi:g}]")
    return Parameter(OFFSET_KEY, lo, hi, guess)


def parse_optimum(raw: dict, cfg: Config, spec: FitSpec) -> Problem:
    """The fitted athlete's optimal-control problem: the config's ``optimize`` section, or
    :data:`DEFAULT_OPTIMUM`; a fitted parameter cannot also be a decision."""
    problem = parse_problem(raw.get(OPTIMIZE_SECTION, DEFAULT_OPTIMUM), cfg)
    both = sorted(set(problem.keys) & {p.key for p in spec.parameters})
    if both:
        raise ConfigError(f"optimize.decision.{both[0]}: also a fitted parameter; a key is either "
                          "measured-and-fitted or optimised")
    return problem


def replicate_seconds(spec: FitSpec, problem: Problem) -> float:
    """The estimated time [s] of one bootstrap replicate: a refit and (``spec.optimum``) a re-optimisation."""
    refit = START_SECONDS + PARAMETER_SECONDS * len(spec.free)
    points = problem.settings.intervals * problem.settings.degree
    return refit + (points * POINT_SECONDS if spec.optimum else 0.0)


def check_bootstrap_cost(spec: FitSpec, problem: Problem) -> None:
    """Refuse a ``fit.bootstrap`` whose replicates would take more than :data:`BOOTSTRAP_MINUTES`."""
    each = replicate_seconds(spec, problem)
    allowed = int(BOOTSTRAP_MINUTES * 60 / each)
    if spec.bootstrap > allowed:
        what = "a refit and a re-optimisation" if spec.optimum else "a refit"
        raise ConfigError(f"fit.bootstrap = {spec.bootstrap}: {spec.bootstrap} replicates (each {what}, "
                          f"~{each:.2g} s) would need about {spec.bootstrap * each / 60:.3g} min; at most "
                          f"{allowed} allowed at these settings ({BOOTSTRAP_MINUTES:g} min)")


def data_override(overrides: list[str] | None,
                  data: str | Path | None = None) -> tuple[list[str], str | None]:
    """The ``--set`` items without ``fit.data=FILE``, and the data file given on the command line
    (``--data FILE`` or ``--set fit.data=FILE``, the path as typed; None when neither). Every other
    ``fit.`` entry is set in the config file."""
    rest, given = [], None
    for item in overrides or []:
        key, _, value = item.partition("=")
        key = key.strip()
        if key == "fit.data":
            given = value.strip()
        elif key.startswith("fit."):
            raise ConfigError(f"--set {short(item)}: {label(key)} is an entry of the config file's fit "
                              "section; on the command line only fit.data (the data file: --set "
                              "fit.data=FILE or --data FILE) is set")
        else:
            rest.append(item)
    if data is not None and given is not None and str(data) != given:
        raise ConfigError(f"--data {short(str(data))} and --set fit.data={short(given)}: two data files; "
                          "give one")
    return rest, (str(data) if data is not None else given)


@checked(path=check.config_file, overrides=check.overrides, data=check.optional(check.path))
def load_fit(path: str | Path, overrides: list[str] | None = None,
             data: str | Path | None = None) -> tuple[Config, FitSpec, Problem]:
    """Read a fit config: the model config (with ``--set``), its ``fit`` section and the problem of the
    athlete's optimum. ``data`` (``--data FILE``; also ``--set fit.data=FILE`` in ``overrides``)
    replaces the section's data file: a relative path given so is relative to the current folder,
    one in the config file to the config file's folder."""
    overrides, data = data_override(overrides, data)
    path = shipped.resolve(path)  # a shipped config by name: its data lie beside it
    cfg, section = load_with_section(path, SECTION, overrides)
    base = Path(path).resolve().parent
    if data is not None and isinstance(section, dict):
        section, base = {**section, "data": data}, Path.cwd()
    spec = parse_fit(section, cfg, base)
    problem = parse_optimum(read_config_file(path), cfg, spec)
    check_bootstrap_cost(spec, problem)
    return cfg, spec, problem


def referenced_files(raw: dict) -> list[str]:
    """The files a config (its YAML as read) refers to by a path relative to itself: the ``fit``
    section's data file. What ``configs --copy`` copies beside the config."""
    fit = raw.get(SECTION) if isinstance(raw, dict) else None
    data = fit.get("data") if isinstance(fit, dict) else None
    return [data] if isinstance(data, str) and data.strip() and not Path(data).is_absolute() else []
