"""Is an optimum the best in its box? A scan of the decisions on the checked batch kernel.

IPOPT finds a local optimum, and the distance of this model is not concave in its decisions: a
weak muscle has a second, better maximum at a flat angle of attack (the leg folded to 48 deg). So
every optimisation scans its decisions' box before it is reported: a full grid for up to three
decisions (and controls, as constant profiles), a scrambled Sobol' sample beyond, every jump on the
checked batch kernel (:func:`longjump_ocp.batch.run_checked`, the exact laws) with its plausibility
verdict (:mod:`longjump_ocp.plausibility`). The optimiser then starts from every distinct scanned
point that could beat its answer (:func:`basin_starts`), and the result is "optimal" only when no
plausible scanned point beats it by more than ``optimize.global_tolerance`` (relative to its IDAS
distance): otherwise it is a "local_optimum", naming the better point (:func:`verdict`).

A scan is evidence, not proof: a maximum narrower than the scan's spacing can hide between its
points (``optimize.global_points`` sets their number).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import plausibility
from ..config import Config
from ..model import Status
from .problem import Problem

#: Scanned points closer than this (in the box scaled to [0, 1] per decision) are one basin.
BASIN_RADIUS = 0.1
#: At most this many points per axis of a full grid; beyond three axes a Sobol' sample.
GRID_AXES = 3


@dataclass
class Scan:
    """The scanned points of a problem's box and their jumps."""

    keys: tuple[str, ...]  #: the decision keys, then the control keys (constant profiles)
    lower: np.ndarray
    upper: np.ndarray
    points: np.ndarray  #: (n, len(keys)) values in config units
    distance: np.ndarray  #: [m], NaN where no take-off
    plausible: np.ndarray  #: bool
    limits_kept: dict  #: {limit name: bool array}
    method: str  #: "grid" or "sobol"

    @property
    def scaled(self) -> np.ndarray:
        return (self.points - self.lower) / np.where(self.upper > self.lower, self.upper - self.lower, 1.0)

    def best(self, plausible_only: bool) -> int | None:
        """Index of the longest jump (among the plausible ones), or None."""
        d = np.where(np.isfinite(self.distance), self.distance, -np.inf)
        if plausible_only:
            d = np.where(self.plausible, d, -np.inf)
        i = int(np.argmax(d))
        return i if np.isfinite(d[i]) else None

    def decision(self, i: int) -> dict:
        return {k: float(v) for k, v in zip(self.keys, self.points[i], strict=True)}


def scan_points(lower: np.ndarray, upper: np.ndarray, n: int, seed: int = 0) -> tuple[np.ndarray, str]:
    """About ``n`` points of the box [lower, upper]: a full grid (ends included) for up to
    :data:`GRID_AXES` axes, else a scrambled Sobol' sample of the next power of two."""
    k = len(lower)
    if k <= GRID_AXES:
        per = max(2, int(np.floor(n ** (1.0 / k) + 1e-9)))
        axes = [np.linspace(lo, hi, per) for lo, hi in zip(lower, upper, strict=True)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1), "grid"
    from scipy.stats import qmc

    m = int(np.ceil(np.log2(max(n, 2))))
    u = qmc.Sobol(k, scramble=True, seed=seed).random_base2(m)
    return lower + u * (upper - lower), "sobol"


def scan(cfg: Config, problem: Problem, n: int, progress=None) -> Scan:
    """The checked batch-kernel jumps at about ``n`` points of ``problem``'s box (its decisions and
    its controls held constant over the contact), each with its plausibility verdict."""
    from ..batch import run_checked  # deferred: the batch kernel is only built for a scan

    dims = (*problem.decisions, *problem.controls)
    keys = tuple(d.key for d in dims)
    lower = np.array([d.lower for d in dims], dtype=float)
    upper = np.array([d.upper for d in dims], dtype=float)
    points, method = scan_points(lower, upper, n)
    P = cfg.columns({key: points[:, j] for j, key in enumerate(keys)}, len(points))
    out = run_checked(cfg, P, progress=progress)
    plausible, kept = plausibility.mask(cfg, plausibility.batch_values(out), len(points))
    distance = np.where(feasible(problem, cfg, out), out["distance"], np.nan)
    if problem.ending != "auto":  # a jump with another ending is no point of this problem
        distance[out["status"] != Status(problem.ending).code] = np.nan
    return Scan(keys, lower, upper, points, distance, plausible, kept, method)


