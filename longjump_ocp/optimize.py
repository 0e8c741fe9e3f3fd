"""Optimal technique and muscle design: the collocation NLP (collocation.py) solved by IPOPT, from
simulated guesses, with multistart and built-in verification.

A problem is a model config plus an ``optimize`` section::

    optimize:
      decision:                                  # any numeric model keys, config units
        touchdown.angle_of_attack: {min: 45, max: 85, guess: 62}
      ending: auto                               # tendon_slack, knee_extension, or auto
      intervals: 40                              # collocation intervals N (degree 3, Radau)
      max_tendon_strain: 1.0                     # path constraints
      multistart: [{touchdown.angle_of_attack: 75}]

How a start is solved. IPOPT from a distant guess wanders (the Lagrangian Hessian built from
poor multiplier estimates sends the decision parameters ten degrees at a time into infeasible
regions). So each start is solved in two stages: the *square* problem with the decisions fixed at
the guess (a converged, feasible trajectory and its adjoint multipliers, 3-4 iterations), then the
free problem warm-started from that primal-dual point, with each decision confined to a trust
region around its current value (``trust_region`` of its range); the region is re-centred until the
optimum falls strictly inside it. With ``ending: auto`` the ending is the one the simulation of the
guess took; if that fails the other is tried.

Nothing unconverged is returned as an answer: a start that fails reports IPOPT's status,
iterations and constraint violation, and if no start converges the result has status "failed" and
no distance. Every optimum is re-simulated with IDAS, and (``refine_check``) re-solved on twice the
intervals; both differences are reported.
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

from . import folders
from .collocation import ENDINGS, Mesh, Transcription
from .config import (
    PARAM_KEYS,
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
from .model import NOT_LONG_JUMP, ModelStructure
from .results import SimulationResult, versions
from .simulate import simulate

#: The config section this layer reads (declared with the schema machinery).
SECTION = register_section("optimize", "configs/optimal_technique.yaml")

# --------------------------------------------------------------------------- problem description

@dataclass(frozen=True)
class Decision:
    key: str
    lower: float
    upper: float
    guess: float


#: Size limits of a problem. The NLP grows with intervals x degree (collocation points). Measured on
#: configs/optimal_technique.yaml (one start, no refine check): 40 x 3 points 0.4 s, 160 x 3 points
#: 2.4 s and +43 MB, i.e. at least ~5 ms and ~0.12 MB per point and solve (more for larger NLPs; the
#: refine check solves twice the intervals again, each start and continuation value solves anew).
#: The cost grows faster than linearly beyond that: configs/optimal_design.yaml at 400 x 3 points ran
#: 93 s (and did not converge), at 1000 x 3 points it was still factorising after 13 min at 2.3 GB,
#: so the limit stops where a solve stays within minutes.
MAX_INTERVALS = 400
MAX_DEGREE = 9  # ca.collocation_points supports Radau degrees 1..9
MAX_POINTS = 3 * MAX_INTERVALS  # intervals x degree (the refine check solves twice as many)
MAX_STARTS = 20  # multistart guesses
MAX_CONTROLS = 4  # control keys (each adds one unknown per interval)
MAX_CONTINUATION = 500  # continuation values (one full solve each)
MAX_SWEEP_JUMPS = 200_000  # sweep_guess ** (number of decisions): batch-engine jumps (as studies.MAX_JUMPS)
POINT_SECONDS, POINT_BYTES = 5e-3, 1.2e5


def _nlp_cost(points: int) -> str:
    # linear in the points up to ~500 (measured), then at least quadratic (1200 points: 93 s)
    seconds = points * POINT_SECONDS * max(1.0, points / 500) ** 2
    return f"would need at least {points * POINT_BYTES / 1e9:.3g} GB / {seconds / 60:.3g} min per solve"


#: The scalar entries of the ``optimize`` section: kind, allowed range, meaning (units).
_SCALARS: dict[str, Entry] = {
    "intervals": Entry("int", "collocation intervals N", lo=1, hi=MAX_INTERVALS,
                       why=lambda n: _nlp_cost(3 * n)),
    "degree": Entry("int", "Radau collocation degree", lo=1, hi=MAX_DEGREE,
                    why="CasADi's Radau points go to degree 9"),
    "grading": Entry("number", "first interval this many times shorter than the last [-]",
                     Bounds(1.0, 1e3)),
    "end_grading": Entry("number", "last interval this many times shorter than the middle [-]",
                         Bounds(1.0, 1e3)),
    "max_tendon_strain": Entry("number", "path limit on the tendon strain [-]", Bounds(0.0, 10.0, True)),
    "min_fibre_strain": Entry("number", "path limit: least fibre strain (l - l_f) / l_f [-]",
                              Bounds(-1.0, 0.0, True, True)),
    "max_fibre_strain": Entry("number", "path limit: largest fibre strain (l - l_f) / l_f [-]",
                              Bounds(0.0, 100.0, True)),
    "min_knee_angle": Entry("number", "path limit on the knee angle [deg] (null: "
                            "simulation.min_knee_angle)", Bounds(0.0, 180.0, False, True), optional=True),
    "trust_region": Entry("number", "trust region of each decision, fraction of its range [-]",
                          Bounds(0.0, 1.0, True)),
    "refine_check": Entry("bool", "re-solve on twice the intervals and report the difference"),
    "verify_tolerance": Entry("number", "largest |IDAS re-simulation / collocation - 1| [-]",
                              Bounds(0.0, 1.0, True)),
    "max_iter": Entry("int", "IPOPT iterations per stage", lo=1, hi=100_000),
    "tol": Entry("number", "IPOPT tolerance [-]", Bounds(1e-14, 1e-2)),
    "sweep_guess": Entry("int", "values per decision of the batch-engine start grid (0: off)", lo=0,
                         hi=MAX_SWEEP_JUMPS, why=lambda n: _sweep_cost(n)),
}


@dataclass(frozen=True)
class Problem:
    decisions: tuple[Decision, ...]
    ending: str = "auto"
    intervals: int = 40
    degree: int = 3
    grading: float = 4.0
    end_grading: float = 1.0  # see collocation.Mesh
    max_tendon_strain: float = 1.0
    min_fibre_strain: float = -0.9
    max_fibre_strain: float = 2.0
    min_knee_angle: float | None = None  # None: simulation.min_knee_angle
    trust_region: float = 0.05
    multistart: tuple[tuple[tuple[str, float], ...], ...] = ()
    refine_check: bool = True
    verify_tolerance: float = 0.005  # |IDAS re-simulation / collocation - 1| above this: not optimal
    #: piecewise-constant controls, one value per collocation interval (e.g. activation.excitation)
    controls: tuple[Decision, ...] = ()
    sweep_guess: int = 0  # > 0: start from the best of a batch-engine grid with this many values per decision
    continuation_key: str | None = None  # optimise at each value in turn, warm-started from the last
    continuation_values: tuple[float, ...] = ()
    max_iter: int = 150
    tol: float = 1e-8

    def __post_init__(self):
        """The same checks as the ``optimize`` section (one-line ConfigError), for Python callers."""
        for name, spec in _SCALARS.items():
            object.__setattr__(self, name, spec.read(f"optimize.{name}", getattr(self, name)))
        read_choice("optimize.ending", self.ending, ("auto", *ENDINGS))
        if not self.decisions:
            raise ConfigError("optimize.decision: must name at least one decision key")
        for d in (*self.decisions, *self.controls):
            model_key("optimize decision key", d.key)
            if not d.lower < d.upper or not d.lower <= d.guess <= d.upper:
                raise ConfigError(f"optimize.decision.{d.key}: min = {d.lower:g}, max = {d.upper:g}, "
                                  f"guess = {d.guess:g}: need min < max and guess in [min, max]")
        if len(self.controls) > MAX_CONTROLS:
            raise ConfigError(f"optimize.controls: {len(self.controls)} keys; at most {MAX_CONTROLS} allowed")
        points = self.intervals * self.degree
        if points > MAX_POINTS:
            raise ConfigError(f"optimize.intervals x degree = {self.intervals} x {self.degree} = {points} "
                              f"collocation points; {_nlp_cost(points)}; at most {MAX_POINTS} allowed")
        jumps = self.sweep_guess ** len(self.decisions)
        if jumps > MAX_SWEEP_JUMPS:
            raise ConfigError(f"optimize.sweep_guess = {self.sweep_guess}: a grid of {short(jumps)} jumps "
                              f"over {len(self.decisions)} decisions; {_sweep_cost(jumps)}; at most "
                              f"{MAX_SWEEP_JUMPS} allowed")
        if len(self.multistart) > MAX_STARTS:
            raise ConfigError(f"optimize.multistart: {len(self.multistart)} starts; at most {MAX_STARTS} "
                              "allowed")
        if len(self.continuation_values) > MAX_CONTINUATION:
            raise ConfigError(f"optimize.continuation.values: {len(self.continuation_values)} values; "
                              f"at most {MAX_CONTINUATION} allowed")
        if self.continuation_key is not None:
            model_key("optimize.continuation.key", self.continuation_key)

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(d.key for d in self.decisions)

    def mesh(self, intervals: int | None = None) -> Mesh:
        return Mesh(intervals or self.intervals, self.degree, self.grading, self.end_grading)

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name not in ("decisions", "multistart", "controls")}
        d["decision"] = {x.key: {"min": x.lower, "max": x.upper, "guess": x.guess} for x in self.decisions}
        d["controls"] = {x.key: {"min": x.lower, "max": x.upper} for x in self.controls}
        d["multistart"] = [dict(s) for s in self.multistart]
        d["continuation_values"] = list(self.continuation_values)
        return d


def _length(value) -> int:
    return len(value) if isinstance(value, (list, tuple)) else 0


def _solves_cost(n: int, kw: dict) -> str:
    """The time estimate of ``n`` full solves of the problem's NLP (entries ``kw`` read so far)."""
    points = kw.get("intervals", 40) * kw.get("degree", 3)
    points *= 3 if kw.get("refine_check", True) else 1  # the refine check solves 2N intervals again
    return f"{n} solves would need about {n * points * POINT_SECONDS / 60:.3g} min"


