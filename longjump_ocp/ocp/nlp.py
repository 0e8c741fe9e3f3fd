"""The one NLP object of the optimal-control layer: K >= 1 scenarios' collocation transcriptions
stacked into one nonlinear program, built once and passed along.

A single problem is the case K = 1; several scenarios (speeds, athletes) share some decisions
(:mod:`.design`). Each scenario has its own contact phase, a :class:`.Transcription` of the same
model structure with its own model parameter vector, ending and path limits. The stacked vectors
(:class:`StackedLayout`): the shared decisions once at the top of w, then each scenario's own part
of its transcription's w (its own decisions, T_i, controls, states, algebraic unknowns); the
constraints are the scenarios' g_i one after the other. The objective is the weighted mean of the
distances, -sum_i w_i D_i, with the weights (normalised to sum 1) among the NLP parameters::

    p = [p_1; ...; p_K; w_1 .. w_K]        p_i: scenario i's model parameter vector (PARAM_KEYS)

With K = 1 the layout is the transcription's own and the weight is 1, so the NLP is the single
problem's. The KKT matrix of K > 1 is block-arrowhead (a block per scenario, a border of the shared
columns); MUMPS with the QAMD ordering (:data:`LINEAR_SOLVER`) handles it at the cost of the blocks.

An :class:`NLP` is made by :func:`nlp_of` (cached per model structure, decisions, ranges,
endings, mesh, controls and limits) and holds the vectors, the bounds' rules, the guess and unpack
of every scenario, the distance function and its IPOPT solvers (each made once).
"""

from __future__ import annotations

import dataclasses
import os
from functools import lru_cache

import casadi as ca
import numpy as np

from ..config import PARAM_KEYS, Config
from ..console import DEBUG_ENV
from ..model import ModelStructure, build_model, takeoff_quantities
from . import compiled
from .settings import Settings
from .transcription import CONTACT_TIME_RANGE, Mesh, Transcription

#: MUMPS with the QAMD ordering, which detects the quasi-dense rows and columns of the decisions
#: and contact times (each touches every collocation point of its scenarios): measured on
#: configs/design_across_speeds.yaml, the free problem's 19 iterations took 1.5 s against 7 s with
#: the default ordering and 12 s with METIS; on configs/optimal_technique.yaml IPOPT's own work per
#: iteration 8 ms against 14 ms.
LINEAR_SOLVER = {"linear_solver": "mumps", "mumps_pivot_order": 6}
#: IPOPT options of the warm-started free problem: keep the square problem's primal-dual point
#: (bound pushes this small leave it where it is) and start the barrier near its end.
WARM_START = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
              "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-6}
#: IPOPT options of the one free solve tried first with ``Settings.fast_start``, from the simulated
#: guess with the decisions within their whole range. IPOPT's default barrier start (mu_init = 0.1)
#: pushes the start off its nearly feasible trajectory, and IPOPT then wanders (restorations, 150
#: iterations, or the local optimum near alpha0 = 24 deg); started at 1e-3 the barrier keeps the
#: guess and converges in 13-18 iterations on configs/optimal_technique.yaml.
FAST_START = {"mu_init": 1e-3}
#: The solvers an NLP makes: the square problem (cold start), the warm-started free rounds, the
#: one free solve of the fast start.
SOLVERS = ("square", "free", "fast")
#: The plausibility limits that are rows of their own in the NLP (the model writes each,
#: ``Model.limit_row``); the others bound existing path constraints (:func:`bounds_of`).
LIMIT_ROWS = ("mtc_force", "ankle_angle", "achilles_strain", "tendon_strain")


def mesh_of(settings: Settings, intervals: int | None = None) -> Mesh:
    """The collocation mesh of ``settings`` (with ``intervals`` instead of its own, if given)."""
    return Mesh(intervals or settings.intervals, settings.degree, settings.grading, settings.end_grading)


def limit_rows(cfg: Config, structure: ModelStructure, free: tuple[str, ...]) -> tuple:
    """The (name, limit) rows of :data:`LIMIT_ROWS` that ``cfg`` keeps as constraints for a model
    of ``structure`` with the keys ``free`` decided (none with ``plausibility.constrain: false``,
    the limit off, or implied by the other constraints: ``Model.limit_implied``)."""
    pl = cfg.plausibility
    if not pl.constrain:
        return ()
    model = build_model(structure)
    return tuple((k, float(getattr(pl, k))) for k in LIMIT_ROWS
                 if getattr(pl, k) is not None and k in model.measure_expr
                 and (k != "tendon_strain" or k in model.own_limit_rows)
                 and not model.limit_implied(k, cfg, free))


