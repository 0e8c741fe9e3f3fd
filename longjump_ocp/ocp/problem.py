"""What is optimised: decisions, controls, path limits, the ending, and a continuation. User input
only; how it is solved is :mod:`.settings` (carried along as ``Problem.settings``, as a method is
attached to a problem, so one object describes a run).

A problem is a model config plus an ``optimize`` section::

    optimize:
      decision:                                  # any numeric model keys, config units
        touchdown.angle_of_attack: {min: 45, max: 85, guess: 62}
      controls:                                  # piecewise constant, one value per interval
        activation.excitation: {min: 0, max: 1}  # guess: the config's value
      ending: auto                               # a take-off event of the model, or auto
      max_tendon_strain: 1.0                     # path limits
      continuation: {key: touchdown.speed, values: [9, 8, 7]}
      intervals: 40                              # ... and the solver settings (settings.py)
      multistart: [{touchdown.angle_of_attack: 75}]

The objective is the jump distance (take-off position plus the flight to the ground).
:meth:`Problem.to_dict` writes the section back so that :func:`parse_problem` reads it to an equal
problem (every entry explicit, the control guesses included).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .. import arguments as check
from ..arguments import checked
from ..config import (
    Bounds,
    Config,
    ConfigError,
    Entry,
    check_entries,
    control_key,
    key_value,
    label,
    load_with_section,
    model_key,
    read_choice,
    read_entries,
    read_list,
    register_section,
    short,
)
from ..model import ModelStructure, build_model
from .settings import ENTRIES as SETTINGS_ENTRIES
from .settings import MAX_STARTS, MAX_SWEEP_JUMPS, Settings, read_settings, solves_cost, sweep_cost
from .transcription import ALL_ENDINGS

MAX_CONTROLS = 4  # control keys (each adds one unknown per interval)
MAX_CONTINUATION = 500  # continuation values (one full solve each)

#: The path limits: kind, allowed range, meaning (units). Each is a field of :class:`Problem`.
LIMITS: dict[str, Entry] = {
    "max_tendon_strain": Entry("number", "path limit on the tendon strain [-]", Bounds(0.0, 10.0, True)),
    "min_fibre_strain": Entry("number", "path limit: least fibre strain (l - l_f) / l_f [-]",
                              Bounds(-1.0, 0.0, True, True)),
    "max_fibre_strain": Entry("number", "path limit: largest fibre strain (l - l_f) / l_f [-]",
                              Bounds(0.0, 100.0, True)),
    "min_knee_angle": Entry("number", "path limit on the knee angle [deg] (null: "
                            "simulation.min_knee_angle)", Bounds(0.0, 180.0, False, True), optional=True),
}
#: The model output each path limit bounds: a limit is refused for a model without that output.
LIMIT_OUTPUT = {"max_tendon_strain": "eps_SE", "min_fibre_strain": "eps_CE", "max_fibre_strain": "eps_CE",
                "min_knee_angle": "knee_angle"}
#: The entries of the section that describe the problem (the rest are solver settings).
PROBLEM_ENTRIES = ("decision", "controls", "ending", "continuation", *LIMITS)
ENTRY_NAMES = (*PROBLEM_ENTRIES, "multistart", *SETTINGS_ENTRIES)


@dataclass(frozen=True)
class Decision:
    """A decision (or a control): config key, range [lower, upper] and guess, in config units."""

    key: str
    lower: float
    upper: float
    guess: float


@dataclass(frozen=True)
class Problem:
    """An optimisation problem: maximise the distance over ``decisions`` (and the per-interval
    ``controls``) subject to the path limits, ending at the take-off event ``ending``."""

    decisions: tuple[Decision, ...]
    ending: str = "auto"  #: a take-off event name, or "auto": the one the guess's simulation takes
    max_tendon_strain: float = 1.0
    min_fibre_strain: float = -0.9
    max_fibre_strain: float = 2.0
    min_knee_angle: float | None = None  #: [deg]; None: simulation.min_knee_angle
    #: piecewise-constant controls, one value per collocation interval (e.g. activation.excitation)
    controls: tuple[Decision, ...] = ()
    continuation_key: str | None = None  #: optimise at each value in turn, warm-started from the last
    continuation_values: tuple[float, ...] = ()
    settings: Settings = field(default_factory=Settings)  #: how it is solved

    def __post_init__(self):
        """The same checks as the ``optimize`` section (one-line ConfigError), for Python callers."""
        for name in ("decisions", "controls"):
            value = getattr(self, name)
            if not isinstance(value, tuple | list) or not all(isinstance(d, Decision) for d in value):
                raise ConfigError(f"Problem({name}=...) = {short(value)}: must be a tuple of "
                                  "Decision(key, lower, upper, guess)")
            object.__setattr__(self, name, tuple(value))
            for d in value:  # numbers in the key's range (a decision is a dataclass anyone can build)
                key = model_key("optimize decision key", d.key)
                for part in ("lower", "upper", "guess"):
                    key_value(f"optimize.{name}.{label(key)}.{part}", key, getattr(d, part))
        for name, spec in LIMITS.items():
            object.__setattr__(self, name, spec.read(f"optimize.{name}", getattr(self, name)))
        read_choice("optimize.ending", self.ending, ("auto", *ALL_ENDINGS))
        if not self.decisions:
            raise ConfigError("optimize.decision: must name at least one decision key")
        for d in (*self.decisions, *self.controls):
            model_key("optimize decision key", d.key)
            if not d.lower < d.upper or not d.lower <= d.guess <= d.upper:
                raise ConfigError(f"optimize.decision.{d.key}: min = {d.lower:g}, max = {d.upper:g}, "
                                  f"guess = {d.guess:g}: need min < max and guess in [min, max]")
        if len(self.controls) > MAX_CONTROLS:
            raise ConfigError(f"optimize.controls: {len(self.controls)} keys; at most {MAX_CONTROLS} allowed")
        if not isinstance(self.settings, Settings):
            raise ConfigError(f"Problem(settings=...) = {short(self.settings)}: must be a Settings")
        jumps = self.settings.sweep_guess ** len(self.decisions)
        if jumps > MAX_SWEEP_JUMPS:
            raise ConfigError(f"optimize.sweep_guess = {self.settings.sweep_guess}: a grid of {short(jumps)} "
                              f"jumps over {len(self.decisions)} decisions; {sweep_cost(jumps)}; at most "
                              f"{MAX_SWEEP_JUMPS} allowed")
        keys = set(self.keys)
        for i, start in enumerate(self.settings.multistart):
            for k, _ in start:
                if k not in keys:
                    raise ConfigError(f"optimize.multistart[{i}].{k}: not a decision key")
        if len(self.continuation_values) > MAX_CONTINUATION:
            raise ConfigError(f"optimize.continuation.values: {len(self.continuation_values)} values; "
                              f"at most {MAX_CONTINUATION} allowed")
        if self.continuation_key is not None:
            continuation_key("optimize.continuation.key", self.continuation_key,
                             (*self.keys, *self.control_keys))

    @property
    def keys(self) -> tuple[str, ...]:
        """The decision keys, in the order of the NLP's decision block."""
        return tuple(d.key for d in self.decisions)

    @property
    def control_keys(self) -> tuple[str, ...]:
        return tuple(c.key for c in self.controls)

    def guess(self) -> dict[str, float]:
        """The decisions' guesses by key."""
        return {d.key: d.guess for d in self.decisions}

    def with_settings(self, **changes) -> Problem:
        """This problem with the solver settings ``changes`` (e.g. ``refine_check=False``)."""
        return dataclasses.replace(self, settings=self.settings.replace(**changes))

    def with_guess(self, guess: dict[str, float]) -> Problem:
        """This problem with the decisions' guesses ``guess`` (by key), clipped to their ranges."""
        return dataclasses.replace(self, decisions=tuple(
            dataclasses.replace(d, guess=min(max(float(guess.get(d.key, d.guess)), d.lower), d.upper))
            for d in self.decisions))

    def to_dict(self) -> dict:
        """The ``optimize`` section of this problem and its settings (reads back to an equal one)."""
        d: dict[str, Any] = {
            "decision": {x.key: {"min": x.lower, "max": x.upper, "guess": x.guess} for x in self.decisions},
            "controls": {x.key: {"min": x.lower, "max": x.upper, "guess": x.guess} for x in self.controls},
            "ending": self.ending,
        }
        d.update({name: getattr(self, name) for name in LIMITS if getattr(self, name) is not None})
        if self.continuation_key is not None:
            d["continuation"] = {"key": self.continuation_key, "values": list(self.continuation_values)}
        d.update(self.settings.to_dict())
        return d


