"""What one optimisation solves: K >= 1 scenarios, some decisions shared between them.

A *scenario* is one take-off: the base config with some model keys set (``touchdown.speed``,
``body.mass``, ...), a weight, the guesses of its own decisions, its ending and path limits. The
decisions of the problem split in two: the *shared* ones take one value for every scenario, the
others are chosen anew for each. A single problem is one scenario with nothing shared
(:func:`single`): every layer below (the NLP of :mod:`.nlp`, the start and the optimisation of
:mod:`.solver`) solves the one case K >= 1.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import (
    Config,
    ConfigError,
    check_entries,
    key_value,
    label,
    load_with_section,
    model_key,
    read_choice,
    read_config_file,
    read_list,
    register_section,
    short,
)
from ..model import ModelStructure, build_model
from .problem import LIMITS, Problem, parse_problem
from .problem import SECTION as OPTIMIZE
from .settings import MAX_SWEEP_JUMPS, sweep_cost

MAX_SCENARIOS = 16  #: scenarios of one problem (each adds a whole contact phase to the NLP)
#: The entries of one scenario (``scenarios.cases[i]``).
CASE_ENTRIES = ("name", "set", "weight", "guess", "ending", *LIMITS)
#: The entries of the ``scenarios`` section.
SCENARIO_ENTRIES = ("shared", "cases")

#: The config section this module reads (beside ``optimize``, which holds the decisions).
SECTION = register_section("scenarios", "configs/design_across_speeds.yaml", entries={
    "shared": "the decisions (keys of optimize.decision) that take one value for every scenario; every "
              "other decision is chosen per scenario; a list, may be empty",
    "cases": f"the scenarios (at most {MAX_SCENARIOS}): a list of {{name, set, weight, guess, ending, "
             f"{', '.join(LIMITS)}}}; set: model keys to values [config units]; weight (default 1, > 0) "
             "of its distance in the weighted mean; guess: its own decisions' guesses; ending and the "
             "path limits default to the optimize section's",
}, check=lambda data, cfg, path: _check_section(data, cfg, path))


@dataclass(frozen=True)
class Scenario:
    """One take-off of a multi-scenario problem: the model keys it sets, its weight, the guesses of
    its own decisions, its ending and the path limits it overrides (config units)."""

    name: str
    values: tuple[tuple[str, float], ...] = ()  #: (model key, value) pairs over the base config
    weight: float = 1.0
    guess: tuple[tuple[str, float], ...] = ()  #: (scenario decision key, guess) pairs
    ending: str | None = None  #: None: the optimize section's
    limits: tuple[tuple[str, float | None], ...] = ()  #: (path limit name, value) overrides

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"name": self.name, "set": dict(self.values), "weight": self.weight}
        if self.guess:
            d["guess"] = dict(self.guess)
        if self.ending is not None:
            d["ending"] = self.ending
        d.update(dict(self.limits))
        return d


@dataclass(frozen=True)
class ScenarioProblem:
    """Shared decisions over several scenarios: the ``optimize`` problem (decisions, limits,
    settings), which of its decisions are shared, and the scenarios."""

    problem: Problem
    shared: tuple[str, ...]
    scenarios: tuple[Scenario, ...]

    def __post_init__(self):
        keys = self.problem.keys
        for k in self.shared:
            if k not in keys:
                raise ConfigError(f"scenarios.shared: {k} is not a decision (optimize.decision: "
                                  f"{', '.join(keys)})")
        if not self.scenarios or len(self.scenarios) > MAX_SCENARIOS:
            raise ConfigError(f"scenarios.cases: {len(self.scenarios)} scenarios; 1 to {MAX_SCENARIOS} "
                              "allowed")
        key = self.problem.continuation_key
        for i, s in enumerate(self.scenarios):
            if key is not None and key in dict(s.values):
                # the scenario's own value would replace every value of the continuation
                raise ConfigError(f"optimize.continuation.key: {key} is set by scenarios.cases[{i}].set; "
                                  "continue over a key no scenario sets")

    @property
    def settings(self):
        return self.problem.settings

    @property
    def keys(self) -> tuple[str, ...]:
        """Every scenario's decision keys in NLP order: the shared ones first, then its own."""
        return (*self.shared, *self.own)

    @property
    def own(self) -> tuple[str, ...]:
        """The scenario decisions (chosen per scenario), in the order of ``optimize.decision``."""
        return tuple(k for k in self.problem.keys if k not in self.shared)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.scenarios)

    @property
    def continuation_key(self) -> str | None:
        """The ``optimize`` section's continuation key (None: no continuation)."""
        return self.problem.continuation_key

    @property
    def continuation_values(self) -> tuple[float, ...]:
        return self.problem.continuation_values

    @property
    def control_keys(self) -> tuple[str, ...]:
        return self.problem.control_keys

    def with_settings(self, **changes) -> ScenarioProblem:
        """These scenarios with the solver settings ``changes`` (e.g. ``refine_check=False``)."""
        return dataclasses.replace(self, problem=self.problem.with_settings(**changes))

    def with_guesses(self, decisions: list[dict]) -> ScenarioProblem:
        """These scenarios started from ``decisions`` (each scenario's decisions by key, as
        :attr:`.Attempt.decisions` holds them): the shared guesses from the first scenario's, each
        scenario's own guesses from its own, clipped to their ranges."""
        by_key = {d.key: d for d in self.problem.decisions}

        def clip(k: str, v) -> float:
            return min(max(float(v), by_key[k].lower), by_key[k].upper)

        cases = tuple(dataclasses.replace(s, guess=tuple((k, clip(k, d[k])) for k in self.own))
                      for s, d in zip(self.scenarios, decisions, strict=True))
        return dataclasses.replace(self, problem=self.problem.with_guess(
            {k: decisions[0][k] for k in self.shared}), scenarios=cases)

    def labels(self) -> tuple[str, ...]:
        """A name for each decision of the whole problem: the shared keys, then each scenario's own
        decisions as ``key (scenario name)``."""
        return (*self.shared, *(f"{k} ({s.name})" for s in self.scenarios for k in self.own))

    def labelled(self, decisions: list[dict]) -> dict[str, float]:
        """Each scenario's ``decisions`` by the names of :meth:`labels`."""
        own = [decisions[i][k] for i in range(len(self.scenarios)) for k in self.own]
        return dict(zip(self.labels(), [*(decisions[0][k] for k in self.shared), *own], strict=True))

    @property
    def weights(self) -> np.ndarray:
        """The scenarios' weights, normalised to sum 1."""
        w = np.array([s.weight for s in self.scenarios], dtype=float)
        return w / w.sum()

    def config_of(self, cfg: Config, i: int) -> Config:
        """Scenario ``i``'s model config: ``cfg`` with its keys set."""
        return cfg.replace(**dict(self.scenarios[i].values)) if self.scenarios[i].values else cfg

    def problem_of(self, i: int) -> Problem:
        """Scenario ``i`` as a single-scenario problem over ``keys`` (every decision free): its path
        limits, ending and guesses; its optimum is the best design for that scenario alone."""
        s = self.scenarios[i]
        by_key = {d.key: d for d in self.problem.decisions}
        prob = dataclasses.replace(self.problem, decisions=tuple(by_key[k] for k in self.keys),
                                   **dict(s.limits), **({"ending": s.ending} if s.ending else {}))
        return prob.with_guess(dict(s.guess)) if s.guess else prob

    @property
    def single(self) -> bool:
        """Whether this is one scenario with nothing shared: a single problem (:func:`single`)."""
        return len(self.scenarios) == 1 and not self.shared

    def alone(self, i: int) -> ScenarioProblem:
        """Scenario ``i`` alone with nothing shared: its own best design, as a problem of this module."""
        return ScenarioProblem(self.problem, (), (self.scenarios[i],))

    def guess(self) -> dict:
        """The start: {"shared": {key: value}, "own": [{key: value} per scenario]}."""
        base = self.problem.guess()
        return {"shared": {k: base[k] for k in self.shared},
                "own": [{k: self.problem_of(i).guess()[k] for k in self.own}
                        for i in range(len(self.scenarios))]}

    def sections(self) -> dict:
        """The ``optimize`` and ``scenarios`` sections that re-run this problem."""
        return {OPTIMIZE: self.problem.to_dict(),
                SECTION: {"shared": list(self.shared), "cases": [s.to_dict() for s in self.scenarios]}}


