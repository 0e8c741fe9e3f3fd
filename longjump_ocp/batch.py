"""Many take-offs at once: a compiled fixed-step kernel built from the same model definition.

The scheme. The point-mass mechanics (x, y, vx, vy) are not stiff, the fibre is: l_CE relaxes against
the tendon with a time constant tau = (dF_CE/dv_CE) / (k_SE + k_PE), down to microseconds for thick
tendons (small R_A), long fibres or the literal PE. So each step is an IMEX Runge-Kutta step, the
stiffly accurate, L-stable pair ARS(2,2,2) of Ascher, Ruuth & Spiteri (1997): explicit for the
mechanics, diagonally implicit for the fibre. Every implicit stage solves the model's own algebraic
equation (force equilibrium) for v_CE with l_CE = base + h gamma v_CE, a scalar monotone equation,
by Newton's method warm-started from the previous stage (:data:`NEWTON` iterations: a third
changed the Fig. 5 distances by less than 1e-4 relative and did not improve their agreement with
IDAS; the energy balance and the force mismatch below check every stage's solution). Second
order, A-stable in the fibre: with the default 1 ms step the distance agrees with IDAS to ~1e-4
relative on the paper's ranges (at most ~3e-4 on the Fig. 5 plane).
The kernel takes the split, the events, the energies and the mismatch from the model interface
(``model.stiff``, ``event_records``, ``elastic_energy``, ``equilibrium_mismatch``): a model without a
stiff part (the spring-mass model) is stepped by the explicit tableau alone, and each jump ends
with the status of the model's event that crossed.

The loop. One step with its event checks is an SX function; :data:`UNROLL` of them make one call,
a ``fold`` of :data:`CHUNK` steps one chunk, and the whole chunk is generated C compiled by gcc
(``longjump_ocp.compile_cache``), mapped over jumps on 2 threads. A jump freezes at the last step
before an event changes sign, and from then on its calls are skipped (a branch in the C code, not
a step computed and discarded); the chunks repeat from Python only while jumps are still in
contact, and only for those jumps. The crossing inside the last step is then located by an
Illinois iteration on the length of a partial step (:data:`REFINE` iterations), in a second
compiled function that also evaluates the take-off quantities. What makes a step cheap, each
measured by ``benchmarks/bench_batch.py``:

- the model's powers x^y with a parameter exponent (the elastic laws' c2) are evaluated as
  exp(y ln x) (:func:`cheap_powers`), whose derivative in the Newton iteration reuses the value;
  a general ``pow``, and a second one for its derivative, were the largest part of a step;
- what depends only on the parameters and the settings (the muscle geometry, F_max, v_max, the
  laws' constants) is computed once per chunk and passed to the steps
  (``casadi.extract_parametric``);
- the pair's last explicit stage is the step's solution (first same as last): the mechanics
  there are kept in the kernel state and are the next step's first stage;
- the arrays go to and from CasADi as buffers (``_evaluate``): converting numpy arrays to
  CasADi matrices element by element cost more than the steps of a chunk;
- the touch-down algebraic unknowns come from a compiled Newton iteration (the model's rootfinder,
  which cannot be compiled, only where it does not converge).

What is checked. A fixed step is not stable everywhere in the allowed parameter space (stiff legs
and light bodies make the explicit mechanics unstable; on the eccentric plateau the fibre
equilibrium can go unsolved; slow, long contacts accumulate error), so every jump carries three
error indicators, computed in the kernel:

- the energy-balance defect: E + U_SE + U_PE - (E + U)(0) - W_CE at the end, over (E + U)(0),
  with the CE work W_CE integrated as one more kernel state by the same scheme and the elastic
  energies U in closed form (:func:`~longjump_ocp.laws.elastic_energy_density`); it shrinks with h^2 where the
  scheme is accurate and is O(1) where it is unstable;
- the time-mean force mismatch |F_CE + F_PE - F_SE| / (F_max + F_SE) over the contact, zero for a
  solved equilibrium, O(1) where the stage equations were not solved;
- the sum over the steps of a local error estimate of the mechanics (the same stages with a
  second set of second-order weights), in units of the leg length and the touch-down speed.

A kernel take-off that leaves the ground backward or lands behind the foot is ``not_long_jump`` (the
shared rule of :func:`longjump_ocp.model.not_long_jump_reason`); one with a non-finite state or
output is ``numerical_failure``. :func:`run_checked` (used by the studies) accepts a jump when its
defect and mismatch are within :data:`ENERGY_TOL` and :data:`MISMATCH_TOL`, its state is finite, it
ended after at least :data:`MIN_STEPS` full steps and,
where its local error sum exceeds :data:`LOCAL_SCREEN` or any of its parameters lies outside the
box :data:`CALIBRATED` where the tolerances were calibrated (or ``batch.step`` exceeds the
calibration's 1 ms), a run at 2h gives the same ending and distance (step doubling,
:data:`DOUBLING_TOL`); the others are re-integrated with h/4, then h/16
(each verified by step doubling), and what still fails by IDAS (:func:`longjump_ocp.simulate`).
IDAS (on the exact laws, at its default accuracy or tighter, console output silenced) is taken
as it is: a take-off with its numbers, or its status (``eccentric_limit``,
``integrator_failure``, ``knee_collapse``, ...) with its reason; a jump on which IDAS raises is
``unresolved``. Each jump's ``method`` says which integration its numbers come from
(:data:`METHODS`). On the Fig. 5 grid all jumps but a few are accepted at the 1 ms step (the
benchmark prints how many each method settled).
The tolerances are calibrated against IDAS, not error bounds: outside the calibration box designs
combining several extreme values slipped past them by ~1 % in distance, hence the doubling there;
``run_checked(..., doubling=True)`` verifies every jump (about 1.5x the time).

Every jump comes back with a status code (:data:`STATUS`); only take-offs carry numbers, the rest NaN.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from types import SimpleNamespace

import casadi as ca
import numpy as np

from .compile_cache import _compile, cache_dir  # noqa: F401 - cache_dir: public here before
from .config import PARAM_KEYS, Config, ConfigError, Smoothing
from .console import quietly
from .model import (
    CODE,
    MEASURES,
    STATUS,
    TAKEOFF_CODES,
    ModelStructure,
    Status,
    build_model,
    not_long_jump_reason,
    takeoff_quantities,
)
from .plausibility import simulation_values

# The status codes of a batch jump are those of the one vocabulary (:class:`~longjump_ocp.model.Status`,
# ``Status.X.code``; :data:`STATUS` maps code -> Status, :data:`CODE` name -> code). Besides the
# model's events the kernel itself gives ``numerical_failure`` and ``no_takeoff``; the checks and the
# IDAS fallback of :func:`run_checked` give ``not_long_jump``, IDAS's own statuses and ``unresolved``.
RE_EXPORTED = (CODE, STATUS, TAKEOFF_CODES)  # importers read them from here too
#: Output rows of :meth:`BatchEngine.run`.
OUTPUTS = ("distance", "flight_distance", "x_E", "takeoff_angle_deg", "energy_ratio", "contact_time")

CHUNK = 24  # steps per compiled fold: the Python loop runs ~t_contact / (CHUNK h) times
UNROLL = 4  # steps inlined in one compiled call (CHUNK must be a multiple)
NEWTON = 2  # Newton iterations per implicit stage (warm-started; the equation is monotone)
#: A model with several fibres and one more unknown (the foot model's ankle angle): Newton steps on
#: that unknown per implicit stage, each with the fibres solved (NEWTON iterations) at its value,
#: and the largest step [rad] of one
NEWTON_OUTER = 6
BETA_STEP = 0.1
REFINE = 6  # Illinois iterations locating the event inside the last step
TOUCHDOWN_NEWTON = 6  # Newton steps for the algebraic unknowns at touch-down (from the model's guess)
#: Largest |alg| accepted from those steps (the model rootfinder's abstol); above it, the rootfinder
TOUCHDOWN_TOL = 1e-13

_GAMMA = 1 - 1 / math.sqrt(2)
_DELTA = 1 - 1 / (2 * _GAMMA)
# ARS(2,2,2): explicit and implicit tableaux (stage 0 explicit in both; stiffly accurate)
_AE = ((0.0, 0.0, 0.0), (_GAMMA, 0.0, 0.0), (_DELTA, 1 - _DELTA, 0.0))
_BE = (_DELTA, 1 - _DELTA, 0.0)
_AI = ((0.0, 0.0, 0.0), (0.0, _GAMMA, 0.0), (0.0, 1 - _GAMMA, _GAMMA))

# state of a jump inside the kernel: t, active, loaded (the regular take-off event has been
# positive), status code, last step, largest value of the regular take-off event so far (the tendon
# strain), work delivered by the model's actuator so far [J], time integral of the equilibrium
# mismatch [s], sum of the local error estimates [-], then the model's nx differential states and its
# nz algebraic unknowns
_T, _ACTIVE, _LOADED, _CODE, _H, _EPS, _W, _RES, _LE, _X = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9


@dataclass(frozen=True)
class _Symbols:
    x: ca.SX
    z: ca.SX
    p: ca.SX
    h: ca.SX


class BatchEngine:
    """Compiled kernels for one model structure and step size ``h`` [s].

    >>> eng = BatchEngine.for_config(cfg)                         # doctest: +SKIP
    >>> out = eng.run(P, t_max=0.5, min_knee_angle=30)            # P: (n_params, n_jumps)
    >>> out["distance"], out["status"]                            # doctest: +SKIP
    """

    def __init__(self, structure: ModelStructure, h: float):
        self.structure, self.h = structure, float(h)
        self.model = m = build_model(structure)
        if m.nz and m.stiff is None:
            raise ValueError(f"the batch kernel integrates models without algebraic unknowns or whose "
                             f"first ones are stiff states' derivatives; the {m.name} model has "
                             f"{', '.join(m.algebraic_names)} ({structure.algebraic} form)")
        self.nx, self.nz = m.nx, m.nz
        self.iz = _X + self.nx  # the algebraic unknowns in the kernel state
        self.ig = self.iz + self.nz  # the explicit part's derivative at the state (first same as last)
        self.ne = len(m.event_names)
        self.armed = m.event_names.index(m.takeoff_events[0])
        # the stiff state(s) (integrated implicitly) and the others (explicitly); several stiff
        # states (one per fibre) are contiguous, their derivatives the first algebraic unknowns
        stiff_states = m.stiff.states if m.stiff else ()
        self.n_stiff = len(stiff_states)
        self.k_stiff = m.state_names.index(stiff_states[0]) if stiff_states else None
        if stiff_states and [m.state_names.index(n) for n in stiff_states] != list(
                range(self.k_stiff, self.k_stiff + self.n_stiff)):
            raise ValueError(f"the {m.name} model's stiff states {stiff_states} must be contiguous")
        self.explicit = [i for i in range(self.nx) if not (
            self.k_stiff is not None and self.k_stiff <= i < self.k_stiff + self.n_stiff)]
        # then the running extremes of the model's plausibility measures (``model.measures``,
        # signed so that each is a maximum), sampled at the step ends
        self.im = self.ig + len(self.explicit)
        self.measure_names = m.measure_names
        self.ns = self.im + len(self.measure_names)
        sym = _Symbols(ca.SX.sym("x", self.nx), ca.SX.sym("z", self.nz), ca.SX.sym("p", len(PARAM_KEYS)),
                       ca.SX.sym("h"))
        # the model's DAE and mismatch as the kernel evaluates them: powers x^y with both operands
        # variable as exp(y ln x) (:func:`cheap_powers`)
        self._dae = cheap_powers(m.dae_function)
        self._mismatch_f = cheap_powers(ca.Function("mismatch", [m.x, m.z, m.p],
                                                    [m.equilibrium_mismatch(m.x, m.z, m.p)]))
        self._step_sx = self._build_step(sym)
        self._chunk = self._build_chunk()
        self._refine = self._build_refine()
        self._check = self._build_check()
        self._touchdown = self._build_touchdown()

    def at_step(self, h: float) -> BatchEngine:
        """This engine with the default step ``h`` [s]: the same kernels (the step is their input)."""
        other = copy.copy(self)
        other.h = float(h)
        return other

    @classmethod
    def for_config(cls, cfg: Config, h: float | None = None) -> BatchEngine:
        """The (cached) engine for ``cfg``'s model structure, with the exact laws.

        The fixed-step kernel needs no smoothness (its stage equations are solved by a bracketed
        Newton iteration), so it integrates the paper's exact piecewise laws, ~10 % faster than the
        smoothed ones; ``smoothing`` settings apply to the IDAS and collocation layers.
        """
        structure = dataclasses.replace(ModelStructure.from_config(cfg), exact=True)
        return _engine(structure, float(h or cfg.batch.step))

    # ------------------------------------------------------------------ kernels
    def _build_step(self, s: _Symbols) -> ca.Function:
        """One IMEX step (x, z, g, p, h) -> (x_next, z_next, work of the actuator over the step [J],
        local error estimate, g_next); without a stiff part, the explicit tableau alone. g is the
        derivative of the explicit part at x (:meth:`mechanics`): the pair's last explicit stage is
        its solution (first same as last), so a step hands the next one its first stage.

        The actuator's work W = int P dt (``model.source_power``, the CE) is a quadrature of the
        stiff state's stage values, so it takes the implicit tableau's weights (those of l_CE;
        stage 0 has weight 0 in the stiffly accurate pair). P_CE = -F_CE v_CE with F_CE from the
        force-velocity law, not from the equilibrium, so a stage equation left unsolved shows up in
        the energy balance (:meth:`_energy_error`).
        """
        m, k = self.model, self.k_stiff
        ode = self._dae(s.x, s.z, s.p)[0]
        # explicit part: the point mass (and the activation, if any); implicit: the stiff state
        # (of z too: a leg whose geometry has an algebraic unknown, the foot model's ankle angle)
        mech = self.mechanics = ca.Function("mech", [s.x, s.z, s.p], [ode[self.explicit]])
        y0 = s.x[self.explicit]
        g0 = ca.SX.sym("g", len(self.explicit))
        zs, gs, ls = [s.z], [g0], [None if k is None else s.x[k:k + self.n_stiff]]
        ys = [y0]
        solve = None if k is None else (self._stage_solver(s) if self.n_stiff == 1 and self.nz == 1
                                        else self._stage_solver_multi(s))
        for i in (1, 2):
            yi = y0 + s.h * sum(_AE[i][j] * gs[j] for j in range(i))
            xi = yi
            if k is not None:
                ns = self.n_stiff  # (the stiff states' derivatives are z[:ns])
                bi = ls[0] + s.h * sum(_AI[i][j] * zs[j][:ns] for j in range(i))
                vi = solve(yi, bi, zs[-1], s.p, s.h)
                li = bi + s.h * _GAMMA * vi[:ns]
                zs.append(vi)
                ls.append(li)
                xi = self._join(yi, li)
            ys.append(yi)
            gs.append(mech(xi, zs[-1], s.p))
        y1 = y0 + s.h * sum(_BE[j] * gs[j] for j in range(3))
        x1, z1 = (self._join(y1, ls[2]), zs[2]) if k is not None else (y1, s.z)
        work = 0
        if m.source_power is not None:
            power = ca.Function("power", [m.x, m.z, m.p], [m.output_expression(m.source_power)])
            if k is not None:
                work = s.h * sum(_AI[2][j] * power(self._join(ys[j], ls[j]), zs[j], s.p) for j in (1, 2))
            else:  # an explicit model (a damped leg): the explicit weights, as its mechanics take
                work = s.h * sum(_BE[j] * power(ys[j], s.z, s.p) for j in range(3))
        # local error estimate of the mechanics: the same stages with the implicit weights (also
        # second order, as sum b c = 1/2 holds for both) give a second solution; their difference
        # is O(h^3) like the local error itself, free since every stage derivative is at hand
        # (an indicator rather than an asymptotic estimate: it can miss the error by ~10x, so it
        # only selects the jumps that step doubling verifies, LOCAL_SCREEN). Entries 0-3 of the
        # explicit part are the point mass (the first four states of every model).
        dy = s.h * sum((_BE[j] - _AI[2][j]) * gs[j] for j in range(3))
        pi = PARAM_KEYS.index
        v_scale = ca.sqrt(s.p[pi("touchdown.speed")] ** 2 + s.p[pi("touchdown.vertical_speed")] ** 2)
        l_scale = 2 * s.p[pi("body.segment_length")]
        local = (ca.fabs(dy[0]) + ca.fabs(dy[1])) / l_scale + (ca.fabs(dy[2]) + ca.fabs(dy[3])) / v_scale
        # (common subexpressions: the model's callables recompute derived constants such as v_max)
        # (y1 is the last explicit stage's y: its derivative there is gs[2], shared by the cse)
        outs = ca.cse([ca.SX(x1), ca.SX(z1), ca.SX(work), ca.SX(local), mech(x1, z1, s.p)])
        return ca.Function("imex_step", [s.x, s.z, g0, s.p, s.h], outs,
                           ["x", "z", "g", "p", "h"], ["xf", "zf", "wf", "ef", "gf"])

    def _join(self, y, l_stiff):
        """The state vector from its explicit part ``y`` and the stiff states' values."""
        k = self.k_stiff
        return ca.vertcat(y[:k], l_stiff, y[k:])

    def _stage_solver_multi(self, s: _Symbols) -> ca.Function:
        """(y, base, z guess, p, h) -> z solving the model's algebraic equations with the stiff
        states at base + h gamma z[:n], for n fibres and one more unknown (the foot model's ankle
        angle beta) on which every fibre's equation depends but no fibre on another's velocity.

        Given beta the fibres are apart: each fibre's velocity by :data:`NEWTON` bracketed Newton
        iterations as for one fibre (its bracket in the force f, reset for each beta). Beta by
        Newton's method on the remaining equation with the fibres' answers eliminated (its slope the
        Schur complement J_bb - sum J_bi J_ib / J_ii), :data:`NEWTON_OUTER` times, each step at most
        :data:`BETA_STEP` rad and inside beta's bounds. The indicators (energy balance, force
        mismatch, step doubling, IDAS) check every solution, as for one fibre."""
        stiff, ns, nz = self.model.stiff, self.n_stiff, self.nz
        if nz != ns + 1:
            raise ValueError(f"the batch kernel's stage solver takes n fibres and one more unknown; the "
                             f"{self.model.name} model has {ns} stiff states and {nz} algebraic unknowns")
        y_b, base, v = ca.SX.sym("y", self.nx - ns), ca.SX.sym("base", ns), ca.SX.sym("v", nz)
        r = self._dae(self._join(y_b, base + s.h * _GAMMA * v[:ns]), v, s.p)[1]
        res = ca.Function("res", [v, y_b, base, s.p, s.h], [r, ca.jacobian(r, v)])
        lo0, hi0 = stiff.bounds(s.p)

        def fibres(vk):  # the fibres' velocities at vk's beta (NEWTON bracketed iterations each)
            lo, hi = [lo0[i] for i in range(ns)], [hi0[i] for i in range(ns)]
            for _ in range(NEWTON):
                rk, dk = res(vk, y_b, base, s.p, s.h)
                fk = stiff.to_bounded(vk, s.p)
                vn = vk - ca.vertcat(*[rk[i] / dk[i, i] for i in range(ns)], 0)
                fn = stiff.to_bounded(vn, s.p)
                for i in range(ns):
                    lo[i] = ca.if_else(rk[i] < 0, ca.fmax(lo[i], fk[i]), lo[i])
                    hi[i] = ca.if_else(rk[i] < 0, hi[i], ca.fmin(hi[i], fk[i]))
                mid = stiff.from_bounded(ca.vertcat(*[0.5 * (lo[i] + hi[i]) for i in range(ns)], vk[ns]), s.p)
                vk = ca.vertcat(*[ca.if_else(ca.logic_and(fn[i] >= lo[i] - 1e-9, fn[i] <= hi[i] + 1e-9),
                                             vn[i], mid[i]) for i in range(ns)], vk[ns])
            return vk

        # beta's equation, the fibres eliminated, falls with beta; near zero load it is almost a step
        # (the moments' split swings from one joint to the other), where Newton alone wanders: a
        # bracket of BETA_STEP on the side its sign points to, Newton inside it, bisection outside
        vk = fibres(v)
        rk, dk = res(vk, y_b, base, s.p, s.h)
        up = rk[ns] > 0
        b_lo = ca.if_else(up, vk[ns], ca.fmax(vk[ns] - BETA_STEP, lo0[ns]))
        b_hi = ca.if_else(up, ca.fmin(vk[ns] + BETA_STEP, hi0[ns]), vk[ns])
        for _ in range(NEWTON_OUTER):
            slope = dk[ns, ns] - sum(dk[ns, i] * dk[i, ns] / dk[i, i] for i in range(ns))
            bn = vk[ns] - rk[ns] / slope
            beta = ca.if_else(ca.logic_and(bn > b_lo, bn < b_hi), bn, 0.5 * (b_lo + b_hi))
            # the fibres follow beta to first order (v_i - J_ib / J_ii d beta), then are solved
            follow = [vk[i] - dk[i, ns] / dk[i, i] * (beta - vk[ns]) for i in range(ns)]
            vk = fibres(ca.vertcat(*follow, beta))
            rk, dk = res(vk, y_b, base, s.p, s.h)
            b_lo = ca.if_else(rk[ns] > 0, ca.fmax(b_lo, vk[ns]), b_lo)
            b_hi = ca.if_else(rk[ns] > 0, b_hi, ca.fmin(b_hi, vk[ns]))
        return ca.Function("stage_solve", [y_b, base, v, s.p, s.h], [vk])

    def _stage_solver(self, s: _Symbols) -> ca.Function:
        """(y, base, z guess, p, h) -> z solving the model's algebraic equation with the stiff state
        at base + h gamma z (the fibre: v_CE with l_CE = base + h gamma v_CE).

        Newton's method in z (quadratic from the warm start of the previous stage), safeguarded
        by a bracket kept in the model's bounded variable f (``model.stiff``: for the fibre the
        force f = f_v(v_CE / v_max) in (-1/G, N + (N - 1)/(7.56 G))): the residual increases with z,
        so each iterate narrows the bracket, and a Newton step that leaves it is replaced by
        bisection in f (mapped back by the exact inverse). Plain Newton diverges where the
        force-velocity curve flattens (thick or stiff tendons, the first step after touch-down).
        """
        stiff = self.model.stiff
        y_b, base, v = ca.SX.sym("y", self.nx - 1), ca.SX.sym("base"), ca.SX.sym("v")
        r = self._dae(self._join(y_b, base + s.h * _GAMMA * v), v, s.p)[1]
        res = ca.Function("res", [v, y_b, base, s.p, s.h], [r, ca.jacobian(r, v)])
        res0 = ca.Function("res0", [v, y_b, base, s.p, s.h], [r])

        def v_of(f):
            return stiff.from_bounded(f, s.p)

        def f_of(vv):
            return stiff.to_bounded(vv, s.p)

        lo, hi = stiff.bounds(s.p)
        vk = v
        for it in range(NEWTON):
            # the slope is refreshed on the first two iterations (every one at NEWTON = 2); any
            # further one is simplified Newton: the residual costs less without its derivative
            if it < 2:
                rk, dk = res(vk, y_b, base, s.p, s.h)
            else:
                rk = res0(vk, y_b, base, s.p, s.h)
            fk = f_of(vk)
            lo = ca.if_else(rk < 0, ca.fmax(lo, fk), lo)
            hi = ca.if_else(rk < 0, hi, ca.fmin(hi, fk))
            vn = vk - rk / dk
            fn = f_of(vn)
            # (a tolerance, so that a converged iterate sitting on a bracket end is kept)
            inside = ca.logic_and(fn >= lo - 1e-9, fn <= hi + 1e-9)
            vk = ca.if_else(inside, vn, v_of(0.5 * (lo + hi)))
        return ca.Function("stage_solve", [y_b, base, v, s.p, s.h], [vk])

    def _mismatch(self, x, z, p):
        """The model's equilibrium mismatch at the end of a step [-] (for the fibre
        |F_CE + F_PE - F_SE| / (F_max + F_SE)).

        The step is stiffly accurate: its end state solves the force equilibrium whenever the
        Newton iteration of the last stage converged. Where it did not (the tendon force pushed
        beyond what the fibres can hold on the eccentric plateau, where dF_CE/dv_CE -> 0), the
        mismatch is O(1) while the energy balance can still look fine.
        """
        return self._mismatch_f(x, z, p)

    def _events(self, x, z, p, floors) -> list:
        """The model's event functions at (x, z), less their floors (``floors``: one symbol per
        event, used only by the events that have a floor setting)."""
        g = self.model.events(x, z, p)
        return [g[i] - floors[i] if e.floor else g[i] for i, e in enumerate(self.model.event_records)]

    def _build_chunk(self) -> ca.Function:
        """(state, p, [h, min_knee]) -> state after CHUNK steps, frozen before any event.

        One step with its event checks is a single compiled SX function; the fold over CHUNK steps
        is MX, so the loop stays a loop (an SX fold would inline every step into one huge graph).
        """
        S, P, C = ca.SX.sym("s", self.ns), ca.SX.sym("p", len(PARAM_KEYS)), ca.SX.sym("c", 1 + self.ne)
        h_max, floors = C[0], C[1:]
        x, z, gx, ext = S[_X:self.iz], S[self.iz:self.ig], S[self.ig:self.im], S[self.im:]
        # Near a singular ending (full knee extension: phi' ~ 1/sqrt(t_e - t)) steps cover at most
        # half the time left to it (linear estimate from the event function's rate), so the
        # kernel closes in on it geometrically instead of stepping across it.
        xdot = self._dae(x, z, P)[0]
        g_now = self.model.events(x, z, P)
        h = h_max
        for i, e in enumerate(self.model.event_records):
            if e.singular:
                rate = ca.jtimes(g_now[i], x, xdot)
                h = ca.if_else(rate < 0, ca.fmin(h, ca.fmax(-0.5 * g_now[i] / rate, 1e-9)), h)
        xn, zn, wn, en, gn = self._step_sx(x, z, gx, P, h)
        rn = self._mismatch(xn, zn, P)
        g = self._events(xn, zn, P, floors)
        loaded = S[_LOADED]
        finite = ca.fabs(ca.sum1(xn) + ca.sum1(zn) + wn) < 1e300  # false for NaN or inf in any entry
        # the first event (in the model's order) that has crossed gives the status
        code = 0
        for i in reversed(range(self.ne)):
            crossed = g[i] <= 0 if i != self.armed else ca.logic_and(loaded > 0, g[i] <= 0)
            code = ca.if_else(crossed, self.model.event_records[i].status.code, code)
        code = ca.if_else(ca.logic_not(finite), Status.NUMERICAL_FAILURE.code, code)
        go_on = ca.logic_and(S[_ACTIVE] > 0, code == 0)
        stop_now = ca.logic_and(S[_ACTIVE] > 0, code > 0)
        g_arm = g[self.armed]
        advanced = ca.vertcat(S[_T] + h, 1, ca.fmax(loaded, g_arm > 0), 0, h, ca.fmax(S[_EPS], g_arm),
                              S[_W] + wn, S[_RES] + h * rn, S[_LE] + en, xn, zn, gn,
                              ca.fmax(ext, self.model.measures(xn, zn, P)))
        frozen = ca.vertcat(S[_T], 0, loaded, ca.if_else(stop_now, code, S[_CODE]),
                            ca.if_else(stop_now, h, S[_H]), S[_EPS], S[_W], S[_RES], S[_LE], x, z, gx, ext)
        # common subexpressions (the stage solver, outputs and events share most of their graph)
        expr = ca.cse(ca.if_else(go_on, advanced, frozen))
        # what depends only on the parameters and the settings (muscle geometry, F_max, v_max, the
        # elastic laws' constants, ...) is computed once per chunk, not in every step: Q = q(p, c)
        expr, q_sym, q_val = ca.extract_parametric(expr, ca.vertcat(P, C))
        Q = ca.vertcat(*q_sym)
        one = ca.Function("advance", [S, P, C, Q], [expr])
        # UNROLL steps per compiled call: each call out of the MX fold has a fixed overhead
        s_k = S
        # (a model with a coupled stage solve is one step per call: its step's C code is large, and
        # gcc's time grows faster than the code)
        unroll = UNROLL if self.nz <= 1 else 1
        for _ in range(unroll):
            s_k = one(s_k, P, C, Q)
        step = ca.Function("advance_n", [S, P, C, Q], [s_k])
        Sm, Pm, Cm = ca.MX.sym("s", self.ns), ca.MX.sym("p", len(PARAM_KEYS)), ca.MX.sym("c", 1 + self.ne)
        Qm = ca.MX.sym("q", Q.numel())
        # a jump that has ended skips its remaining calls (a short-circuit branch, not a computed
        # and discarded one), so a chunk costs only the steps its jumps still take
        body = ca.Function("maybe_advance", [Sm, Pm, Cm, Qm],
                           [ca.if_else(Sm[_ACTIVE] > 0, step(Sm, Pm, Cm, Qm), Sm, True)])
        k = CHUNK // unroll
        derived = ca.Function("derived", [P, C], [ca.vertcat(*q_val)])
        Qc = derived(Pm, Cm)
        chunk = ca.Function("chunk", [Sm, Pm, Cm], [body.fold(k)(Sm, ca.repmat(Pm, 1, k), ca.repmat(Cm, 1, k),
                                                                 ca.repmat(Qc, 1, k))])
        return _compile(chunk)

    def _build_refine(self) -> ca.Function:
        """(state frozen before the event, p, [h, min_knee]) -> outputs at the located event.

        The event lies within one step of the frozen state; its time is found by the Illinois
        variant of regula falsi on the length T of a partial step (REFINE iterations).
        """
        S, P, C = ca.SX.sym("s", self.ns), ca.SX.sym("p", len(PARAM_KEYS)), ca.SX.sym("c", 1 + self.ne)
        x, z, gx, code = S[_X:self.iz], S[self.iz:self.ig], S[self.ig:self.im], S[_CODE]
        codes = [e.status.code for e in self.model.event_records]

        def g_of(T):
            g = self._events(*self._step_sx(x, z, gx, P, T)[:2], P, C[1:])
            out = g[-1]  # the event whose status the jump froze with
            for i in reversed(range(self.ne - 1)):
                out = ca.if_else(code == codes[i], g[i], out)
            return out

        # bracket (lo, hi) with g(lo) > 0 >= g(hi); the step that froze the jump was at most h
        B = ca.SX.sym("bracket", 5)  # lo, hi, g(lo), g(hi), side of the last update
        lo, hi, flo, fhi, side = (B[i] for i in range(5))
        T = hi - fhi * (hi - lo) / (fhi - flo)
        T = ca.fmin(ca.fmax(T, lo + 1e-3 * (hi - lo)), hi - 1e-3 * (hi - lo))
        fT = g_of(T)
        up = fT > 0  # the root is above T
        new = ca.vertcat(
            ca.if_else(up, T, lo), ca.if_else(up, hi, T),
            ca.if_else(up, fT, ca.if_else(side < 0, 0.5 * flo, flo)),
            ca.if_else(up, ca.if_else(side > 0, 0.5 * fhi, fhi), fT),
            ca.if_else(up, 1, -1))
        it = ca.Function("illinois", [B, S, P, C], [new])
        first = ca.Function("bracket0", [S, P, C], [ca.vertcat(g_of(0.0), g_of(S[_H]))])
        finish = self._finish_function()

        Sm, Pm, Cm = ca.MX.sym("s", self.ns), ca.MX.sym("p", len(PARAM_KEYS)), ca.MX.sym("c", 1 + self.ne)
        g0 = first(Sm, Pm, Cm)
        b = ca.vertcat(0, Sm[_H], g0[0], g0[1], 0)
        b = it.fold(REFINE)(b, ca.repmat(Sm, 1, REFINE), ca.repmat(Pm, 1, REFINE), ca.repmat(Cm, 1, REFINE))
        return _compile(ca.Function("refine", [Sm, Pm, Cm], [finish(Sm, Pm, b[1])]))

    def _finish_function(self) -> ca.Function:
        """(frozen state, p, T) -> outputs at the state one partial step T further, then v_Ex and
        the energy error there (:meth:`_energy_error`)."""
        S, P, T = ca.SX.sym("s", self.ns), ca.SX.sym("p", len(PARAM_KEYS)), ca.SX.sym("T")
        xe, ze, we = self._step_sx(S[_X:self.iz], S[self.iz:self.ig], S[self.ig:self.im], P, T)[:3]
        tq = takeoff_quantities(xe, P)
        e0 = takeoff_quantities(self.model.initial(P)[0], P)["energy"]
        out = ca.vertcat(tq["distance"], tq["flight_distance"], tq["x_E"], tq["takeoff_angle_deg"],
                         tq["energy"] / e0, S[_T] + T, tq["takeoff_vx"],
                         self._energy_error(xe, ze, S[_W] + we, P))
        return ca.Function("finish", [S, P, T], [out])

    def _energy_error(self, x, z, w_ce, p):
        """Relative energy-balance error of a trajectory at state (x, z) with actuator work ``w_ce``.

        Exactly, E(t) + U(t) - E(0) - U(0) = W_CE(t): the body's mechanical energy E and the
        elastic energy U stored in the leg (``model.elastic_energy``: tendon and PE, or the
        spring) change only by the work the actuator (the CE) delivers. The fixed-step
        scheme satisfies it only to its truncation error (and not at all where it is unstable or
        where a stage equation has no solution), so the defect, divided by E(0) + U(0), is the
        kernel's per-jump error estimate [-].
        """
        x0, z0 = self.model.initial(p)  # (z0: the touch-down guess; the leg's geometry may read z)
        total = takeoff_quantities(x, p)["energy"] + self.model.elastic_energy(x, z, p)
        total0 = takeoff_quantities(x0, p)["energy"] + self.model.elastic_energy(x0, z0, p)
        return (total - total0 - w_ce) / ca.fmax(ca.fabs(total0), 1e-300)

    def _build_check(self) -> ca.Function:
        """(frozen state, p) -> energy error at the state itself (jumps that did not take off)."""
        S, P = ca.SX.sym("s", self.ns), ca.SX.sym("p", len(PARAM_KEYS))
        return _compile(ca.Function("energy_check", [S, P],
                                    [self._energy_error(S[_X:self.iz], S[self.iz:self.ig], S[_W], P)]))

    # ------------------------------------------------------------------ running
    def initial_states(self, P: np.ndarray) -> np.ndarray:
        """The kernel states at touch-down: the model's initial state, its algebraic unknowns
        solved by a compiled Newton iteration (``_build_touchdown``); a jump whose residual is
        then not within the model rootfinder's tolerance gets the rootfinder's answer instead."""
        n = P.shape[1]
        S = np.zeros((self.ns, n))
        if not n:
            return S
        R = _evaluate(self._touchdown, P)
        X0, Z0 = R[:self.nx], R[self.nx:self.nx + self.nz]
        S[_X:self.iz], S[_ACTIVE] = X0, 1.0
        if self.nz:
            S[self.iz:self.ig] = Z0
            hard = np.nonzero(~(R[-1] <= TOUCHDOWN_TOL))[0]
            if hard.size:
                # an unsolvable touch-down equilibrium (NaN) makes the jump a numerical failure that
                # run_checked hands on; the rootfinder's console warnings would say no more
                guess = np.asarray(_mapped(self.model.initial, hard.size)(P[:, hard])[1])
                S[self.iz:self.ig, hard] = np.asarray(quietly(_mapped_alg(self.model, hard.size), guess,
                                                              X0[:, hard], P[:, hard]))
        # the explicit part's derivative and the measures at touch-down
        S[self.ig:] = R[self.nx + self.nz:-1]
        return S

    def _build_touchdown(self) -> ca.Function:
        """p -> [x0; z0; g0; measures; largest |alg|]: the touch-down state, its algebraic unknowns by
        TOUCHDOWN_NEWTON Newton steps on the model's equation from its guess (compiled; the
        rootfinder the model provides cannot be)."""
        m, P = self.model, ca.SX.sym("p", len(PARAM_KEYS))
        x0, z = m.initial(P)
        if not self.nz:
            return _compile(ca.Function("touchdown", [P], [ca.vertcat(x0, self.mechanics(x0, z, P),
                                                                      m.measures(x0, z, P), 0)]))
        zs = ca.SX.sym("z", self.nz)
        alg = m.dae_function(x0, zs, P)[1]
        res = ca.Function("alg", [zs, P], [alg, ca.jacobian(alg, zs)])
        for _ in range(TOUCHDOWN_NEWTON):
            r, J = res(z, P)
            z = z - ca.solve(J, r)
        r = res(z, P)[0]
        out = ca.vertcat(x0, z, self.mechanics(x0, z, P), m.measures(x0, z, P), ca.mmax(ca.fabs(r)))
        return _compile(ca.Function("touchdown", [P], [out]))

    def run(self, P: np.ndarray, t_max: float, min_knee_angle: float, progress=None,
            h: float | None = None) -> dict:
        """Simulate the jumps whose parameter vectors are the columns of ``P`` with step ``h`` [s]
        (default: the engine's), unchecked: see :func:`run_checked` for results to rely on.

        Returns a dict of arrays: :data:`OUTPUTS` (NaN unless the jump took off), ``status``
        (codes of :data:`STATUS`), ``max_tendon_strain`` (the largest value on the step grid of the
        model's regular take-off event function: the tendon strain; for the spring-mass model the
        leg compression) and the two
        error indicators of every jump: ``energy_error`` (relative energy-balance defect at the
        end), ``force_mismatch`` (time-mean relative force mismatch) and ``local_error`` (sum of
        the mechanics' local error estimates), and ``steps``, the number of full steps before the
        ending (the indicators and step doubling say nothing about a contact of a step or two).
        A take-off backward or landing behind the foot is ``not_long_jump``; a take-off with
        non-finite outputs is ``numerical_failure``. ``progress(done, total)`` is called after every chunk.
        """
        P = np.asarray(P, dtype=float)
        n = P.shape[1]
        h = self.h if h is None else float(h)
        floors = self.model.event_floors(SimpleNamespace(min_knee_angle=min_knee_angle))
        C = np.array([h, *floors])
        S = self.initial_states(P)
        active = np.arange(n)
        while active.size:
            S[:, active] = _evaluate(self._chunk, S[:, active], P[:, active], C)
            still = S[_ACTIVE, active] > 0
            timed_out = S[_T, active] >= t_max - 0.5 * h
            S[_CODE, active[still & timed_out]] = Status.NO_TAKEOFF.code
            S[_ACTIVE, active[still & timed_out]] = 0
            active = active[still & ~timed_out]
            if progress is not None:
                progress(n - active.size, n)
        code = S[_CODE].astype(int)
        out = {k: np.full(n, np.nan) for k in OUTPUTS}
        took = np.nonzero(np.isin(code, TAKEOFF_CODES))[0]
        # the energy defect at the frozen state, for the jumps that did not take off (the others
        # get it at the located take-off, from the refinement)
        error = np.zeros(n)
        rest = np.setdiff1d(np.arange(n), took)
        if rest.size:
            error[rest] = _evaluate(self._check, S[:, rest], P[:, rest]).ravel()
        if took.size:
            R = _evaluate(self._refine, S[:, took], P[:, took], C)
            for i, k in enumerate(OUTPUTS):
                out[k][took] = R[i]
            error[took] = R[len(OUTPUTS) + 1]
            vx, dist = R[len(OUTPUTS)], R[0]
            finite = np.all(np.isfinite(R), axis=0)
            backward = finite & ~((vx > 0) & (dist > 0))  # the shared rule of model.not_long_jump_reason
            # a chunk runs up to CHUNK steps past t_max before the time-out is seen: an ending
            # after t_max is no take-off, as in simulate
            late = finite & (R[OUTPUTS.index("contact_time")] > t_max * (1 + 1e-12))
            code[took[~finite]] = Status.NUMERICAL_FAILURE.code
            code[took[backward]] = Status.NOT_LONG_JUMP.code
            code[took[late]] = Status.NO_TAKEOFF.code
            for k in OUTPUTS:
                out[k][took[~finite | backward | late]] = np.nan
        out["status"] = code
        out["max_tendon_strain"] = S[_EPS].copy()  # on the step grid (up to the step before take-off)
        out["energy_error"] = error
        # time-mean: the first steps after touch-down (a poor warm start) leave a transient
        # mismatch that the L-stable stage damps within steps; a persistent one is a failure
        out["force_mismatch"] = S[_RES] / np.maximum(S[_T], 1e-300)
        out["local_error"] = S[_LE].copy()
        # the extremes of the plausibility measures on the step grid (up to the step before the ending)
        for i, name in enumerate(self.measure_names):
            out["extreme_" + name] = MEASURES[name].sense * S[self.im + i]
        out["steps"] = np.rint(S[_T] / h)  # full steps before the ending (the last one is partial)
        return out