#: The config section this layer reads (declared with the schema machinery, its entries documented).
SECTION = register_section("optimize", "configs/optimal_technique.yaml", entries={
    "decision": "the decisions: a mapping of model config keys to {min, max, guess} in config units "
                "(guess defaults to the config's value, clipped to [min, max]); at least one",
    "controls": f"piecewise-constant controls, one value per collocation interval: a mapping of model "
                f"config keys to {{min, max, guess}} (at most {MAX_CONTROLS}; touch-down keys refused)",
    "ending": Entry("choice", "the take-off event that ends the contact; auto: the one the guess's "
                    "simulation takes", choices=("auto", *ALL_ENDINGS)),
    "continuation": f"optimise at each value in turn, warm-started from the last: {{key, values: [...]}} "
                    f"(at most {MAX_CONTINUATION} values)",
    **LIMITS,
    "multistart": f"further starts: a list of {{decision key: guess}} (at most {MAX_STARTS})",
    **SETTINGS_ENTRIES,
}, defaults={
    **{f.name: f.default for f in fields(Problem) if f.name in ("ending", *LIMITS)},
    **{f.name: f.default for f in fields(Settings) if f.name in SETTINGS_ENTRIES},
}, check=lambda data, cfg, path: parse_problem(data["optimize"], cfg))


