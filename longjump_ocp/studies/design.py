"""A study's design: which jumps it runs, validated from the ``study`` section.

Every kind is one design of numbered jumps 0 .. N-1, each a pure function of the study
(:func:`design_vectors`), so that any chunk of them runs on its own, in any process:

- ``grid``: a two-axis factorial (``y`` slowest, then ``x``; a grid without ``y`` a one-axis one);
- ``one_at_a_time``: a list design, the base jump and one jump per change;
- ``factorial``: every combination of any number of axes, the first slowest;
- ``random``, ``latin_hypercube``, ``sobol``, ``monte_carlo``: sampled designs.

An axis is ``{key, start, stop, num}`` (evenly spaced, ends included) or ``{key, values: [...]}``;
its key is any numeric model key, and every value must lie in that key's allowed range
(:data:`longjump_ocp.config.KEY_BOUNDS`) and appear once (an axis is a coordinate: ``start = stop``
with ``num > 1`` is refused like ``values: [9, 9]``). A grid or one-at-a-time study runs at most
:data:`MAX_JUMPS` jumps (2 x 10^5, about a minute and a GB in memory) and :data:`MAX_CHANGES`
changes; a design written to a store at most :data:`MAX_STORE_JUMPS`; larger ones are refused with
an estimate of their cost.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from .. import arguments as check
from ..arguments import checked
from ..batch import refuse_smoothing
from ..budget import JUMP_BYTES, JUMP_SECONDS
from ..budget import cost as _cost
from ..config import (
    KEY_BOUNDS,
    PARAM_KEYS,
    Bounds,
    Config,
    ConfigError,
    Entry,
    check_entries,
    key_value,
    load_with_section,
    model_key,
    read_choice,
    read_int,
    read_list,
    read_number,
    register_section,
    short,
    warnings_held,
)
from .alpha import ALPHA, ALPHA_JUMPS, ALPHA_RANGE, read_alpha_range

# --------------------------------------------------------------------------- study description

#: Largest study held in memory: jumps on the batch engine (about a minute and a GB at the cost per
#: jump of :mod:`longjump_ocp.budget`, JUMP_SECONDS and JUMP_BYTES).
MAX_JUMPS = 200_000
MAX_CHANGES = 1000  #: one-at-a-time changes in one study


@dataclass(frozen=True)
class Axis:
    """One swept config key and its values (config units), each within the key's allowed range."""

    key: str
    values: tuple[float, ...]

    def __post_init__(self):
        model_key("Axis.key", self.key)
        where = f"Axis({self.key}).values"
        given = self.values.tolist() if isinstance(self.values, np.ndarray) and self.values.ndim == 1 \
            else self.values
        vals = read_list(where, given, MAX_JUMPS, why=_cost(_length(given)))
        values = tuple(key_value(where, self.key, v) for v in vals)  # plain floats: YAML
        object.__setattr__(self, "values", distinct(where, values))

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
#: chunk's; the limit is time (JUMP_SECONDS per jump at batch.step = 1 ms: 10^8 jumps, a four-axis
#: map at 100 values each, ~3 h on one machine, minutes on a cluster: docs/cluster.md).
MAX_STORE_JUMPS = 100_000_000
#: A Latin hypercube is drawn whole (scipy's LatinHypercube): samples x keys x 8 bytes at once.
MAX_LHS_SAMPLES = 1_000_000
MAX_CHUNK = 1_000_000
DEFAULT_CHUNK = 4096
FAMILIES = ("normal", "lognormal", "uniform")