def _sweep_cost(jumps: int) -> str:
    from .studies import JUMP_BYTES, JUMP_SECONDS

    return f"would need about {jumps * JUMP_BYTES / 1e9:.3g} GB / {jumps * JUMP_SECONDS / 60:.3g} min"


_ENTRIES = ("decision", "ending", "multistart", "continuation", "controls", *_SCALARS)
#: ``Problem.to_dict()`` writes the continuation as these two entries; they read back like it.
_TO_DICT_ENTRIES = ("continuation_key", "continuation_values")


def _bounds_of(where: str, key: str, spec, cfg: Config, entries=("min", "max", "guess")) -> tuple:
    """(min, max, guess or None) of a decision or control, each a valid value of ``key``."""
    spec = check_entries(where, spec, entries, required=("min", "max"),
                         what="{" + ", ".join(entries) + "}")
    lo, hi = key_value(f"{where}.min", key, spec["min"]), key_value(f"{where}.max", key, spec["max"])
    if not lo < hi:
        raise ConfigError(f"{where}.min = {lo:g}: must be below max = {hi:g}")
    for v in (lo, hi):
        cfg.replace(**{key: v})  # the bounds must be valid with the rest of the config too
    guess = key_value(f"{where}.guess", key, spec["guess"]) if "guess" in spec else None
    return lo, hi, guess