def cheap_powers(f: ca.Function) -> ca.Function:
    """The SX function ``f`` with every power x^y whose exponent is not a constant evaluated as
    exp(y ln x), every other operation as it is.

    Where x > 0 (the elastic laws' x^c2 of a clamped strain, whose base is floored at 1e-200) the
    two agree to rounding; exp and ln cost about two thirds of a general ``pow`` and, which pays
    more, the derivative y x^y / x reuses the value where CasADi's rule for ``pow`` evaluates a
    second power y x^(y - 1). A negative base gives NaN (a ``pow`` could give a real number for an
    integer-valued exponent): the kernel's finiteness check then hands the jump on
    (:func:`run_checked`), so no wrong number can come of it.
    """
    ins = f.sx_in()
    work: dict[int, ca.SX] = {}
    outs = [[ca.SX(0)] * f.nnz_out(k) for k in range(f.n_out())]
    for k in range(f.n_instructions()):
        op, i, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[o[0]] = ins[i[0]].nz[i[1]]
        elif op == ca.OP_OUTPUT:
            outs[o[0]][o[1]] = work[i[0]]
        elif op == ca.OP_CONST:
            work[o[0]] = ca.SX(f.instruction_constant(k))
        elif op == ca.OP_POW:
            work[o[0]] = ca.exp(work[i[1]] * ca.log(work[i[0]]))
        elif len(i) == 2:
            work[o[0]] = ca.SX.binary(op, work[i[0]], work[i[1]])
        elif len(i) == 1:
            work[o[0]] = ca.SX.unary(op, work[i[0]])
        else:  # pragma: no cover - an operation of another arity (a call): keep f as it is
            return f
    res = [ca.SX(f.sparsity_out(k), ca.vertcat(*outs[k]) if outs[k] else ca.SX(0, 1))
           for k in range(f.n_out())]
    return ca.Function(f.name(), ins, res, f.name_in(), f.name_out())