def feasible(problem: Problem, cfg: Config, out: dict) -> np.ndarray:
    """Per jump of a batch-kernel result ``out``: whether it keeps the problem's own path limits
    (the tendon strain, the largest fibre strain, the knee angle; the kernel tracks these extremes),
    so that it is a point of the problem at all. (The least fibre strain is not tracked.)"""
    min_knee = cfg.simulation.min_knee_angle if problem.min_knee_angle is None else problem.min_knee_angle
    ok = np.ones(out["distance"].shape, dtype=bool)
    limits = (("tendon_strain", problem.max_tendon_strain, 1),
              ("fibre_strain", problem.max_fibre_strain, 1), ("knee_angle", min_knee, -1))
    for key, bound, sense in limits:
        if "extreme_" + key in out:
            ok &= plausibility.keeps(out["extreme_" + key], bound, sense)
    return ok


def basin_starts(sc: Scan, beat: float, near: list[dict], k: int) -> list[tuple[dict, float]]:
    """Up to ``k`` starts (decision values by key; controls left to their guess), each with its
    scanned distance [m], at the longest plausible scanned points that jump further than ``beat``
    [m], one per basin: a point within :data:`BASIN_RADIUS` of a longer one, or of a decision in
    ``near`` (where a start converged already), is skipped."""
    order = np.argsort(-np.where(sc.plausible & np.isfinite(sc.distance), sc.distance, -np.inf))
    span = np.where(sc.upper > sc.lower, sc.upper - sc.lower, 1.0)
    taken = [(np.array([d.get(key, np.nan) for key in sc.keys]) - sc.lower) / span for d in near]
    out = []
    for i in order:
        if len(out) >= k or not (sc.plausible[i] and sc.distance[i] > beat):
            break
        x = sc.scaled[i]
        if any(np.nanmax(np.abs(x - t)) < BASIN_RADIUS for t in taken if np.any(np.isfinite(t))):
            continue
        taken.append(x)
        out.append((sc.decision(i), float(sc.distance[i])))
    return out


def verdict(sc: Scan, distance: float, tolerance: float) -> dict:
    """The ``global_check`` of an answer of ``distance`` [m] (its IDAS distance): the scan's size,
    its best plausible point, whether that beats the answer by more than ``tolerance`` (relative),
    and, when the best point without the limits beats it, that point and the limits it breaks."""
    out: dict = {"points": int(len(sc.points)), "method": sc.method,
                 "plausible_points": int(np.sum(sc.plausible & np.isfinite(sc.distance))),
                 "best_distance": None, "best_decision": None, "beaten": False, "tolerance": tolerance}
    i = sc.best(plausible_only=True)
    if i is not None:
        out["best_distance"] = float(sc.distance[i])
        out["best_decision"] = sc.decision(i)
        out["beaten"] = bool(sc.distance[i] > distance * (1 + tolerance))
    j = sc.best(plausible_only=False)
    if j is not None and not sc.plausible[j] and sc.distance[j] > distance * (1 + tolerance):
        out["unconstrained"] = {"distance": float(sc.distance[j]), "decision": sc.decision(j),
                                "excluded_by": [name for name, ok in sc.limits_kept.items() if not ok[j]]}
    return out


def where(decision: dict) -> str:
    """A decision as text: "key = value, ..."."""
    return ", ".join(f"{k} = {v:.4g}" for k, v in decision.items())


def status_of(check: dict | None, answer: float, reasons: list[str], what: str = "jumps") -> str:
    """The status of a verified answer of IDAS distance ``answer`` [m]: ``local_optimum`` when the
    global check ``check`` beats it (its reason put first in ``reasons``, which it extends),
    else ``inexact`` when ``reasons`` holds the exact check's, else ``optimal``. The numbers are
    kept either way."""
    if check and check["beaten"]:
        reasons.insert(0, f"a local optimum: a plausible point of the global check's scan {what} "
                          f"{check['best_distance']:.4f} m at {where(check['best_decision'])}, "
                          f"against {answer:.4f} m")
        return "local_optimum"
    return "inexact" if reasons else "optimal"


def on_bound(problem: Problem, decision: dict, rel: float = 1e-6) -> list[dict]:
    """The decisions of ``decision`` that sit on a bound of their range (within ``rel`` of it)."""
    out = []
    for d in problem.decisions:
        v, span = decision[d.key], max(d.upper - d.lower, 1e-300)
        for side, b in (("lower", d.lower), ("upper", d.upper)):
            if abs(v - b) <= rel * span:
                out.append({"key": d.key, "bound": side, "value": float(b)})
    return out


def text_lines(check: dict | None, bound: list[dict]) -> list[str]:
    """The global check and the decisions on a bound as lines of the text output."""
    lines = []
    if check is not None:
        best = check["best_decision"]
        at = where(best or {})
        if check["beaten"]:
            lines.append(f"global check: BEATEN: a plausible scanned point jumps "
                         f"{check['best_distance']:.4f} m at {at} ({check['points']} points, "
                         "batch kernel)")
        elif best is not None:
            lines.append(f"global check: no plausible point of {check['points']} scanned ({check['method']}, "
                         f"batch kernel) beats it; best {check['best_distance']:.4f} m at {at}")
        else:
            lines.append(f"global check: none of {check['points']} scanned points is a plausible take-off")
        un = check.get("unconstrained")
        if un:
            lines.append(f"without the limits: {un['distance']:.4f} m at {where(un['decision'])} "
                         f"(scanned), excluded by {', '.join(un['excluded_by'])}")
    for b in bound:
        lines.append(f"on its {b['bound']} bound: {b['key']} = {b['value']:g}")
    return lines


