"""The paper's parameter studies, run on the batch engine: grids over alpha0 and a second key, the
optimal angle of attack along alpha0, and one-at-a-time changes.

A study config is a model config (every model section, applied to every jump) plus a
``study`` section::

    study:
      kind: grid                    # or one_at_a_time
      x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 100}
      y: {key: touchdown.speed, values: [3, 4, 5]}       # optional second axis
      # one_at_a_time:  changes: [{key: muscle.mass, factor: 0.5},
      #                            {key: muscle.eccentric_enhancement, value: 1.4}]

An axis is ``{key, start, stop, num}`` (evenly spaced, ends included) or ``{key, values: [...]}``;
its key is any numeric model key, and every value must lie in that key's allowed range
(:data:`longjump_ocp.config.KEY_BOUNDS`). A study runs at most :data:`MAX_JUMPS` jumps (2 x 10^5, about a
minute and a GB) and :data:`MAX_CHANGES` one-at-a-time changes; larger ones are refused with
an estimate of their cost. Results hold, per cell, distance [m], flight_distance [m], x_E [m],
takeoff_angle_deg, energy_ratio [-] and contact_time [s]; cells without a take-off are NaN and
their status says why. Every number is under error control (:func:`longjump_ocp.batch.run_checked`):
``method`` tells per cell whether it came from the batch kernel at its step, a refined step or IDAS,
and ``reasons`` gives one line per cell. Along alpha0 (the x axis) the optimum is refined between
grid points on the batch engine (a golden section, then a least-squares parabola's vertex), not
read off the grid; a cell that is not a long jump is never the optimum.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import folders
from .batch import METHODS, OUTPUTS, run_checked
from .config import (
    KEY_BOUNDS,
    PARAM_KEYS,
    Bounds,
    Config,
    ConfigError,
    Entry,
    check_entries,
    from_dict,
    key_value,
    load_with_section,
    model_key,
    read_choice,
    read_int,
    read_list,
    read_number,
    register_section,
    short,
)
from .model import STATUS, TAKEOFF_CODES
from .results import versions

ALPHA = "touchdown.angle_of_attack"
GOLDEN_ITERATIONS = 18  # golden-section steps: the bracket shrinks to 0.618^18 ~ 2e-4 of two cells
#: The vertex fit after the golden section: VERTEX_POINTS kernel jumps within +-VERTEX_HALF_WIDTH
#: [deg] of its result. Why: the fixed-step kernel's distance carries a noise of ~0.2 mm from one
#: alpha0 to the next (the last partial step), and near the flat optimum (curvature ~5.5 mm/deg^2 at
#: 9 m/s) a search by comparisons wanders by sqrt(0.2/5.5) ~ 0.2 deg: the ridge of Fig. 5 zig-zagged
#: by that much from speed to speed. A least-squares parabola over +-0.75 deg (where the distance
#: falls by ~3 mm, fifteen times the noise) averages the noise out; a wider window biases the vertex,
#: as the distance is skewed about its maximum (over +-1.5 deg by 0.12 deg at 9 m/s).
VERTEX_POINTS = 13
VERTEX_HALF_WIDTH = 0.75


# --------------------------------------------------------------------------- study description

#: Largest study: jumps on the batch engine. Measured (batch.step = 1 ms, golden refinement of
#: alpha_opt included): 10^4 jumps of the Fig. 5 grid 2.1-3.3 s and 150 MB peak, 10^5 jumps 22 s and
#: 660 MB peak, i.e. ~220 us and ~5.6 kB per jump; 2 x 10^5 jumps is about a GB and a minute.
MAX_JUMPS = 200_000
JUMP_SECONDS = 2.2e-4
JUMP_BYTES = 5600
MAX_CHANGES = 1000  #: one-at-a-time changes in one study


def _cost(jumps: int) -> str:
    """The up-front estimate of a study of ``jumps`` jumps, for the refusal message."""
    return f"would need about {jumps * JUMP_BYTES / 1e9:.3g} GB / {jumps * JUMP_SECONDS / 60:.3g} min"


@dataclass(frozen=True)
class Axis:
    """One swept config key and its values (config units), each within the key's allowed range."""

    key: str
    values: tuple[float, ...]

    def __post_init__(self):
        model_key("Axis.key", self.key)
        vals = read_list(f"Axis({self.key}).values", list(self.values), MAX_JUMPS,
                         why=_cost(len(self.values)))
        object.__setattr__(self, "values", tuple(key_value(f"Axis({self.key}).values", self.key, v)
                                                 for v in vals))  # plain floats: YAML

    def to_dict(self) -> dict:
        return {"key": self.key, "values": list(self.values)}


@dataclass(frozen=True)
class Change:
    """One one-at-a-time change: ``key`` multiplied by ``factor`` or set to ``value``."""

    key: str
    factor: float | None = None
    value: float | None = None

    def __post_init__(self):
        model_key("Change.key", self.key)
        if (self.factor is None) == (self.value is None):
            raise ConfigError(f"Change({self.key}): give exactly one of factor and value")
        if self.factor is not None:
            object.__setattr__(self, "factor", read_number(f"Change({self.key}).factor", self.factor,
                                                           FACTOR_BOUNDS))
        else:
            object.__setattr__(self, "value", key_value(f"Change({self.key}).value", self.key,
                                                        self.value))

    def apply(self, base: float) -> float:
        return base * self.factor if self.factor is not None else float(self.value)

    def label(self) -> str:
        return f"{self.key} x{self.factor:g}" if self.factor is not None else f"{self.key} = {self.value:g}"

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"key": self.key}
        d.update({"factor": self.factor} if self.factor is not None else {"value": self.value})
        return d


