"""One take-off, integrated with CasADi's IDAS from touch-down to take-off.

IDAS in CasADi 3.8 ignores event functions, so events are found here: the DAE is integrated in short
chunks (``_CHUNK`` output steps), every output point is checked for a sign change of the event
functions (:data:`longjump_ocp.model.EVENT_NAMES`), and a crossing is located inside its output step
by a safeguarded Illinois iteration on the duration of a single IDAS step from the last output point,
to ``simulation.event_tol`` (default 1e-9 s). Chunks keep the integration from running far past the
take-off, where the model is no longer valid (a straight knee makes 1/d blow up).

Two settings matter for speed: ``suppress_algebraic`` keeps the algebraic fibre velocity v_CE out of
IDAS's error test (near the eccentric force plateau v_CE is extremely sensitive to the tendon force,
and without it every restart crawls with thousands of failed steps), and the integrators are built
once per model structure and tolerance and reused (time scaling makes one integrator serve any step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .config import PARAM_KEYS, Config, check_controls
from .model import EVENT_NAMES, OUTPUT_NAMES, QUAD_NAMES, RELEASE, ModelStructure, build_model
from .results import SimulationResult, summarize

_CHUNK = 50  # output steps per IDAS call (5 ms): restarts cost, overshooting past take-off too


class _StepFailed(RuntimeError):
    """IDAS could not integrate a step; the message is IDAS's."""


@dataclass
class _Point:
    """State at one instant: time [s], differential x, algebraic z, accumulated quadratures q."""

    t: float
    x: np.ndarray
    z: np.ndarray
    q: np.ndarray


@lru_cache(maxsize=16)
def _integrators(structure: ModelStructure, rtol: float, atol: float):
    """(first-chunk integrator, chunk integrator with _CHUNK equal outputs, single-output
    integrator), all time scaled."""
    model = build_model(structure)
    dae = model.dae_dict(time_scaled=True)
    # Step limits: a regular output step takes tens of IDAS steps, so a call that needs thousands
    # is past the take-off in the singular region and is better abandoned early.
    # calc_ic off: every call starts from a consistent point (z from the previous call, or solved at
    # touch-down), and IDACalcIC's line search was seen to fail from such points in extreme cases.
    opts = {"abstol": atol, "reltol": rtol, "suppress_algebraic": True, "calc_ic": False}
    grid = np.linspace(0, 1, _CHUNK + 1)[1:]
    chunk = ca.integrator("contact_chunk", "idas", dae, 0.0, grid, {**opts, "max_num_steps": 5000})
    step = ca.integrator("contact_step", "idas", dae, 0.0, 1.0, {**opts, "max_num_steps": 1000})
    # Touch-down is the one start without a consistent state derivative at hand: there calc_ic
    # supplies it (without, the first steps fail the error test at tolerances below ~1e-10).
    first = ca.integrator("contact_first", "idas", dae, 0.0, grid,
                          {**opts, "calc_ic": True, "max_num_steps": 5000})
    return first, chunk, step