def single(problem: Problem) -> ScenarioProblem:
    """``problem`` as one scenario with nothing shared (the base config, weight 1)."""
    return ScenarioProblem(problem, (), (Scenario("base"),))


# --------------------------------------------------------------------------- reading the section

def _scenario_name(values: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]} = {v:g}" for k, v in values.items()) or "base"


def _read_case(i: int, data, cfg: Config, problem: Problem, shared: tuple[str, ...]) -> Scenario:
    where = f"scenarios.cases[{i}]"
    data = check_entries(where, data, CASE_ENTRIES, what="{name, set, weight, guess, ending, limits}")
    values = {}
    sets = data.get("set") or {}
    if not isinstance(sets, dict):
        raise ConfigError(f"{where}.set = {short(sets)}: must map model keys to values")
    for key, v in sets.items():
        at = f"{where}.set.{label(key)}"
        model_key(at, key)
        if key in problem.keys:
            raise ConfigError(f"{at}: a decision of optimize.decision; a scenario sets fixed keys only "
                              f"(give a scenario decision's start in {where}.guess)")
        values[key] = key_value(at, key, v)
    try:
        cfg.replace(**values)
    except ConfigError as exc:
        raise ConfigError(f"{where}.set: {exc}") from None
    name = data.get("name", _scenario_name(values))
    if not isinstance(name, (str, int, float)) or isinstance(name, bool) or not str(name).strip() \
            or len(str(name)) > 60:
        raise ConfigError(f"{where}.name = {short(name)}: must be a short text (1 to 60 characters)")
    weight = data.get("weight", 1.0)
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not math.isfinite(weight) \
            or not 0 < weight <= 1e6:
        raise ConfigError(f"{where}.weight = {short(weight)}: must be a number in (0, 1e6]")
    guess = {}
    by_key = {d.key: d for d in problem.decisions}
    g = data.get("guess") or {}
    if not isinstance(g, dict):
        raise ConfigError(f"{where}.guess = {short(g)}: must map scenario decision keys to guesses")
    for key, v in g.items():
        at = f"{where}.guess.{label(key)}"
        if key in shared:
            raise ConfigError(f"{at}: a shared decision has one guess, in optimize.decision")
        if key not in by_key:
            raise ConfigError(f"{at}: not a decision; scenario decisions: "
                              f"{', '.join(k for k in problem.keys if k not in shared) or 'none'}")
        x = key_value(at, key, v)
        if not by_key[key].lower <= x <= by_key[key].upper:
            raise ConfigError(f"{at} = {x:g}: must lie in [min, max] = [{by_key[key].lower:g}, "
                              f"{by_key[key].upper:g}]")
        guess[key] = x
    ending = None
    if "ending" in data:
        endings = build_model(ModelStructure.from_config(cfg)).takeoff_events
        ending = read_choice(f"{where}.ending", data["ending"], ("auto", *endings))
    limits = {name: LIMITS[name].read(f"{where}.{name}", data[name]) for name in LIMITS if name in data}
    return Scenario(str(name), tuple(values.items()), float(weight), tuple(guess.items()), ending,
                    tuple(limits.items()))