#: A one-at-a-time factor (the result must also lie in the key's range; checked when run).
FACTOR_BOUNDS = Bounds(1e-6, 1e6)
SAMPLED = ("random", "latin_hypercube", "sobol")  #: designs over ranges, sampled in the unit cube
KINDS = ("grid", "one_at_a_time", "factorial", *SAMPLED, "monte_carlo")
#: Largest study written to a store (``sweep --store``): jumps run chunk by chunk, memory is one
#: chunk's; the limit is time (~220 us per jump on one core at batch.step = 1 ms: 10^7 jumps ~ 40 min
#: on two cores).
MAX_STORE_JUMPS = 10_000_000
#: A Latin hypercube is drawn whole (scipy's LatinHypercube): samples x keys x 8 bytes at once.
MAX_LHS_SAMPLES = 1_000_000
MAX_CHUNK = 1_000_000
DEFAULT_CHUNK = 4096
FAMILIES = ("normal", "lognormal", "uniform")


def _store_cost(jumps: int) -> str:
    """The estimate of a stored study's cost (memory is one chunk's: only time counts)."""
    return f"would need about {jumps * JUMP_SECONDS / 60:.3g} min on one core"


@dataclass(frozen=True)
class Range:
    """A sampled key and its range [lo, hi] (config units), both ends within the key's allowed range."""

    key: str
    lo: float
    hi: float

    def to_dict(self) -> dict:
        return {"min": self.lo, "max": self.hi}


@dataclass(frozen=True)
class Distribution:
    """A Monte Carlo key's distribution, truncated to [lo, hi] (the key's allowed range unless the
    entry narrows it with ``min``/``max``). ``a, b``: mean and sd (normal, lognormal: of the value
    itself, not of its logarithm) or min and max (uniform)."""

    key: str
    family: str
    a: float
    b: float
    lo: float
    hi: float
    narrowed: tuple = ()  #: which of "min", "max" the entry gave (written back by to_dict)

    def frozen(self):
        """The scipy.stats distribution (untruncated)."""
        from scipy import stats

        if self.family == "normal":
            return stats.norm(self.a, self.b)
        if self.family == "uniform":
            return stats.uniform(self.a, self.b - self.a)
        s2 = math.log1p((self.b / self.a) ** 2)  # lognormal with mean a and sd b
        return stats.lognorm(math.sqrt(s2), scale=self.a * math.exp(-s2 / 2))

    def to_dict(self) -> dict:
        names = ("min", "max") if self.family == "uniform" else ("mean", "sd")
        d: dict[str, Any] = {self.family: {names[0]: self.a, names[1]: self.b}}
        for n in self.narrowed:
            d[n] = self.lo if n == "min" else self.hi
        return d