def _evaluate(f: ca.Function, *args: np.ndarray) -> np.ndarray:
    """The first output of ``f`` (one column per jump) mapped over the columns of ``args``, as an
    array (rows, n); a 1-D argument is the same for every jump.

    The arrays are handed to CasADi as buffers (its memory layout is column-major: the transpose
    of a row-major numpy array), not converted element by element: the conversion of numpy arrays
    to and from CasADi matrices costs several microseconds per jump and call, more than the
    compiled steps of a chunk. The jumps go in blocks whose sizes are powers of two (the binary
    digits of n), so that the mapped functions, ~5 ms each to create, are created once for every
    size and not for every number of jumps still in contact.
    """
    n = next(a.shape[1] for a in args if np.ndim(a) == 2)
    ins = [np.ascontiguousarray((np.broadcast_to(np.asarray(a, dtype=float)[:, None], (len(a), n))
                                 if np.ndim(a) == 1 else np.asarray(a, dtype=float)).T) for a in args]
    out = np.empty((n, f.size1_out(0)))
    start = 0
    for bit in reversed(range(max(n.bit_length(), 1))):
        size = 1 << bit
        if not n & size:
            continue
        F = _mapped(f, size)
        buf, run = F.buffer()
        for k, a in enumerate(ins):
            buf.set_arg(k, memoryview(a[start:start + size]))
        buf.set_res(0, memoryview(out[start:start + size]))
        for k in range(1, F.n_out()):  # (the kernels have one output; any other is not wanted)
            buf.set_res(k, memoryview(np.empty(F.nnz_out(k))))
        run()
        start += size
    return out.T