def parse_problem(data, cfg: Config) -> Problem:
    """Validate the ``optimize`` section against ``cfg`` (one-line ConfigError on bad input)."""
    data = check_entries("optimize", data, _ENTRIES + _TO_DICT_ENTRIES, required=("decision",),
                         what="with a 'decision' entry")
    if any(k in data for k in _TO_DICT_ENTRIES):  # the layout of Problem.to_dict()
        if "continuation" in data:
            raise ConfigError("optimize.continuation_key: give continuation {key, values} or "
                              "continuation_key and continuation_values, not both")
        data = dict(data)
        key, values = data.pop("continuation_key", None), data.pop("continuation_values", None)
        if key is not None or values:
            data["continuation"] = {"key": key, "values": values}
    dec = data["decision"]
    if not isinstance(dec, dict) or not dec:
        raise ConfigError(f"optimize.decision = {short(dec)}: must map config keys to {{min, max, guess}}")
    decisions = []
    for key, spec in dec.items():
        where = f"optimize.decision.{label(key)}"
        model_key(where, key)
        lo, hi, guess = _bounds_of(where, key, spec, cfg)
        guess = float(cfg.get(key)) if guess is None else guess
        if not lo <= guess <= hi:
            raise ConfigError(f"{where}.guess = {guess:g}: must lie in [min, max] = [{lo:g}, {hi:g}]")
        decisions.append(Decision(key, lo, hi, guess))
    kw: dict[str, Any] = read_entries("optimize", data, _SCALARS)
    ending = read_choice("optimize.ending", data.get("ending", "auto"), ("auto", *ENDINGS))
    by_key = {d.key: d for d in decisions}
    starts = []
    multistart = data.get("multistart")
    if multistart is not None and multistart != []:
        multistart = read_list("optimize.multistart", multistart, MAX_STARTS, "{decision key: guess}",
                               why=_solves_cost(_length(multistart), kw))
    for i, s in enumerate(multistart or []):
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
    controls = []
    ctrl = data.get("controls") or {}
    if not isinstance(ctrl, dict):
        raise ConfigError(f"optimize.controls = {short(ctrl)}: must map a config key to {{min, max}}")
    if len(ctrl) > MAX_CONTROLS:
        raise ConfigError(f"optimize.controls: {len(ctrl)} keys; at most {MAX_CONTROLS} allowed")
    for key, spec in ctrl.items():
        where = f"optimize.controls.{label(key)}"
        model_key(where, key)
        control_key(where, key, cfg)
        if key in by_key:
            raise ConfigError(f"{where}: already a decision; a key is a decision or a control")
        lo, hi, _ = _bounds_of(where, key, spec, cfg, entries=("min", "max"))
        controls.append(Decision(key, lo, hi, min(max(float(cfg.get(key)), lo), hi)))
    kw["controls"] = tuple(controls)
    if "continuation" in data:
        c = check_entries("optimize.continuation", data["continuation"], ("key", "values"),
                          required=("key", "values"), what="{key, values: [...]}")
        key = model_key("optimize.continuation.key", c["key"])
        vals = read_list("optimize.continuation.values", c["values"], MAX_CONTINUATION,
                         why=_solves_cost(_length(c["values"]), kw))
        vals = tuple(key_value(f"optimize.continuation.values[{i}]", key, v) for i, v in enumerate(vals))
        for v in vals:
            cfg.replace(**{key: v})
        kw["continuation_key"], kw["continuation_values"] = key, vals
    return Problem(decisions=tuple(decisions), ending=ending, multistart=tuple(starts), **kw)