def _store_cost(jumps: int) -> str:
    """The estimate of a stored study's cost (memory is one chunk's: only time counts)."""
    return f"would need about {jumps * JUMP_SECONDS / 60:.3g} min (at ~{JUMP_SECONDS * 1e6:.0f} us per jump)"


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
    chunk: int = DEFAULT_CHUNK  #: jumps per chunk (of a run on a scheduler, of a store)
    #: factorial and sampled designs: the bracket [lo, hi] (deg) of alpha_opt per jump, or None
    alpha_opt: tuple[float, float] | None = None

    def __post_init__(self):
        read_choice("study.kind", self.kind, KINDS)
        self._check_types()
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
        if self.alpha_opt is not None and ALPHA in self.keys:
            raise ConfigError(f"study.alpha_opt: {ALPHA} is also varied by the design; alpha_opt searches "
                              "the angle itself at every jump (within its [lo, hi]): drop the key from the "
                              "design, or drop alpha_opt")
        jumps = self.batch_jumps
        limit = MAX_STORE_JUMPS if self.designed else MAX_JUMPS
        if jumps > limit:
            cost = _store_cost(jumps) if self.designed else _cost(jumps)
            per = f" ({self.jumps} x {1 + ALPHA_JUMPS} with alpha_opt)" if self.alpha_opt else ""
            raise ConfigError(f"study: {jumps} batch jumps{per}; {cost}; at most {limit} allowed")

    def _check_types(self) -> None:
        """Each field's type and range, and only the fields of this kind (the checks of
        :func:`parse_study`, for Python callers): one-line ConfigError."""
        for name, cls in (("x", Axis), ("y", Axis)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, cls):
                raise ConfigError(f"study.{name} = {short(value)}: must be an Axis(key, values) or None")
        for name, cls, how in (("changes", Change, "Change(key, factor=...)"),
                               ("axes", Axis, "Axis(key, values)"), ("ranges", Range, "Range(key, lo, hi)"),
                               ("distributions", Distribution, "Distribution(...)")):
            value = getattr(self, name)
            if not isinstance(value, tuple | list) or not all(isinstance(v, cls) for v in value):
                raise ConfigError(f"study.{name} = {short(value)}: must be a tuple of {how}")
            object.__setattr__(self, name, tuple(value))
        defaults = {f.name: f.default for f in fields(Study)}
        for name in STUDY_ENTRIES[1:]:
            if name not in KIND_ENTRIES[self.kind] and getattr(self, name) != defaults[name]:
                takes = [k for k, v in KIND_ENTRIES.items() if name in v]
                raise ConfigError(f"study.{name} = {short(getattr(self, name))}: only for kind: "
                                  f"{' or '.join(takes)} (this study is {self.kind})")
        if self.sampled:
            cap = MAX_LHS_SAMPLES if self.kind == "latin_hypercube" else MAX_STORE_JUMPS
            samples = read_int("study.samples", self.samples, 1, cap, "jumps")
            object.__setattr__(self, "samples", samples)
        object.__setattr__(self, "seed", read_int("study.seed", self.seed, 0, MAX_SEED, "the seed"))
        object.__setattr__(self, "chunk", read_int("study.chunk", self.chunk, 1, MAX_CHUNK, "jumps a chunk"))
        if self.alpha_opt is not None:
            object.__setattr__(self, "alpha_opt", read_alpha_range("study.alpha_opt", self.alpha_opt))

    @property
    def designed(self) -> bool:
        """A factorial or sampled design (results as an xarray Dataset, storable chunk by chunk)."""
        return self.kind not in ("grid", "one_at_a_time")

    @property
    def sampled(self) -> bool:
        return self.kind in SAMPLED or self.kind == "monte_carlo"

    @property
    def grid_axes(self) -> tuple[Axis, ...]:
        """The axes of a factorial design, the first varying slowest: a grid's (y, x), or (x,)
        without y; a factorial's axes; none for the other kinds."""
        if self.kind == "grid":
            return (self.y, self.x) if self.y else (self.x,)
        return self.axes

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys the design varies in every jump, in the order of its dimensions (a grid: y,
        then x); none for one-at-a-time (each change varies its own key)."""
        items = self.grid_axes or self.ranges or self.distributions
        return tuple(i.key for i in items)

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape of the results: one length per axis (a grid (ny, nx) or (nx,), a factorial
        one per axis); one-at-a-time (changes + 1,); sampled (samples,)."""
        if self.grid_axes:
            return tuple(len(a.values) for a in self.grid_axes)
        if self.kind == "one_at_a_time":
            return (len(self.changes) + 1,)
        return (self.samples,)

    @property
    def jumps(self) -> int:
        """How many jumps the study runs (before the refinement of alpha_opt)."""
        return math.prod(self.shape)

    @property
    def batch_jumps(self) -> int:
        """How many jumps the batch engine runs: :attr:`jumps`, and :data:`ALPHA_JUMPS` more per jump
        with ``alpha_opt``."""
        return self.jumps * (1 + ALPHA_JUMPS) if self.alpha_opt is not None else self.jumps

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
        if self.designed or self.chunk != DEFAULT_CHUNK:
            d["chunk"] = self.chunk
        if self.alpha_opt is not None:
            d["alpha_opt"] = list(self.alpha_opt)
        return d