class _Run:
    """The integration of one jump: holds the integrators, parameters and the sampled trajectory."""

    def __init__(self, cfg: Config, controls: dict | None = None):
        self.cfg = cfg
        # piecewise-constant controls: key -> (knots t_0 = 0 < t_1 < ... < t_N, values for each
        # [t_k, t_k+1)); the last value holds after t_N
        self.controls = {k: (np.asarray(t, dtype=float), np.asarray(v, dtype=float))
                         for k, (t, v) in (controls or {}).items()}
        self.structure = ModelStructure.from_config(cfg)
        self.model = build_model(self.structure)
        sim = cfg.simulation
        self.first_int, self.chunk_int, self.step_int = _integrators(self.structure, sim.rtol, sim.atol)
        self.p = np.asarray(cfg.vector(), dtype=float)
        self.h = sim.output_step
        self.min_knee = math.radians(sim.min_knee_angle)

    def p_at(self, t: float) -> np.ndarray:
        """The parameter vector in force from time ``t`` on (controls at their value there)."""
        if not self.controls:
            return self.p
        p = self.p.copy()
        for key, (knots, values) in self.controls.items():
            k = int(np.searchsorted(knots, t + 1e-12, side="right")) - 1
            p[PARAM_KEYS.index(key)] = values[min(max(k, 0), len(values) - 1)]
        return p

    def next_knot(self, t: float) -> float | None:
        later = [kn[kn > t + 1e-12] for kn, _ in self.controls.values()]
        later = [float(x[0]) for x in later if len(x)]
        return min(later) if later else None

    def step(self, a: _Point, T: float) -> _Point:
        """Integrate from ``a`` over ``T`` seconds (controls as in force at ``a``)."""
        try:
            r = self.step_int(x0=a.x, z0=a.z, p=np.r_[self.p_at(a.t), T])
        except RuntimeError as exc:
            raise _StepFailed(_idas_message(exc)) from None
        return _Point(a.t + T, _col(r["xf"]), _col(r["zf"]), a.q + _col(r["qf"]))

    def chunk(self, a: _Point) -> list[_Point]:
        """_CHUNK output steps from ``a``; if IDAS fails, single steps up to the failing one.
        With controls, single steps that end on every knot (a control changes only between calls)."""
        if self.controls:
            points, cur = [], a
            for _ in range(_CHUNK):
                T, knot = self.h, self.next_knot(cur.t)
                if knot is not None and knot - cur.t < T:
                    T = knot - cur.t
                try:
                    cur = self.step(cur, T)
                except _StepFailed:
                    break
                points.append(cur)
            return points
        integrator = self.first_int if a.t == 0.0 else self.chunk_int
        try:
            r = integrator(x0=a.x, z0=a.z, p=np.r_[self.p, _CHUNK * self.h])
        except RuntimeError:
            points, cur = [], a
            for _ in range(_CHUNK):
                try:
                    cur = self.step(cur, self.h)
                except _StepFailed:
                    break
                points.append(cur)
            return points
        X, Z, Q = (np.asarray(r[k]) for k in ("xf", "zf", "qf"))
        return [_Point(a.t + (k + 1) * self.h, X[:, k], Z[:, k], a.q + Q[:, k]) for k in range(_CHUNK)]

    def event_values(self, pts: list[_Point]) -> np.ndarray:
        """Event functions (rows: :data:`EVENT_NAMES`) at each point (columns); positive = contact."""
        X = np.column_stack([p.x for p in pts])
        Z = np.column_stack([p.z for p in pts])
        G = np.asarray(_mapped(self.model.events, len(pts))(X, Z, self.p))
        G[3] -= self.min_knee  # knee angle above its floor
        return G

    def locate(self, a: _Point, g_a: float, which: int, g_b: float | None,
               T_b: float | None = None) -> _Point | None:
        """The point where event ``which`` crosses zero in (a.t, a.t + h], to ``event_tol``.

        Illinois (false position that halves the stale end) on the step duration; where IDAS fails
        (``g_b`` None, or a failed trial) the bracket is bisected instead. Returns the first point
        at or just past the crossing, or None if IDAS fails before the event function vanishes.
        """
        lo, hi, f_lo, f_hi = 0.0, self.h if T_b is None else T_b, g_a, g_b
        side = 0
        while hi - lo > self.cfg.simulation.event_tol:
            if f_hi is None:
                T = 0.5 * (lo + hi)
            else:
                T = hi - f_hi * (hi - lo) / (f_hi - f_lo)
                T = min(max(T, lo + 0.01 * (hi - lo)), hi - 0.01 * (hi - lo))
            try:
                f = self.event_values([self.step(a, T)])[which, 0]
            except _StepFailed:
                hi, f_hi, side = T, None, 0
                continue
            if f > 0:
                lo, f_lo = T, f
                if side == -1 and f_hi is not None:
                    f_hi *= 0.5
                side = -1
            else:
                hi, f_hi = T, f
                if side == 1:
                    f_lo *= 0.5
                side = 1
        if f_hi is None:
            return None
        return self.step(a, hi)


@lru_cache(maxsize=64)
def _mapped(f: ca.Function, n: int) -> ca.Function:
    return f.map(n)


def _col(v) -> np.ndarray:
    return np.asarray(v, dtype=float).ravel()