def load_problem(path: str | Path, overrides: list[str] | None = None) -> tuple[Config, Problem]:
    """Read an optimisation config: the model config (with ``--set``) and its ``optimize`` section."""
    cfg, section = load_with_section(path, SECTION, overrides)
    return cfg, parse_problem(section, cfg)


# --------------------------------------------------------------------------- solving

@dataclass
class Attempt:
    """One start: what IPOPT did, and (when it converged) the optimum."""

    guess: dict
    ending: str
    success: bool
    status: str
    iterations: int
    constraint_violation: float
    solve_time: float
    decision: dict = field(default_factory=dict)
    distance: float | None = None
    contact_time: float | None = None
    w: np.ndarray | None = None
    lam_x: np.ndarray | None = None  # multipliers at the solution (bounds, constraints)
    lam_g: np.ndarray | None = None
    intervals: int | None = None
    controls: dict = field(default_factory=dict)  # control values per interval, by key
    knots: list = field(default_factory=list)  # interval boundaries [s]

    def summary(self) -> dict:
        return {k: getattr(self, k) for k in ("guess", "ending", "success", "status", "iterations",
                                              "constraint_violation", "solve_time", "decision",
                                              "distance", "contact_time")}


@lru_cache(maxsize=16)
def _solvers(structure: ModelStructure, keys: tuple, ranges: tuple, ending: str, mesh: Mesh, max_iter: int,
             tol: float, controls: tuple = ()):
    tr = Transcription(structure, keys, ending, mesh, ranges, controls)
    nlp = {"x": tr.w, "f": -tr.distance, "g": tr.g, "p": tr.p_nlp}
    base = {"print_level": 0, "tol": tol, "max_iter": max_iter, "sb": "yes"}
    cold = ca.nlpsol("square", "ipopt", nlp, {"ipopt": base, "print_time": False})
    warm = ca.nlpsol("free", "ipopt", nlp, {"ipopt": dict(
        base, warm_start_init_point="yes", warm_start_bound_push=1e-9, warm_start_mult_bound_push=1e-9,
        mu_init=1e-6), "print_time": False})
    return tr, cold, warm


