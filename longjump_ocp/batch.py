"""Many take-offs at once: a compiled fixed-step kernel built from the same model definition.

The scheme. The point-mass mechanics (x, y, vx, vy) are not stiff, the fibre is: l_CE relaxes against
the tendon with a time constant tau = (dF_CE/dv_CE) / (k_SE + k_PE), down to microseconds for thick
tendons (small R_A), long fibres or the literal PE. So each step is an IMEX Runge-Kutta step, the
stiffly accurate, L-stable pair ARS(2,2,2) of Ascher, Ruuth & Spiteri (1997): explicit for the
mechanics, diagonally implicit for the fibre. Every implicit stage solves the model's own algebraic
equation (force equilibrium) for v_CE with l_CE = base + h gamma v_CE, a scalar monotone equation,
by Newton's method warm-started from the previous stage. Second order, A-stable in the fibre: with
the default 1 ms step the distance agrees with IDAS to ~1e-4 relative (tests and benchmark).

The loop. One step is an SX function, expanded and compiled by CasADi's jit (gcc). A ``fold`` of
``CHUNK`` steps is wrapped in an MX function (so the loop stays a loop, not an inlined graph) and
mapped over jumps. A jump freezes at the last step before an event changes sign; the chunks repeat
from Python only while jumps are still in contact, and only for those jumps. The crossing inside the
last step is then located by bisection on the length of a partial step, in a second compiled
function that also evaluates the take-off quantities.

Every jump comes back with a status code (:data:`STATUS`); only take-offs carry numbers, the rest NaN.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from . import laws
from .compile_cache import _compile, cache_dir  # noqa: F401 - cache_dir: public here before
from .config import PARAM_KEYS, Config
from .model import ModelStructure, build_model, takeoff_quantities

#: Status codes of a batch jump.
STATUS = {0: "in_contact", 1: "tendon_slack", 2: "knee_extension", 3: "hip_on_ground",
          4: "knee_collapse", 5: "numerical_failure", 6: "no_takeoff"}
TAKEOFF_CODES = (1, 2)
#: Output rows of :meth:`BatchEngine.run`.
OUTPUTS = ("distance", "flight_distance", "x_E", "takeoff_angle_deg", "energy_ratio", "contact_time")

CHUNK = 24  # steps per compiled fold: the Python loop runs ~t_contact / (CHUNK h) times
UNROLL = 4  # steps inlined in one compiled call (CHUNK must be a multiple)
NEWTON = 3  # Newton iterations per implicit stage (warm-started; the equation is monotone)
REFINE = 12  # Illinois iterations locating the event inside the last step

_GAMMA = 1 - 1 / math.sqrt(2)
_DELTA = 1 - 1 / (2 * _GAMMA)
# ARS(2,2,2): explicit and implicit tableaux (stage 0 explicit in both; stiffly accurate)
_AE = ((0.0, 0.0, 0.0), (_GAMMA, 0.0, 0.0), (_DELTA, 1 - _DELTA, 0.0))
_BE = (_DELTA, 1 - _DELTA, 0.0)
_AI = ((0.0, 0.0, 0.0), (0.0, _GAMMA, 0.0), (0.0, 1 - _GAMMA, _GAMMA))

# state of a jump inside the kernel: v_CE, t, active, loaded, status code, last step, largest tendon
# strain so far, then the nx differential states (5; 6 with activation dynamics)
_V, _T, _ACTIVE, _LOADED, _CODE, _H, _EPS, _X = 0, 1, 2, 3, 4, 5, 6, 7


@dataclass(frozen=True)
class _Symbols:
    x: ca.SX
    v: ca.SX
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
        self.model = build_model(structure)
        self.nx = self.model.nx
        self.ns = _X + self.nx
        sym = _Symbols(ca.SX.sym("x", self.nx), ca.SX.sym("v"), ca.SX.sym("p", len(PARAM_KEYS)),
                       ca.SX.sym("h"))
        self._step_sx = self._build_step(sym)
        self._chunk = self._build_chunk()
        self._refine = self._build_refine()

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
        """One IMEX step (x, v_CE, p, h) -> (x_next, v_CE_next)."""
        m = self.model
        ode = m.dae_function(s.x, s.v, s.p)[0]
        # explicit part: the point mass (and the activation, if any); implicit: the fibre l_CE
        explicit = [0, 1, 2, 3] + list(range(5, self.nx))
        mech = ca.Function("mech", [s.x, s.p], [ode[explicit]])
        solve = self._stage_solver(s)
        y0, l0 = s.x[explicit], s.x[4]
        vs, gs, ls = [s.v], [mech(s.x, s.p)], [l0]
        for i in (1, 2):
            yi = y0 + s.h * sum(_AE[i][j] * gs[j] for j in range(i))
            bi = l0 + s.h * sum(_AI[i][j] * vs[j] for j in range(i))
            vi = solve(yi, bi, vs[-1], s.p, s.h)
            li = bi + s.h * _GAMMA * vi
            vs.append(vi)
            ls.append(li)
            gs.append(mech(_join(yi, li), s.p))
        y1 = y0 + s.h * sum(_BE[j] * gs[j] for j in range(3))
        return ca.Function("imex_step", [s.x, s.v, s.p, s.h], [_join(y1, ls[2]), vs[2]],
                           ["x", "v", "p", "h"], ["xf", "vf"])

    def _stage_solver(self, s: _Symbols) -> ca.Function:
        """(y, base, v guess, p, h) -> v_CE solving the model's equilibrium with l_CE = base + h gamma v.

        Newton's method in v_CE (quadratic from the warm start of the previous stage), safeguarded
        by a bracket kept in the force variable f = f_v(v_CE / v_max), which is bounded in
        (-1/G, N + (N - 1)/(7.56 G)): the residual increases with v_CE, so each iterate narrows the
        bracket, and a Newton step that leaves it is replaced by bisection in f (mapped back by the
        exact inverse law). Plain Newton diverges where the force-velocity curve flattens (thick or
        stiff tendons, the first step after touch-down).
        """
        m = self.model
        pi = PARAM_KEYS.index
        G, N = s.p[pi("muscle.hill_constant")], s.p[pi("muscle.eccentric_enhancement")]
        v_max = m.geometry_function(s.p)[list(vars(m.geometry)).index("v_max")]
        y_b, base, v = ca.SX.sym("y", self.nx - 1), ca.SX.sym("base"), ca.SX.sym("v")
        r = m.dae_function(_join(y_b, base + s.h * _GAMMA * v), v, s.p)[1]
        res = ca.Function("res", [v, y_b, base, s.p, s.h], [r, ca.jacobian(r, v)])
        res0 = ca.Function("res0", [v, y_b, base, s.p, s.h], [r])

        def v_of(f):
            return v_max * laws.force_velocity_inverse(f, G, N)

        def f_of(vv):
            return laws.force_velocity(vv / v_max, G, N)

        lo, hi = -1 / G + 1e-12, laws.eccentric_limit(G, N) - 1e-12
        vk = v
        for it in range(NEWTON):
            # the slope is refreshed on the first two iterations only (simplified Newton after
            # that): the residual costs half as much without its derivative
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

    def _events(self, x, v, p, min_knee):
        g = self.model.events(x, v, p)
        return g[0], g[1], g[2], g[3] - min_knee

    def _build_chunk(self) -> ca.Function:
        """(state, p, [h, min_knee]) -> state after CHUNK steps, frozen before any event.

        One step with its event checks is a single compiled SX function; the fold over CHUNK steps
        is MX, so the loop stays a loop (an SX fold would inline every step into one huge graph).
        """
        S, P, C = ca.SX.sym("s", self.ns), ca.SX.sym("p", len(PARAM_KEYS)), ca.SX.sym("c", 2)
        h_max, min_knee = C[0], C[1]
        # Near full knee extension phi' ~ 1/sqrt(t_e - t): steps there cover at most half the
        # time left to the extension (linear estimate from the leg's lengthening rate), so the
        # kernel closes in on the singular ending geometrically instead of stepping across it.
        xdot = self.model.dae_function(S[_X:], S[_V], P)[0]
        g_knee = self.model.events(S[_X:], S[_V], P)[1]
        rate = ca.jtimes(g_knee, S[_X:], xdot)
        h = ca.if_else(rate < 0, ca.fmin(h_max, ca.fmax(-0.5 * g_knee / rate, 1e-9)), h_max)
        xn, vn = self._step_sx(S[_X:], S[_V], P, h)
        g0, g1, g2, g3 = self._events(xn, vn, P, min_knee)
        loaded = S[_LOADED]
        finite = ca.fabs(ca.sum1(xn) + vn) < 1e300  # false for NaN or inf in any entry
        slack = ca.logic_and(loaded > 0, g0 <= 0)
        code = ca.if_else(ca.logic_not(finite), 5, ca.if_else(slack, 1, ca.if_else(
            g1 <= 0, 2, ca.if_else(g2 <= 0, 3, ca.if_else(g3 <= 0, 4, 0)))))
        go_on = ca.logic_and(S[_ACTIVE] > 0, code == 0)
        stop_now = ca.logic_and(S[_ACTIVE] > 0, code > 0)
        advanced = ca.vertcat(vn, S[_T] + h, 1, ca.fmax(loaded, g0 > 0), 0, h, ca.fmax(S[_EPS], g0), xn)
        frozen = ca.vertcat(S[_V], S[_T], 0, loaded, ca.if_else(stop_now, code, S[_CODE]),
                            ca.if_else(stop_now, h, S[_H]), S[_EPS], S[_X:])
        one = ca.Function("advance", [S, P, C], [ca.if_else(go_on, advanced, frozen)])
        # UNROLL steps per compiled call: each call out of the MX fold has a fixed overhead
        s_k = S
        for _ in range(UNROLL):
            s_k = one(s_k, P, C)
        step = _compile(ca.Function("advance_n", [S, P, C], [s_k]))
        fold = step.fold(CHUNK // UNROLL)
        Sm, Pm, Cm = ca.MX.sym("s", self.ns), ca.MX.sym("p", len(PARAM_KEYS)), ca.MX.sym("c", 2)
        k = CHUNK // UNROLL
        return ca.Function("chunk", [Sm, Pm, Cm], [fold(Sm, ca.repmat(Pm, 1, k), ca.repmat(Cm, 1, k))])

    def _build_refine(self) -> ca.Function:
        """(state frozen before the event, p, [h, min_knee]) -> outputs at the located event.

        The event lies within one step of the frozen state; its time is found by the Illinois
        variant of regula falsi on the length T of a partial step (REFINE iterations).
        """
        S, P, C = ca.SX.sym("s", self.ns), ca.SX.sym("p", len(PARAM_KEYS)), ca.SX.sym("c", 2)
        x, v, code = S[_X:], S[_V], S[_CODE]

        def g_of(T):
            g = self._events(*self._step_sx(x, v, P, T), P, C[1])
            return ca.if_else(code == 1, g[0], ca.if_else(code == 2, g[1], ca.if_else(code == 3, g[2], g[3])))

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
        it = _compile(ca.Function("illinois", [B, S, P, C], [new]))
        first = _compile(ca.Function("bracket0", [S, P, C], [ca.vertcat(g_of(0.0), g_of(S[_H]))]))
        finish = self._finish_function()

        Sm, Pm, Cm = ca.MX.sym("s", self.ns), ca.MX.sym("p", len(PARAM_KEYS)), ca.MX.sym("c", 2)
        g0 = first(Sm, Pm, Cm)
        b = ca.vertcat(0, Sm[_H], g0[0], g0[1], 0)
        b = it.fold(REFINE)(b, ca.repmat(Sm, 1, REFINE), ca.repmat(Pm, 1, REFINE), ca.repmat(Cm, 1, REFINE))
        return ca.Function("refine", [Sm, Pm, Cm], [finish(Sm, Pm, b[1])])

    def _finish_function(self) -> ca.Function:
        """(frozen state, p, T) -> outputs at the state one partial step T further."""
        S, P, T = ca.SX.sym("s", self.ns), ca.SX.sym("p", len(PARAM_KEYS)), ca.SX.sym("T")
        xe, _ = self._step_sx(S[_X:], S[_V], P, T)
        tq = takeoff_quantities(xe, P)
        e0 = takeoff_quantities(self.model.initial(P)[0], P)["energy"]
        out = ca.vertcat(tq["distance"], tq["flight_distance"], tq["x_E"], tq["takeoff_angle_deg"],
                         tq["energy"] / e0, S[_T] + T)
        return _compile(ca.Function("finish", [S, P, T], [out]))

    # ------------------------------------------------------------------ running
    def initial_states(self, P: np.ndarray) -> np.ndarray:
        n = P.shape[1]
        X0, Z0 = (np.asarray(a) for a in _mapped(self.model.initial, n)(P))
        Z0 = np.asarray(_mapped_alg(self.model, n)(Z0, X0, P))
        S = np.zeros((self.ns, n))
        S[_X:], S[_V], S[_ACTIVE] = X0, Z0, 1.0
        return S

    def run(self, P: np.ndarray, t_max: float, min_knee_angle: float, progress=None) -> dict:
        """Simulate the jumps whose parameter vectors are the columns of ``P``.

        Returns a dict of arrays: :data:`OUTPUTS` (NaN unless the jump took off), ``status``
        (codes of :data:`STATUS`) and ``max_tendon_strain`` (largest on the step grid).
        ``progress(done, total)`` is called after every chunk.
        """
        P = np.asarray(P, dtype=float)
        n = P.shape[1]
        C = np.array([self.h, math.radians(min_knee_angle)])
        S = self.initial_states(P)
        active = np.arange(n)
        while active.size:
            S[:, active] = np.asarray(_mapped(self._chunk, active.size)(S[:, active], P[:, active], C))
            still = S[_ACTIVE, active] > 0
            timed_out = S[_T, active] >= t_max - 0.5 * self.h
            S[_CODE, active[still & timed_out]] = 6
            S[_ACTIVE, active[still & timed_out]] = 0
            active = active[still & ~timed_out]
            if progress is not None:
                progress(n - active.size, n)
        code = S[_CODE].astype(int)
        out = {k: np.full(n, np.nan) for k in OUTPUTS}
        took = np.nonzero(np.isin(code, TAKEOFF_CODES))[0]
        if took.size:
            R = np.asarray(_mapped(self._refine, took.size)(S[:, took], P[:, took], C))
            for i, k in enumerate(OUTPUTS):
                out[k][took] = R[i]
        out["status"] = code
        out["max_tendon_strain"] = S[_EPS].copy()  # on the step grid (up to the step before take-off)
        return out


def _join(y, l_ce):
    """The state vector from its explicit part y (x, y, vx, vy[, a]) and the fibre length."""
    return ca.vertcat(y[:4], l_ce, y[4:])


@lru_cache(maxsize=64)
def _mapped(f: ca.Function, n: int) -> ca.Function:
    return f.map(n, "thread", 2) if n > 1 else f


@lru_cache(maxsize=16)
def _mapped_alg(model, n: int) -> ca.Function:
    """Consistent v_CE at touch-down for n jumps (the model's rootfinder, mapped)."""
    zg, x, p = ca.MX.sym("z"), ca.MX.sym("x", model.nx), ca.MX.sym("p", len(PARAM_KEYS))
    f = ca.Function("z0", [zg, x, p], [model._alg_solver(zg, ca.vertcat(x, p))])
    return f.map(n)


@lru_cache(maxsize=8)
def _engine(structure: ModelStructure, h: float) -> BatchEngine:
    return BatchEngine(structure, h)