#: Blocks of at most this many jumps run on one thread: starting the threads costs more there.
SERIAL_BLOCK = 8
#: Threads of the CasADi map over the jumps of one kernel call. A Dask worker process sets 1
#: (:mod:`longjump_ocp.studies.scheduler`: the worker processes fill the cores) and clears :func:`_mapped`.
MAP_THREADS = 2


@lru_cache(maxsize=512)  # (a few kernels per engine, at most ~20 block sizes each)
def _mapped(f: ca.Function, n: int) -> ca.Function:
    if n == 1:
        return f
    return f.map(n) if n <= SERIAL_BLOCK or MAP_THREADS == 1 else f.map(n, "thread", MAP_THREADS)


@lru_cache(maxsize=16)
def _mapped_alg(model, n: int) -> ca.Function:
    """Consistent algebraic unknowns at touch-down for n jumps (the model's rootfinder, mapped)."""
    zg, x, p = ca.MX.sym("z", model.nz), ca.MX.sym("x", model.nx), ca.MX.sym("p", len(PARAM_KEYS))
    f = ca.Function("z0", [zg, x, p], [model.consistent_z_function(zg, ca.vertcat(x, p))])
    return f.map(n)


# --------------------------------------------------------------------------- checked runs

# The tolerances below were calibrated against IDAS on ~3000 random designs (the ranges of
# tests/test_batch_checked.py): within a factor ~4 of the defaults no accepted distance was off by
# more than 0.5 %; the paper's Fig. 5 grid passes all checks at 1 ms.
#: Largest accepted relative energy-balance defect of a batch jump (:meth:`BatchEngine._energy_error`).
#: Fig. 5 at the 1 ms step: at most 1.9e-4.
ENERGY_TOL = 2.5e-4
#: Sum of the mechanics' local error estimates over the contact (the step's embedded second
#: solution, :meth:`BatchEngine._build_step`) [-] above which a jump is verified by step doubling
#: (:data:`DOUBLING_TOL`). Fig. 5 at 1 ms: median 3.7e-4, 90 % below 6.5e-4, at most 1.3e-3.
LOCAL_SCREEN = 8e-4
#: Largest accepted difference between the distances at h and 2h, over max(|d|, 1 m), for a
#: jump verified by step doubling: for a second-order scheme the error at h is about a third of it.
DOUBLING_TOL = 3e-3
#: Largest accepted time-mean force mismatch (:meth:`BatchEngine._mismatch`) [-]. The paper's
#: ranges stay below ~1e-3 with the 1 ms step; a persistent O(1) mismatch means the fibre
#: equilibrium was not solved (the energy balance can miss that: stage values that oscillate about
#: the true fibre velocity leak little energy on average).
MISMATCH_TOL = 1e-2
#: Fewest full steps before its ending for a kernel jump to be accepted: a contact shorter than a
#: few steps is one partial step from touch-down, whose error neither the indicators (summed over
#: full steps: zero) nor step doubling (the same partial step at h and 2h) can see; seen: 1 cm legs,
#: a 0.3 ms contact, 0.327 m for IDAS's 0.317 m with every indicator at zero.
MIN_STEPS = 8
#: Step refinements tried, as divisors of the engine's step, before IDAS takes over.
REFINEMENTS = (4, 16)
#: How each jump's numbers were obtained (``method`` codes of :func:`run_checked`).
METHODS = ("batch", "batch_h/4", "batch_h/16", "idas")
#: The box of parameter values in which the indicators' tolerances were calibrated: ``key: (lo, hi)``
#: over :data:`~longjump_ocp.config.PARAM_KEYS`, inclusive. The first twelve keys are the ranges
#: varied jointly in the calibration (~3000 random designs against IDAS; the ``MODERATE`` ranges of
#: tests/test_batch_checked.py: a factor ~4 about the defaults, the paper's ranges for the angle of
#: attack and the speeds); the other keys were held at their defaults there, and their box is a
#: factor ~4 about the default (scale parameters) or a plausible range for fractions and angles, as
#: checked by the whole-range tests. A jump with any parameter outside the box is always verified
#: by step doubling (:func:`run_checked`), whatever its local error screen says.
CALIBRATED: dict[str, tuple[float, float]] = {
    "touchdown.angle_of_attack": (40.0, 85.0),
    "touchdown.speed": (2.0, 13.0),
    "touchdown.vertical_speed": (-1.0, 0.5),
    "body.mass": (20.0, 320.0),
    "muscle.area_ratio": (25.0, 400.0),
    "muscle.fibre_length_ratio": (0.04, 0.6),
    "muscle.tendon_compliance": (0.25, 4.0),
    "elastic.modulus": (4e8, 6e9),
    "muscle.max_stress": (7.5e4, 1.2e6),
    "muscle.eccentric_enhancement": (1.2, 2.6),
    "muscle.pe_area_fraction": (0.0, 0.1),
    "muscle.mass": (1.0, 16.0),
    # held at the defaults in the calibration: a factor ~4 about them
    "body.segment_length": (0.15, 2.4),
    "body.gravity": (2.5, 40.0),
    "muscle.moment_arm": (0.01, 0.16),
    "muscle.length": (0.125, 2.0),
    "muscle.density": (275.0, 4400.0),
    "muscle.max_strain_rate": (3.5, 56.0),
    "muscle.hill_constant": (1.25, 20.0),
    "muscle.pe_slack_length": (1.0, 5.6),
    "muscle.optimal_length_ratio": (0.35, 5.6),
    "muscle.force_length_width": (0.1, 1.6),
    "elastic.exponent": (1.2, 4.0),
    "elastic.tendon_critical_strain": (0.009, 0.14),
    "elastic.pe_critical_strain": (0.025, 0.4),
    "spring_mass.stiffness": (4e3, 6.4e4),
    "touchdown.knee_angle": (140.0, 175.0),
    "activation.preactivation": (0.0, 1.0),
    "activation.excitation": (0.0, 1.0),
    "activation.activation_time": (0.004, 0.06),
    "activation.deactivation_time": (0.0125, 0.2),
    "activation.min_activation": (0.0, 0.1),
}
#: The kernel step [s] of the calibration: with a coarser ``batch.step`` every jump is verified by
#: step doubling.
CALIBRATED_STEP = 1e-3
# a key without a calibrated range (a new model's parameter) is outside the box at every value: its
# jumps are always verified by step doubling until a range is calibrated for it
_BOX_LO = np.array([CALIBRATED.get(k, (math.nan, math.nan))[0] for k in PARAM_KEYS])
_BOX_HI = np.array([CALIBRATED.get(k, (math.nan, math.nan))[1] for k in PARAM_KEYS])
_CALIBRATED_ROWS = [i for i, k in enumerate(PARAM_KEYS) if k in CALIBRATED]


