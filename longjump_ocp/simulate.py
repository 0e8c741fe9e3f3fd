"""One take-off, integrated with CasADi's IDAS from touch-down to take-off.

IDAS in CasADi 3.8 ignores event functions, so events are found here: the DAE is integrated in short
chunks (``_CHUNK`` steps of the detection grid), every grid point is checked for a sign change of the
event functions (the model's ``event_names``), and a crossing is located inside its grid
step by a safeguarded Illinois iteration on the duration of a single IDAS step from the last grid
point, to ``simulation.event_tol`` (default 1e-9 s). Chunks keep the integration from running far
past the take-off, where the model is no longer valid (a straight knee makes 1/d blow up).

The detection grid does not depend on ``simulation.output_step``: its step is output_step / n with
n = ceil(output_step / DETECTION_STEP), at most :data:`DETECTION_STEP` (0.1 ms), so the stored
samples (every n-th grid point, plus the take-off instant as the last one) are a subset of it.
The summary's extrema and fibre phase ends are bracketed on the grid and then narrowed by sampling
the bracket again with IDAS (``_ZOOM_LEVELS`` times, ``_CHUNK`` samples each): the take-off, its
ending and the summary are the same whatever the output step.

Two settings matter for speed: ``suppress_algebraic`` keeps the algebraic fibre velocity v_CE out of
IDAS's error test (near the eccentric force plateau v_CE is extremely sensitive to the tendon force,
and without it every restart crawls with thousands of failed steps), and the integrators are built
once per model structure and tolerance and reused (time scaling makes one integrator serve any step).

Every jump on the smoothed laws is also integrated on the exact piecewise laws (its take-off only,
on a coarser detection grid) and the difference is in its summary (:func:`simulate`).

A jump on which IDAS fails (status ``integrator_failure``) is integrated once more with
``simulation.atol`` raised :data:`RETRY_ATOL_FACTOR` times (at most to a tenth of the allowed range's
top, so that the check stays in it): the failures seen in the allowed range are
an absolute tolerance below the rounding noise of the vertical hip velocity where it passes zero (the
error test can then never pass). That answer is kept only if a check at :data:`CHECK_ATOL_FACTOR`
times the retry's atol ends the same way, with the distance and contact time within
:func:`check_tolerance`; the reason then says so (:data:`RETRIED`). Otherwise the first failure stands,
its reason extended by what the retry gave.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from . import arguments as check
from .arguments import checked
from .config import KEY_BOUNDS, PARAM_KEYS, Config, ConfigError, check_controls
from .console import solver_output_hidden
from .model import ModelStructure, Status, build_model, not_long_jump_reason, takeoff_quantities
from .results import SimulationResult, compare_exact, not_compared
from .summary import EXTREMA, KNEE_PEAK_LIMIT, extremum_score, phase_end_indices, summarize

_CHUNK = 50  # grid steps per IDAS call (5 ms): restarts cost, overshooting past take-off too
_BLOCK = _CHUNK + 1  # points per call of a mapped output function (a chunk, a bracket)
#: Coarsest step [s] of the grid on which events are detected and extrema bracketed.
DETECTION_STEP = 1e-4
#: The detection grid step [s] of the exact check (:func:`simulate` on the exact laws, its take-off
#: only). Each IDAS call (_CHUNK steps) restarts IDAS at its first order and step; at 5x
#: DETECTION_STEP the check costs a third of what it did (measured on the Fig. 2 jump and twelve
#: corner designs: 0.71 s against 1.91 s in all) and its distances moved by at most 3e-6 m; at 2 ms
#: IDAS failed its first steps from touch-down.
EXACT_CHECK_STEP = 5e-4
#: Most samples a run may store (simulation.t_max / simulation.output_step): a memory bound.
MAX_SAMPLES = 500_000
# Event location: a hard cap on the iterations (the safeguarded iteration needs a few tens).
_LOCATE_MAX_ITER = 300
# Resampling rounds of a bracket around an extremum: each narrows it by _CHUNK / 2 (25x), so two
# take a 0.2 ms grid bracket to 0.16 us samples. The sign changes of v_CE take as many (with one,
# the linear interpolation over 2 us scatters by 3e-8 s near touch-down).
_ZOOM_LEVELS = 2
_CROSSING_LEVELS = 2
#: After an IDAS failure, the jump is integrated again with simulation.atol times this (measured:
#: the Fig. 2 jump and most corner designs fail at atol 1e-12 with rtol 1e-11, one design already
#: at the default 1e-11, and all pass at 1e-10: 1000x leaves a factor 100 of margin).
RETRY_ATOL_FACTOR = 1000.0
#: The retry's answer is checked against one more run at this times the retry's atol.
CHECK_ATOL_FACTOR = 10.0
#: Least relative difference of distance and contact time the check allows (the distance's shown
#: digits: 0.1 mm in 8 m). Two runs at atol 1e-9 and 1e-8 differ by up to 1.5e-6 (seen: the
#: contact time of the design in tests/test_simulate.py::HARD): the accuracy at the retry's atol.
CHECK_REL = 1e-5
#: Words in the reason of an answer that came from the retry.
RETRIED = "second IDAS attempt"


def grid_step(output_step: float) -> tuple[float, int]:
    """(detection grid step h [s], n): h = output_step / n with n = ceil(output_step /
    :data:`DETECTION_STEP`), so h <= DETECTION_STEP and every n-th grid point is an output point."""
    n = max(1, math.ceil(output_step / DETECTION_STEP * (1 - 1e-12)))  # 2e-3/1e-4 = 20.000000000000004
    return output_step / n, n


def _check_sample_count(sim) -> None:
    """Refuse an output step that would store more than :data:`MAX_SAMPLES` samples."""
    if sim.t_max / sim.output_step > MAX_SAMPLES:
        raise ConfigError(f"simulation.output_step = {sim.output_step:.3g}: with simulation.t_max = "
                          f"{sim.t_max:g} s it must be at least {sim.t_max / MAX_SAMPLES:.3g} s (at most "
                          f"{MAX_SAMPLES} stored samples)")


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

    def __init__(self, cfg: Config, controls: dict | None = None, atol: float | None = None,
                 light: bool = False):
        """``atol``: IDAS's absolute tolerance, if not ``cfg``'s (a retry). ``light``: the result is
        only the status and the take-off (the exact check), no refined summary or series."""
        self.cfg, self.light = cfg, light
        # piecewise-constant controls: key -> (knots t_0 = 0 < t_1 < ... < t_N, values for each
        # [t_k, t_k+1)); the last value holds after t_N
        self.controls = {k: (np.asarray(t, dtype=float), np.asarray(v, dtype=float))
                         for k, (t, v) in (controls or {}).items()}
        self.structure = ModelStructure.from_config(cfg)
        self.model = build_model(self.structure)
        sim = cfg.simulation
        _check_sample_count(sim)
        self.atol = sim.atol if atol is None else atol
        self.first_int, self.chunk_int, self.step_int = _integrators(self.structure, sim.rtol, self.atol)
        self.p = np.asarray(cfg.vector(), dtype=float)
        self.h, self.every = grid_step(sim.output_step)  # detection grid step [s]; output every n-th
        if light:  # the exact check: its take-off only, on a coarser grid
            self.h = self.model.exact_check_step or EXACT_CHECK_STEP
        self.floors = np.asarray(self.model.event_floors(sim), dtype=float)[:, None]
        # the regular take-off event ends a contact only once it has been positive (the tendon
        # or spring loaded): it starts at zero at touch-down
        self.armed = self.model.event_names.index(self.model.takeoff_events[0])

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

    def samples(self, a: _Point, T: float) -> list[_Point]:
        """Points at ``a.t + k T / _CHUNK``, k = 1 ... _CHUNK, from one IDAS call; with a control knot
        inside, ``_CHUNK`` points on either side of it (a control changes only between calls). Fewer
        (single steps up to the failing one) where IDAS fails."""
        knot = self.next_knot(a.t) if self.controls else None
        if knot is not None and knot < a.t + T * (1 - 1e-9):
            first = self.samples(a, knot - a.t)
            if len(first) < _CHUNK:
                return first
            return first + self.samples(first[-1], a.t + T - first[-1].t)
        integrator = self.first_int if a.t == 0.0 else self.chunk_int
        try:
            r = integrator(x0=a.x, z0=a.z, p=np.r_[self.p_at(a.t), T])
        except RuntimeError:
            points, cur = [], a
            for _ in range(_CHUNK):
                try:
                    cur = self.step(cur, T / _CHUNK)
                except _StepFailed:
                    break
                points.append(cur)
            return points
        X, Z, Q = (np.asarray(r[k]) for k in ("xf", "zf", "qf"))
        return [_Point(a.t + (k + 1) * T / _CHUNK, X[:, k], Z[:, k], a.q + Q[:, k]) for k in range(_CHUNK)]

    def chunk(self, a: _Point) -> list[_Point]:
        """_CHUNK grid steps from ``a``; if IDAS fails, single steps up to the failing one.
        With controls, single steps that end on every knot (a control changes only between calls)."""
        if not self.controls:
            return self.samples(a, _CHUNK * self.h)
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

    def evaluate(self, f: ca.Function, X: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """``f(x, z, p)`` at the columns of X, Z, in blocks of _BLOCK columns (the last one
        padded): one mapped Function per f serves any number of points (mapping costs ~2 ms)."""
        n = X.shape[1]
        if n <= 4:
            return _mapped(f, n)(X, Z, self.p).full()
        m = -(-n // _BLOCK) * _BLOCK
        if m > n:
            X = np.concatenate([X, np.repeat(X[:, -1:], m - n, axis=1)], axis=1)
            Z = np.concatenate([Z, np.repeat(Z[:, -1:], m - n, axis=1)], axis=1)
        g = _mapped(f, _BLOCK)
        return np.concatenate([g(X[:, k:k + _BLOCK], Z[:, k:k + _BLOCK], self.p).full()
                               for k in range(0, m, _BLOCK)], axis=1)[:, :n]

    def event_values(self, pts: list[_Point]) -> np.ndarray:
        """Event functions (rows: the model's ``event_names``, less their floors from the
        simulation settings) at each point (columns); positive = contact."""
        X, Z = _stack(pts)
        return self.evaluate(self.model.events, X, Z) - self.floors

    def series(self, pts: list[_Point]) -> dict:
        """The named time series (states, v_CE, outputs, quadratures) at ``pts``."""
        X, Z = _stack(pts)
        Y = self.evaluate(self.model.outputs, X, Z)
        out = {"t": np.array([p.t for p in pts])}
        out.update({n: X[i] for i, n in enumerate(self.model.state_names)})
        out.update({n: Z[i] for i, n in enumerate(self.model.algebraic_names)})
        out.update({n: Y[i] for i, n in enumerate(self.model.output_names)})
        Q = np.array([p.q for p in pts]).T.reshape(len(self.model.quad_names), len(pts))
        out.update({n: Q[i] for i, n in enumerate(self.model.quad_names)})
        return out

    def extrema_series(self, pts: list[_Point]) -> dict:
        """The series the summary extrema are taken from (and ``t``), at ``pts``: a light
        version of :meth:`series` for resampled brackets."""
        X, Z = _stack(pts)
        names = _extrema_series(self.model)
        Y = self.evaluate(_extrema_outputs(self.model), X, Z)
        out = {"t": np.array([p.t for p in pts])}
        out.update({n: Y[i] for i, n in enumerate(names)})
        return out

    def locate(self, a: _Point, g_a: float, which: int, b: _Point | None, g_b: float | None,
               T_b: float | None = None) -> _Point | None:
        """The point where event ``which`` crosses zero in (a.t, a.t + T_b] (T_b default: the grid
        step), to ``event_tol``; ``b`` is the point at a.t + T_b with event value ``g_b`` (both None
        where IDAS failed to reach it).

        Illinois (false position that halves the stale end) on the step duration, bisection where
        IDAS fails (a failed trial) or where the bracket has not halved in three iterations. It
        stops at ``event_tol``, or where the bracket no longer shrinks in floating point (a
        tolerance below the spacing of t), and after at most ``_LOCATE_MAX_ITER`` iterations.
        Returns the first point at or just past the crossing, or None if IDAS fails before the
        event function vanishes; raises :class:`_StepFailed` if the bracket did not reach the
        tolerance.
        """
        lo, hi, f_lo, f_hi = 0.0, self.h if T_b is None else T_b, g_a, g_b
        tol = max(self.cfg.simulation.event_tol, 4 * math.ulp(a.t + hi))
        side, ref_width, stale = 0, hi - lo, 0
        for _ in range(_LOCATE_MAX_ITER):
            if hi - lo <= tol:
                break
            if f_hi is None or stale >= 3:
                T = 0.5 * (lo + hi)
            else:
                T = hi - f_hi * (hi - lo) / (f_hi - f_lo)
                T = min(max(T, lo + 0.01 * (hi - lo)), hi - 0.01 * (hi - lo))
            if not lo < T < hi:
                break  # the bracket is a few ulps wide: it cannot shrink further
            try:
                pt = self.step(a, T)
                f = self.event_values([pt])[which, 0]
            except _StepFailed:
                hi, b, f_hi, side = T, None, None, 0
            else:
                if f > 0:
                    lo, f_lo = T, f
                    if side == -1 and f_hi is not None:
                        f_hi *= 0.5
                    side = -1
                else:
                    hi, b, f_hi = T, pt, f
                    if side == 1:
                        f_lo *= 0.5
                    side = 1
            if hi - lo <= 0.5 * ref_width:
                ref_width, stale = hi - lo, 0
            else:
                stale += 1
        else:
            if hi - lo > tol:
                raise _StepFailed(f"the {self.model.event_names[which]} event was not located to "
                                  f"simulation.event_tol = {self.cfg.simulation.event_tol:g} s in "
                                  f"{_LOCATE_MAX_ITER} iterations")
        if f_hi is None:
            return None
        return b if b is not None else self.step(a, hi)


def _extrema_series(model) -> tuple[str, ...]:
    """The outputs the summary extrema of ``model`` are taken from (and the knee angle, for the
    peak force at a knee-extension ending), as far as the model has them."""
    wanted = [name for name, _, _ in EXTREMA.values()] + ["knee_angle"]
    return tuple(n for n in dict.fromkeys(wanted) if n in model.output_names)


def _extrema(model) -> dict:
    """The summary extrema (:data:`~longjump_ocp.summary.EXTREMA`) whose series ``model`` has."""
    return {k: v for k, v in EXTREMA.items() if v[0] in model.output_names}


@lru_cache(maxsize=8)
def _extrema_outputs(model) -> ca.Function:
    """(x, z, p) -> the outputs :func:`_extrema_series` (a subset of ``model.outputs``)."""
    return model.outputs_of(_extrema_series(model))


@lru_cache(maxsize=64)
def _mapped(f: ca.Function, n: int) -> ca.Function:
    return f.map(n)


def _stack(pts: list[_Point]) -> tuple[np.ndarray, np.ndarray]:
    """Differential and algebraic states of ``pts`` as columns."""
    return np.array([p.x for p in pts]).T, np.array([p.z for p in pts]).T


def _col(v) -> np.ndarray:
    return np.asarray(v, dtype=float).ravel()


#: What IDAS's return codes mean, for the reason of a failure.
_IDAS_CODES = {"IDA_ERR_FAIL": "the error test failed repeatedly",
               "IDA_CONV_FAIL": "the corrector did not converge",
               "IDA_TOO_MUCH_WORK": "too many steps", "IDA_TOO_CLOSE": "the interval is too short"}


def _idas_message(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    message = text[-1].split(":")[-1].strip() if text else "IDAS failed"
    code = next((c for c in _IDAS_CODES if f'"{c}"' in message), None)
    return f"{code} ({_IDAS_CODES[code]})" if code else message


@checked(cfg=check.config)
def simulate(cfg: Config, controls: dict | None = None) -> SimulationResult:
    """Simulate the contact phase of one jump from touch-down to take-off.

    ``cfg``: a :class:`~longjump_ocp.config.Config`, or the path or shipped name of a config file
    (read with :func:`~longjump_ocp.config.load_config`).

    Returns a :class:`~longjump_ocp.results.SimulationResult`; ``result.status`` is ``"takeoff"``
    (with ``result.ending`` one of the model's ``takeoff_events``: ``"tendon_slack"`` or
    ``"knee_extension"``, ``"spring_release"`` for the spring-mass model), ``"not_long_jump"`` (it
    left the ground, but backward or landing behind the foot: ending as for a take-off, no
    distance) or one of ``"no_takeoff"``, ``"knee_collapse"``, ``"hip_on_ground"``,
    ``"eccentric_limit"``, ``"integrator_failure"``, with a readable ``result.reason``. Only a
    take-off carries a distance. Raises :class:`~longjump_ocp.config.ConfigError` if
    ``simulation.output_step`` would store more than :data:`MAX_SAMPLES` samples.

    ``controls`` (optional): ``{config key: (knots, values)}``, piecewise-constant values of numeric
    keys over time, e.g. the excitation profile of an optimum (knots t_0 = 0 < ... < t_N [s]).

    A jump on smoothed laws is integrated once more on the exact piecewise laws (the same settings,
    up to its take-off, on a :data:`EXACT_CHECK_STEP` detection grid): the summary's
    ``exact_distance``, ``smoothing_error`` (distance - exact_distance [m]), ``exact_status`` and
    ``smoothing_check`` (see :data:`~longjump_ocp.results.SMOOTHING_CHECKS`; ``beyond_tolerance``
    beyond ``smoothing.tolerance``).

    >>> from longjump_ocp import load_config, simulate
    >>> res = simulate(load_config("configs/fig2.yaml"))  # doctest: +SKIP
    >>> round(res.summary["distance"], 2)  # doctest: +SKIP
    6.19
    """
    check_controls(cfg, controls)  # (before anything is built)
    with solver_output_hidden():  # IDAS's messages: its failures become the status and reason
        return _exact_check(_simulate(cfg, controls), controls)


def simulate_without_check(cfg: Config, controls: dict | None = None) -> SimulationResult:
    """:func:`simulate` without the exact check (its summary has no ``smoothing_check``): for a
    trajectory that only starts a computation whose own answer is checked (an optimisation's guess),
    never for a reported number."""
    check_controls(cfg, controls)
    with solver_output_hidden():
        return _simulate(cfg, controls)


def exact_checked(res: SimulationResult, controls: dict | None = None) -> SimulationResult:
    """The jump of :func:`simulate_without_check` with its exact check added: what :func:`simulate`
    returns, in two steps (a live view shows the jump first and the check after it)."""
    with solver_output_hidden():
        return _exact_check(res, controls)


def _exact_check(res: SimulationResult, controls: dict | None) -> SimulationResult:
    """``res`` with the exact check's summary entries (:data:`~longjump_ocp.results.EXACT_ENTRIES`):
    a jump on smoothed laws integrated again on the exact piecewise laws (the same settings, its
    take-off only) and compared by :func:`~longjump_ocp.results.compare_exact`."""
    cfg = res.config
    if cfg.smoothing.exact:
        entries = not_compared("exact_laws")
    elif not build_model(ModelStructure.from_config(cfg)).smoothed:
        entries = not_compared("no_smoothed_laws")
    else:
        exact = _simulate(cfg.replace(**{"smoothing.exact": True}), controls, light=True)
        entries = compare_exact(res.summary, exact.summary, cfg.smoothing.tolerance)
    return SimulationResult(config=cfg, series=res.series, summary={**res.summary, **entries}, meta=res.meta)


def _simulate(cfg: Config, controls: dict | None, light: bool = False) -> SimulationResult:
    run = _Run(cfg, controls, light=light)
    x0, z0 = (_col(v) for v in run.model.initial(run.p))
    q0 = np.zeros(len(run.model.quad_names))
    try:
        z0 = _col(run.model.consistent_z(z0, x0, run.p))
    except RuntimeError:  # the rootfinder found no solution of the algebraic equations at touch-down
        return _assemble(run, [_Point(0.0, x0, z0, q0)], Status.INTEGRATOR_FAILURE, None,
                         f"no consistent {', '.join(run.model.algebraic_names)} at touch-down: the "
                         f"algebraic equations have no solution the rootfinder could find")
    start = _Point(0.0, x0, z0, q0)
    first = _integrate(run, start)
    if first.status != Status.INTEGRATOR_FAILURE:
        return first
    return _retry(cfg, controls, start, first, light)


def check_tolerance(rtol: float, atol: float) -> float:
    """Largest relative difference of distance and contact time between a retry and its check at
    ``atol`` (the looser): :data:`CHECK_REL`, or 100 max(rtol, atol) where that is larger (a check
    at a loose atol, whose own error against an independent integrator reaches ~100 atol)."""
    return max(CHECK_REL, 100.0 * max(rtol, atol))


def _retry(cfg: Config, controls: dict | None, start: _Point, failed: SimulationResult,
           light: bool = False) -> SimulationResult:
    """The jump integrated again after IDAS failed (``failed``), with simulation.atol raised
    :data:`RETRY_ATOL_FACTOR` times, and checked at :data:`CHECK_ATOL_FACTOR` times that; the
    retry's result if the check agrees, else ``failed`` with its reason extended."""
    # the retry and its check stay within the allowed range: at most hi / CHECK_ATOL_FACTOR
    atol = min(cfg.simulation.atol * RETRY_ATOL_FACTOR, KEY_BOUNDS["simulation.atol"].hi / CHECK_ATOL_FACTOR)
    check_atol = atol * CHECK_ATOL_FACTOR
    if atol <= cfg.simulation.atol:
        return _with_reason(failed, f"{failed.reason}; no retry: simulation.atol = "
                                    f"{cfg.simulation.atol:g} is already loose")
    retried = _integrate(_Run(cfg, controls, atol, light), start)
    if retried.status == Status.INTEGRATOR_FAILURE:
        return _with_reason(failed, f"{failed.reason}; again with simulation.atol raised to {atol:g}: "
                                    f"{retried.reason}")
    check = _integrate(_Run(cfg, controls, check_atol, light), start)
    tol = check_tolerance(cfg.simulation.rtol, check_atol)
    problem = _disagreement(retried.summary, check.summary, tol)
    if problem is not None:
        return _with_reason(failed, f"{failed.reason}; the retry with simulation.atol raised to "
                                    f"{atol:g} failed its check at {check_atol:g}: {problem}")
    return _with_reason(retried, f"{retried.reason}; {RETRIED}, simulation.atol raised to {atol:g} "
                                 f"after the first failed ({failed.reason}), checked at {check_atol:g} "
                                 f"(agrees within {tol:.0e})")


def _disagreement(a: dict, b: dict, tol: float) -> str | None:
    """Why summaries ``a`` and ``b`` are not the same answer (status, ending, distance and contact
    time within relative ``tol``), or None."""
    if (a["status"], a["ending"]) != (b["status"], b["ending"]):
        return f"it ended as {a['ending'] or a['status']}, the check as {b['ending'] or b['status']}"
    for key in ("distance", "contact_time"):
        u, v = a[key], b[key]
        if u is not None and v is not None and abs(u - v) > tol * abs(v):
            return f"{key} differs by {abs(u - v) / abs(v):.1e} (relative; allowed {tol:.0e})"
    return None


def _with_reason(res: SimulationResult, reason: str) -> SimulationResult:
    return SimulationResult(config=res.config, series=res.series, summary={**res.summary, "reason": reason},
                            meta=res.meta)


def _integrate(run: _Run, start: _Point) -> SimulationResult:
    """The contact from the consistent touch-down point ``start`` to its end."""
    cfg = run.cfg
    points = [start]  # every detection grid point
    g_prev = run.event_values(points)[:, 0]
    names = run.model.event_names
    loaded = False  # the regular take-off event is armed once it has been positive
    t_max = cfg.simulation.t_max
    while points[-1].t < t_max - 1e-12:
        new = run.chunk(points[-1])
        G = run.event_values(new) if new else np.zeros((len(names), 0))
        for k, pt in enumerate(new):
            g = G[:, k]
            crossed = [i for i in range(len(names))
                       if g[i] <= 0 < g_prev[i] and (i != run.armed or loaded)]
            if crossed:
                a = points[-1]
                try:
                    hits = [(run.locate(a, g_prev[i], i, pt, g[i], pt.t - a.t), i) for i in crossed]
                except _StepFailed as exc:
                    return _assemble(run, points, Status.INTEGRATOR_FAILURE, None,
                                     f"IDAS failed at t = {a.t * 1e3:.3f} ms: {exc}")
                hits = [h for h in hits if h[0] is not None]
                if hits:
                    end, which = min(hits, key=lambda h: h[0].t)
                    if end.t > t_max * (1 + 1e-12):  # the chunk ran past t_max: too late
                        return _no_takeoff(run, points)
                    return _finish(run, points + [end], names[which])
                return _assemble(run, points, Status.INTEGRATOR_FAILURE, None,
                                 f"IDAS failed at t = {a.t * 1e3:.3f} ms while locating "
                                 f"{', '.join(names[i] for i in crossed)}")
            if pt.t > t_max * (1 + 1e-12):  # nothing happened up to t_max
                return _no_takeoff(run, points)
            loaded = loaded or g[run.armed] > 0
            points.append(pt)
            g_prev = g
        if len(new) < _CHUNK:
            return _failed(run, points, g_prev, loaded)
    return _no_takeoff(run, points)


def _no_takeoff(run: _Run, points: list[_Point]) -> SimulationResult:
    """No event up to simulation.t_max: the trajectory up to the last grid point before it."""
    t_max = run.cfg.simulation.t_max
    return _assemble(run, points, Status.NO_TAKEOFF, None, Status.NO_TAKEOFF.explain(t_max=t_max))


def _failed(run: _Run, points: list[_Point], g_prev: np.ndarray, loaded: bool) -> SimulationResult:
    """IDAS failed within the next grid step. An event may sit right at the failure (a
    singularity the event guards against); otherwise report the failure."""
    a = points[-1]
    for i, name in enumerate(run.model.event_names):
        if i != run.armed or loaded:
            try:
                end = run.locate(a, g_prev[i], i, None, None)
            except _StepFailed:
                end = None
            if end is not None:
                return _finish(run, points + [end], name)
    known = run.model.diagnose_failure(a.t, a.x, a.z, run.p)
    if known is not None:
        return _assemble(run, points, known[0], None, known[1])
    try:
        run.step(a, run.h)
        message = "IDAS failed"
    except _StepFailed as exc:
        message = str(exc)
    return _assemble(run, points, Status.INTEGRATOR_FAILURE, None,
                     f"IDAS failed at t = {a.t * 1e3:.3f} ms: {message}")


def _finish(run: _Run, points: list[_Point], name: str) -> SimulationResult:
    """The result of a contact ended by the model's event ``name``."""
    status = run.model.event(name).status
    if status.takeoff:
        tq = {k: float(v) for k, v in takeoff_quantities(points[-1].x[:4], list(run.p)).items()}
        why = not_long_jump_reason(tq)
        if why is not None:
            return _assemble(run, points, Status.NOT_LONG_JUMP, status, why)
        return _assemble(run, points, Status.TAKEOFF, status, status.reason)
    return _assemble(run, points, status, None, status.explain(floor=run.cfg.simulation.min_knee_angle))


def _assemble(run: _Run, points: list[_Point], status: Status, ending: Status | None, reason: str):
    """The result from every grid point up to the end: the summary over all of them (extrema and
    phase ends refined between them), the series on the output grid plus the final instant. A light
    run (the exact check) gives the status and the take-off only: its series are the first and the
    last point, its extrema theirs."""
    if run.light:
        ends = run.series([points[0], points[-1]])
        return SimulationResult(config=run.cfg, series=ends,
                                summary=summarize(ends, run.p, status, ending, reason))
    grid = run.series(points)
    refined = _refine_extrema(run, points, grid, ending)
    if "v_CE" in grid:  # the fibre phases, for a model with a fibre velocity
        refined.update(_refine_phase_ends(run, points, grid["v_CE"]))
    summary = summarize(grid, run.p, status, ending, reason, refined)
    keep = np.arange(len(points)) % run.every == 0
    keep[-1] = True  # the take-off (or the last instant reached)
    series = {k: v[keep] for k, v in grid.items()}
    return SimulationResult(config=run.cfg, series=series, summary=summary)


def _refine_extrema(run: _Run, points: list[_Point], grid: dict, ending: str | None) -> dict:
    """Each summary extremum (:data:`~longjump_ocp.summary.EXTREMA`) located between the grid
    points: its bracket (the grid points either side of the extreme one) is sampled again with IDAS
    and narrowed ``_ZOOM_LEVELS`` times; the value [series unit] and instant [s] are those of the
    extreme sample of the last round. Where IDAS cannot resample, the best sample so far stands."""
    out, cache = {}, {}  # extrema in one bracket (F_MTC and eps_SE peak together) share its samples
    for key, (_, _, time_key) in _extrema(run.model).items():
        value, t = _zoom_max(run, points, grid, key, ending, cache)
        out[key] = value
        if time_key:
            out[time_key] = t
    return out


def _zoom_max(run: _Run, pts: list[_Point], sub: dict, key: str, ending: str | None,
              cache: dict) -> tuple[float, float]:
    """(value, instant [s]) of extremum ``key`` over the samples ``pts`` (their series ``sub``),
    narrowed by resampling the bracket around the extreme sample (``cache``: bracket -> samples)."""
    name = EXTREMA[key][0]
    best_score, best = -np.inf, (math.nan, math.nan)
    for level in range(_ZOOM_LEVELS + 1):
        score = extremum_score(sub, key, ending)
        k = int(np.argmax(score))
        if score[k] >= best_score:
            best_score, best = score[k], (float(sub[name][k]), float(sub["t"][k]))
        lo, hi = max(k - 1, 0), min(k + 1, len(pts) - 1)
        if level == _ZOOM_LEVELS:
            at_limit = k + 1 < len(pts) and score[k + 1] == -np.inf
            if key == "peak_grf" and ending == "knee_extension" and at_limit:
                # F_G still rises where it stops counting: the peak is at the knee limit. Only
                # here, where the samples are a fraction of a microsecond apart, is the linear
                # interpolation accurate (over a grid step it overstates the convex F_G by 2 %).
                best = max(best, _at_knee_limit(sub, k))
            break
        if hi <= lo:
            break
        bracket = (pts[lo].t, pts[hi].t)
        if bracket not in cache:
            new = run.samples(pts[lo], pts[hi].t - pts[lo].t)
            cache[bracket] = ([pts[lo]] + new, run.extrema_series([pts[lo]] + new)) if new else None
        if cache[bracket] is None:
            break
        pts, sub = cache[bracket]
    return best


def _at_knee_limit(sub: dict, k: int) -> tuple[float, float]:
    """(F_G [N], t [s]) where the knee angle passes KNEE_PEAK_LIMIT between samples k and k + 1,
    linearly interpolated (the samples are a fraction of a microsecond apart after zooming)."""
    phi, f, t = (sub[n][k:k + 2] for n in ("knee_angle", "F_G", "t"))
    w = (KNEE_PEAK_LIMIT - phi[0]) / (phi[1] - phi[0]) if phi[1] != phi[0] else 0.0
    w = min(max(w, 0.0), 1.0)
    return float(f[0] + w * (f[1] - f[0])), float(t[0] + w * (t[1] - t[0]))


def _refine_phase_ends(run: _Run, points: list[_Point], v: np.ndarray) -> dict:
    """The ends of the fibre shortening and lengthening phases [s], where v_CE changes sign,
    located between the grid points by resampling the bracket (as the extrema)."""
    i, j = phase_end_indices(v)
    out = {}
    if i is not None and i > 0:
        out["fibre_shortening_until"] = _zoom_crossing(run, points[i - 1], points[i], lambda u: u > 0)
    if j is not None:
        out["fibre_lengthening_until"] = _zoom_crossing(run, points[j - 1], points[j], lambda u: u <= 0)
    return out


def _zoom_crossing(run: _Run, a: _Point, b: _Point, past) -> float:
    """The instant [s] where v_CE first satisfies ``past`` in (a.t, b.t] (``past(v(a))`` false,
    ``past(v(b))`` true), narrowed ``_CROSSING_LEVELS`` times, then linearly interpolated.

    v_CE is IDAS's algebraic unknown, left out of its error test: near zero it scatters by ~1e-6
    m/s between calls. The sign change is found on IDAS's values and then checked (and moved) on
    v_CE solved from the accurately integrated state by Newton's method."""
    solve = run.model.consistent_z_function
    iv = run.model.algebraic_names.index("v_CE")

    def v(pt: _Point) -> float:
        return float(np.asarray(solve(pt.z, np.r_[pt.x, run.p])).ravel()[iv])

    for _ in range(_CROSSING_LEVELS):
        pts = [a] + run.samples(a, b.t - a.t)
        hit = np.nonzero(past(np.array([p.z[iv] for p in pts])))[0]
        if len(hit) == 0 or hit[0] == 0:
            break  # IDAS stopped short of the crossing: keep the bracket
        k = int(hit[0])
        while k > 1 and past(v(pts[k - 1])):
            k -= 1
        while k < len(pts) - 1 and not past(v(pts[k])):
            k += 1
        a, b = pts[k - 1], pts[k]
    va, vb = v(a), v(b)
    if va == vb:
        return float(b.t)
    return float(a.t + (b.t - a.t) * min(max(va / (va - vb), 0.0), 1.0))