def problem_solvers(cfg: Config, problem: Problem, ending: str, intervals: int | None = None):
    """(transcription, cold-start solver, warm-start solver) of ``problem`` for ``cfg``'s model
    structure, one ending and a mesh of ``intervals`` (default: the problem's): the one place the NLP
    of a problem is built, so that its solve, its trajectory and its sensitivities share one layout
    (controls included)."""
    structure = dataclasses.replace(ModelStructure.from_config(cfg), algebraic="force")
    return _solvers(structure, problem.keys, _ranges(problem), ending, problem.mesh(intervals),
                    problem.max_iter, problem.tol, tuple(c.key for c in problem.controls))


def _ranges(problem: Problem) -> tuple:
    return tuple((d.lower, d.upper) for d in problem.decisions)


def _violation(g, lbg, ubg) -> float:
    g = np.asarray(g).ravel()
    return float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))


def nlp_bounds(tr: Transcription, cfg: Config, problem: Problem):
    """(lbw, ubw, lbg, ubg) of the problem's NLP: decisions in [0, 1], controls in their range, the
    path limits, and the fibre force variable within the open range of the force-velocity law."""
    min_knee = cfg.simulation.min_knee_angle if problem.min_knee_angle is None else problem.min_knee_angle
    lbw, ubw, lbg, ubg = tr.bounds([0.0, 0.0, min_knee, problem.min_fibre_strain],
                                   [problem.max_tendon_strain, np.inf, 180.0, problem.max_fibre_strain],
                                   control_ranges=[(c.lower, c.upper) for c in problem.controls])
    G, N = cfg.muscle.hill_constant, cfg.muscle.eccentric_enhancement
    f_lo, f_hi = -1 / G + 1e-6, N + (N - 1) / (7.56 * G) - 1e-6
    for k in range(tr.mesh.intervals):
        o = tr.interval_offset(k)
        for j in range(tr.mesh.degree):
            q = o + tr.nx + j * (tr.nx + 1)
            lbw[q + tr.nx], ubw[q + tr.nx] = f_lo, f_hi
    return lbw, ubw, lbg, ubg