def debugging() -> bool:
    """Whether ``--debug`` is on (IPOPT then prints its iterations)."""
    return os.environ.get(DEBUG_ENV, "") not in ("", "0")


class StackedLayout:
    """Where each scenario's transcription vectors sit in the stacked NLP.

    ``w_of[i]`` indexes scenario i's decision vector w_i (its transcription's layout) in the
    stacked w: its first ``n_shared`` entries are the shared decisions (one copy for all), the rest
    its own part. ``g_of[i]`` indexes its constraint vector g_i in the stacked g. With one scenario
    ``w_of[0]`` and ``g_of[0]`` are the identity.
    """

    def __init__(self, n_shared: int, nws: list[int], ngs: list[int]):
        self.n_shared = n_shared
        shared = np.arange(n_shared)
        self.w_of, self.g_of, nxt, row = [], [], n_shared, 0
        for nw, ng in zip(nws, ngs, strict=True):
            own = np.arange(nxt, nxt + nw - n_shared)
            self.w_of.append(np.concatenate([shared, own]).astype(int))
            self.g_of.append(np.arange(row, row + ng))
            nxt += nw - n_shared
            row += ng
        self.nw, self.ng = nxt, row


class NLP:
    """The stacked collocation NLP of K scenarios (see the module docstring), with its solvers."""

    def __init__(self, structure: ModelStructure, keys: tuple[str, ...], n_shared: int,
                 ranges: tuple, endings: tuple[str, ...], mesh: Mesh, controls: tuple[str, ...] = (),
                 expand: bool = True, limits: tuple = ()):
        self.structure, self.keys, self.n_shared, self.endings = structure, keys, n_shared, endings
        #: everything the NLP's graph depends on: the compiled library's key (:mod:`.compiled`)
        self.structural_key = repr((structure, keys, n_shared, ranges, endings, mesh, controls, expand,
                                    limits))
        self.mesh, self.controls, self.limits = mesh, controls, limits
        by_ending = {e: Transcription(structure, keys, e, mesh, ranges, controls, expand=expand,
                                      limits=limits) for e in dict.fromkeys(endings)}
        self.scenarios = [by_ending[e] for e in endings]  #: each scenario's transcription
        self.K = len(endings)
        first = self.scenarios[0]
        self.model = first.model
        self.layout = StackedLayout(n_shared, [t.layout.nw for t in self.scenarios],
                                    [t.layout.ng for t in self.scenarios])
        lay = self.layout
        #: every scaled decision's index in the stacked w (the shared ones once)
        self.theta = np.unique(np.concatenate([lay.w_of[i][t.layout.w["theta"]]
                                               for i, t in enumerate(self.scenarios)]))
        #: every control value's index in the stacked w
        self.control_index = np.concatenate([lay.w_of[i][t.layout.w["controls"]].ravel()
                                             for i, t in enumerate(self.scenarios)]).astype(int)
        self._by_ending = by_ending
        self._solvers: dict = {}

    #: The symbolic NLP, built on first use (:meth:`_build`): bounds, guesses, unpacking and the
    #: distances are numeric, so a run whose NLP functions come compiled never builds it.
    SYMBOLIC = ("w", "g", "p", "f", "g_function")

    def __getattr__(self, name):  # (called only for attributes not set yet)
        if name in NLP.SYMBOLIC and "_by_ending" in self.__dict__:
            self._build()
            return getattr(self, name)
        raise AttributeError(name)

    def _build(self) -> None:
        nlp = self._graph(expand=True)
        self.w, self.g, self.p, self.f = nlp["x"], nlp["g"], nlp["p"], nlp["f"]
        self.g_function = ca.Function("g", [self.w, self.p], [self.g])

    def _graph(self, expand: bool) -> dict:
        """The NLP ({"x", "f", "g", "p"}); with several scenarios each ending's transcription is
        expanded to scalar operations (SX) once if ``expand``: IPOPT's evaluations then run several
        times faster than on the MX graph, and the scenarios of one ending share the function and
        its derivatives (so building K scenarios costs about one). The C code of the compiled NLP
        is written from the graph without that expansion (whose code is too long to compile)."""
        endings, lay, first = self.endings, self.layout, self.scenarios[0]
        if self.K == 1:  # the transcription's own vectors: the single problem as it is
            W, P = first.w, first.p_nlp
            dists, gs = [first.distance], [first.g]
        else:
            fns = {}
            for e, t in self._by_ending.items():
                fns[e] = ca.Function(f"scenario_{e}", [t.w, t.p_nlp], [t.distance, t.g])
                fns[e] = fns[e].expand() if expand else fns[e]
            W = ca.MX.sym("w", lay.nw)
            P = ca.MX.sym("p", len(PARAM_KEYS), self.K)
            dists, gs = [], []
            for i, e in enumerate(endings):
                d, g = fns[e](W[lay.w_of[i].tolist()], P[:, i])
                dists.append(d)
                gs.append(g)
        weights = ca.MX.sym("weights", self.K)
        D = ca.vertcat(*dists)
        return {"x": W, "f": -ca.dot(weights, D), "g": ca.vertcat(*gs), "p": ca.vertcat(ca.vec(P), weights)}

    # ------------------------------------------------------------------ solvers
    def solver(self, kind: str, settings: Settings, extra: dict | None = None) -> ca.Function:
        """The IPOPT solver ``kind`` (of ``SOLVERS``) with ``settings``' iterations, tolerance
        and Hessian (and the IPOPT options ``extra`` instead of the kind's own), made once per NLP
        and options. With ``--debug`` IPOPT prints its iterations."""
        base = {"print_level": 5 if debugging() else 0, "tol": settings.tol, "max_iter": settings.max_iter,
                "sb": "yes", **LINEAR_SOLVER}
        own = {"square": {}, "free": WARM_START, "fast": FAST_START}[kind]
        options = dict(base, **(own if extra is None else extra))
        if kind != "square":
            options["hessian_approximation"] = settings.hessian
        key = (kind, tuple(sorted(options.items())))
        if key not in self._solvers:
            # from the compiled library of this NLP's structure when the cache has one (nothing
            # built), else on the symbolic NLP, compiled for later runs (:mod:`.compiled`)
            self._solvers[key] = compiled.nlp_solver(
                kind, self.structural_key, lambda: {"x": self.w, "f": self.f, "g": self.g, "p": self.p},
                {"ipopt": options, "print_time": False},
                source=None if self.K == 1 else lambda: self._graph(expand=False))
        return self._solvers[key]

    # ------------------------------------------------------------------ vectors
    def parameters(self, cfgs: list[Config], weights) -> np.ndarray:
        """The NLP parameter p of the scenarios' configs ``cfgs`` and ``weights`` (normalised)."""
        P = np.array([c.vector() for c in cfgs], dtype=float).T  # (n_p, K), column-major vec
        return np.concatenate([P.ravel(order="F"), np.asarray(weights, dtype=float)])

    def stack(self, parts: list[np.ndarray]) -> np.ndarray:
        """The stacked w of each scenario's own w_i (the shared entries taken from each, equal)."""
        w = np.zeros(self.layout.nw)
        for i, part in enumerate(parts):
            w[self.layout.w_of[i]] = part
        return w

    def part(self, w, i: int) -> np.ndarray:
        """Scenario ``i``'s own decision vector w_i of the stacked ``w``."""
        return np.asarray(w).ravel()[self.layout.w_of[i]]

    def decisions(self, w, clip: bool = True) -> list[dict[str, float]]:
        """Each scenario's decisions by key [config units] of the stacked ``w`` (the scaled
        decisions clipped to [0, 1]: IPOPT may end a few 1e-9 outside, bound_relax_factor; the
        decision must be a valid config value even when its bound is the key's own limit)."""
        out = []
        for i, tr in enumerate(self.scenarios):
            s = self.part(w, i)[tr.layout.w["theta"]]
            s = np.clip(s, 0.0, 1.0) if clip else s
            out.append(dict(zip(self.keys, map(float, tr.unscaled(s)), strict=True)))
        return out

    def distances(self, w, p) -> np.ndarray:
        """Each scenario's collocation distance [m] at the stacked ``w``, parameters ``p`` (numeric:
        the take-off state and the model parameters with the decisions in place)."""
        w, p = np.asarray(w, dtype=float).ravel(), np.asarray(p, dtype=float).ravel()
        n = len(PARAM_KEYS)
        out = []
        for i, (tr, theta) in enumerate(zip(self.scenarios, self.decisions(w, clip=False), strict=True)):
            params = p[i * n:(i + 1) * n].copy()
            for k, v in theta.items():
                params[PARAM_KEYS.index(k)] = v
            out.append(float(_takeoff(self.structure)(self.part(w, i)[tr.layout.w["XN"]], params)))
        return np.array(out)

    def unpack(self, w, i: int = 0) -> dict:
        """Scenario ``i``'s trajectory of the stacked ``w`` (:meth:`.Transcription.unpack`)."""
        return self.scenarios[i].unpack(self.part(w, i))