@dataclass(frozen=True)
class Study:
    """A study design (see the module docstring); built by :func:`parse_study` from the ``study``
    section, which checks every entry."""

    kind: str = "grid"
    x: Axis | None = None
    y: Axis | None = None
    changes: tuple[Change, ...] = ()
    axes: tuple[Axis, ...] = ()  #: factorial: every combination, the first axis varying slowest
    ranges: tuple[Range, ...] = ()  #: random, latin_hypercube, sobol
    distributions: tuple[Distribution, ...] = ()  #: monte_carlo
    samples: int = 0  #: sampled designs: how many jumps
    seed: int = 0  #: sampled designs: the seed of the generator
    chunk: int = DEFAULT_CHUNK  #: factorial and sampled designs: jumps per chunk of a store

    def __post_init__(self):
        read_choice("study.kind", self.kind, KINDS)
        if self.kind == "grid" and self.x is None:
            raise ConfigError("study.x: missing; a grid study needs an x axis (and optionally y)")
        if self.kind == "grid" and self.y is not None and self.y.key == self.x.key:
            raise ConfigError(f"study.y.key = {self.y.key}: must differ from study.x.key (one key cannot "
                              "take two values in one jump)")
        if self.kind == "one_at_a_time" and not self.changes:
            raise ConfigError("study.changes: missing; a one_at_a_time study needs changes")
        if self.kind == "factorial" and not self.axes:
            raise ConfigError("study.axes: missing; a factorial study needs a list of axes")
        if self.kind in SAMPLED and not self.ranges:
            raise ConfigError(f"study.ranges: missing; a {self.kind} study needs ranges")
        if self.kind == "monte_carlo" and not self.distributions:
            raise ConfigError("study.distributions: missing; a monte_carlo study needs distributions")
        if self.designed and len(set(self.keys)) != len(self.keys):
            dup = next(k for k in self.keys if self.keys.count(k) > 1)
            raise ConfigError(f"study: {dup} appears twice (one key cannot take two values in one jump)")
        jumps = self.jumps
        limit = MAX_STORE_JUMPS if self.designed else MAX_JUMPS
        if jumps > limit:
            cost = _store_cost(jumps) if self.designed else _cost(jumps)
            raise ConfigError(f"study: {jumps} jumps; {cost}; at most {limit} allowed")

    @property
    def designed(self) -> bool:
        """A factorial or sampled design (results as an xarray Dataset, storable chunk by chunk)."""
        return self.kind not in ("grid", "one_at_a_time")

    @property
    def sampled(self) -> bool:
        return self.kind in SAMPLED or self.kind == "monte_carlo"

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys a factorial or sampled design varies, in the order of the section."""
        items = self.axes or self.ranges or self.distributions
        return tuple(i.key for i in items)

    @property
    def shape(self) -> tuple[int, ...]:
        """Factorial: one length per axis; sampled: (samples,)."""
        if self.kind == "factorial":
            return tuple(len(a.values) for a in self.axes)
        return (self.samples,)

    @property
    def jumps(self) -> int:
        """How many jumps the study runs (before the golden refinement of alpha_opt)."""
        if self.kind == "one_at_a_time":
            return len(self.changes) + 1
        if self.kind == "factorial":
            return math.prod(len(a.values) for a in self.axes)
        if self.sampled:
            return self.samples
        return len(self.x.values) * (len(self.y.values) if self.y else 1)

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"kind": self.kind}
        if self.x:
            d["x"] = self.x.to_dict()
        if self.y:
            d["y"] = self.y.to_dict()
        if self.changes:
            d["changes"] = [c.to_dict() for c in self.changes]
        if self.axes:
            d["axes"] = [a.to_dict() for a in self.axes]
        if self.ranges:
            d["ranges"] = {r.key: r.to_dict() for r in self.ranges}
        if self.distributions:
            d["distributions"] = {m.key: m.to_dict() for m in self.distributions}
        if self.sampled:
            d.update(samples=self.samples, seed=self.seed)
        if self.designed:
            d["chunk"] = self.chunk
        return d


def _key(where: str, key) -> str:
    return model_key(where, key)


AXIS_ENTRIES = ("key", "start", "stop", "num", "values")


def _axis(name: str, spec) -> Axis:
    where = f"study.{name}"
    spec = check_entries(where, spec, AXIS_ENTRIES, required=("key",),
                         what="{key, start, stop, num} or {key, values}")
    key = _key(f"{where}.key", spec["key"])
    if "values" in spec:
        if {"start", "stop", "num"} & set(spec):
            raise ConfigError(f"{where}: give start, stop and num, or values, not both")
        vals = read_list(f"{where}.values", spec["values"], MAX_JUMPS,
                         why=_cost(_length(spec["values"])))
        values = tuple(key_value(f"{where}.values[{i}]", key, v) for i, v in enumerate(vals))
    else:
        missing = [k for k in ("start", "stop", "num") if k not in spec]
        if missing:
            raise ConfigError(f"{where}: missing {missing[0]!r}; give start, stop and num, or values")
        num = spec["num"]
        n = _length(num)
        num = read_int(f"{where}.num", num, 1, MAX_JUMPS, "values along the axis", why=_cost(n))
        start = key_value(f"{where}.start", key, spec["start"])
        stop = key_value(f"{where}.stop", key, spec["stop"])
        values = tuple(float(v) for v in np.linspace(start, stop, num))
    return Axis(key, values)


def _length(value) -> int:
    """How many jumps an axis entry asks for (for the estimate in the refusal; 0 if unreadable)."""
    if isinstance(value, (list, tuple)):
        return len(value)
    try:
        return int(min(float(value), 1e18))
    except (TypeError, ValueError, OverflowError):
        return 0


CHANGE_ENTRIES = ("key", "factor", "value")


def _change(i: int, spec) -> Change:
    where = f"study.changes[{i}]"
    spec = check_entries(where, spec, CHANGE_ENTRIES, required=("key",),
                         what="{key, factor} or {key, value}")
    if ("factor" in spec) == ("value" in spec):
        raise ConfigError(f"{where} = {short(spec)}: must be {{key, factor}} or {{key, value}}")
    key = _key(f"{where}.key", spec["key"])
    if "factor" in spec:
        return Change(key, factor=read_number(f"{where}.factor", spec["factor"], FACTOR_BOUNDS,
                                              "multiplies the key's value"))
    return Change(key, value=key_value(f"{where}.value", key, spec["value"]))


STUDY_ENTRIES = ("kind", "x", "y", "changes", "axes", "ranges", "distributions", "samples", "seed",
                 "chunk")
#: The entries each kind takes besides ``kind`` (and which of them it requires).
KIND_ENTRIES = {"grid": ("x", "y"), "one_at_a_time": ("changes",), "factorial": ("axes", "chunk"),
                **{k: ("ranges", "samples", "seed", "chunk") for k in SAMPLED},
                "monte_carlo": ("distributions", "samples", "seed", "chunk")}
KIND_REQUIRED = {"grid": ("x",), "one_at_a_time": ("changes",), "factorial": ("axes",),
                 **{k: ("ranges", "samples") for k in SAMPLED},
                 "monte_carlo": ("distributions", "samples")}
MAX_SEED = 2**63 - 1


_AXIS_DOC = ("{key, start, stop, num} (num values from start to stop) or {key, values: [...]}: a model "
             "config key and its values, each within the key's allowed range")
#: The config section this layer reads (declared with the schema machinery, its entries documented).
SECTION = register_section("study", "configs/fig5.yaml", entries={
    "kind": Entry("choice", "grid: every combination of x (and y); one_at_a_time: the base jump and one "
                  "jump per change; factorial: every combination of any number of axes; random, "
                  "latin_hypercube, sobol: samples over ranges; monte_carlo: samples from distributions",
                  choices=KINDS),
    "x": f"grid: the first axis, {_AXIS_DOC}",
    "y": f"grid, optional: the second axis, {_AXIS_DOC}; its key differs from x's",
    "changes": f"one_at_a_time: a list of {{key, factor}} (the key's value times factor, factor "
               f"{FACTOR_BOUNDS.text()}) or {{key, value}} (at most {MAX_CHANGES})",
    "axes": f"factorial: a list of axes, each {_AXIS_DOC}; the first varies slowest",
    "ranges": "random, latin_hypercube, sobol: {key: {min, max}}, each key sampled in [min, max] "
              "(within its allowed range)",
    "distributions": "monte_carlo: {key: {normal: {mean, sd}} | {lognormal: {mean, sd}} | "
                     "{uniform: {min, max}}}, each truncated to the key's allowed range (or to the "
                     "entry's own min and max, within it); lognormal's mean and sd are the value's",
    "samples": Entry("int", f"sampled designs: how many jumps (at most {MAX_STORE_JUMPS}; a "
                     f"latin_hypercube at most {MAX_LHS_SAMPLES})", lo=1, hi=MAX_STORE_JUMPS),
    "seed": Entry("int", "sampled designs: the seed of the generator (the same seed, the same samples)",
                  lo=0, hi=MAX_SEED),
    "chunk": Entry("int", "factorial and sampled designs: jumps per chunk written to a store "
                   "(sweep --store)", lo=1, hi=MAX_CHUNK),
}, defaults={"kind": "grid", "seed": 0, "chunk": DEFAULT_CHUNK})


def parse_study(data) -> Study:
    """Validate the ``study`` section (one-line :class:`ConfigError` on bad input)."""
    data = check_entries("study", data, STUDY_ENTRIES, what="with kind and the entries of that kind")
    kind = read_choice("study.kind", data.get("kind", "grid"), KINDS)
    for name in data:
        if name != "kind" and name not in KIND_ENTRIES[kind]:
            takes = [k for k, v in KIND_ENTRIES.items() if name in v]
            raise ConfigError(f"study.{name}: only for kind: {' or '.join(takes)} (this study is {kind})")
    for name in KIND_REQUIRED[kind]:
        if name not in data:
            raise ConfigError(f"study.{name}: missing; a {kind} study needs {name}")
    if kind == "grid":
        x = _axis("x", data["x"])
        y = _axis("y", data["y"]) if "y" in data else None
        jumps = len(x.values) * (len(y.values) if y else 1)
        if jumps > MAX_JUMPS:
            raise ConfigError(f"study: x and y axes give {jumps} jumps; {_cost(jumps)}; "
                              f"at most {MAX_JUMPS} allowed")
        return Study("grid", x, y)
    if kind == "one_at_a_time":
        changes = read_list("study.changes", data.get("changes"), MAX_CHANGES,
                            "{key, factor} or {key, value}")
        return Study("one_at_a_time", changes=tuple(_change(i, c) for i, c in enumerate(changes)))
    chunk = read_int("study.chunk", data.get("chunk", DEFAULT_CHUNK), 1, MAX_CHUNK, "jumps per chunk")
    if kind == "factorial":
        specs = read_list("study.axes", data["axes"], len(PARAM_KEYS), "axes")
        axes = tuple(_axis(f"axes[{i}]", a) for i, a in enumerate(specs))
        jumps = math.prod(len(a.values) for a in axes)
        if jumps > MAX_STORE_JUMPS:
            raise ConfigError(f"study.axes: {' x '.join(str(len(a.values)) for a in axes)} = {jumps} "
                              f"jumps; {_store_cost(jumps)}; at most {MAX_STORE_JUMPS} allowed")
        return Study("factorial", axes=axes, chunk=chunk)
    cap = MAX_LHS_SAMPLES if kind == "latin_hypercube" else MAX_STORE_JUMPS
    why = ("a Latin hypercube is drawn whole, samples x keys x 8 bytes" if kind == "latin_hypercube"
           else _store_cost)
    samples = read_int("study.samples", data["samples"], 1, cap, "jumps", why=why)
    seed = read_int("study.seed", data.get("seed", 0), 0, MAX_SEED, "the generator's seed")
    if kind == "monte_carlo":
        dists = _mapping("study.distributions", data["distributions"], "{key: {normal: {mean, sd}}, ...}")
        return Study(kind, distributions=tuple(_distribution(k, v) for k, v in dists.items()),
                     samples=samples, seed=seed, chunk=chunk)
    ranges = _mapping("study.ranges", data["ranges"], "{key: {min, max}, ...}")
    return Study(kind, ranges=tuple(_range(k, v) for k, v in ranges.items()), samples=samples, seed=seed,
                 chunk=chunk)


def _mapping(where: str, data, what: str) -> dict:
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"{where} = {short(data)}: must be a non-empty mapping {what}")
    if len(data) > len(PARAM_KEYS):
        raise ConfigError(f"{where}: {len(data)} keys; there are only {len(PARAM_KEYS)} numeric keys")
    return data


def _range(key, spec) -> Range:
    where = f"study.ranges.{key}"
    key = _key(f"study.ranges: key {key}", key)
    spec = check_entries(where, spec, ("min", "max"), required=("min", "max"), what="{min, max}")
    lo = key_value(f"{where}.min", key, spec["min"])
    hi = key_value(f"{where}.max", key, spec["max"])
    if not lo < hi:
        raise ConfigError(f"{where}: min = {lo:g} must be below max = {hi:g}")
    return Range(key, lo, hi)


#: Monte Carlo truncation: at least this share of a distribution must lie inside its interval.
MIN_MASS = 1e-6


def _distribution(key, spec) -> Distribution:
    where = f"study.distributions.{key}"
    key = _key(f"study.distributions: key {key}", key)
    spec = check_entries(where, spec, (*FAMILIES, "min", "max"),
                         what="{normal: {mean, sd}} | {lognormal: {mean, sd}} | {uniform: {min, max}}")
    families = [f for f in FAMILIES if f in spec]
    if len(families) != 1:
        raise ConfigError(f"{where}: give exactly one of {', '.join(FAMILIES)}")
    family = families[0]
    names = ("min", "max") if family == "uniform" else ("mean", "sd")
    params = check_entries(f"{where}.{family}", spec[family], names, required=names,
                           what="{" + ", ".join(names) + "}")
    a = read_number(f"{where}.{family}.{names[0]}", params[names[0]], Bounds(-math.inf, math.inf))
    b = read_number(f"{where}.{family}.{names[1]}", params[names[1]], Bounds(-math.inf, math.inf))
    if family == "uniform":
        a = key_value(f"{where}.uniform.min", key, a)
        b = key_value(f"{where}.uniform.max", key, b)
        if not a < b:
            raise ConfigError(f"{where}.uniform: min = {a:g} must be below max = {b:g}")
    elif b <= 0:
        raise ConfigError(f"{where}.{family}.sd = {b:g}: must be > 0")
    elif family == "lognormal" and a <= 0:
        raise ConfigError(f"{where}.lognormal.mean = {a:g}: must be > 0 (a log-normal value is positive)")
    lo, hi = KEY_BOUNDS[key].closed()
    narrowed = tuple(n for n in ("min", "max") if n in spec)
    if "min" in spec:
        lo = key_value(f"{where}.min", key, spec["min"])
    if "max" in spec:
        hi = key_value(f"{where}.max", key, spec["max"])
    if not lo < hi:
        raise ConfigError(f"{where}: min = {lo:g} must be below max = {hi:g}")
    dist = Distribution(key, family, a, b, lo, hi, narrowed)
    mass = float(dist.frozen().cdf(hi) - dist.frozen().cdf(lo))
    if not mass >= MIN_MASS:
        raise ConfigError(f"{where}: only {mass:.2g} of the distribution lies in [{lo:g}, {hi:g}] (the "
                          f"key's allowed range or the entry's min/max); at least {MIN_MASS:g} needed")
    return dist


def load_study(path: str | Path, overrides: list[str] | None = None) -> tuple[Config, Study]:
    """Read a study config: the model config (with ``--set`` overrides) and its ``study`` section."""
    cfg, section = load_with_section(path, SECTION, overrides)
    study = parse_study(section)
    check_study_cost(cfg, study)
    return cfg, study


def check_study_cost(cfg: Config, study: Study) -> None:
    """Refuse a study whose batch-engine run would take too long at ``cfg``'s ``batch.step``: the
    time per jump grows as 1 / step (measured ~210 us per jump at 1 ms), so at most
    ``MAX_JUMPS * step / 1 ms`` jumps are allowed below the default step (``MAX_STORE_JUMPS`` for
    factorial and sampled designs, which run chunk by chunk). A design's keys are also checked at
    the ends of their ranges against ``cfg`` (the checks that involve more than one key)."""
    scale = max(1.0, 1e-3 / cfg.batch.step)
    allowed = int((MAX_STORE_JUMPS if study.designed else MAX_JUMPS) / scale)
    if study.jumps > allowed:
        minutes = study.jumps * JUMP_SECONDS * scale / 60
        memory = "" if study.designed else f"{study.jumps * JUMP_BYTES / 1e9:.3g} GB / "
        raise ConfigError(f"study: {study.jumps} jumps at batch.step = {cfg.batch.step:g} s would need "
                          f"about {memory}{minutes:.3g} min; at most {allowed} jumps allowed at this step")
    if study.designed:
        for key, (lo, hi) in design_bounds(study).items():
            for v in (lo, hi):
                try:
                    cfg.replace(**{key: v})
                except ConfigError as exc:
                    raise ConfigError(f"study: at an end of its range, {exc} (narrow the range, or "
                                      "give the distribution its own min and max)") from None


def design_bounds(study: Study) -> dict[str, tuple[float, float]]:
    """Per key of a factorial or sampled design, the smallest and largest value it can take."""
    if study.kind == "factorial":
        return {a.key: (min(a.values), max(a.values)) for a in study.axes}
    return {r.key: (r.lo, r.hi) for r in study.ranges or study.distributions}


def design_points(study: Study, start: int, stop: int) -> np.ndarray:
    """The values (config units) of the design's keys for jumps ``start .. stop - 1``: an array
    (stop - start, len(study.keys)). A pure function of the study: any chunk of jumps is computed
    on its own and equals the same rows of the whole design.

    - factorial: jump ``i`` is the C-order multi-index of ``study.shape`` (the first axis slowest);
    - random: ``numpy.random.default_rng(seed).random((samples, keys))`` scaled to the ranges (a
      chunk advances the PCG64 stream by start x keys draws, one per number);
    - sobol: scrambled Sobol' points (``scipy.stats.qmc.Sobol``, seeded; a chunk fast-forwards);
    - latin_hypercube: ``scipy.stats.qmc.LatinHypercube`` (seeded), drawn whole, cached;
    - monte_carlo: the uniform stream of ``random`` mapped through each truncated distribution's
      inverse CDF: u -> F^-1(F(lo) + u (F(hi) - F(lo))), exact truncation without resampling.
    """
    n, d = stop - start, len(study.keys)
    if study.kind == "factorial":
        idx = np.unravel_index(np.arange(start, stop), study.shape)
        return np.column_stack([np.asarray(a.values)[i] for a, i in zip(study.axes, idx, strict=True)])
    if study.kind == "latin_hypercube":
        u = _lhs(d, study.seed, study.samples)[start:stop]
    elif study.kind == "sobol":
        import warnings

        from scipy.stats import qmc

        engine = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(study.seed))
        if start:
            engine.fast_forward(start)
        with warnings.catch_warnings():  # the balance warning for n not a power of 2 (see the docs)
            warnings.simplefilter("ignore", UserWarning)
            u = engine.random(n)
    else:
        bits = np.random.PCG64(study.seed)
        bits.advance(start * d)
        u = np.random.Generator(bits).random((n, d))
    if study.kind == "monte_carlo":
        cols = []
        for j, m in enumerate(study.distributions):
            dist = m.frozen()
            flo, fhi = dist.cdf(m.lo), dist.cdf(m.hi)
            cols.append(np.clip(dist.ppf(flo + u[:, j] * (fhi - flo)), m.lo, m.hi))
        return np.column_stack(cols)
    lo = np.array([r.lo for r in study.ranges])
    hi = np.array([r.hi for r in study.ranges])
    return lo + u * (hi - lo)


_LHS_CACHE: dict = {}


def _lhs(d: int, seed: int, samples: int) -> np.ndarray:
    key = (d, seed, samples)
    if key not in _LHS_CACHE:
        from scipy.stats import qmc

        _LHS_CACHE.clear()  # one design at a time: it is samples x keys x 8 bytes
        _LHS_CACHE[key] = qmc.LatinHypercube(d, rng=np.random.default_rng(seed)).random(samples)
    return _LHS_CACHE[key]


def design_vectors(cfg: Config, study: Study, start: int, stop: int) -> np.ndarray:
    """Parameter vectors (columns, the order of :data:`PARAM_KEYS`) of jumps ``start .. stop - 1``:
    ``cfg``'s vector with the design's keys set (their ranges were checked by :func:`check_study_cost`)."""
    pts = design_points(study, start, stop)
    P = np.tile(np.asarray(cfg.vector(), dtype=float)[:, None], (1, stop - start))
    for j, key in enumerate(study.keys):
        P[PARAM_KEYS.index(key)] = pts[:, j]
    return P


# --------------------------------------------------------------------------- running

def _vectors(cfg: Config, changes: list[dict]) -> np.ndarray:
    """Parameter vectors (columns) of ``cfg`` with each change applied.

    Each distinct (key, value) is validated once against ``cfg`` (one-line ConfigError naming it);
    the vectors are then assembled directly: validating 10^4 full configs would cost more than
    running their jumps.
    """
    seen = set()
    for ch in changes:
        for item in ch.items():
            if item not in seen:
                cfg.replace(**dict([item]))
                seen.add(item)
    P = np.tile(np.asarray(cfg.vector(), dtype=float)[:, None], (1, len(changes)))
    for j, ch in enumerate(changes):
        for key, value in ch.items():
            P[PARAM_KEYS.index(key), j] = value
    return P


def _run(cfg: Config, P: np.ndarray, progress=None) -> dict:
    """The jumps of ``P`` with every number under error control (:func:`~longjump_ocp.batch.run_checked`)."""
    return run_checked(cfg, P, progress)


def _golden_alpha(cfg: Config, base_cols: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """Golden-section maximisation of the distance over alpha0 in [lo, hi], one search per column
    of ``base_cols``, all searches advanced together on the batch engine."""
    ia = PARAM_KEYS.index(ALPHA)
    invphi = (math.sqrt(5) - 1) / 2
    a, b = lo.astype(float).copy(), hi.astype(float).copy()

    def dist(alpha):
        P = base_cols.copy()
        P[ia] = alpha
        d = _run(cfg, P)["distance"]
        return np.where(np.isnan(d), -np.inf, d)

    c, d = b - invphi * (b - a), a + invphi * (b - a)
    fc, fd = dist(c), dist(d)
    for _ in range(GOLDEN_ITERATIONS):
        left = fc >= fd  # the maximum lies in [a, d]: drop (d, b]; else drop [a, c)
        a, b = np.where(left, a, c), np.where(left, d, b)
        # the surviving interior point is reused, one new evaluation per search and iteration
        c_new = np.where(left, b - invphi * (b - a), d)
        d_new = np.where(left, c, a + invphi * (b - a))
        f_new = dist(np.where(left, c_new, d_new))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = c_new, d_new
    alpha = 0.5 * (a + b)
    return _vertex(dist, alpha, lo, hi)


def _vertex(dist, alpha: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """The golden-section results ``alpha`` replaced by the vertex of a least-squares parabola through
    the distances at :data:`VERTEX_POINTS` angles around them (see :data:`VERTEX_HALF_WIDTH`), where the
    fit can be trusted: every point a take-off, the vertex a maximum inside the sampled window and
    within ``[lo, hi]``, and its distance within 1 mm of the golden section's. Elsewhere (an optimum at
    a kink between two endings, at a bound, or a window that leaves the take-offs) the golden-section
    result stands. Returns (alpha, distance at alpha)."""
    offsets = np.linspace(-VERTEX_HALF_WIDTH, VERTEX_HALF_WIDTH, VERTEX_POINTS)
    samples = np.array([dist(alpha + o) for o in offsets])  # (points, searches)
    best = dist(alpha)
    vertex = alpha.copy()
    for k in range(alpha.size):
        f = samples[:, k]
        if not np.all(np.isfinite(f)):
            continue
        c2, c1, _ = np.polyfit(offsets, f, 2)
        if c2 < 0:
            vertex[k] = alpha[k] - c1 / (2 * c2)
    inside = (np.abs(vertex - alpha) < VERTEX_HALF_WIDTH) & (vertex >= lo) & (vertex <= hi)
    vertex = np.where(inside, vertex, alpha)
    at_vertex = dist(vertex)
    keep = inside & (at_vertex >= best - 1e-3)
    return np.where(keep, vertex, alpha), np.where(keep, at_vertex, best)


@dataclass
class StudyResult:
    """Arrays of a study (shape (ny, nx) for a grid; (n_changes + 1,) for one-at-a-time)."""

    config: Config
    study: Study
    results: dict  # OUTPUTS -> array
    status: np.ndarray  # STATUS codes
    alpha_opt: list = field(default_factory=list)  # [{y, alpha_opt, distance, ...}] per y value
    meta: dict = field(default_factory=versions)
    #: per cell, which integration the numbers come from (index into batch.METHODS); None if unknown
    method: np.ndarray | None = None
    #: per cell, one readable line: how the jump ended and how it was integrated
    reasons: list | None = None

    def reason_counts(self) -> dict:
        """How many cells did not take off, by reason."""
        counts = Counter(STATUS[int(c)] for c in np.ravel(self.status) if int(c) not in TAKEOFF_CODES)
        return dict(counts)

    def method_counts(self) -> dict:
        """How many cells each integration settled (``batch`` on the paper's ranges; a step
        refinement or IDAS where the fixed step lost control of its error)."""
        if self.method is None:
            return {}
        return dict(Counter(METHODS[int(m)] for m in np.ravel(self.method)))

    def method_names(self) -> list | None:
        """Per cell, the name of the integration its numbers come from (:data:`METHODS`), in the
        study's shape as nested lists; None if unknown (a folder saved before methods were kept)."""
        if self.method is None:
            return None
        names = np.array(METHODS, dtype=object)[np.asarray(self.method, dtype=int)]
        return names.reshape(self.shape()).tolist()

    def reasons_array(self) -> np.ndarray:
        """The per-cell reasons in the study's shape (an object array of str)."""
        flat = np.empty(int(np.prod(self.shape())), dtype=object)
        flat[:] = list(_flatten(self.reasons))
        return flat.reshape(self.shape())

    def to_json_dict(self) -> dict:
        def clean(a):
            return _nan_to_none(np.asarray(a, dtype=float).tolist())

        d = {"kind": self.study.kind,
             "axes": {n: ax.to_dict() for n, ax in (("x", self.study.x), ("y", self.study.y)) if ax},
             "results": {k: clean(v) for k, v in self.results.items()},
             "status": np.asarray(self.status).tolist(),
             "status_names": STATUS, "no_takeoff_reasons": self.reason_counts(),
             "method_counts": self.method_counts(), "method": self.method_names(),
             "reasons": self.reasons_array().tolist() if self.reasons is not None else None,
             "alpha_opt": _nan_to_none(self.alpha_opt)}
        if self.study.kind == "one_at_a_time":
            d["changes"] = ["baseline"] + [c.label() for c in self.study.changes]
        return d

    def to_xarray(self):
        """The result as an ``xarray.Dataset`` (the layout of :mod:`longjump_ocp.study_store`):
        a grid has the dimensions (y key, x key), or (x key,), with the axis values as coordinates; a
        one-at-a-time study the dimension ``change`` with the labels (``baseline`` first). The
        variables are the outputs (with units), ``status`` and ``method`` (CF flags name the codes;
        ``method`` is -1 where unknown) and, where refined, ``alpha_opt`` [deg] and
        ``alpha_opt_distance`` [m] along y; the attributes the config with its study section (YAML)
        and the versions."""
        from .study_store import labelled

        if self.study.kind == "one_at_a_time":
            dims = ("change",)
            coords = {"change": ["baseline"] + [c.label() for c in self.study.changes]}
        else:
            axes = (self.study.y, self.study.x) if self.study.y else (self.study.x,)
            dims = tuple(a.key for a in axes)
            coords = {a.key: (a.key, np.asarray(a.values)) for a in axes}
        flat = {k: np.ravel(v) for k, v in self.results.items()}
        flat["status"] = np.ravel(self.status)
        flat["method"] = np.full(flat["status"].size, -1) if self.method is None else np.ravel(self.method)
        text = yaml.safe_dump({**self.config.to_dict(), "study": self.study.to_dict()}, sort_keys=False)
        ds = labelled(text, self.study.kind, dims, coords, self.shape(), flat, self.meta)
        if self.alpha_opt:  # along y, or a scalar for a grid without y
            ydim = dims[:1] if self.study.y else ()
            for name, entry, unit in (("alpha_opt", "alpha_opt", "deg"),
                                      ("alpha_opt_distance", "distance", "m")):
                vals = np.array([e[entry] for e in self.alpha_opt], dtype=float)
                ds[name] = (ydim, vals if self.study.y else vals[0], {"units": unit})
        return ds

    def shape(self) -> tuple[int, ...]:
        """Shape of every result array: (ny, nx), (nx,) or (n_changes + 1,)."""
        if self.study.kind == "one_at_a_time":
            return (len(self.study.changes) + 1,)
        nx = len(self.study.x.values)
        return (len(self.study.y.values), nx) if self.study.y else (nx,)

    def save(self, folder: str | Path) -> Path:
        """Write ``study.json``, ``study.npz`` and ``config.yaml`` atomically (whole or not at all,
        see :mod:`longjump_ocp.folders`); returns the folder."""
        with folders.staging(folder) as tmp:
            self.write(tmp)
        return Path(folder)

    def write(self, folder: str | Path) -> Path:
        """The files and their manifest into the existing ``folder`` (not atomic: for a folder that
        is itself staged, with figures or inside a larger result)."""
        folder = Path(folder)
        doc = self.to_json_dict()
        doc.update({"config": self.config.to_dict(), "study": self.study.to_dict(), "versions": self.meta})
        (folder / "study.json").write_text(json.dumps(doc, indent=2))
        extra = {} if self.method is None else {"method": np.asarray(self.method, dtype=np.int64)}
        np.savez(folder / "study.npz", status=self.status, **extra, **self.results)
        cfg = self.config.to_dict()
        cfg["study"] = self.study.to_dict()
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        folders.finish(folder, "study", shape=list(self.shape()))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> StudyResult:
        """Read a folder written by :meth:`save`, checked against its manifest, the axes against the
        array shapes and the JSON copy of the results against the arrays. Raises
        :class:`~longjump_ocp.folders.ResultFolderError`.

        The per-cell ``method`` (study.npz, with its names in study.json) and ``reasons``
        (study.json) are checked for the study's shape, and the method codes against
        :data:`METHODS`. A folder saved before they were kept (neither present) loads with both
        None: method unknown, :meth:`method_counts` empty. One without the other is refused."""
        manifest, files = folders.read_folder(folder, ("study",), ("study.json", "study.npz", "config.yaml"))
        doc = folders.json_file(folder, files, "study.json", ("config", "study", "results", "status",
                                                              "alpha_opt"))
        try:
            res = cls(config=from_dict(doc["config"]), study=parse_study(doc["study"]), results={},
                      status=np.zeros(0), alpha_opt=_none_to_nan(doc["alpha_opt"]),
                      meta=doc.get("versions", {}))
        except ConfigError as exc:
            raise folders.ResultFolderError(folder, f"config or study not valid ({exc})",
                                            "study.json") from None
        arrays = folders.npz_file(folder, files, "study.npz")
        _check_arrays(folder, arrays, res.shape(), manifest, doc)
        res.status = arrays.pop("status")
        method = arrays.pop("method", None)
        res.method, res.reasons = _checked_method(folder, method, res.shape(), doc)
        res.results = arrays
        return res