def parse_scenarios(section, optimize_section, cfg: Config) -> ScenarioProblem:
    """Validate the ``scenarios`` section with its ``optimize`` section against ``cfg`` (one-line
    ConfigError on bad input)."""
    problem = parse_problem(optimize_section, cfg)
    data = check_entries("scenarios", section, SCENARIO_ENTRIES, required=("cases",),
                         what="with 'shared' and 'cases'")
    shared = data.get("shared") or []
    if not isinstance(shared, (list, tuple)):
        raise ConfigError(f"scenarios.shared = {short(shared)}: must be a list of decision keys")
    for k in shared:
        if k not in problem.keys:
            raise ConfigError(f"scenarios.shared: {short(k)} is not a decision of optimize.decision "
                              f"({', '.join(problem.keys)})")
    if len(set(shared)) != len(shared):
        raise ConfigError(f"scenarios.shared = {short(shared)}: names a decision twice")
    shared = tuple(k for k in problem.keys if k in shared)  # the order of optimize.decision
    cases = read_list("scenarios.cases", data["cases"], MAX_SCENARIOS, "scenarios",
                      why="each adds a whole contact phase to the NLP")
    scenarios = tuple(_read_case(i, c, cfg, problem, shared) for i, c in enumerate(cases))
    names = [s.name for s in scenarios]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError(f"scenarios.cases: two scenarios are named {dup!r}; give each its own name")
    s = problem.settings
    jumps = s.sweep_guess ** len(problem.keys) * len(scenarios)
    if jumps > MAX_SWEEP_JUMPS:
        raise ConfigError(f"optimize.sweep_guess = {s.sweep_guess}: a grid of {short(jumps)} jumps over "
                          f"{len(problem.keys)} decisions and {len(scenarios)} scenarios; "
                          f"{sweep_cost(jumps)}; "
                          f"at most {MAX_SWEEP_JUMPS} allowed")
    return ScenarioProblem(problem, shared, scenarios)


def _check_section(data: dict, cfg: Config, path) -> None:
    """The ``scenarios`` section of a config file's mapping ``data``, checked with its ``optimize``."""
    if OPTIMIZE not in data:
        raise ConfigError(f"config file {str(path)!r}: has a 'scenarios' section but no {OPTIMIZE!r} "
                          "section with its decisions (see configs/design_across_speeds.yaml)")
    parse_scenarios(data[SECTION], data[OPTIMIZE], cfg)


def has_scenarios(path) -> bool:
    """Whether the config file ``path`` has a ``scenarios`` section (the command line's switch)."""
    data = read_config_file(path)
    return isinstance(data, dict) and SECTION in data


def load_scenarios(path: str | Path, overrides: list[str] | None = None) -> tuple[Config, ScenarioProblem]:
    """Read a multi-scenario config: the model config (with ``--set``), its ``optimize`` and
    ``scenarios`` sections."""
    cfg, section = load_with_section(path, SECTION, overrides)
    _, opt = load_with_section(path, OPTIMIZE, None, example="configs/design_across_speeds.yaml")
    return cfg, parse_scenarios(section, opt, cfg)