@lru_cache(maxsize=8)
def _takeoff(structure: ModelStructure) -> ca.Function:
    """The jump distance [m] of a take-off state and a model parameter vector (SX, built once)."""
    model = build_model(structure)
    x, p = ca.SX.sym("x", model.nx), ca.SX.sym("p", len(PARAM_KEYS))
    return ca.Function("distance", [x, p], [takeoff_quantities(x, p)["distance"]])


@lru_cache(maxsize=32)
def _nlp(*key) -> NLP:
    return NLP(*key)


def nlp_of(cfg: Config, keys: tuple[str, ...], n_shared: int, ranges: tuple, endings: tuple[str, ...],
           settings: Settings, controls: tuple[str, ...] = (), intervals: int | None = None,
           free: tuple[str, ...] = ()) -> NLP:
    """The NLP of ``cfg``'s model structure (in its force form) for the decision ``keys`` (the
    first ``n_shared`` shared), their ``ranges``, one ending per scenario, the controls and the mesh
    of ``settings`` (``intervals`` instead of its own, if given); the plausibility rows that
    ``cfg`` keeps with the keys ``free`` decided or varied. Built once per distinct key."""
    structure = dataclasses.replace(ModelStructure.from_config(cfg), algebraic="force")
    limits = limit_rows(cfg, structure, (*keys, *controls, *free))
    return _nlp(structure, tuple(keys), n_shared, tuple(ranges), tuple(endings), mesh_of(settings, intervals),
                tuple(controls), settings.expand, limits)


