"""Direct collocation of the contact phase: the take-off as a nonlinear program for IPOPT.

The contact phase [0, T] is cut into N intervals whose lengths are fixed fractions of the free
contact time T (time scaling); on each, the states are polynomials of degree d through the
interval start and d Radau points, and the model's DAE (the same CasADi expressions IDAS integrates)
holds at the Radau points. The touch-down state is the model's function of the parameters, so the
decision parameters (angle of attack, knee angle, muscle design: any numeric config key) enter
through it and through the dynamics.

Layout of the decision vector ``w`` (``nθ`` decision parameters, n states: 5, or 6 with activation
dynamics; one algebraic)::

    w[0 : nθ]                       s, the decision parameters scaled to their bounds, order of
                                    ``keys``: θ = lower + (upper - lower) s, s in [0, 1] (IPOPT is
                                    not scale invariant: R_A spans hundreds, R_ℓ tenths)
    w[nθ]                           T, contact time [s]
    then for each interval k = 0 .. N-1, at offset nθ + 1 + k (n + d (n + 1)):
        X_k         (n)             state at the start of interval k (x, y, vx, vy, l_CE)
        for j = 1 .. d:
            X_kj    (n)             state at Radau point j
            Z_kj    (1)             fibre velocity v_CE at Radau point j
    X_N             (n)             state at take-off, last n entries

Layout of the constraint vector ``g``::

    g[0 : n]                        X_0 - x0(p): touch-down state
    per interval k, at offset n + k (d (n + 1 + m) + n):
        for j = 1 .. d:
            collocation (n)         sum_i C_ij X_ki - h_k f(X_kj, Z_kj, p) = 0
            algebraic (1)           force equilibrium at X_kj, Z_kj = 0
            path (m)                path constraints at X_kj (see ``PATH``), bounded
        continuity (n)              X_{k+1} - sum_i D_i X_ki = 0
    g[-1]                           the ending: tendon strain (tendon_slack) or knee extension gap
                                    (knee_extension) at X_N, = 0

The NLP parameter is the full model parameter vector ``p`` (layout ``PARAM_KEYS``); the entries named
in ``keys`` are replaced by θ. So the optimum's sensitivity to any fixed parameter is the NLP's
parametric sensitivity with respect to its parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .config import PARAM_KEYS
from .model import ModelStructure, build_model, takeoff_quantities

NZ = 1  # one algebraic unknown (v_CE, or the fibre force in force form)
#: Path constraints at every collocation point, each bounded [lower, upper] by the problem.
PATH = ("tendon_strain", "knee_gap", "knee_angle_deg", "fibre_strain")
ENDINGS = ("tendon_slack", "knee_extension")
#: The spring-mass model's take-off is the same first event (its spring's compression).
FIRST_EVENT_ENDINGS = ("tendon_slack", "spring_release")
#: In the NLP, full knee extension means 1 - l_leg/(2l) = KNEE_GAP (knee at ~179.5 deg), and the gap
#: stays at least this large along the path. Closer to 180 deg, d = l cos(phi/2) -> 0 makes
#: F_G = r F_SE / d singular, and the collocation polynomial of the last interval can turn that
#: integrable spike into a spurious impulse (seen: 3.5 m "optimum" re-simulating at 1.8 m).
KNEE_GAP = 1e-5


@dataclass(frozen=True)
class Mesh:
    """N intervals, degree d, and the interval fractions (sum 1): finer near touch-down, where the
    force rises from zero in a few milliseconds. ``end_grading`` > 1 also refines the last quarter
    toward take-off, where a knee-extension ending turns singular: graded 4x, the collocation
    distance at 3-5 m/s came within 0.07 % of its re-simulation (0.3 % uniform), but the optimum's
    dependence on parameters turned rough (d alpha_opt / d v0 from re-solved optima 3x off the KKT
    value), so it is off by default."""

    intervals: int = 40
    degree: int = 3
    grading: float = 4.0  # first interval is this many times shorter than the last
    end_grading: float = 1.0  # and the last this many times shorter than the middle ones

    def fractions(self) -> np.ndarray:
        r = self.grading ** (1.0 / max(self.intervals - 1, 1))
        f = r ** np.arange(self.intervals)
        if self.end_grading > 1:
            k = max(self.intervals // 4, 1)  # the last quarter shrinks geometrically to the end
            f[-k:] /= self.end_grading ** (np.arange(1, k + 1) / k)
        return f / f.sum()


class Transcription:
    """The collocation NLP for one model structure, ending, decision keys and mesh."""

    def __init__(self, structure: ModelStructure, keys: tuple[str, ...], ending: str, mesh: Mesh,
                 ranges: tuple[tuple[float, float], ...], controls: tuple[str, ...] = ()):
        if ending not in ENDINGS + FIRST_EVENT_ENDINGS:
            raise ValueError(f"ending {ending!r}: must be one of {ENDINGS + FIRST_EVENT_ENDINGS}")
        self.structure, self.keys, self.ending, self.mesh = structure, tuple(keys), ending, mesh
        self.controls = tuple(controls)  # keys held constant on each interval, free per interval
        self.lower = np.array([r[0] for r in ranges], dtype=float)
        self.span = np.array([r[1] - r[0] for r in ranges], dtype=float)
        self.model = build_model(structure)
        self.nx = self.model.nx  # differential states (5; 6 with activation dynamics)
        self._build()

    # ------------------------------------------------------------------ layout helpers
    @property
    def n_theta(self) -> int:
        return len(self.keys)

    @property
    def control_offset(self) -> int:
        return self.n_theta + 1

    def interval_offset(self, k: int) -> int:
        d = self.mesh.degree
        n_u = len(self.controls) * self.mesh.intervals
        return self.n_theta + 1 + n_u + k * (self.nx + d * (self.nx + NZ))

    def _build(self):
        m, mesh = self.model, self.mesh
        d, N = mesh.degree, mesh.intervals
        tau = ca.collocation_points(d, "radau")
        C, D, _ = ca.collocation_coeff(tau)
        self.tau = np.asarray(tau)
        frac = mesh.fractions()
        self.fractions = frac

        nw = self.interval_offset(N) + self.nx
        W = ca.MX.sym("w", nw)
        p_nlp = ca.MX.sym("p", len(PARAM_KEYS))
        theta = self.lower + self.span * W[: self.n_theta]
        T = W[self.n_theta]
        entries = [p_nlp[i] for i in range(len(PARAM_KEYS))]
        for j, key in enumerate(self.keys):
            entries[PARAM_KEYS.index(key)] = theta[j]
        p = ca.vertcat(*entries)

        # one interval as a Function (mapped over N intervals: a small graph, fast to build)
        Xk = ca.MX.sym("Xk", self.nx)
        Xc = ca.MX.sym("Xc", self.nx, d)
        Zc = ca.MX.sym("Zc", NZ, d)
        hk = ca.MX.sym("h")
        pk = ca.MX.sym("pk", len(PARAM_KEYS))
        dae = m.dae_function.map(d)
        ode, alg = dae(Xc, Zc, ca.repmat(pk, 1, d))
        ev = m.events.map(d)(Xc, Zc, ca.repmat(pk, 1, d))
        colloc = ca.horzcat(Xk, Xc) @ C - hk * ode
        geo_lf = m.geometry_function(pk)[list(vars(m.geometry)).index("l_f")]
        path = ca.vertcat(ev[0, :], ev[1, :], ev[3, :] * 180 / math.pi, (Xc[4, :] - geo_lf) / geo_lf)
        g_int = ca.vertcat(ca.vertcat(colloc, alg, path))  # (self.nx + 1 + 4) x d
        x_end = ca.horzcat(Xk, Xc) @ D
        interval = ca.Function("interval", [Xk, Xc, Zc, hk, pk], [ca.vec(g_int), x_end])

        xs, xcs, zcs = [], [], []
        for k in range(N):
            o = self.interval_offset(k)
            xs.append(W[o: o + self.nx])
            block = ca.reshape(W[o + self.nx: o + self.nx + d * (self.nx + NZ)], self.nx + NZ, d)
            xcs.append(block[:self.nx, :])
            zcs.append(block[self.nx:, :])
        XN = W[nw - self.nx:]
        self.w = W

        x0 = m.initial(p)[0]
        g_parts = [xs[0] - x0]
        n_per = d * (self.nx + NZ + len(PATH))
        for k in range(N):
            pk_entries = [p[i] for i in range(len(PARAM_KEYS))]
            for c, key in enumerate(self.controls):  # this interval's control values
                pk_entries[PARAM_KEYS.index(key)] = W[self.control_offset + k * len(self.controls) + c]
            pk = ca.vertcat(*pk_entries) if self.controls else p
            gk, xe = interval(xs[k], xcs[k], zcs[k], T * frac[k], pk)
            nxt = xs[k + 1] if k + 1 < N else XN
            g_parts += [gk, nxt - xe]
        evN = m.events(XN, 0, p)
        g_parts.append(evN[0] if self.ending in FIRST_EVENT_ENDINGS else evN[1] - KNEE_GAP)
        self.g = ca.vertcat(*g_parts)
        self.n_per_interval = n_per + self.nx

        tq = takeoff_quantities(XN, p)
        self.distance = tq["distance"]
        self.p_nlp, self.theta, self.T, self.XN = p_nlp, theta, T, XN
        self.outputs = ca.Function("takeoff", [self.w, p_nlp],
                                   [tq["distance"], tq["takeoff_angle_deg"], tq["flight_distance"]])

    # ------------------------------------------------------------------ bounds and guesses
    def scaled(self, theta) -> np.ndarray:
        """Decision values in config units -> the NLP's scaled s."""
        return (np.asarray(theta, dtype=float) - self.lower) / self.span

    def unscaled(self, s) -> np.ndarray:
        """The NLP's scaled s -> decision values in config units."""
        return self.lower + self.span * np.asarray(s, dtype=float)

    def bounds(self, path_lo, path_hi, T_range=(0.005, 0.6), control_ranges=()):
        """(lbw, ubw, lbg, ubg): s in [0, 1], each control within its own ``(lower, upper)`` of
        ``control_ranges`` (one pair per control key, in the order of ``controls``), path-constraint
        bounds per ``PATH`` (the knee-gap lower bound is raised to at least KNEE_GAP)."""
        path_lo = np.array(path_lo, dtype=float)
        path_lo[PATH.index("knee_gap")] = max(path_lo[PATH.index("knee_gap")], KNEE_GAP)
        nw, ng = self.w.shape[0], self.g.shape[0]
        lbw, ubw = np.full(nw, -np.inf), np.full(nw, np.inf)
        lbw[: self.n_theta], ubw[: self.n_theta] = 0.0, 1.0
        lbw[self.n_theta], ubw[self.n_theta] = T_range
        if len(control_ranges) != len(self.controls):
            raise ValueError(f"{len(control_ranges)} control ranges for {len(self.controls)} controls")
        n_u = len(self.controls) * self.mesh.intervals
        if n_u:  # interval-major: interval k holds one value per control
            lo, hi = np.array(control_ranges, dtype=float).T
            lbw[self.control_offset: self.control_offset + n_u] = np.tile(lo, self.mesh.intervals)
            ubw[self.control_offset: self.control_offset + n_u] = np.tile(hi, self.mesh.intervals)
        lbg, ubg = np.zeros(ng), np.zeros(ng)
        d = self.mesh.degree
        for k in range(self.mesh.intervals):
            base = self.nx + k * self.n_per_interval
            block = d * (self.nx + NZ + len(PATH))
            rows = np.arange(block).reshape(d, self.nx + NZ + len(PATH))  # column-major vec of g_int
            # vec() stacks columns: collocation point j occupies rows j*(n+1+m) .. (j+1)*(n+1+m)
            for j in range(d):
                r = base + rows[j, self.nx + NZ:]
                lbg[r], ubg[r] = path_lo, path_hi
        # The last Radau point is the take-off state itself: there the path bound that the ending
        # makes an equality (tendon strain >= 0, or knee gap >= KNEE_GAP) would duplicate the
        # terminal constraint; dropping it keeps the active constraints independent (a singular
        # KKT matrix otherwise makes the parametric sensitivities fail).
        per_point = self.nx + NZ + len(PATH)
        last = self.nx + (self.mesh.intervals - 1) * self.n_per_interval + (d - 1) * per_point
        dup = PATH.index("tendon_strain" if self.ending in FIRST_EVENT_ENDINGS else "knee_gap")
        lbg[last + self.nx + NZ + dup] = -np.inf
        return lbw, ubw, lbg, ubg

    def times(self, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Times [s] of the interval starts (N + 1, with T) and of the collocation points (N, d)."""
        starts = np.concatenate([[0.0], np.cumsum(self.fractions)]) * T
        h = self.fractions * T
        return starts, starts[:-1, None] + h[:, None] * self.tau[None, :]

    def guess_from(self, theta, T, series, z, control_values=()) -> np.ndarray:
        """Initial guess from a simulated trajectory (``series`` with t, x, y, vx, vy, l_CE) and the
        algebraic unknown ``z`` on the same times, interpolated onto the collocation times of
        contact time ``T``."""
        starts, tc = self.times(T)
        names = self.model.state_names

        def at(t):
            return [float(np.interp(t, series["t"], series[n])) for n in names]

        parts = [self.scaled(theta), [T], np.tile(np.asarray(control_values, dtype=float),
                                                  self.mesh.intervals) if self.controls else []]
        for k in range(self.mesh.intervals):
            parts.append(at(starts[k]))
            for j in range(self.mesh.degree):
                parts.append(at(tc[k, j]))
                parts.append([float(np.interp(tc[k, j], series["t"], z))])
        parts.append(at(starts[-1]))
        return np.concatenate([np.ravel(p) for p in parts])

    def unpack(self, w: np.ndarray) -> dict:
        """θ, T and the trajectory (times, states, v_CE at interval starts and collocation points)."""
        w = np.asarray(w).ravel()
        d, N = self.mesh.degree, self.mesh.intervals
        theta, T = self.unscaled(w[: self.n_theta]), float(w[self.n_theta])
        starts, tc = self.times(T)
        t, X, Z = [], [], []
        for k in range(N):
            o = self.interval_offset(k)
            t.append(starts[k])
            X.append(w[o: o + self.nx])
            Z.append(np.nan)
            for j in range(d):
                q = o + self.nx + j * (self.nx + NZ)
                t.append(tc[k, j])
                X.append(w[q: q + self.nx])
                Z.append(w[q + self.nx])
        n_u = len(self.controls) * N
        u = w[self.control_offset: self.control_offset + n_u].reshape(N, len(self.controls))
        return {"theta": theta, "T": T, "t": np.array(t), "X": np.array(X).T, "v_CE": np.array(Z),
                "XN": w[-self.nx:], "knots": self.times(T)[0],
                "controls": {key: u[:, c] for c, key in enumerate(self.controls)}}