def outside_calibration(P: np.ndarray, rows=None) -> np.ndarray:
    """Per jump (column of ``P``, parameters in the order of :data:`PARAM_KEYS`), whether any
    parameter lies outside the :data:`CALIBRATED` box (NaN counts as outside); ``rows``: only those
    parameters (the keys the model depends on, ``Model.used_keys``, where one without a calibrated
    range counts as outside; default: every calibrated one)."""
    P = np.asarray(P, dtype=float)
    inside = (P >= _BOX_LO[:, None]) & (P <= _BOX_HI[:, None])
    return ~np.all(inside[_CALIBRATED_ROWS if rows is None else list(rows)], axis=0)



def _accepted(out: dict, i: np.ndarray) -> np.ndarray:
    """Which jumps ``i`` of a kernel result pass the indicators: energy defect within
    :data:`ENERGY_TOL`, mean force mismatch within :data:`MISMATCH_TOL`, no non-finite state
    (a NaN fails the comparisons) and at least :data:`MIN_STEPS` full steps."""
    err = np.abs(out["energy_error"][i])
    return ((err <= ENERGY_TOL) & (out["force_mismatch"][i] <= MISMATCH_TOL)
            & (out["steps"][i] >= MIN_STEPS)
            & (out["status"][i] != Status.NUMERICAL_FAILURE.code))


