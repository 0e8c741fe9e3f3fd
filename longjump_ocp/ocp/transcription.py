"""Direct collocation of the contact phase: the take-off as a nonlinear program for IPOPT.

The contact phase [0, T] is cut into N intervals whose lengths are fixed fractions of the free
contact time T (time scaling); on each, the states are polynomials of degree d through the
interval start and d Radau points, and the model's DAE (the same CasADi expressions IDAS integrates)
holds at the Radau points. The touch-down state is the model's function of the parameters, so the
decision parameters (angle of attack, knee angle, muscle design: any numeric config key) enter
through it and through the dynamics. Everything model-specific comes through the model interface
(:mod:`longjump_ocp.model.base`): its states, its algebraic unknowns (for the two-segment model the
normalised fibre force f_CE = F_CE / (F_max f_L) of its force formulation, bounded and well
conditioned where v_CE is not; the spring-mass model has none), its take-off events (the endings)
and the path constraints of :data:`PATH` that it has.

The NLP's vectors, as :class:`Layout` lays them out (nθ decisions, n_u controls, n_x states: 5 for
the two-segment model, 6 with activation dynamics, 4 for the spring-mass model; n_z algebraic
unknowns; n_path path constraints; this text is :meth:`Layout.describe`, and a test holds the two
equal)::

{layout}

The decisions are scaled to their bounds, θ = lower + (upper - lower) s with s in [0, 1] (IPOPT is
not scale invariant: R_A spans hundreds, R_ℓ tenths). The NLP parameter is the full model parameter
vector ``p`` (layout ``PARAM_KEYS``); the entries named in ``keys`` are replaced by θ, those of the
controls by each interval's value. So the optimum's sensitivity to any fixed parameter is the NLP's
parametric sensitivity with respect to its parameter.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..config import PARAM_KEYS
from ..model import MODELS, ModelStructure, build_model, takeoff_quantities

#: In the NLP, full knee extension means 1 - l_leg/(2l) = KNEE_GAP (knee at ~179.5 deg), and the gap
#: stays at least this large along the path. Closer to 180 deg, d = l cos(phi/2) -> 0 makes
#: F_G = r F_SE / d singular, and the collocation polynomial of the last interval can turn that
#: integrable spike into a spurious impulse (seen: 3.5 m "optimum" re-simulating at 1.8 m).
KNEE_GAP = 1e-5
#: Bounds of the contact time T [s]: a take-off needs a few ms of loading; no contact of this model
#: lasts 0.6 s (at 3 m/s it is under 0.3 s).
CONTACT_TIME_RANGE = (0.005, 0.6)


# --------------------------------------------------------------------------- path constraints

#: Path constraints at the collocation points, each bounded [lower, upper] by the problem; a model
#: gets those of them it has (:func:`path_sources`).
PATH = ("tendon_strain", "knee_gap", "knee_angle_deg", "fibre_strain", "force_line_gap", "ankle_room",
        "ankle_extension_room")
#: Where each path quantity comes from: ("event", name) or ("output", name); "takeoff" stands for
#: the model's regular take-off event (the tendon strain, or a spring's compression), which is
#: positive while the leg is loaded.
PATH_SOURCE = {"tendon_strain": ("event", "takeoff"), "knee_gap": ("event", "knee_extension"),
               "knee_angle_deg": ("output", "knee_angle"), "fibre_strain": ("output", "eps_CE"),
               # the leg with a foot: its contact holds only while these stay positive
               "force_line_gap": ("event", "knee_on_force_line"), "ankle_room": ("event", "ankle_collapse"),
               "ankle_extension_room": ("event", "ankle_extension")}


def path_event(model, name: str) -> str | None:
    """The event of ``model`` that path quantity ``name`` is, or None (an output, or an event the
    model lacks)."""
    kind, source = PATH_SOURCE.get(name, ("limit", None))  # (a plausibility limit's row: no event)
    if kind != "event":
        return None
    source = model.takeoff_events[0] if source == "takeoff" else source
    return source if source in model.event_names else None


def path_sources(model) -> dict[str, object]:
    """{path name: SX expression of (x, z, p)} for the entries of :data:`PATH` that ``model`` has."""
    out = {}
    for name in PATH:
        event, (kind, source) = path_event(model, name), PATH_SOURCE[name]
        if event is not None:
            out[name] = model.event_expression(event)
        elif kind == "output" and source in model.output_names:
            out[name] = model.output_expression(source)
    return out


#: Every take-off event of any registered model (the problem checks ``ending`` against these; the
#: parser, which knows the config, against its model's own).
ALL_ENDINGS = tuple(dict.fromkeys(e.name for cls in MODELS.values() for e in cls.event_records if e.takeoff))


def path_of_event(model, event: str) -> str | None:
    """The path constraint (of :data:`PATH`) that is ``model``'s event ``event``, or None."""
    return next((name for name in PATH if path_event(model, name) == event), None)