def _key(where: str, key) -> str:
    return model_key(where, key)


def distinct(where: str, values: tuple[float, ...]) -> tuple[float, ...]:
    """``values`` if no value appears twice (an axis is a coordinate: each value once)."""
    seen: set[float] = set()
    for v in values:
        if v in seen:
            raise ConfigError(f"{where}: {v:g} appears twice (each value once: the axis is a coordinate)")
        seen.add(v)
    return values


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
        values = distinct(f"{where}.values", tuple(key_value(f"{where}.values[{i}]", key, v)
                                                   for i, v in enumerate(vals)))
    else:
        missing = [k for k in ("start", "stop", "num") if k not in spec]
        if missing:
            raise ConfigError(f"{where}: missing {missing[0]!r}; give start, stop and num, or values")
        num = spec["num"]
        n = _length(num)
        num = read_int(f"{where}.num", num, 1, MAX_JUMPS, "values along the axis", why=_cost(n))
        start = key_value(f"{where}.start", key, spec["start"])
        stop = key_value(f"{where}.stop", key, spec["stop"])
        if num == 1 and start != stop:
            raise ConfigError(f"{where}.num = 1: one value cannot run from start = {start:g} to stop = "
                              f"{stop:g}; give num >= 2, or values: [{start:g}]")
        if num > 1 and start == stop:
            raise ConfigError(f"{where}.num = {num}: start = stop = {start:g} gives {num} equal values (each "
                              f"value once: the axis is a coordinate); give num: 1, or different ends")
        values = distinct(where, tuple(float(v) for v in np.linspace(start, stop, num)))
    return Axis(key, values)


def _length(value) -> int:
    """How many jumps an axis entry asks for (for the estimate in the refusal; 0 if unreadable)."""
    if isinstance(value, (list, tuple)):
        return len(value)
    try:
        return int(min(max(float(value), 0.0), 1e18))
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
                 "chunk", "alpha_opt")
#: The entries each kind takes besides ``kind`` (and which of them it requires).
KIND_ENTRIES = {"grid": ("x", "y", "chunk"), "one_at_a_time": ("changes", "chunk"),
                "factorial": ("axes", "chunk", "alpha_opt"),
                **{k: ("ranges", "samples", "seed", "chunk", "alpha_opt") for k in SAMPLED},
                "monte_carlo": ("distributions", "samples", "seed", "chunk", "alpha_opt")}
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
    "chunk": Entry("int", "jumps per chunk: what one task of a scheduler computes and a store writes "
                   "at a time (sweep --scheduler, --store)", lo=1, hi=MAX_CHUNK),
    "alpha_opt": f"factorial and sampled designs, optional: [lo, hi] in deg (or true: {list(ALPHA_RANGE)}): "
                 f"per jump, the angle of attack in [lo, hi] of the longest jump (alpha_opt), its distance "
                 f"(distance_opt) and whether it lies at an end of [lo, hi], the optimum perhaps beyond "
                 f"(alpha_opt_at_edge); "
                 f"{ALPHA_JUMPS} more batch jumps per jump; {ALPHA} cannot be a key of the design",
}, defaults={"kind": "grid", "seed": 0, "chunk": DEFAULT_CHUNK},
   check=lambda data, cfg, path: check_study_cost(cfg, parse_study(data["study"])))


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
    chunk = read_int("study.chunk", data.get("chunk", DEFAULT_CHUNK), 1, MAX_CHUNK, "jumps per chunk")
    if kind == "grid":
        x = _axis("x", data["x"])
        y = _axis("y", data["y"]) if "y" in data else None
        jumps = len(x.values) * (len(y.values) if y else 1)
        if jumps > MAX_JUMPS:
            raise ConfigError(f"study: x and y axes give {jumps} jumps; {_cost(jumps)}; "
                              f"at most {MAX_JUMPS} allowed")
        return Study("grid", x, y, chunk=chunk)
    if kind == "one_at_a_time":
        changes = read_list("study.changes", data.get("changes"), MAX_CHANGES,
                            "{key, factor} or {key, value}")
        return Study("one_at_a_time", changes=tuple(_change(i, c) for i, c in enumerate(changes)),
                     chunk=chunk)
    opt = {"alpha_opt": read_alpha_range("study.alpha_opt", data["alpha_opt"], allow_true=True)
           } if data.get("alpha_opt", False) is not False else {}  # false: off, as when absent
    if kind == "factorial":
        specs = read_list("study.axes", data["axes"], len(PARAM_KEYS), "axes")
        axes = tuple(_axis(f"axes[{i}]", a) for i, a in enumerate(specs))
        jumps = math.prod(len(a.values) for a in axes)
        if jumps > MAX_STORE_JUMPS:
            raise ConfigError(f"study.axes: {' x '.join(str(len(a.values)) for a in axes)} = {jumps} "
                              f"jumps; {_store_cost(jumps)}; at most {MAX_STORE_JUMPS} allowed")
        return Study("factorial", axes=axes, chunk=chunk, **opt)
    cap = MAX_LHS_SAMPLES if kind == "latin_hypercube" else MAX_STORE_JUMPS
    why = ("a Latin hypercube is drawn whole, samples x keys x 8 bytes" if kind == "latin_hypercube"
           else _store_cost)
    samples = read_int("study.samples", data["samples"], 1, cap, "jumps", why=why)
    seed = read_int("study.seed", data.get("seed", 0), 0, MAX_SEED, "the generator's seed")
    if kind == "monte_carlo":
        dists = _mapping("study.distributions", data["distributions"], "{key: {normal: {mean, sd}}, ...}")
        return Study(kind, distributions=tuple(_distribution(k, v) for k, v in dists.items()),
                     samples=samples, seed=seed, chunk=chunk, **opt)
    ranges = _mapping("study.ranges", data["ranges"], "{key: {min, max}, ...}")
    return Study(kind, ranges=tuple(_range(k, v) for k, v in ranges.items()), samples=samples, seed=seed,
                 chunk=chunk, **opt)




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