def _verified(eng: BatchEngine, P: np.ndarray, out: dict, h: float, sim, screen) -> np.ndarray:
    """Step doubling for the jumps (columns of ``P``, results ``out`` at step ``h``) whose local
    error sum exceeds ``screen`` (a number, or one per jump): each is run again at 2h and kept
    only if both runs end the same way and their distances agree to :data:`DOUBLING_TOL`. The
    indicators can miss an error that builds up slowly (long contacts, a grazing approach to full
    knee extension); two step sizes cannot agree by accident."""
    ok = np.ones(P.shape[1], dtype=bool)
    need = np.nonzero(~(out["local_error"] <= screen))[0]
    if need.size:
        coarse = eng.run(P[:, need], t_max=sim.t_max, min_knee_angle=sim.min_knee_angle, h=2 * h)
        d, d2 = out["distance"][need], coarse["distance"]
        same = out["status"][need] == coarse["status"]
        close = np.abs(d - d2) <= DOUBLING_TOL * np.maximum(np.abs(d), 1.0)
        ok[need] = same & (close | (np.isnan(d) & np.isnan(d2)))
    return ok


def _kernel_reason(out: dict, j: int, method: str, sim) -> str:
    """One line: why kernel jump ``j`` ended (``sim``: the simulation settings), how, and its indicators."""
    status = STATUS[int(out["status"][j])]
    err, mis, loc = out["energy_error"][j], out["force_mismatch"][j], out["local_error"][j]
    # the kernel's own endings need at most these numbers (it never ends at the eccentric limit)
    text = status.explain(floor=sim.min_knee_angle, t_max=sim.t_max)
    return f"{text} ({method}; energy defect {err:.1e}, force mismatch {mis:.1e}, local error {loc:.1e})"