def _length(value) -> int:
    return len(value) if isinstance(value, (list, tuple)) else 0


def read_range(where: str, key: str, spec, cfg: Config) -> tuple[float, float, float]:
    """(min, max, guess) of a decision or control, each a valid value of ``key``; the guess defaults
    to the config's value (clipped to the range)."""
    spec = check_entries(where, spec, ("min", "max", "guess"), required=("min", "max"),
                         what="{min, max, guess}")
    lo, hi = key_value(f"{where}.min", key, spec["min"]), key_value(f"{where}.max", key, spec["max"])
    if not lo < hi:
        raise ConfigError(f"{where}.min = {lo:g}: must be below max = {hi:g}")
    for v in (lo, hi):
        cfg.replace(**{key: v})  # the bounds must be valid with the rest of the config too
    if "guess" not in spec:
        return lo, hi, min(max(float(cfg.get(key)), lo), hi)
    guess = key_value(f"{where}.guess", key, spec["guess"])
    if not lo <= guess <= hi:
        raise ConfigError(f"{where}.guess = {guess:g}: must lie in [min, max] = [{lo:g}, {hi:g}]")
    return lo, hi, guess


def _read_ranges(name: str, value, cfg: Config, taken: tuple[str, ...] = ()) -> tuple[Decision, ...]:
    """The decisions (or controls) of the entry ``name``: a mapping of config keys to ranges."""
    if not isinstance(value, dict):
        raise ConfigError(f"optimize.{name} = {short(value)}: must map config keys to {{min, max, guess}}")
    out = []
    for key, spec in value.items():
        where = f"optimize.{name}.{label(key)}"
        model_key(where, key)
        if key in taken:
            raise ConfigError(f"{where}: already a decision; a key is a decision or a control")
        if name == "controls":
            control_key(where, key, cfg)
        out.append(Decision(key, *read_range(where, key, spec, cfg)))
    return tuple(out)


def _read_multistart(data: dict, decisions: tuple[Decision, ...]) -> tuple:
    multistart = data.get("multistart")
    if multistart is None or multistart == []:
        return ()
    multistart = read_list("optimize.multistart", multistart, MAX_STARTS, "{decision key: guess}",
                           why=solves_cost(_length(multistart), data))
    by_key = {d.key: d for d in decisions}
    starts = []
    for i, s in enumerate(multistart):
        where = f"optimize.multistart[{i}]"
        s = check_entries(where, s, tuple(by_key), what="of decision keys to guesses")
        start = []
        for k, v in s.items():
            x = key_value(f"{where}.{k}", k, v)
            if not by_key[k].lower <= x <= by_key[k].upper:
                raise ConfigError(f"{where}.{k} = {x:g}: must lie in [min, max] = "
                                  f"[{by_key[k].lower:g}, {by_key[k].upper:g}]")
            start.append((k, x))
        starts.append(tuple(start))
    return tuple(starts)