@checked(path=check.config_file, overrides=check.overrides)
def load_study(path: str | Path, overrides: list[str] | None = None) -> tuple[Config, Study]:
    """Read a study config: the model config (with ``--set`` overrides) and its ``study`` section."""
    with warnings_held():  # a refusal is the one line printed
        cfg, section = load_with_section(path, SECTION, overrides)
        refuse_smoothing(cfg, "a study")
    study = parse_study(section)
    varied = set(study.keys)
    for text in overrides or ():
        key = text.split("=", 1)[0].strip()
        if key in varied:
            raise ConfigError(f"--set {text}: {key} is a key the study varies (its values come from the "
                              "study section, which the --set value would not change); change the design")
    check_study_cost(cfg, study)
    return cfg, study


def check_study_cost(cfg: Config, study: Study, in_memory: bool = False) -> None:
    """Refuse a study whose batch-engine run would take too long at ``cfg``'s ``batch.step``: the
    time per jump grows as 1 / step, so at most ``MAX_JUMPS * step / 1 ms`` batch jumps (the
    alpha_opt searches counted) are allowed below the default step (``MAX_STORE_JUMPS`` for
    factorial and sampled designs written to a store, chunk by chunk; ``in_memory``: a design held
    in memory, whose limit is a grid's). A design's keys are also checked at the ends of their
    ranges against ``cfg`` (the checks that involve more than one key)."""
    scale = max(1.0, 1e-3 / cfg.batch.step)
    stored = study.designed and not in_memory
    allowed = int((MAX_STORE_JUMPS if stored else MAX_JUMPS) / scale)
    jumps = study.batch_jumps
    if jumps > allowed:
        minutes = jumps * JUMP_SECONDS * scale / 60
        what = "batch jumps (alpha_opt included)" if study.alpha_opt is not None else "jumps"
        if study.designed and in_memory:
            raise ConfigError(f"study: {jumps} {what} would need about {minutes:.3g} min; in memory at "
                              f"most {allowed} allowed at batch.step = {cfg.batch.step:g} s; write it to a "
                              "store chunk by chunk (sweep --store DIR.zarr, or run_to_store): it resumes "
                              "if killed")
        memory = "" if study.designed else f"{jumps * JUMP_BYTES / 1e9:.3g} GB / "
        raise ConfigError(f"study: {jumps} {what} at batch.step = {cfg.batch.step:g} s would need "
                          f"about {memory}{minutes:.3g} min; at most {allowed} jumps allowed at this step")
    if study.designed:
        for key, (lo, hi) in design_bounds(study).items():
            for v in (lo, hi):
                try:
                    cfg.replace(**{key: v})
                except ConfigError as exc:
                    raise ConfigError(f"study: at an end of its range, {exc} (narrow the range, or "
                                      "give the distribution its own min and max)") from None