# --------------------------------------------------------------------------- the layout

@dataclass(frozen=True)
class Part:
    """A block of ``size`` consecutive entries of an NLP vector, named ``name``."""

    name: str
    size: str  # a key of Layout.sizes
    doc: str


@dataclass(frozen=True)
class Loop:
    """``body`` repeated for ``index`` = first .. first + count - 1 (``count`` a key of Layout.sizes)."""

    index: str
    first: int
    count: str
    body: tuple


#: The decision vector w, in order.
W_SPEC = (
    Part("theta", "n_theta", "s: the decisions scaled to [0, 1], in the order of ``keys``"),
    Part("T", "1", "T: contact time [s]"),
    Loop("k", 0, "N", (Part("controls", "n_u", "U_k: the controls on interval k, order of ``controls``"),)),
    Loop("k", 0, "N", (
        Part("X", "n_x", "X_k: state at the start of interval k (the model's states)"),
        Loop("j", 1, "d", (
            Part("Xc", "n_x", "X_kj: state at Radau point j"),
            Part("Z", "n_z", "Z_kj: algebraic unknowns at Radau point j (the fibre force f_CE)"),
        )),
    )),
    Part("XN", "n_x", "X_N: state at take-off"),
)
#: The constraint vector g, in order.
G_SPEC = (
    Part("initial", "n_x", "X_0 - x0(p): touch-down state, = 0"),
    Loop("k", 0, "N", (
        Loop("j", 1, "d", (
            Part("collocation", "n_x", "sum_i C_ij X_ki - h_k f(X_kj, Z_kj, p), = 0"),
            Part("algebraic", "n_z", "the model's algebraic equations at X_kj, Z_kj, = 0"),
            Part("path", "n_path", "the model's path constraints at X_kj (of ``PATH``), bounded"),
        )),
        Part("continuity", "n_x", "X_{k+1} - sum_i D_i X_ki, = 0 (X_N after the last)"),
    )),
    Part("ending", "1", "the ending's take-off event at X_N (- KNEE_GAP if singular), = 0"),
)


def _walk(spec, visit, loops=()):
    """Call ``visit(part, loops)`` for every part in vector order; ``loops`` holds (index, value)."""
    for item in spec:
        if isinstance(item, Part):
            visit(item, loops)
        else:
            for i in range(item.first, item.first + visit.sizes[item.count]):
                _walk(item.body, visit, loops + ((item.index, i),))


def _describe(spec, indent: str = "    ") -> list[str]:
    lines = []
    for item in spec:
        if isinstance(item, Part):
            lines.append(f"{indent}{item.name:<12} ({item.size}) ".ljust(40) + item.doc)
        else:
            last = f"{item.count}-1" if item.first == 0 else item.count
            lines.append(f"{indent}for {item.index} = {item.first} .. {last}:")
            lines += _describe(item.body, indent + "    ")
    return lines


class _Allocator:
    """Hands out consecutive indices to the parts, in the order ``_walk`` visits them."""

    def __init__(self, sizes: dict[str, int]):
        self.sizes, self.next, self.index = sizes, 0, {}

    def __call__(self, part: Part, loops):
        n = self.sizes[part.size]
        self.index.setdefault(part.name, []).append(np.arange(self.next, self.next + n))
        self.next += n