def bounds_of(tr: Transcription, cfg: Config, problem) -> tuple:
    """(lbw, ubw, lbg, ubg) of one scenario's transcription ``tr``: decisions in [0, 1], controls
    in their range, the problem's path limits (those of them the model has), and the algebraic
    unknowns within the model's range (the fibre force within the open range of the force-velocity
    law).

    With ``plausibility.constrain`` (the default) the physiological limits are constraints too:
    the knee angle, the fibre and tendon strains and the muscle force at every collocation point,
    the contact time on T; the tighter of each and the problem's own path limit holds. (The ground
    reaction force is not one: F_G = r F_SE / d is singular at full knee extension; the verdict
    checks it on the IDAS re-simulation.)"""
    min_knee = cfg.simulation.min_knee_angle if problem.min_knee_angle is None else problem.min_knee_angle
    ranges = {"tendon_strain": (0.0, problem.max_tendon_strain), "knee_gap": (0.0, np.inf),
              "force_line_gap": (0.0, np.inf), "ankle_room": (0.0, np.inf),
              "ankle_extension_room": (0.0, np.inf),
              "knee_angle_deg": (min_knee, 180.0),
              "fibre_strain": (problem.min_fibre_strain, problem.max_fibre_strain),
              **{"limit_" + name: (-np.inf, 0.0) for name, _ in tr.limits}}
    T_range = CONTACT_TIME_RANGE
    pl = cfg.plausibility
    if pl.constrain:
        has = tr.model.measure_expr  # (the "tendon_strain" path row is the model's take-off event:
        for name, limit in (("tendon_strain", pl.tendon_strain), ("fibre_strain", pl.fibre_strain)):
            if limit is not None and name in has and not (
                    name == "tendon_strain" and name in tr.model.own_limit_rows):  # (a spring's
                # compression is no tendon strain; the foot's take-off row sums two tendons)
                ranges[name] = (ranges[name][0], min(ranges[name][1], limit))
        if pl.knee_angle is not None:
            ranges["knee_angle_deg"] = (max(min_knee, pl.knee_angle), 180.0)
        if pl.contact_time is not None:
            T_range = (T_range[0], min(T_range[1], pl.contact_time))
    return tr.bounds(ranges, T_range=T_range, control_ranges=[(c.lower, c.upper) for c in problem.controls],
                     z_range=tr.model.algebraic_range(cfg))


def stacked_bounds(nlp: NLP, cfgs: list[Config], problems: list) -> tuple:
    """(lbw, ubw, lbg, ubg) of the stacked NLP: each scenario's :func:`bounds_of` in its place."""
    lay = nlp.layout
    lbw, ubw = np.full(lay.nw, -np.inf), np.full(lay.nw, np.inf)
    lbg, ubg = np.zeros(lay.ng), np.zeros(lay.ng)
    for i, tr in enumerate(nlp.scenarios):
        lo, hi, glo, ghi = bounds_of(tr, cfgs[i], problems[i])
        lbw[lay.w_of[i]], ubw[lay.w_of[i]] = lo, hi
        lbg[lay.g_of[i]], ubg[lay.g_of[i]] = glo, ghi
    return lbw, ubw, lbg, ubg