def _check_arrays(folder, arrays: dict, shape: tuple, manifest: dict, doc: dict) -> None:
    """Raise ResultFolderError unless the arrays have the study's shape and match the JSON copy."""
    def bad(problem: str, file: str = "study.npz"):
        raise folders.ResultFolderError(folder, problem, file)

    missing = [k for k in ("status", *OUTPUTS) if k not in arrays]
    if missing:
        bad(f"missing arrays {', '.join(missing)}")
    if manifest.get("shape") != list(shape):
        bad(f"the axes give shape {shape}, the manifest says {manifest.get('shape')}", "study.json")
    for k, a in arrays.items():
        if a.shape != shape or not np.issubdtype(a.dtype, np.number):
            bad(f"array {k!r} has shape {a.shape}, the study's axes give {shape}")
    for k in OUTPUTS:
        try:
            copy = np.asarray(_none_to_nan(doc["results"][k]), dtype=float)
        except (KeyError, TypeError, ValueError):
            bad(f"results.{k} missing or not numbers", "study.json")
        if copy.shape != shape or not np.array_equal(copy, arrays[k], equal_nan=True):
            bad(f"results.{k} differs from study.npz", "study.json")
    if np.asarray(doc["status"]).shape != shape or not np.array_equal(doc["status"], arrays["status"]):
        bad("status differs from study.npz", "study.json")
    rows = shape[0] if len(shape) == 2 else 1
    if not isinstance(doc["alpha_opt"], list) or len(doc["alpha_opt"]) not in (0, rows):
        bad(f"alpha_opt has {len(doc['alpha_opt'])} entries for shape {shape}", "study.json")