#: Points per scenario of the own (per-scenario) decisions in a scenario scan.
OWN_POINTS = 32


@dataclass
class ScenarioScan:
    """The scan of a scenario problem: the shared decisions' points, and for each the best
    plausible own decisions of every scenario (the own decisions of one scenario do not change
    another's jump, so the best of each is found on its own)."""

    shared_keys: tuple[str, ...]
    own_keys: tuple[str, ...]
    shared: np.ndarray  #: (n_s, len(shared_keys))
    own: np.ndarray  #: (n_o, len(own_keys))
    #: (n_s,) weighted mean of the scenarios' best plausible distances, NaN where one has none
    objective: np.ndarray
    best_own: np.ndarray  #: (K, n_s) index into ``own`` of each scenario's best plausible point
    points: int  #: jumps run
    method: str


def scenario_scan(cfg: Config, design, n: int) -> ScenarioScan:
    """The global check's scan of a scenario problem ``design`` (:class:`.design.ScenarioProblem`):
    about ``n`` points of the shared decisions' box times :data:`OWN_POINTS` of the own decisions'
    box, every scenario's jumps on the checked batch kernel with their plausibility verdicts."""
    from ..batch import run_checked

    by_key = {d.key: d for d in design.problem.decisions}

    def box(keys, m):
        lo = np.array([by_key[k].lower for k in keys], dtype=float)
        hi = np.array([by_key[k].upper for k in keys], dtype=float)
        return scan_points(lo, hi, m) if keys else (np.zeros((1, 0)), "grid")

    shared, method = box(design.shared, n)
    own, _ = box(design.own, OWN_POINTS)
    ns, no, K = len(shared), len(own), len(design.scenarios)
    best_d = np.full((K, ns), -np.inf)
    best_own = np.zeros((K, ns), dtype=int)
    for i in range(K):
        cfg_i = design.config_of(cfg, i)
        P = cfg_i.columns({**{key: np.repeat(shared[:, j], no) for j, key in enumerate(design.shared)},
                           **{key: np.tile(own[:, j], ns) for j, key in enumerate(design.own)}}, ns * no)
        out = run_checked(cfg_i, P)
        plausible, _ = plausibility.mask(cfg_i, plausibility.batch_values(out), ns * no)
        prob_i = design.problem_of(i)
        d = np.where(plausible & feasible(prob_i, cfg_i, out) & np.isfinite(out["distance"]),
                     out["distance"], -np.inf)
        ending = prob_i.ending
        if ending != "auto":
            d[out["status"] != Status(ending).code] = -np.inf
        d = d.reshape(ns, no)
        best_own[i] = np.argmax(d, axis=1)
        best_d[i] = d[np.arange(ns), best_own[i]]
    objective = np.where(np.all(np.isfinite(best_d), axis=0), design.weights @ np.where(
        np.isfinite(best_d), best_d, 0.0), np.nan)
    return ScenarioScan(tuple(design.shared), tuple(design.own), shared, own, objective, best_own,
                        K * ns * no, method)


def scenario_verdict(sc: ScenarioScan, objective: float, tolerance: float) -> dict:
    """The ``global_check`` of a scenario answer of weighted mean IDAS distance ``objective`` [m]."""
    out: dict = {"points": int(sc.points), "method": sc.method,
                 "plausible_points": int(np.sum(np.isfinite(sc.objective))),
                 "best_distance": None, "best_decision": None, "beaten": False, "tolerance": tolerance}
    if np.any(np.isfinite(sc.objective)):
        s = int(np.nanargmax(sc.objective))
        out["best_distance"] = float(sc.objective[s])
        out["best_decision"] = {k: float(v) for k, v in zip(sc.shared_keys, sc.shared[s], strict=True)}
        out["beaten"] = bool(sc.objective[s] > objective * (1 + tolerance))
    return out


def scenario_start(sc: ScenarioScan) -> dict | None:
    """The scan's best point as a start of the scenario problem ({"shared": ..., "own": [...]})."""
    if not np.any(np.isfinite(sc.objective)):
        return None
    s = int(np.nanargmax(sc.objective))
    own = [{k: float(v) for k, v in zip(sc.own_keys, sc.own[sc.best_own[i, s]], strict=True)}
           for i in range(sc.best_own.shape[0])]
    return {"shared": {k: float(v) for k, v in zip(sc.shared_keys, sc.shared[s], strict=True)}, "own": own}