def solve_start(cfg: Config, problem: Problem, guess: dict, ending: str | None = None,
                intervals: int | None = None, log=None) -> Attempt:
    """Solve the problem from one guess (decision values by key) for one ending.

    ``log(message)``, if given, is told about every trust-region round."""
    t0 = time.perf_counter()
    keys = problem.keys
    theta0 = np.array([guess[k] for k in keys], dtype=float)
    start_cfg = cfg.replace(**dict(zip(keys, theta0, strict=True)))
    sim = simulate(start_cfg)
    # a guess that leaves the ground, even backward, has the trajectory a warm start needs (whether
    # the optimum is a long jump is decided by its re-simulation in optimize)
    if not (sim.ok or sim.status == NOT_LONG_JUMP):
        return Attempt(guess, ending or "-", False, f"guess does not take off: {sim.reason}", 0, math.nan,
                       time.perf_counter() - t0)
    ending = ending or (sim.ending if problem.ending == "auto" else problem.ending)
    mesh = problem.mesh(intervals)
    tr, cold, warm = problem_solvers(cfg, problem, ending, intervals)

    lbw, ubw, lbg, ubg = nlp_bounds(tr, cfg, problem)
    g = cfg.geometry
    z = sim.series["F_CE"] / (g.F_max * _f_l(sim, cfg))
    u0 = [c.guess for c in problem.controls]
    w0 = tr.guess_from(theta0, sim.summary["contact_time"], sim.series, z, u0)
    n_u = len(problem.controls) * mesh.intervals
    ctrl = slice(tr.control_offset, tr.control_offset + n_u)
    p = np.asarray(cfg.vector())

    iters = 0
    fixed_lo, fixed_hi = lbw.copy(), ubw.copy()
    s0 = tr.scaled(theta0)  # decisions live in [0, 1] inside the NLP
    fixed_lo[: len(keys)] = fixed_hi[: len(keys)] = s0
    fixed_lo[ctrl] = fixed_hi[ctrl] = np.tile(u0, mesh.intervals) if n_u else []  # square: controls too
    r = cold(x0=w0, lbx=fixed_lo, ubx=fixed_hi, lbg=lbg, ubg=ubg, p=p)
    st = cold.stats()
    iters += st["iter_count"]
    if not st["success"]:
        return Attempt(guess, ending, False, f"square problem: {st['return_status']}", iters,
                       _violation(r["g"], lbg, ubg), time.perf_counter() - t0)
    sk, radius = s0.copy(), problem.trust_region
    for _ in range(60):
        tlo, thi = np.maximum(0.0, sk - radius), np.minimum(1.0, sk + radius)
        b_lo, b_hi = lbw.copy(), ubw.copy()
        b_lo[: len(keys)], b_hi[: len(keys)] = tlo, thi
        lam_x = np.asarray(r["lam_x"]).ravel().copy()
        lam_x[: len(keys)] = 0.0
        trial = warm(x0=r["x"], lam_x0=lam_x, lam_g0=r["lam_g"], lbx=b_lo, ubx=b_hi, lbg=lbg, ubg=ubg, p=p)
        st = warm.stats()
        iters += st["iter_count"]
        where = f"trust region {np.round(tr.unscaled(tlo), 4)}..{np.round(tr.unscaled(thi), 4)}"
        if not st["success"]:
            # a failed round shrinks the region and retries from the last converged point
            if log is not None:
                log(f"{where}: {st['return_status']}; radius {radius:g} -> {radius / 4:g}")
            radius /= 4
            if radius < 1e-3:
                return Attempt(guess, ending, False, st["return_status"], iters,
                               _violation(trial["g"], lbg, ubg), time.perf_counter() - t0)
            continue
        r = trial
        new = np.asarray(r["x"]).ravel()[: len(keys)]
        if log is not None:
            log(f"{where}: {st['return_status']}, {st['iter_count']} iterations, decision "
                f"{np.round(tr.unscaled(new), 4)}, distance {-float(r['f']):.5f} m")
        on_region = ((np.abs(new - tlo) < 1e-7) & (tlo > 0)) | ((np.abs(new - thi) < 1e-7) & (thi < 1))
        sk = new
        if not np.any(on_region):
            break
        radius = min(2 * radius, problem.trust_region)  # a good round earns back the full radius
    else:
        return Attempt(guess, ending, False, "trust region did not settle in 60 rounds", iters,
                       _violation(r["g"], lbg, ubg), time.perf_counter() - t0)
    w = np.asarray(r["x"]).ravel()
    return Attempt(guess, ending, True, st["return_status"], iters, _violation(r["g"], lbg, ubg),
                   time.perf_counter() - t0,
                   # IPOPT may end a few 1e-9 outside [0, 1] (bound_relax_factor); the decision
                   # must be a valid config value even when its bound is the key's own limit
                   decision=dict(zip(keys, map(float, tr.unscaled(np.clip(sk, 0.0, 1.0))), strict=True)),
                   distance=-float(r["f"]), contact_time=float(w[len(keys)]), w=w,
                   controls={k: list(map(float, v)) for k, v in tr.unpack(w)["controls"].items()},
                   knots=list(map(float, tr.unpack(w)["knots"])),
                   lam_x=np.asarray(r["lam_x"]).ravel(), lam_g=np.asarray(r["lam_g"]).ravel(),
                   intervals=mesh.intervals)


def _f_l(sim: SimulationResult, cfg: Config) -> np.ndarray:
    """Force-length factor along a simulated trajectory (1 without the extension)."""
    if not cfg.muscle.force_length:
        return np.ones_like(sim.series["t"])
    m, g = cfg.muscle, cfg.geometry
    x = (sim.series["l_CE"] - m.optimal_length_ratio * g.l_f) / (m.force_length_width * m.optimal_length_ratio
                                                                  * g.l_f)
    return np.exp(math.log(0.05) * np.abs(x) ** 3)


# --------------------------------------------------------------------------- the optimum