def _checked_method(folder, method, shape: tuple, doc: dict) -> tuple:
    """(method codes, reasons) of a loaded study, after checking them (see StudyResult.load)."""
    def bad(problem: str, file: str = "study.json"):
        raise folders.ResultFolderError(folder, problem, file)

    names, reasons = doc.get("method"), doc.get("reasons")
    if method is None and names is None and reasons is None:
        return None, None  # saved before per-cell methods were kept: unknown
    if method is None:
        bad("study.json has per-cell methods or reasons but study.npz has no method array", "study.npz")
    if not np.issubdtype(method.dtype, np.integer) or method.size and (
            method.min() < 0 or method.max() >= len(METHODS)):
        bad(f"array 'method' must hold codes 0..{len(METHODS) - 1} of {', '.join(METHODS)}", "study.npz")
    try:
        same = np.array_equal(np.array(names, dtype=object),
                              np.array(METHODS, dtype=object)[method])
    except (TypeError, ValueError, IndexError):
        same = False
    if not same:
        bad("method differs from study.npz")
    flat = list(_flatten(reasons)) if isinstance(reasons, list) else None
    if (flat is None or len(flat) != int(np.prod(shape)) or not all(isinstance(r, str) for r in flat)
            or np.array(reasons, dtype=object).shape != shape):
        bad(f"reasons must be one line of text per cell, in the study's shape {shape}")
    return method, reasons