def _idas_message(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[-1].split(":")[-1].strip() if text else "IDAS failed"


_REASONS = {
    "tendon_slack": "take-off: the tendon returned to its slack length (F_G = 0)",
    "spring_release": "take-off: the leg spring regained its rest length (F_G = 0)",
    "knee_extension": "take-off: the knee reached full extension (180 deg) before the tendon unloaded",
    "hip_on_ground": "no take-off: the hip reached the ground",
    "knee_collapse": "no take-off: the knee angle fell below simulation.min_knee_angle = {floor:g} deg",
    "eccentric_limit": "no take-off: at t = {t:.3f} ms the tendon force reached the fibres' eccentric "
                       "limit F_max (N + (N - 1)/(7.56 G)) (v_CE = {u:.3g} v_max): beyond it the "
                       "force-velocity law has no solution",
}
# Lengthening faster than this (in v_max) puts F_CE within 0.25 % of its eccentric limit.
_ECCENTRIC_U = 5.0


def simulate(cfg: Config, controls: dict | None = None) -> SimulationResult:
    """Simulate the contact phase of one jump from touch-down to take-off.

    Returns a :class:`~longjump_ocp.results.SimulationResult`; ``result.status`` is ``"takeoff"``
    (with ``result.ending`` ``"tendon_slack"`` or ``"knee_extension"``) or one of
    ``"no_takeoff"``, ``"knee_collapse"``, ``"hip_on_ground"``, ``"integrator_failure"``, with a
    readable ``result.reason``. Only a take-off carries a distance.

    ``controls`` (optional): ``{config key: (knots, values)}``, piecewise-constant values of numeric
    keys over time, e.g. the excitation profile of an optimum (knots t_0 = 0 < ... < t_N [s]).

    >>> from longjump_ocp import load_config, simulate
    >>> res = simulate(load_config("configs/fig2.yaml"))  # doctest: +SKIP
    >>> round(res.summary["distance"], 2)  # doctest: +SKIP
    6.19
    """
    check_controls(cfg, controls)
    run = _Run(cfg, controls)
    x0, z0 = (_col(v) for v in run.model.initial(run.p))
    z0 = _col(run.model.consistent_z(z0, x0, run.p))
    points = [_Point(0.0, x0, z0, np.zeros(len(QUAD_NAMES)))]
    g_prev = run.event_values(points)[:, 0]
    loaded = False  # the tendon-slack event is armed once the tendon has been stretched
    t_max = cfg.simulation.t_max
    while points[-1].t < t_max - 1e-12:
        new = run.chunk(points[-1])
        G = run.event_values(new) if new else np.zeros((len(EVENT_NAMES), 0))
        for k, pt in enumerate(new):
            g = G[:, k]
            crossed = [i for i in range(len(EVENT_NAMES)) if g[i] <= 0 < g_prev[i] and (i or loaded)]
            if crossed:
                a = points[-1]
                hits = [(run.locate(a, g_prev[i], i, g[i], pt.t - a.t), i) for i in crossed]
                end, which = min(hits, key=lambda h: h[0].t)
                return _finish(run, points + [end], EVENT_NAMES[which])
            loaded = loaded or g[0] > 0
            points.append(pt)
            g_prev = g
        if len(new) < _CHUNK:
            # IDAS failed within the next output step. An event may sit right at the failure
            # (a singularity the event guards against); otherwise report the failure.
            a = points[-1]
            for i in range(len(EVENT_NAMES)):
                if i or loaded:
                    end = run.locate(a, g_prev[i], i, None)
                    if end is not None:
                        return _finish(run, points + [end], EVENT_NAMES[i])
            u = a.z[0] / float(run.model.geometry_function(p=run.p)["v_max"])
            if u > _ECCENTRIC_U:
                return _assemble(run, points, "eccentric_limit", None, _REASONS["eccentric_limit"].format(
                    t=a.t * 1e3, u=u))
            try:
                run.step(a, run.h)
                message = "IDAS failed"
            except _StepFailed as exc:
                message = str(exc)
            return _assemble(run, points, "integrator_failure", None,
                             f"IDAS failed at t = {a.t * 1e3:.3f} ms: {message}")
    return _assemble(run, points, "no_takeoff", None,
                     f"no take-off within simulation.t_max = {t_max:g} s")


def _finish(run: _Run, points: list[_Point], name: str) -> SimulationResult:
    if name == "tendon_slack":
        name = RELEASE[run.structure.kind]  # the first event: tendon slack, or the spring released
    if name in ("tendon_slack", "spring_release", "knee_extension"):
        return _assemble(run, points, "takeoff", name, _REASONS[name])
    return _assemble(run, points, name, None,
                     _REASONS[name].format(floor=run.cfg.simulation.min_knee_angle))


def _assemble(run: _Run, points: list[_Point], status: str, ending: str | None, reason: str):
    X = np.column_stack([p.x for p in points])
    Z = np.column_stack([p.z for p in points])
    Y = np.asarray(run.model.outputs.map(len(points))(X, Z, run.p))
    series = {"t": np.array([p.t for p in points])}
    series.update({n: X[i] for i, n in enumerate(run.model.state_names)})
    series["v_CE"] = Z[0]
    series.update({n: Y[i] for i, n in enumerate(OUTPUT_NAMES)})
    Q = np.column_stack([p.q for p in points])
    series.update({n: Q[i] for i, n in enumerate(QUAD_NAMES)})
    summary = summarize(series, run.p, status, ending, reason)
    return SimulationResult(config=run.cfg, series=series, summary=summary)