@dataclass
class OptimizationResult:
    """The best converged optimum over the starts, its verification, and every start's record."""

    config: Config  # with the optimal decision values applied
    problem: Problem
    status: str  # "optimal" or "failed"
    summary: dict
    attempts: list
    trajectory: SimulationResult | None = None
    best: Attempt | None = None
    collocation: dict = field(default_factory=dict)
    meta: dict = field(default_factory=versions)

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

    def save(self, folder: str | Path) -> Path:
        """``optimum.json`` (summary, attempts, problem, config, versions), ``collocation.npz``, and
        the IDAS re-simulation of the optimum as a simulation result folder (loadable with
        :meth:`SimulationResult.load`) with its Fig. 2-4 plots, written atomically (whole or not at
        all, see :mod:`longjump_ocp.folders`)."""
        with folders.staging(folder) as tmp:
            self.write(tmp)
        return Path(folder)

    def write(self, folder: str | Path) -> Path:
        """The files of :meth:`save` and their manifest into the existing ``folder`` (not atomic)."""
        folder = Path(folder)
        doc = {"summary": self.summary, "attempts": [a.summary() for a in self.attempts],
               "problem": self.problem.to_dict(), "config": self.config.to_dict(), "versions": self.meta}
        (folder / "optimum.json").write_text(json.dumps(doc, indent=2, default=float))
        if self.collocation:
            np.savez(folder / "collocation.npz", **{k: np.asarray(v) for k, v in self.collocation.items()})
        if self.trajectory is not None:
            from . import plots

            plots.save_figures(self.trajectory, folder)
            self.trajectory.write(folder, kind="optimization")  # its manifest covers optimum.json too
        else:
            folders.finish(folder, "optimization")
        return folder


def sweep_start(cfg: Config, problem: Problem, n: int) -> dict:
    """The best jump of an n-per-decision grid over the decision ranges (inner points, so no
    start sits on a bound), run on the batch engine: a start near the global optimum for the cost
    of a few hundred jumps, where IPOPT from a hand-picked guess may crawl or find a local one."""
    from .batch import BatchEngine

    axes = [np.linspace(d.lower, d.upper, n + 2)[1:-1] for d in problem.decisions]
    mesh = np.meshgrid(*axes, indexing="ij")
    P = np.tile(np.asarray(cfg.vector(), dtype=float)[:, None], (1, mesh[0].size))
    for d, values in zip(problem.decisions, mesh, strict=True):
        P[PARAM_KEYS.index(d.key)] = values.ravel()
    # unchecked on purpose: this only picks a starting guess for IPOPT, and the optimum it leads
    # to is re-simulated by IDAS before it is reported; the checks would cost more than the sweep
    out = BatchEngine.for_config(cfg).run(P, cfg.simulation.t_max, cfg.simulation.min_knee_angle)
    ok = ~np.isnan(out["distance"]) & (out["max_tendon_strain"] <= problem.max_tendon_strain)
    if not np.any(ok):
        return {d.key: d.guess for d in problem.decisions}
    best = int(np.argmax(np.where(ok, out["distance"], -np.inf)))
    return {d.key: float(P[PARAM_KEYS.index(d.key), best]) for d in problem.decisions}