def check_values(cfg: Config, study: Study) -> None:
    """Refuse a grid value or a one-at-a-time change that ``cfg`` does not take (the checks that
    involve more than one key; one-line ConfigError naming it), each distinct (key, value) once:
    validating every jump's config would cost more than running the jumps."""
    if study.kind == "grid":
        items = [(a.key, v) for a in study.grid_axes for v in a.values]
    elif study.kind == "one_at_a_time":
        items = [item for change in changes(cfg, study)[1:] for item in change.items()]
    else:
        return
    for key, value in dict.fromkeys(items):
        # = cfg.replace(**{key: value}) without rebuilding the other, checked sections: the changed
        # section checks its values, the config the checks across sections (a tenth of cfg.replace)
        section, name = key.split(".", 1)
        dataclasses.replace(cfg, **{section: dataclasses.replace(getattr(cfg, section), **{name: value})})


def changes(cfg: Config, study: Study) -> list[dict[str, float]]:
    """The jumps of a one-at-a-time study as changes of ``cfg``: ``{}`` (the base jump), then
    ``{key: value}`` per change (a factor times ``cfg``'s value)."""
    return [{}] + [{c.key: c.apply(cfg.get(c.key))} for c in study.changes]


def change_labels(study: Study) -> list[str]:
    """The jumps of a one-at-a-time study by name: ``baseline``, then each change's label."""
    return ["baseline"] + [c.label() for c in study.changes]


def design_bounds(study: Study) -> dict[str, tuple[float, float]]:
    """Per key of a factorial or sampled design, the smallest and largest value it can take."""
    if study.kind == "factorial":
        return {a.key: (min(a.values), max(a.values)) for a in study.axes}
    return {r.key: (r.lo, r.hi) for r in study.ranges or study.distributions}


def design_points(study: Study, start: int, stop: int) -> np.ndarray:
    """The values (config units) of the design's keys for jumps ``start .. stop - 1``: an array
    (stop - start, len(study.keys)). A pure function of the study: any chunk of jumps is computed
    on its own and equals the same rows of the whole design.

    - grid, factorial: jump ``i`` is the C-order multi-index of ``study.shape`` (the first axis
      slowest: a grid's y, then x);
    - random: ``numpy.random.default_rng(seed).random((samples, keys))`` scaled to the ranges (a
      chunk advances the PCG64 stream by start x keys draws, one per number);
    - sobol: scrambled Sobol' points (``scipy.stats.qmc.Sobol``, seeded; a chunk fast-forwards);
    - latin_hypercube: ``scipy.stats.qmc.LatinHypercube`` (seeded), drawn whole, cached;
    - monte_carlo: the uniform stream of ``random`` mapped through each truncated distribution's
      inverse CDF: u -> F^-1(F(lo) + u (F(hi) - F(lo))), exact truncation without resampling.
    """
    n, d = stop - start, len(study.keys)
    if study.kind == "one_at_a_time":
        raise ValueError("design_points: a one-at-a-time study changes a key of its own per jump "
                         "(design_vectors gives its jumps)")
    if study.grid_axes:
        idx = np.unravel_index(np.arange(start, stop), study.shape)
        return np.column_stack([np.asarray(a.values)[i] for a, i in zip(study.grid_axes, idx, strict=True)])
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
    """Parameter vectors (columns, the order of :data:`PARAM_KEYS`) of jumps ``start .. stop - 1``,
    for every kind: ``cfg``'s vector with the design's keys set (:meth:`Config.columns`; their
    values were checked by :func:`check_study_cost` and :func:`check_values`)."""
    if study.kind == "one_at_a_time":
        return cfg.columns(changes(cfg, study)[start:stop])
    pts = design_points(study, start, stop)
    return cfg.columns(dict(zip(study.keys, pts.T, strict=True)), n=stop - start)