def _read_continuation(data: dict, cfg: Config, decided: tuple[str, ...]) -> dict:
    if "continuation" not in data:
        return {}
    c = check_entries("optimize.continuation", data["continuation"], ("key", "values"),
                      required=("key", "values"), what="{key, values: [...]}")
    read_list("optimize.continuation.values", c["values"], MAX_CONTINUATION,
              why=solves_cost(_length(c["values"]), data))
    key = continuation_key("optimize.continuation.key", c["key"], decided)
    return {"continuation_key": key, "continuation_values": continuation_values(
        "optimize.continuation.values", key, c["values"], cfg)}


def continuation_key(where: str, key, decided: tuple[str, ...]) -> str:
    """``key`` if it is a numeric model key that the optimiser does not set (not one of the problem's
    ``decided`` decisions and controls); one-line ConfigError otherwise."""
    model_key(where, key)
    if key in decided:
        raise ConfigError(f"{where} = {key}: a decision (or control) of the problem, set by the optimiser at "
                          "each solve, so it cannot also be given values; continue over another key")
    return key


def continuation_values(where: str, key: str, values, cfg: Config) -> tuple:
    """The values of a continuation over ``key`` (named ``where``): a non-empty list of at most
    :data:`MAX_CONTINUATION` numbers, each within the key's range and valid with ``cfg``."""
    vals = check.numbers(where, values, MAX_CONTINUATION)
    vals = tuple(key_value(f"{where}[{i}]", key, v) for i, v in enumerate(vals))
    for v in vals:
        cfg.replace(**{key: v})
    return vals


def parse_problem(data, cfg: Config) -> Problem:
    """Validate the ``optimize`` section against ``cfg`` (one-line ConfigError on bad input): the
    problem, with its solver settings."""
    data = check_entries("optimize", data, ENTRY_NAMES, required=("decision",),
                         what="with a 'decision' entry")
    dec = data["decision"]
    if not isinstance(dec, dict) or not dec:
        raise ConfigError(f"optimize.decision = {short(dec)}: must map config keys to {{min, max, guess}}")
    decisions = _read_ranges("decision", dec, cfg)
    limits = read_entries("optimize", data, LIMITS)
    read_entries("optimize", data, SETTINGS_ENTRIES)  # the scalar settings' errors before the lists'
    model = build_model(ModelStructure.from_config(cfg))
    for name in limits:
        if LIMIT_OUTPUT[name] not in model.output_names:
            raise ConfigError(f"optimize.{name} = {short(limits[name])}: the {model.name} model has no "
                              f"{LIMIT_OUTPUT[name]} to limit; remove the entry")
    ending = read_choice("optimize.ending", data.get("ending", "auto"), ("auto", *model.takeoff_events))
    starts = _read_multistart(data, decisions)
    ctrl = data.get("controls") or {}
    if isinstance(ctrl, dict) and len(ctrl) > MAX_CONTROLS:
        raise ConfigError(f"optimize.controls: {len(ctrl)} keys; at most {MAX_CONTROLS} allowed")
    controls = _read_ranges("controls", ctrl, cfg, taken=tuple(d.key for d in decisions))
    settings = read_settings(data, starts)
    return Problem(decisions=decisions, ending=ending, controls=controls, settings=settings,
                   **limits, **_read_continuation(data, cfg, (*(d.key for d in decisions),
                                                              *(c.key for c in controls))))


@checked(path=check.config_file, overrides=check.overrides)
def load_problem(path: str | Path, overrides: list[str] | None = None) -> tuple[Config, Problem]:
    """Read an optimisation config: the model config (with ``--set``) and its ``optimize`` section."""
    cfg, section = load_with_section(path, SECTION, overrides)
    return cfg, parse_problem(section, cfg)