def _kernel_reasons(out: dict, method: str, sim) -> list[str]:
    """:func:`_kernel_reason` of every jump of ``out`` (each status's text made once)."""
    codes = out["status"].astype(int).tolist()
    texts = {c: STATUS[c].explain(floor=sim.min_knee_angle, t_max=sim.t_max) for c in set(codes)}
    return [f"{texts[c]} ({method}; energy defect {e:.1e}, force mismatch {m:.1e}, local error {le:.1e})"
            for c, e, m, le in zip(codes, out["energy_error"].tolist(), out["force_mismatch"].tolist(),
                                   out["local_error"].tolist(), strict=True)]


def run_checked(cfg: Config, P: np.ndarray, progress=None, checked: bool = True,
                doubling: bool = False) -> dict:
    """Jumps with parameter vectors the columns of ``P``, every reported number under error control.

    The jumps run on the batch engine with ``cfg.batch.step`` h. A jump whose energy-balance
    defect exceeds :data:`ENERGY_TOL`, whose force mismatch exceeds :data:`MISMATCH_TOL`, whose
    state became non-finite, which ended within :data:`MIN_STEPS` full steps, or whose summed
    local error exceeds :data:`LOCAL_SCREEN` and whose distance at 2h differs
    (:data:`DOUBLING_TOL`) is re-run with h/4, then h/16 (there every jump
    is verified by step doubling), then by IDAS (:func:`longjump_ocp.simulate` on ``cfg`` with
    the exact laws and the smaller of ``cfg``'s and the default rtol, atol and event_tol, so its
    numbers are as accurate as the kernel's whatever quick-look tolerances ``cfg`` sets; its
    console warnings are silenced, the status and reason carry them), whose answer is taken: a
    take-off with its numbers, or its own status with its reason (``eccentric_limit``,
    ``integrator_failure``, ...); a jump on which IDAS raises is ``unresolved``. Everything that is
    not a take-off has NaN outputs.

    Returns the dict of :meth:`BatchEngine.run` plus ``method`` (index into :data:`METHODS`: which
    integration the numbers come from) and ``reason`` (a list of one readable line per jump).
    ``checked=False`` returns the unchecked single-step result (for benchmarks), with method
    ``batch`` everywhere.

    Which jumps are verified by step doubling at the engine's step: those whose local error sum
    exceeds :data:`LOCAL_SCREEN`, and every jump with a parameter outside the box
    :data:`CALIBRATED` (per jump, :func:`outside_calibration`; within a factor ~4 of the defaults
    for scale parameters, the paper's ranges for the angle of attack and the speeds), or all of
    them when ``cfg.batch.step`` exceeds :data:`CALIBRATED_STEP`: the indicators are calibrated
    in that box, not bounds. ``doubling=True`` verifies every jump (about 1.5x the time).
    """
    P = np.asarray(P, dtype=float)
    eng = BatchEngine.for_config(cfg)
    sim = cfg.simulation
    out = eng.run(P, t_max=sim.t_max, min_knee_angle=sim.min_knee_angle, progress=progress)
    n = P.shape[1]
    method = np.zeros(n, dtype=int)
    reason = _kernel_reasons(out, "batch", sim)
    out["method"], out["reason"] = method, reason
    if not checked:
        return out
    # outside the calibration box the screen is not trusted: those jumps are always verified
    always = doubling or eng.h > CALIBRATED_STEP * (1 + 1e-9)
    screen = np.where(always | outside_calibration(P, eng.model.used_keys), -np.inf, LOCAL_SCREEN)
    todo = np.nonzero(~(_accepted(out, np.arange(n)) & _verified(eng, P, out, eng.h, sim, screen)))[0]
    for level, div in enumerate(REFINEMENTS, start=1):
        if not todo.size:
            break
        h = eng.h / div
        fine = eng.run(P[:, todo], t_max=sim.t_max, min_knee_angle=sim.min_knee_angle, h=h)
        # a jump that needed a finer step is suspect: it is always verified by step doubling
        ok = _accepted(fine, np.arange(todo.size)) & _verified(eng, P[:, todo], fine, h, sim, -np.inf)
        for k, j in enumerate(todo):
            _copy_jump(out, j, fine, k)
            method[j] = level
            reason[j] = _kernel_reason(fine, k, METHODS[level], sim)
        todo = todo[~ok]
    for j in todo:
        _idas_jump(cfg, P[:, j], out, j)
    return out


