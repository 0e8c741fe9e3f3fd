"""Design decisions shared by several scenarios: one NLP for a muscle that must serve several
touch-down speeds (or several athletes) at once.

A *scenario* is one take-off: the base config with some model keys set (``touchdown.speed``,
``body.mass``, ``body.segment_length``, ...), a weight, and its own technique. The decisions of the
``optimize`` section are split in two: the *shared* ones (named in ``scenarios.shared``, e.g. the
muscle design R_A and R_ℓ) have one value for every scenario; every other decision (e.g. the angle
of attack α0, the knee angle φ0) is a *scenario decision*, chosen anew for each scenario. Each
scenario has its own contact phase (its own free contact time T_i and trajectory, its own ending
and path limits). The objective is the weighted mean of the distances,

    J = sum_i w_i D_i / sum_i w_i,

maximised over the shared decisions and every scenario's decisions at once::

    optimize:                                   # decisions, path limits, solver settings as usual
      decision:
        touchdown.angle_of_attack: {min: 40, max: 89, guess: 65}
        muscle.area_ratio: {min: 20, max: 1000, guess: 100}
      max_tendon_strain: 0.08
    scenarios:
      shared: [muscle.area_ratio]               # one value for all; the other decisions per scenario
      cases:
        - {name: "6 m/s", set: {touchdown.speed: 6}}
        - {name: "10 m/s", set: {touchdown.speed: 10}, weight: 2, guess: {touchdown.angle_of_attack: 55}}

The NLP stacks the scenarios' collocation transcriptions (each a :class:`.Transcription` of the same
structure with its own model parameter vector as NLP parameter): the shared decisions appear once
at the top of the decision vector, then each scenario's own part of its transcription's decision
vector (its scenario decisions, T_i, states, algebraic unknowns), and the constraints are the
scenarios' constraint vectors one after the other (:class:`StackedLayout`). The scenarios are
coupled only through the shared decisions, so the KKT matrix is block-arrowhead: a block per
scenario and a border of the shared columns, which IPOPT's sparse factorisation handles at the cost
of the blocks.

It is solved like a single-scenario problem (:func:`.solver.solve_start`): the square problem
(every decision fixed) first, then the free problem in trust-region rounds on every decision,
optionally from the best point of a batch-kernel grid (``optimize.sweep_guess``: the grid of the
shared decisions times, per scenario, the grid of its own decisions). Every scenario's optimum is
re-simulated with IDAS and must reproduce its collocation distance within
``optimize.verify_tolerance``, and is evaluated on the exact piecewise laws: where a scenario's exact
distance differs by more than ``smoothing.tolerance``, the result is "inexact" (its numbers kept, not
optimal); ``refine_check`` re-solves on twice the intervals. A failed solve is never an answer: the
:class:`ScenarioResult` is then sealed like an :class:`.OptimizationResult`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import yaml

from .. import folders
from ..config import (
    PARAM_KEYS,
    Config,
    ConfigError,
    check_entries,
    from_dict,
    key_value,
    label,
    load_with_section,
    model_key,
    read_choice,
    read_config_file,
    read_list,
    register_section,
    short,
    task_sections,
)
from ..console import Stages
from ..folders import ResultFolderError
from ..model import NOT_LONG_JUMP, ModelStructure, build_model
from ..results import SimulationResult, versions
from ..simulate import simulate, simulate_without_check
from . import global_check
from .problem import LIMITS, Problem, parse_problem
from .problem import SECTION as OPTIMIZE
from .settings import MAX_SWEEP_JUMPS, sweep_cost
from .solution import STATUSES, WITH_OPTIMUM, exact_entries, inexact_reason, read_status, sealed_answer
from .solver import WARM_START, limit_rows, mesh_of, nlp_bounds, round_bounds, violation
from .transcription import Mesh, Transcription

#: MUMPS with the QAMD ordering, which detects the quasi-dense rows and columns of the decisions
#: and contact times (each touches every collocation point of its scenarios): measured on
#: configs/design_across_speeds.yaml, the free problem's 19 iterations took 1.5 s against 7 s with
#: the default ordering and 12 s with METIS.
LINEAR_SOLVER = {"linear_solver": "mumps", "mumps_pivot_order": 6}
MAX_SCENARIOS = 16  #: scenarios of one problem (each adds a whole contact phase to the NLP)
KIND = "scenarios"  #: the manifest kind of a multi-scenario result folder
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
        if self.problem.controls:
            raise ConfigError("optimize.controls: not available with scenarios (decisions only)")
        if self.problem.continuation_key is not None:
            raise ConfigError("optimize.continuation: not available with scenarios (list the values as "
                              "scenarios instead)")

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


# --------------------------------------------------------------------------- the stacked NLP

class StackedLayout:
    """Where each scenario's transcription vectors sit in the stacked NLP.

    ``w_of[i]`` indexes scenario i's decision vector w_i (its transcription's layout) in the
    stacked w: its first ``n_shared`` entries are the shared decisions (one copy for all), the rest
    its own part. ``g_of[i]`` indexes its constraint vector g_i in the stacked g. ``theta`` indexes
    every scaled decision (shared, then each scenario's own); ``shared`` the shared ones.
    """

    def __init__(self, n_shared: int, nws: list[int], ngs: list[int]):
        self.n_shared = n_shared
        shared = np.arange(n_shared)
        self.shared = shared
        self.w_of, self.g_of, nxt, row = [], [], n_shared, 0
        for nw, ng in zip(nws, ngs, strict=True):
            own = np.arange(nxt, nxt + nw - n_shared)
            self.w_of.append(np.concatenate([shared, own]).astype(int))
            self.g_of.append(np.arange(row, row + ng))
            nxt += nw - n_shared
            row += ng
        self.nw, self.ng = nxt, row

    def theta(self, transcriptions) -> np.ndarray:
        """Indices of every scaled decision in the stacked w (shared first, each copy once)."""
        idx = [self.w_of[i][tr.layout.w["theta"]] for i, tr in enumerate(transcriptions)]
        return np.unique(np.concatenate(idx))


@lru_cache(maxsize=8)
def _stacked(structure: ModelStructure, keys: tuple, n_shared: int, ranges: tuple, endings: tuple, mesh: Mesh,
             max_iter: int, tol: float, limits: tuple = ()):
    """(transcriptions, layout, square solver, warm solver, distances Function) of the stacked NLP:
    built once per structure, decisions, endings and mesh; the scenarios' parameter vectors and
    weights are its parameters."""
    trs = {e: Transcription(structure, keys, e, mesh, ranges, limits=limits) for e in dict.fromkeys(endings)}
    scen = [trs[e] for e in endings]
    lay = StackedLayout(n_shared, [t.layout.nw for t in scen], [t.layout.ng for t in scen])
    # each ending's transcription expanded to scalar operations (SX) once: IPOPT's evaluations run
    # several times faster than on the MX graph, and the scenarios of one ending share the function
    # and its derivatives (so building K scenarios costs about one)
    fns = {e: ca.Function(f"scenario_{e}", [t.w, t.p_nlp], [t.distance, t.g]).expand()
           for e, t in trs.items()}
    W = ca.MX.sym("w", lay.nw)
    P = ca.MX.sym("p", len(PARAM_KEYS), len(endings))
    weights = ca.MX.sym("weights", len(endings))
    dists, gs = [], []
    for i, e in enumerate(endings):
        d, g = fns[e](W[lay.w_of[i].tolist()], P[:, i])
        dists.append(d)
        gs.append(g)
    D = ca.vertcat(*dists)
    p = ca.vertcat(ca.vec(P), weights)
    nlp = {"x": W, "f": -ca.dot(weights, D), "g": ca.vertcat(*gs), "p": p}
    base = {"print_level": 0, "tol": tol, "max_iter": max_iter, "sb": "yes", **LINEAR_SOLVER}
    cold = ca.nlpsol("scenarios_square", "ipopt", nlp, {"print_time": False, "ipopt": base})
    warm = ca.nlpsol("scenarios_free", "ipopt", nlp, {"print_time": False, "ipopt": dict(base, **WARM_START)})
    distances = ca.Function("distances", [W, p], [D])
    return scen, lay, cold, warm, distances


def stacked_nlp(cfg: Config, design: ScenarioProblem, endings: tuple[str, ...], intervals: int | None = None):
    """(transcriptions, layout, square solver, warm solver, distances Function) of ``design``'s
    stacked NLP for ``cfg``'s model structure, one ending per scenario and a mesh of ``intervals``
    (default: the settings')."""
    s = design.settings
    by_key = {d.key: d for d in design.problem.decisions}
    structure = dataclasses.replace(ModelStructure.from_config(cfg), algebraic="force")
    ranges = tuple((by_key[k].lower, by_key[k].upper) for k in design.keys)
    free = (*design.keys, *(k for sc in design.scenarios for k in dict(sc.values)))
    return _stacked(structure, design.keys, len(design.shared), ranges, tuple(endings),
                    mesh_of(s, intervals), s.max_iter, s.tol, limit_rows(cfg, structure, free))


def _parameters(cfgs: list[Config], weights: np.ndarray) -> np.ndarray:
    P = np.array([c.vector() for c in cfgs], dtype=float).T  # (n_p, K), column-major vec below
    return np.concatenate([P.ravel(order="F"), weights])


def _stacked_bounds(cfgs, design: ScenarioProblem, scen, lay: StackedLayout):
    lbw, ubw = np.full(lay.nw, -np.inf), np.full(lay.nw, np.inf)
    lbg, ubg = np.zeros(lay.ng), np.zeros(lay.ng)
    for i, tr in enumerate(scen):
        lo, hi, glo, ghi = nlp_bounds(tr, cfgs[i], design.problem_of(i))
        lbw[lay.w_of[i]], ubw[lay.w_of[i]] = lo, hi
        lbg[lay.g_of[i]], ubg[lay.g_of[i]] = glo, ghi
    return lbw, ubw, lbg, ubg


# --------------------------------------------------------------------------- one start

@dataclass
class ScenarioAttempt:
    """One start of a multi-scenario problem: what IPOPT did and, when it converged, the optimum."""

    guess: dict  # {"shared": {...}, "own": [{...} per scenario]}
    endings: list
    success: bool
    status: str
    iterations: int
    constraint_violation: float
    solve_time: float
    shared: dict = field(default_factory=dict)
    own: list = field(default_factory=list)  # each scenario's own decisions
    distances: list = field(default_factory=list)  # each scenario's collocation distance [m]
    contact_times: list = field(default_factory=list)  # [s]
    objective: float | None = None  # the weighted mean distance [m]
    intervals: int | None = None
    w: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None

    def summary(self) -> dict:
        return {k: getattr(self, k) for k in ATTEMPT_RECORD}

    @classmethod
    def from_summary(cls, doc: dict, **arrays) -> ScenarioAttempt:
        return cls(**{k: doc[k] for k in ATTEMPT_RECORD if k in doc}, **arrays)


ATTEMPT_RECORD = ("guess", "endings", "success", "status", "iterations", "constraint_violation", "solve_time",
                  "shared", "own", "distances", "contact_times", "objective", "intervals")
ARRAYS = ("w", "lam_x", "lam_g")


def _failed_attempt(guess, endings, why, iters, viol, t0) -> ScenarioAttempt:
    return ScenarioAttempt(guess, list(endings), False, why, iters, viol, time.perf_counter() - t0)


def solve_scenarios_start(cfg: Config, design: ScenarioProblem, guess: dict, endings=None,
                          intervals: int | None = None, log=None) -> ScenarioAttempt:
    """Solve the stacked problem from one guess (:meth:`ScenarioProblem.guess`'s form), one ending
    per scenario (None: each scenario's ending, or the one its guess's simulation takes), as
    :func:`.solver.solve_start` solves one scenario: the square problem, then trust-region rounds
    on every decision. ``log(message)`` is told about every round."""
    t0 = time.perf_counter()
    s = design.settings
    K = len(design.scenarios)
    cfgs = [design.config_of(cfg, i) for i in range(K)]
    thetas, sims, chosen = [], [], []
    for i in range(K):
        theta = np.array([{**guess["shared"], **guess["own"][i]}[k] for k in design.keys], dtype=float)
        sim = simulate_without_check(cfgs[i].replace(**dict(zip(design.keys, theta, strict=True))))
        if not (sim.ok or sim.status == NOT_LONG_JUMP):
            return _failed_attempt(guess, endings or ["-"] * K,
                                   f"scenario {design.names[i]!r}: guess does not "
                                   f"take off: {sim.reason}", 0, math.nan, t0)
        own = design.problem_of(i).ending
        chosen.append(endings[i] if endings else (sim.ending if own == "auto" else own))
        thetas.append(theta)
        sims.append(sim)
    scen, lay, cold, warm, distances = stacked_nlp(cfg, design, tuple(chosen), intervals)
    lbw, ubw, lbg, ubg = _stacked_bounds(cfgs, design, scen, lay)
    w0 = np.zeros(lay.nw)
    for i, tr in enumerate(scen):
        sim = sims[i]
        w0[lay.w_of[i]] = tr.guess_from(thetas[i], sim.summary["contact_time"], sim.series,
                                        tr.model.algebraic_series(sim.series, cfgs[i]))
    p = _parameters(cfgs, design.weights)
    th = lay.theta(scen)
    s0 = w0[th].copy()

    iters = 0
    fixed_lo, fixed_hi = lbw.copy(), ubw.copy()
    fixed_lo[th] = fixed_hi[th] = s0
    r = cold(x0=w0, lbx=fixed_lo, ubx=fixed_hi, lbg=lbg, ubg=ubg, p=p)
    st = cold.stats()
    iters += st["iter_count"]
    if not st["success"]:
        return _failed_attempt(guess, chosen, f"square problem: {st['return_status']}", iters,
                               violation(r["g"], lbg, ubg), t0)
    sk, radius = s0.copy(), s.trust_region
    for round_ in range(1, s.trust_region_rounds + 1):
        b_lo, b_hi, lam_x = round_bounds(lbw, ubw, th, sk, radius, r)
        tlo, thi = b_lo[th], b_hi[th]
        trial = warm(x0=r["x"], lam_x0=lam_x, lam_g0=r["lam_g"], lbx=b_lo, ubx=b_hi, lbg=lbg, ubg=ubg, p=p)
        st = warm.stats()
        iters += st["iter_count"]
        if not st["success"] and st["return_status"] == "Error_In_Step_Computation":
            # the warm start's barrier (mu 1e-6, pushes 1e-9) can leave IPOPT no usable step;
            # the same round from the same point with the cold start's barrier often has one
            trial = cold(x0=r["x"], lbx=b_lo, ubx=b_hi, lbg=lbg, ubg=ubg, p=p)
            st = cold.stats()
            iters += st["iter_count"]
        if not st["success"]:
            smaller = radius / s.trust_region_shrink
            if log is not None:
                log(f"round {round_}: {st['return_status']}; trust radius {radius:g} -> {smaller:g}")
            radius = smaller
            if radius < s.trust_region_min:
                return _failed_attempt(guess, chosen, st["return_status"], iters,
                                       violation(trial["g"], lbg, ubg), t0)
            continue
        r = trial
        new = np.asarray(r["x"]).ravel()[th]
        if log is not None:
            log(f"round {round_}: {st['return_status']}, {st['iter_count']} iterations, weighted distance "
                f"{-float(r['f']):.5f} m, violation {violation(r['g'], lbg, ubg):.1e}")
        edge = s.trust_region_edge
        on_region = ((np.abs(new - tlo) < edge) & (tlo > 0)) | ((np.abs(new - thi) < edge) & (thi < 1))
        sk = new
        if not np.any(on_region):
            break
        radius = min(2 * radius, s.trust_region)
    else:
        return _failed_attempt(guess, chosen,
                               f"trust region did not settle in {s.trust_region_rounds} rounds",
                               iters, violation(r["g"], lbg, ubg), t0)
    w = np.asarray(r["x"]).ravel()
    w[th] = np.clip(w[th], 0.0, 1.0)  # IPOPT may end a few 1e-9 outside [0, 1] (bound_relax_factor)
    dist = np.asarray(distances(w, p)).ravel()
    decisions = [dict(zip(design.keys, map(float, tr.unscaled(w[lay.w_of[i]][tr.layout.w["theta"]])),
                          strict=True)) for i, tr in enumerate(scen)]
    return ScenarioAttempt(
        guess, chosen, True, st["return_status"], iters, violation(r["g"], lbg, ubg),
        time.perf_counter() - t0,
        shared={k: decisions[0][k] for k in design.shared},
        own=[{k: d[k] for k in design.own} for d in decisions],
        distances=[float(x) for x in dist],
        contact_times=[float(tr.unpack(w[lay.w_of[i]])["T"]) for i, tr in enumerate(scen)],
        objective=float(np.dot(design.weights, dist)), intervals=scen[0].mesh.intervals, w=w,
        lam_x=np.asarray(r["lam_x"]).ravel(), lam_g=np.asarray(r["lam_g"]).ravel())


# --------------------------------------------------------------------------- the start grid

def sweep_scenarios_start(cfg: Config, design: ScenarioProblem, n: int) -> dict:
    """The best point of an n-per-decision grid (inner points) on the batch kernel, zoomed once: for
    each grid point of the shared decisions, each scenario's best grid point of its own decisions
    within its tendon-strain limit, and the shared point whose weighted mean of those is largest;
    then the same on a second grid of n points per decision across one spacing either side of it.
    Unchecked jumps: this only picks IPOPT's start (the optimum is re-simulated by IDAS); the zoom
    leaves the trust-region rounds little ground to cover."""
    dec = {d.key: d for d in design.problem.decisions}
    axes = {k: np.linspace(dec[k].lower, dec[k].upper, n + 2)[1:-1] for k in design.keys}
    best = _grid_best(cfg, design, axes)
    if best is None:
        return design.guess()
    spacing = {k: (dec[k].upper - dec[k].lower) / (n + 1) for k in design.keys}

    def around(x, k):  # inner points only (a start on a bound sits 1e-9 from it in the warm start)
        margin = spacing[k] / 4
        return np.clip(np.linspace(x - spacing[k], x + spacing[k], n), dec[k].lower + margin,
                       dec[k].upper - margin)

    zoom = [{k: around(x, k) for k, x in {**best["shared"], **own}.items()} for own in best["own"]]
    return _grid_best(cfg, design, zoom) or best


def _grid_best(cfg: Config, design: ScenarioProblem, axes) -> dict | None:
    """The best point of the grid ``axes`` ({key: values}, or one such mapping per scenario whose
    shared axes agree); None when no grid point of some scenario takes off within its limits."""
    from ..batch import BatchEngine

    per = axes if isinstance(axes, list) else [axes] * len(design.scenarios)
    n_sh = int(np.prod([len(per[0][k]) for k in design.shared]))
    total = np.zeros(n_sh)
    picks = []
    for i, ax in enumerate(per):
        ci = design.config_of(cfg, i)
        grid = np.meshgrid(*(ax[k] for k in design.keys), indexing="ij")
        P = np.tile(np.asarray(ci.vector(), dtype=float)[:, None], (1, grid[0].size))
        for k, values in zip(design.keys, grid, strict=True):
            P[PARAM_KEYS.index(k)] = values.ravel()
        out = BatchEngine.for_config(ci).run(P, ci.simulation.t_max, ci.simulation.min_knee_angle)
        ok = ~np.isnan(out["distance"]) & (out["max_tendon_strain"] <= design.problem_of(i).max_tendon_strain)
        d = np.where(ok, out["distance"], -np.inf).reshape(n_sh, -1)  # (shared points, own points)
        j = np.argmax(d, axis=1)
        total = total + design.weights[i] * d[np.arange(n_sh), j]
        picks.append((P.reshape(len(PARAM_KEYS), n_sh, -1), j))
    if not np.any(np.isfinite(total)):
        return None
    b = int(np.argmax(total))
    column = [P[:, b, j[b]] for P, j in picks]
    return {"shared": {k: float(column[0][PARAM_KEYS.index(k)]) for k in design.shared},
            "own": [{k: float(c[PARAM_KEYS.index(k)]) for k in design.own} for c in column]}


def _guesses(cfg: Config, design: ScenarioProblem) -> list[dict]:
    s = design.settings
    first = sweep_scenarios_start(cfg, design, s.sweep_guess) if s.sweep_guess else design.guess()
    out = [first]
    for start in s.multistart:
        start = dict(start)
        out.append({"shared": {**first["shared"], **{k: v for k, v in start.items() if k in design.shared}},
                    "own": [{**o, **{k: v for k, v in start.items() if k in design.own}}
                            for o in first["own"]]})
    return out


# --------------------------------------------------------------------------- the result

@dataclass
class ScenarioResult:
    """The best verified optimum of a multi-scenario problem, each scenario's IDAS re-simulation,
    and every start's record; *sealed* when the solve failed (asking for an answer raises
    :class:`.OptimizationFailed`)."""

    config: Config  # the base config (the scenarios' keys and the decisions not applied)
    design: ScenarioProblem
    status: str  # one of solution.STATUSES
    summary: dict
    attempts: list
    trajectories: list = field(default_factory=list)  # each scenario's IDAS re-simulation
    best: ScenarioAttempt | None = None
    meta: dict = field(default_factory=versions)

    def __post_init__(self):
        read_choice("ScenarioResult.status", self.status, STATUSES)

    @property
    def ok(self) -> bool:
        """True for an ``optimal`` result only (not ``local_optimum``, ``inexact`` or ``failed``)."""
        return self.status == "optimal"

    @property
    def answered(self) -> bool:
        """True when the result keeps its optimum (optimal, local_optimum, inexact)."""
        return self.status in WITH_OPTIMUM

    def answer(self) -> ScenarioAttempt:
        """The best start; raises OptimizationFailed if the optimisation failed (an ``inexact``
        result answers)."""
        return sealed_answer(self)

    @property
    def shared(self) -> dict[str, float]:
        """The shared decisions' optimal values [config units] (sealed when failed)."""
        return dict(self.answer().shared)

    @property
    def decisions(self) -> list[dict[str, float]]:
        """Each scenario's full decision (shared and own) [config units] (sealed when failed)."""
        a = self.answer()
        return [{**a.shared, **o} for o in a.own]

    @property
    def distances(self) -> list[float]:
        """Each scenario's collocation distance [m] (sealed when failed)."""
        return list(self.answer().distances)

    @property
    def objective(self) -> float:
        """The weighted mean distance J [m] (sealed when failed)."""
        return float(self.answer().objective)

    def config_of(self, i: int) -> Config:
        """Scenario ``i``'s config with its optimal decisions (sealed when failed)."""
        return self.design.config_of(self.config, i).replace(**self.decisions[i])

    def save(self, folder: str | Path) -> Path:
        """Write the folder atomically (whole or not at all)::

            scenarios.json    status, summary, every start, the sections, the config
            collocation.npz   the stacked NLP solution w and its multipliers
            config.yaml       the config with its optimize and scenarios sections (re-runs it)
            scenario_1/ ...   each scenario's IDAS re-simulation (a simulation result folder)
        """
        with folders.staging(folder) as tmp:
            self.write(tmp)
        return Path(folder)

    def write(self, folder: str | Path) -> Path:
        folder = Path(folder)
        doc = {"status": self.status, "summary": self.summary,
               "attempts": [a.summary() for a in self.attempts],
               "best": next((i for i, a in enumerate(self.attempts) if a is self.best), None),
               "sections": self.design.sections(), "config": self.config.to_dict(), "versions": self.meta}
        (folder / "scenarios.json").write_text(json.dumps(doc, indent=2, default=float))
        if self.best is not None:
            np.savez(folder / "collocation.npz", **{k: np.asarray(getattr(self.best, k)) for k in ARRAYS})
        for i, traj in enumerate(self.trajectories):
            sub = folder / f"scenario_{i + 1}"
            sub.mkdir()
            traj.write(sub)
        self.config.save(folder / "config.yaml", self.design.sections())
        folders.finish(folder, KIND, scenarios=list(self.design.names))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> ScenarioResult:
        """Read a folder written by :meth:`save`, every file checked against its manifest, the
        sections and config against config.yaml. Raises :class:`ResultFolderError`."""
        _, files = folders.read_folder(folder, (KIND,), ("scenarios.json", "config.yaml"))
        doc = folders.json_file(folder, files, "scenarios.json",
                                ("status", "summary", "attempts", "best", "sections", "config"))
        try:
            config = from_dict(doc["config"])
            design = parse_scenarios(doc["sections"].get(SECTION), doc["sections"].get(OPTIMIZE), config)
        except (ConfigError, AttributeError) as exc:
            raise ResultFolderError(folder, f"problem or config not valid ({exc})",
                                    "scenarios.json") from None
        if _config_file(files["config.yaml"]) != (config, design):
            raise ResultFolderError(folder, "differs from the problem and config in scenarios.json",
                                    "config.yaml")
        attempts = [ScenarioAttempt.from_summary(a) for a in doc["attempts"]]
        best = None
        status = read_status(folder, doc, "scenarios.json")
        kept = status in WITH_OPTIMUM
        if doc["best"] is not None:
            best = attempts[doc["best"]]
            if "collocation.npz" in files:
                arrays = folders.npz_file(folder, files, "collocation.npz")
                for k in ARRAYS:
                    setattr(best, k, arrays.get(k))
        if kept != (best is not None and best.w is not None):
            raise ResultFolderError(folder, f"status {status!r} does not match its solution",
                                    "scenarios.json")
        trajectories = []
        if kept:
            for i in range(len(design.scenarios)):
                trajectories.append(SimulationResult.load(Path(folder) / f"scenario_{i + 1}"))
        return cls(config, design, status, doc["summary"], attempts, trajectories, best,
                   meta=doc.get("versions", {}))


def _config_file(data: bytes):
    try:
        doc = yaml.safe_load(data.decode())
        config = from_dict({k: v for k, v in doc.items() if k not in task_sections()})
        return config, parse_scenarios(doc[SECTION], doc[OPTIMIZE], config)
    except (ConfigError, ValueError, KeyError, AttributeError, yaml.YAMLError):
        return None


def _failed_summary(reason: str, iterations: int, t0: float) -> dict:
    return {"status": "failed", "objective": None, "shared": None, "scenarios": None,
            "iterations": iterations, "solve_time": time.perf_counter() - t0, "reason": reason}


# --------------------------------------------------------------------------- the solve

def optimize_scenarios(cfg: Config, design: ScenarioProblem, progress=None) -> ScenarioResult:
    """Solve ``design`` from its guess (or the batch-kernel grid's best point) and every multistart
    guess; keep the best converged optimum, re-simulate every scenario with IDAS (each must match its
    collocation distance within ``verify_tolerance``) and (``refine_check``) re-solve on twice the
    intervals. ``progress(done, total, text)``, if given, is told at every stage."""
    t0 = time.perf_counter()
    s = design.settings
    K = len(design.scenarios)
    tell = Stages(progress, 2 + K + bool(s.refine_check) + bool(s.global_points)).tell
    tell("start guess" + (f" (batch-kernel grid, {s.sweep_guess} per decision)" if s.sweep_guess else ""))
    guesses = _guesses(cfg, design)
    tell("start guess", 1)
    scanned = None
    if s.global_points:
        tell(f"scanning the decisions' box ({s.global_points} x {global_check.OWN_POINTS} points per "
             "scenario, batch kernel)")
        scanned = global_check.scenario_scan(cfg, design, s.global_points)
        tell("scanned", 1)
    attempts = []
    for i, guess in enumerate(guesses):
        tell(f"start {i + 1}/{len(guesses)}")
        attempts.append(solve_scenarios_start(cfg, design, guess,
                                              log=lambda m, i=i: tell(f"start {i + 1}: {m}")))
    tell(f"{len(guesses)} starts", 1)
    start = global_check.scenario_start(scanned) if scanned is not None and s.global_starts else None
    so_far = max((a.objective for a in attempts if a.success), default=-np.inf)
    if start is not None and np.nanmax(scanned.objective) > so_far * (1 + s.global_tolerance):
        tell("start from the scan's best point")  # it could beat every answer so far
        attempts.append(solve_scenarios_start(cfg, design, start, log=lambda m: tell(f"scan start: {m}")))
    good = [a for a in attempts if a.success]
    iters = sum(a.iterations for a in attempts)
    if not good:
        reason = "; ".join(f"start {j + 1}: {a.status} after {a.iterations} iterations, constraint violation "
                           f"{a.constraint_violation:.2g}" for j, a in enumerate(attempts))
        return ScenarioResult(cfg, design, "failed", _failed_summary(reason, iters, t0), attempts)
    best = max(good, key=lambda a: a.objective)
    rows, trajectories, flagged = [], [], []
    for i, sc in enumerate(design.scenarios):
        tell(f"re-simulating {sc.name} with IDAS")
        decision = {**best.shared, **best.own[i]}
        res = simulate(design.config_of(cfg, i).replace(**decision))
        tell(f"re-simulated {sc.name}", 1)
        d = res.summary["distance"]
        dist = best.distances[i]
        if not res.ok or d is None or abs(d / dist - 1) > s.verify_tolerance:
            why = (f"re-simulates with IDAS at {d:.4f} m, beyond optimize.verify_tolerance = "
                   f"{s.verify_tolerance:g}" if res.ok else
                   f"re-simulates with IDAS as {res.status}: {res.reason}")
            reason = f"scenario {sc.name!r} of the best converged optimum ({dist:.4f} m at {decision}) {why}"
            return ScenarioResult(cfg, design, "failed", _failed_summary(reason, iters, t0), attempts)
        trajectories.append(res)
        rows.append({"name": sc.name, "set": dict(sc.values), "weight": float(design.weights[i]),
                     "decision": dict(best.own[i]), "distance": dist, "resimulated_distance": d,
                     "resimulation_difference": d / dist - 1, **exact_entries(res.summary),
                     "ending": best.endings[i], "contact_time": best.contact_times[i],
                     "max_tendon_strain": res.summary.get("max_tendon_strain"),
                     "plausibility": res.plausibility,
                     "on_bound": global_check.on_bound(design.problem, {**best.shared, **best.own[i]})})
        inexact = inexact_reason(res.summary, res.config)
        if inexact is not None:
            flagged.append(f"scenario {sc.name!r}: {inexact}")
    resim = float(np.dot(design.weights, [r["resimulated_distance"] for r in rows]))
    exact = [r["exact_distance"] for r in rows]
    check = None if scanned is None else global_check.scenario_verdict(scanned, resim, s.global_tolerance)
    # beaten by the scan: a local optimum; beyond smoothing.tolerance of the exact laws in any
    # scenario: inexact; the numbers are kept either way, and the result is not optimal
    status = global_check.status_of(check, resim, flagged, "averages")
    summary = {"status": status, "objective": best.objective, "resimulated_objective": resim,
               "exact_objective": None if None in exact else float(np.dot(design.weights, exact)),
               "shared": dict(best.shared), "scenarios": rows, "iterations": iters, "solve_time": None,
               "starts": len(attempts), "converged_starts": len(good),
               "plausible": all(r["plausibility"]["plausible"] for r in rows), "global_check": check,
               **({"reason": "; ".join(flagged)} if flagged else {})}
    if s.refine_check:
        tell(f"refinement ({2 * s.intervals} intervals)")
        fine = solve_scenarios_start(cfg, design, {"shared": best.shared, "own": best.own},
                                     endings=best.endings,
                                     intervals=2 * s.intervals,
                                     log=lambda m: tell(f"refinement ({2 * s.intervals} intervals): {m}"))
        tell("refined", 1)
        summary["refined_objective"] = fine.objective if fine.success else None
        summary["refinement_change"] = (fine.objective / best.objective - 1) if fine.success else None
        summary["refined_shared"] = fine.shared if fine.success else None
        summary["refinement_status"] = fine.status
    summary["solve_time"] = time.perf_counter() - t0
    return ScenarioResult(cfg, design, status, summary, attempts, trajectories, best)


def per_scenario_optima(cfg: Config, design: ScenarioProblem, progress=None, stacked: bool = False) -> list:
    """Each scenario's own best design: every decision free for that scenario alone
    (:meth:`ScenarioProblem.problem_of`). No scenario of the shared design can beat these.

    ``stacked=False``: each solved by :func:`.solver.optimize` (an :class:`.OptimizationResult`
    each); ``stacked=True``: each as a one-scenario problem of this module with nothing shared
    (:meth:`ScenarioProblem.alone`; a :class:`ScenarioResult` each), the same NLP with this
    module's start and guess."""
    from .solver import optimize

    out = []
    for i, sc in enumerate(design.scenarios):
        if stacked:
            out.append(optimize_scenarios(cfg, design.alone(i)))
        else:
            out.append(optimize(design.config_of(cfg, i), design.problem_of(i)))
        if progress is not None:
            progress(i + 1, len(design.scenarios), sc.name)
    return out


def answer_table(data: dict) -> str:
    """The markdown table of the docs page on designs across speeds, from the numbers that
    ``benchmarks/design_across_speeds.py`` computes (``docs/design_across_speeds.json``): each speed's
    own best design beside the all-round design, IDAS distances, and what each speed gives up."""
    ar = data["all_round"]
    lines = ["| v0 [m/s] | own best R_A | own best R_ℓ | own best α0 [°] | own best D [m] | all-round α0 [°] "
             "| all-round D [m] | given up [cm] | tendon strain, all-round [%] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for i, v in enumerate(data["speeds"]):
        own = data["per_speed"][i]
        dec = own["decision"]
        lost = 100 * (ar["resimulated"][i] - own["resimulated"])
        lines.append(f"| {v:g} | {dec['muscle.area_ratio']:.1f} | {dec['muscle.fibre_length_ratio']:.3f} | "
                     f"{dec['touchdown.angle_of_attack']:.2f} | {own['resimulated']:.3f} | "
                     f"{ar['alpha'][i]:.2f} | {ar['resimulated'][i]:.3f} | {lost:+.1f} | "
                     f"{100 * ar['max_tendon_strain'][i]:.2f} |")
    own_mean = sum(w * p["resimulated"] for w, p in zip(data["weights"], data["per_speed"], strict=True))
    lines += ["", f"All-round design: R_A = {ar['shared']['muscle.area_ratio']:.1f}, "
              f"R_ℓ = {ar['shared']['muscle.fibre_length_ratio']:.3f}; mean distance "
              f"{ar['resimulated_objective']:.3f} m (IDAS; collocation {ar['objective']:.3f} m), against "
              f"{own_mean:.3f} m if every speed had its own muscle. Solved in {ar['iterations']} IPOPT "
              "iterations."]
    return "\n".join(lines)