def optimize(cfg: Config, problem: Problem) -> OptimizationResult:
    """Solve ``problem`` from its guess and every multistart guess; keep the best converged optimum,
    re-simulate it with IDAS and (``refine_check``) re-solve on twice the intervals."""
    t0 = time.perf_counter()
    guesses = [{d.key: d.guess for d in problem.decisions}]
    if problem.sweep_guess:
        guesses[0] = sweep_start(cfg, problem, problem.sweep_guess)
    for s in problem.multistart:
        g = dict(guesses[0])
        g.update(dict(s))
        guesses.append(g)
    attempts = []
    for guess in guesses:
        a = solve_start(cfg, problem, guess)
        if not a.success and problem.ending == "auto" and a.ending in ENDINGS and cfg.model == "two_segment":
            other = ENDINGS[1 - ENDINGS.index(a.ending)]
            b = solve_start(cfg, problem, guess, ending=other)
            attempts.append(a)
            a = b
        attempts.append(a)
    good = [a for a in attempts if a.success]
    iters = sum(a.iterations for a in attempts)
    if not good:
        summary = {"status": "failed", "distance": None, "decision": None, "contact_time": None,
                   "resimulated_distance": None, "iterations": iters,
                   "solve_time": time.perf_counter() - t0,
                   "reason": "; ".join(f"start {a.guess}: {a.status} after {a.iterations} iterations, "
                                       f"constraint violation {a.constraint_violation:.2g}"
                                       for a in attempts)}
        return OptimizationResult(cfg, problem, "failed", summary, attempts)
    best = max(good, key=lambda a: a.distance)
    opt_cfg = cfg.replace(**best.decision)
    # IPOPT may leave a control a few 1e-9 outside its bounds (bound_relax_factor): clip to them
    ranges = {c.key: (c.lower, c.upper) for c in problem.controls}
    profile = {k: (best.knots, np.clip(v, *ranges[k])) for k, v in best.controls.items()}
    resim = simulate(opt_cfg, controls=profile or None)
    resim_d = resim.summary["distance"]
    if not resim.ok or resim_d is None or abs(resim_d / best.distance - 1) > problem.verify_tolerance:
        # a converged NLP whose trajectory IDAS does not reproduce (or that IDAS finds is no long
        # jump) is not an answer
        why = (f"re-simulates with IDAS at {resim_d:.4f} m, beyond optimize.verify_tolerance = "
               f"{problem.verify_tolerance:g}" if resim.ok else
               f"re-simulates with IDAS as {resim.status}: {resim.reason}")
        summary = {"status": "failed", "distance": None, "decision": None, "contact_time": None,
                   "resimulated_distance": resim_d, "iterations": iters,
                   "solve_time": time.perf_counter() - t0,
                   "reason": f"the best converged optimum ({best.distance:.4f} m at {best.decision}, ending "
                             f"{best.ending}) {why}"}
        return OptimizationResult(cfg, problem, "failed", summary, attempts)
    summary = {
        "status": "optimal", "distance": best.distance, "decision": best.decision,
        "ending": best.ending, "contact_time": best.contact_time,
        **({"controls": best.controls, "control_knots": best.knots} if best.controls else {}),
        "resimulated_distance": resim.summary["distance"],
        "resimulation_difference": (None if resim.summary["distance"] is None
                                    else resim.summary["distance"] / best.distance - 1),
        "iterations": iters, "solve_time": None, "starts": len(attempts),
        "converged_starts": len(good),
    }
    if problem.refine_check:
        fine = solve_start(cfg, problem, best.decision, ending=best.ending, intervals=2 * problem.intervals)
        summary["refined_distance"] = fine.distance if fine.success else None
        summary["refinement_change"] = (fine.distance / best.distance - 1) if fine.success else None
        summary["refined_decision"] = fine.decision if fine.success else None
        summary["refinement_status"] = fine.status
    summary["solve_time"] = time.perf_counter() - t0
    tr = problem_solvers(cfg, problem, best.ending, best.intervals)[0]
    traj = tr.unpack(best.w)
    return OptimizationResult(opt_cfg, problem, "optimal", summary, attempts, trajectory=resim, best=best,
                              collocation={"t": traj["t"], "X": traj["X"], "f_CE": traj["v_CE"],
                                           "T": traj["T"]})


def continuation(cfg: Config, problem: Problem, key: str, values, progress=None) -> list[OptimizationResult]:
    """Optimise at each value of ``key`` in turn. Each solve starts from a prediction: the previous
    optimum, or the secant through the previous two (first-order continuation)."""
    out = []
    prob = dataclasses.replace(problem, refine_check=False, multistart=())
    done: list[tuple[float, dict]] = []  # (value, optimal decision) of converged solves
    for i, v in enumerate(values):
        if done:
            guess = dict(done[-1][1])
            if len(done) >= 2 and done[-1][0] != done[-2][0]:
                (v1, d1), (v2, d2) = done[-2], done[-1]
                guess = {k: d2[k] + (d2[k] - d1[k]) * (float(v) - v2) / (v2 - v1) for k in d2}
            prob = dataclasses.replace(prob, decisions=tuple(
                dataclasses.replace(d, guess=min(max(guess[d.key], d.lower), d.upper))
                for d in prob.decisions))
        res = optimize(cfg.replace(**{key: float(v)}), prob)
        out.append(res)
        if res.ok:
            done.append((float(v), res.summary["decision"]))
        if progress is not None:
            progress(i + 1, len(values), f"{key} = {v:g}")
    return out