def _flatten(obj):
    """The leaves of a nested list (a list of reasons per cell, in any shape), in order."""
    if isinstance(obj, list):
        for v in obj:
            yield from _flatten(v)
    else:
        yield obj


def _nan_to_none(obj):
    if isinstance(obj, float):
        return None if math.isnan(obj) or math.isinf(obj) else obj
    if isinstance(obj, list):
        return [_nan_to_none(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    return obj


def _none_to_nan(obj):
    if obj is None:
        return float("nan")
    if isinstance(obj, list):
        return [_none_to_nan(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _none_to_nan(v) for k, v in obj.items()}
    return obj


def run_study(cfg: Config, study: Study, progress=None) -> StudyResult:
    """Run a study on the batch engine (see the module docstring)."""
    if study.kind == "one_at_a_time":
        changes = [{}] + [{c.key: c.apply(cfg.get(c.key))} for c in study.changes]
        out = _run(cfg, _vectors(cfg, changes), progress)
        return StudyResult(cfg, study, {k: out[k] for k in OUTPUTS}, out["status"],
                           method=out["method"], reasons=out["reason"])

    xs = study.x.values
    ys = study.y.values if study.y else (None,)
    changes = []
    for yv in ys:
        for xv in xs:
            ch = {study.x.key: xv}
            if study.y:
                ch[study.y.key] = yv
            changes.append(ch)
    P = _vectors(cfg, changes)
    out = _run(cfg, P, progress)
    shape = (len(ys), len(xs)) if study.y else (len(xs),)
    results = {k: out[k].reshape(shape) for k in OUTPUTS}
    status = out["status"].reshape(shape)
    alpha_opt = _alpha_opt(cfg, study, P, results["distance"]) if study.x.key == ALPHA else []
    reasons = np.array(out["reason"], dtype=object).reshape(shape).tolist()
    return StudyResult(cfg, study, results, status, alpha_opt, method=out["method"].reshape(shape),
                       reasons=reasons)


def _alpha_opt(cfg: Config, study: Study, P: np.ndarray, dist: np.ndarray) -> list:
    """Best alpha0 per y value: the best grid cell, refined by golden section between its neighbours."""
    xs = np.asarray(study.x.values)
    D = np.atleast_2d(dist)
    ny, nx = D.shape
    rows, lo, hi, cols = [], [], [], []
    for j in range(ny):
        if np.all(np.isnan(D[j])):
            rows.append(None)
            continue
        i = int(np.nanargmax(D[j]))
        rows.append(i)
        lo.append(xs[max(i - 1, 0)])
        hi.append(xs[min(i + 1, nx - 1)])
        cols.append(P[:, j * nx + i])
    out = []
    if cols:
        alpha, best = _golden_alpha(cfg, np.array(cols).T, np.array(lo), np.array(hi))
    k = 0
    yvals = study.y.values if study.y else (None,)
    for j, i in enumerate(rows):
        entry = {"y": yvals[j]}
        if i is None:
            entry.update(alpha_opt=float("nan"), distance=float("nan"), grid_alpha=float("nan"))
        else:
            # the refinement stands unless the grid's best cell is clearly better (the kernel's
            # distance is noisy by ~0.2 mm from one angle to the next: see VERTEX_HALF_WIDTH)
            refined = float(best[k]) >= float(D[j, i]) - 1e-3
            entry.update(alpha_opt=float(alpha[k]) if refined else float(xs[i]),
                         distance=float(best[k]) if refined else float(D[j, i]),
                         grid_alpha=float(xs[i]), at_grid_edge=i in (0, nx - 1))
            k += 1
        out.append(entry)
    return out