def _copy_jump(out: dict, j: int, src: dict, k: int) -> None:
    for key in (*OUTPUTS, "status", "max_tendon_strain", "energy_error", "force_mismatch", "local_error",
                "steps", *(name for name in out if name.startswith("extreme_"))):
        out[key][j] = src[key][k]


def _fallback_config(cfg: Config) -> Config:
    """``cfg`` as the IDAS fallback integrates it: the exact laws (as the kernel) and IDAS's default
    accuracy or tighter (the smaller of ``cfg``'s and the default rtol, atol and event_tol), so a
    loose ``simulation.rtol`` set for quick looks cannot make a fallback less accurate than the
    kernel it replaces."""
    default = Config().simulation
    sim = cfg.simulation
    return cfg.replace(**{"smoothing.exact": True,
                          "simulation.rtol": min(sim.rtol, default.rtol),
                          "simulation.atol": min(sim.atol, default.atol),
                          "simulation.event_tol": min(sim.event_tol, default.event_tol)})


def _idas_jump(cfg: Config, p: np.ndarray, out: dict, j: int) -> None:
    """Jump ``j`` (parameter vector ``p``) integrated by IDAS (at the accuracy of
    :func:`_fallback_config`, console output silenced), its result written into ``out``."""
    from .simulate import simulate  # deferred: simulate imports the results layer

    for key in (*OUTPUTS, *(k for k in out if k.startswith("extreme_"))):
        out[key][j] = np.nan
    out["method"][j] = METHODS.index("idas")
    try:
        res = quietly(simulate, _fallback_config(cfg.with_column(p)))
        s = res.summary
    except Exception as exc:  # noqa: BLE001 - any failure leaves the jump unresolved, with its cause
        out["status"][j] = Status.UNRESOLVED.code
        out["reason"][j] = (f"unresolved: the batch kernel's error checks failed down to "
                            f"h/{REFINEMENTS[-1]}, and IDAS failed ({type(exc).__name__}: "
                            f"{str(exc).strip().splitlines()[0] if str(exc).strip() else 'no message'})")
        return
    if s["status"] == Status.TAKEOFF:
        tq = {"takeoff_vx": s["takeoff_vx"], "distance": s["distance"]}
        why = not_long_jump_reason(tq)
        if why is not None:
            out["status"][j], out["reason"][j] = Status.NOT_LONG_JUMP.code, f"{why} (idas)"
            return
        out["status"][j] = Status(s["ending"]).code
        for key in OUTPUTS:
            out[key][j] = s[key]
        peak = s["max_tendon_strain"]
        out["max_tendon_strain"][j] = np.nan if peak is None else peak
        for name, value in simulation_values(res).items():
            if "extreme_" + name in out:
                out["extreme_" + name][j] = value
        out["reason"][j] = f"{s['reason']} (idas)"
        return
    # IDAS's own status (one vocabulary); anything else is no answer the kernel can vouch for
    known = s["status"] in Status.__members__.values()
    out["status"][j] = Status(s["status"]).code if known else Status.UNRESOLVED.code
    out["reason"][j] = f"{s['reason']} (idas)"


def refuse_smoothing(cfg: Config, what: str) -> None:
    """One-line ConfigError if ``cfg`` sets a ``smoothing`` key other than its default while
    ``smoothing.exact`` is false: ``what`` (a study on the batch kernel) could not honour it, since
    the kernel integrates the exact piecewise laws (:meth:`BatchEngine.for_config`). With
    ``smoothing.exact: true`` the kernel does what the config asks, and the widths have no effect
    anywhere."""
    if cfg.smoothing.exact:
        return
    default = Smoothing()
    for f in dataclasses.fields(Smoothing):
        value = getattr(cfg.smoothing, f.name)
        if value != getattr(default, f.name):
            raise ConfigError(f"smoothing.{f.name} = {value:g}: {what} runs on the batch kernel, which "
                              "integrates the exact piecewise laws (smoothing applies to simulate and "
                              "optimize, IDAS and the collocation); leave smoothing at its defaults or "
                              "set smoothing.exact: true")


@lru_cache(maxsize=8)
def _kernels(structure: ModelStructure) -> BatchEngine:
    """The engine of one model structure, built once: its kernels take the step as an input, so
    every step shares them and their mapped forms (``_mapped``); building them anew for a
    second step (the alpha_opt window at half the step) cost a quarter of a second and a fresh set
    of mapped kernels."""
    return BatchEngine(structure, math.nan)


@lru_cache(maxsize=32)
def _engine(structure: ModelStructure, h: float) -> BatchEngine:
    return _kernels(structure).at_step(h)