class Layout:
    """Where every block of the decision vector ``w`` and the constraint vector ``g`` sits: the one
    set of extraction indices that every reader (bounds, guess, unpack, sensitivities) uses.

    ``w[name]`` and ``g[name]`` are integer index arrays shaped (loops..., size): e.g. ``w["Xc"]``
    is (N, d, n_x), ``w["XN"]`` is (n_x,), ``g["path"]`` is (N, d, n_path).
    """

    def __init__(self, n_theta: int, n_u: int, N: int, d: int, n_x: int, n_z: int, n_path: int):
        self.sizes = {"n_theta": n_theta, "n_u": n_u, "N": N, "d": d, "n_x": n_x, "n_z": n_z,
                      "n_path": n_path, "1": 1}
        self.w, self.nw = self._allocate(W_SPEC)
        self.g, self.ng = self._allocate(G_SPEC)

    def _allocate(self, spec) -> tuple[dict[str, np.ndarray], int]:
        alloc = _Allocator(self.sizes)
        _walk(spec, alloc)
        shapes = {}
        for item in spec:  # the loop counts around each part give its leading dimensions
            _shapes(item, (), self.sizes, shapes)
        out = {name: np.concatenate(parts).reshape(*shapes[name], self.sizes_of(spec, name))
               for name, parts in alloc.index.items()}
        for name in _names(spec):  # parts of size 0 (no controls) still have their (empty) indices
            out.setdefault(name, np.zeros((*shapes[name], 0), dtype=int))
        return out, alloc.next

    def sizes_of(self, spec, name: str) -> int:
        return self.sizes[next(p.size for p in _parts(spec) if p.name == name)]

    @staticmethod
    def describe() -> str:
        """The layout of ``w`` and ``g`` as text (in the module docstring)."""
        return "\n".join(["    w (decisions):", *_describe(W_SPEC, "        "),
                          "    g (constraints):", *_describe(G_SPEC, "        ")])


def _parts(spec):
    for item in spec:
        if isinstance(item, Part):
            yield item
        else:
            yield from _parts(item.body)


def _names(spec) -> list[str]:
    return [p.name for p in _parts(spec)]


def _shapes(item, dims, sizes, out):
    if isinstance(item, Part):
        out[item.name] = dims
    else:
        for sub in item.body:
            _shapes(sub, dims + (sizes[item.count],), sizes, out)


__doc__ = __doc__.format(layout=Layout.describe())


# --------------------------------------------------------------------------- the mesh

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


# --------------------------------------------------------------------------- the transcription

class Transcription:
    """The collocation NLP for one model structure, ending, decision keys, controls and mesh."""

    def __init__(self, structure: ModelStructure, keys: tuple[str, ...], ending: str, mesh: Mesh,
                 ranges: tuple[tuple[float, float], ...], controls: tuple[str, ...] = (),
                 expand: bool = True, limits: tuple[tuple[str, float], ...] = ()):
        self.model = build_model(structure)
        self.expand = expand  # each interval's equations evaluated as SX inside the MX graph
        endings = self.model.takeoff_events
        if ending not in endings:
            raise ValueError(f"ending {ending!r}: must be one of {endings}")
        self.structure, self.keys, self.ending, self.mesh = structure, tuple(keys), ending, mesh
        self.controls = tuple(controls)  # keys held constant on each interval, free per interval
        self.lower = np.array([r[0] for r in ranges], dtype=float)
        self.span = np.array([r[1] - r[0] for r in ranges], dtype=float)
        self.nx = self.model.nx  # differential states (5; 6 with activation dynamics)
        self.path_exprs = path_sources(self.model)
        # plausibility limits whose row the model writes itself (``Model.limit_row``: <= 0 inside)
        self.limits = tuple(limits)
        for name, value in self.limits:
            self.path_exprs["limit_" + name] = self.model.limit_row(name, value)
        self.path = tuple(self.path_exprs)  # the model's path constraints (order of PATH), then the limits
        self.layout = Layout(len(self.keys), len(self.controls), mesh.intervals, mesh.degree, self.nx,
                             self.model.nz, len(self.path))
        self.tau = np.asarray(ca.collocation_points(mesh.degree, "radau"))
        self.fractions = mesh.fractions()
        self._built = False

    #: The symbolic parts of the NLP, built on first use (:meth:`_build`): the bounds, guesses and
    #: unpacking are numeric, so a run whose NLP functions come compiled never builds them.
    SYMBOLIC = ("w", "g", "p_nlp", "theta", "T", "XN", "distance", "outputs")

    def __getattr__(self, name):  # (called only for attributes not set yet)
        if name in Transcription.SYMBOLIC and not self.__dict__.get("_built", True):
            self._build()
            return getattr(self, name)
        raise AttributeError(name)

    @property
    def n_theta(self) -> int:
        return len(self.keys)

    def _build(self):
        self._built = True
        m, mesh, lay = self.model, self.mesh, self.layout
        d, N = mesh.degree, mesh.intervals
        C, D, _ = ca.collocation_coeff(ca.collocation_points(d, "radau"))
        frac = self.fractions

        W = ca.MX.sym("w", lay.nw)
        p_nlp = ca.MX.sym("p", len(PARAM_KEYS))

        def at(name, *index):  # the entries of block ``name`` at ``index`` as a column
            return W[lay.w[name][index].ravel().tolist()]

        theta = self.lower + self.span * at("theta")
        T = at("T")
        entries = [p_nlp[i] for i in range(len(PARAM_KEYS))]
        for j, key in enumerate(self.keys):
            entries[PARAM_KEYS.index(key)] = theta[j]
        p = ca.vertcat(*entries)

        # one interval as a Function (mapped over N intervals: a small graph, fast to build)
        Xk = ca.MX.sym("Xk", self.nx)
        Xc = ca.MX.sym("Xc", self.nx, d)
        Zc = ca.MX.sym("Zc", m.nz, d)
        hk = ca.MX.sym("h")
        pk = ca.MX.sym("pk", len(PARAM_KEYS))
        ode, alg = m.dae_function.map(d)(Xc, Zc, ca.repmat(pk, 1, d))
        path_fn = ca.Function("path", [m.x, m.z, m.p], [ca.vertcat(*self.path_exprs.values())])
        path = path_fn.map(d)(Xc, Zc, ca.repmat(pk, 1, d))
        colloc = ca.horzcat(Xk, Xc) @ C - hk * ode
        # the column-major vec of (collocation; algebraic; path) x d is G_SPEC's order per interval
        g_int = ca.vec(ca.vertcat(colloc, alg, path))
        x_end = ca.horzcat(Xk, Xc) @ D
        interval = ca.Function("interval", [Xk, Xc, Zc, hk, pk], [g_int, x_end])
        if self.expand:  # one SX function per interval inside the MX graph: its evaluation and its
            interval = interval.expand()  # derivatives run as SX, the NLP stays quick to build

        XN = at("XN")
        x0 = m.initial(p)[0]
        g_parts = [at("X", 0) - x0]
        for k in range(N):
            pk_entries = [p[i] for i in range(len(PARAM_KEYS))]
            u = at("controls", k)
            for c, key in enumerate(self.controls):  # this interval's control values
                pk_entries[PARAM_KEYS.index(key)] = u[c]
            pk_k = ca.vertcat(*pk_entries) if self.controls else p
            xc = ca.reshape(at("Xc", k), self.nx, d)  # lay.w["Xc"][k] is (d, n_x): column j = point j
            zc = ca.reshape(at("Z", k), m.nz, d)
            gk, xe = interval(at("X", k), xc, zc, T * frac[k], pk_k)
            nxt = at("X", k + 1) if k + 1 < N else XN
            g_parts += [gk, nxt - xe]
        # at the take-off state and the algebraic unknowns of the last Radau point, which is the
        # interval's end (a leg whose geometry has an algebraic unknown, the foot's ankle angle,
        # reads them in its ending)
        z_end = ca.reshape(at("Z", N - 1), m.nz, d)[:, d - 1] if m.nz else ca.DM.zeros(0)
        ending = ca.Function("ending", [m.x, m.z, m.p], [m.event_expression(self.ending)])(XN, z_end, p)
        # a singular ending (full knee extension) is met KNEE_GAP short of the singularity
        g_parts.append(ending - KNEE_GAP if m.event(self.ending).singular else ending)
        self.w, self.g = W, ca.vertcat(*g_parts)
        if self.g.shape[0] != lay.ng:
            raise AssertionError(f"g has {self.g.shape[0]} rows, the layout {lay.ng}")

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

    def bounds(self, path_ranges: dict, T_range=CONTACT_TIME_RANGE, control_ranges=(), z_range=None):
        """(lbw, ubw, lbg, ubg): s in [0, 1], T in ``T_range`` [s], each control within its own
        ``(lower, upper)`` of ``control_ranges`` (one pair per control key, in the order of
        ``controls``), Z within ``z_range`` (None: free), and each path constraint of the model
        within its ``path_ranges[name] = (lower, upper)`` (names of :data:`PATH`; the knee-gap lower
        bound is raised to at least KNEE_GAP)."""
        lay = self.layout
        missing = [name for name in self.path if name not in path_ranges]
        if missing:
            raise ValueError(f"no range for the path constraint {missing[0]!r}")
        path_lo = np.array([path_ranges[name][0] for name in self.path], dtype=float)
        path_hi = np.array([path_ranges[name][1] for name in self.path], dtype=float)
        for i, name in enumerate(self.path):  # a singular event keeps at least KNEE_GAP of room
            event = path_event(self.model, name)
            if event is not None and self.model.event(event).singular:
                path_lo[i] = max(path_lo[i], KNEE_GAP)
        lbw, ubw = np.full(lay.nw, -np.inf), np.full(lay.nw, np.inf)
        lbw[lay.w["theta"]], ubw[lay.w["theta"]] = 0.0, 1.0
        lbw[lay.w["T"]], ubw[lay.w["T"]] = T_range
        if len(control_ranges) != len(self.controls):
            raise ValueError(f"{len(control_ranges)} control ranges for {len(self.controls)} controls")
        if self.controls:  # (N, n_u) indices: each column gets its control's range
            lo, hi = np.array(control_ranges, dtype=float).T
            lbw[lay.w["controls"]], ubw[lay.w["controls"]] = lo, hi
        if z_range is not None:
            lbw[lay.w["Z"]], ubw[lay.w["Z"]] = z_range
        lbg, ubg = np.zeros(lay.ng), np.zeros(lay.ng)
        lbg[lay.g["path"]], ubg[lay.g["path"]] = path_lo, path_hi
        # The last Radau point is the take-off state itself: there the path bound that the ending
        # makes an equality (tendon strain >= 0, or knee gap >= KNEE_GAP) would duplicate the
        # terminal constraint; dropping it keeps the active constraints independent (a singular
        # KKT matrix otherwise makes the parametric sensitivities fail).
        own = path_of_event(self.model, self.ending)
        if own is not None:
            lbg[lay.g["path"][-1, -1, self.path.index(own)]] = -np.inf
        return lbw, ubw, lbg, ubg

    def times(self, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Times [s] of the interval starts (N + 1, with T) and of the collocation points (N, d)."""
        starts = np.concatenate([[0.0], np.cumsum(self.fractions)]) * T
        h = self.fractions * T
        return starts, starts[:-1, None] + h[:, None] * self.tau[None, :]

    def guess_from(self, theta, T, series, z, control_values=()) -> np.ndarray:
        """Initial guess from a simulated trajectory (``series`` with t and the states) and the
        algebraic unknowns ``z`` (nz series) on the same times, interpolated onto the collocation times of
        contact time ``T``; each control at its ``control_values`` entry on every interval."""
        lay = self.layout
        starts, tc = self.times(T)

        def at(t):  # states at the times t (any shape) -> (..., n_x)
            return np.stack([np.interp(t, series["t"], series[n]) for n in self.model.state_names], -1)

        w = np.zeros(lay.nw)
        w[lay.w["theta"]], w[lay.w["T"]] = self.scaled(theta), T
        w[lay.w["controls"]] = np.asarray(control_values, dtype=float)
        w[lay.w["X"]], w[lay.w["XN"]] = at(starts[:-1]), at(starts[-1])
        w[lay.w["Xc"]] = at(tc)
        if self.model.nz:
            w[lay.w["Z"]] = np.stack([np.interp(tc, series["t"], zi) for zi in z], -1)
        return w

    def unpack(self, w: np.ndarray) -> dict:
        """θ, T and the trajectory: times [s], states X (n_x, N (d + 1)) at the interval starts and
        collocation points, each algebraic unknown by the model's name for it (the force form's
        f_CE = F_CE/(F_max f_L); NaN at interval starts),
        the take-off state, the knots and the controls per interval by key."""
        lay = self.layout
        w = np.asarray(w).ravel()
        N, d = self.mesh.intervals, self.mesh.degree
        T = float(w[lay.w["T"]][0])
        starts, tc = self.times(T)
        t = np.concatenate([starts[:-1, None], tc], axis=1).ravel()
        X = np.concatenate([w[lay.w["X"]][:, None, :], w[lay.w["Xc"]]], axis=1).reshape(N * (d + 1), -1)
        Z = {name: np.concatenate([np.full((N, 1), np.nan), w[lay.w["Z"]][..., i]], axis=1).ravel()
             for i, name in enumerate(self.model.algebraic_names)}
        u = w[lay.w["controls"]]
        return {"theta": self.unscaled(w[lay.w["theta"]]), "T": T, "t": t, "X": X.T, **Z,
                "XN": w[lay.w["XN"]], "knots": starts,
                "controls": {key: u[:, c] for c, key in enumerate(self.controls)}}
