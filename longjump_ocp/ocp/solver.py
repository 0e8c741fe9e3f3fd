"""The one solve path: K >= 1 scenarios (a single problem is K = 1, :mod:`.design`) solved by IPOPT
on their one NLP (:mod:`.nlp`), from simulated guesses, with multistart, the global check's starts and
built-in verification.

How a start is solved. IPOPT from a distant guess wanders (the Lagrangian Hessian built from
poor multiplier estimates sends the decision parameters ten degrees at a time into infeasible
regions). So each start is solved in two stages: the *square* problem with the decisions fixed at
the guess (a converged, feasible trajectory and its adjoint multipliers, 3-4 iterations), then the
free problem warm-started from that primal-dual point, with each decision confined to a trust
region around its current value (``Settings.trust_region`` of its range); the region is re-centred
until the optimum falls strictly inside it. With ``Settings.fast_start`` one free solve from the
guess comes first (decisions within their whole range, IPOPT's barrier started at 1e-3,
:data:`FAST_START`); its answer is taken only if IPOPT converged, its distance is not below the
guess's own (IDAS) jump beyond ``verify_tolerance``, and no decision jumped onto a bound that the
distance at the guess falls towards (the sign of the square problem's multiplier of that
decision); otherwise the square problem and the trust region solve the start as before. With
``ending: auto`` the ending is the one the
simulation of the guess took; if that fails the model's other take-off events are tried.

Nothing unconverged is returned as an answer: a start that fails reports IPOPT's status,
iterations and constraint violation, and if no start converges the result has status "failed" and
is sealed (no distance, no decision). Every optimum is re-simulated with IDAS (which also
evaluates it on the exact piecewise laws: an optimum of smoothed laws whose exact distance differs by
more than ``smoothing.tolerance`` is "inexact", its numbers kept), and (``refine_check``) re-solved
on twice the intervals, started from the coarse optimum interpolated onto the finer mesh
(``refine_from``); the differences are reported.

The free rounds use IPOPT's exact Hessian of the Lagrangian unless ``Settings.hessian`` says
``limited-memory``: where the exact one is indefinite on the constraints' null space (the muscle
design problem's flat alpha0-R_A ridge), IPOPT regularises it by up to 1e18 and its steps collapse,
while the quasi-Newton (L-BFGS) Hessian is positive definite by construction. Each phase's time
is in the summary's ``phases`` (see docs/optimisation.md and benchmarks/bench_optimize.py).
"""
from __future__ import annotations

import math
import time

import numpy as np

from .. import arguments as check
from .. import plausibility
from ..arguments import checked
from ..config import PARAM_KEYS, Config
from ..console import Stages
from ..model import NOT_LONG_JUMP, ModelStructure, build_model
from ..results import EXACT_ENTRIES
from ..simulate import simulate, simulate_without_check
from . import global_check
from .design import ScenarioProblem, single
from .nlp import FAST_START, NLP, bounds_of, nlp_of, stacked_bounds
from .problem import Problem
from .settings import Settings
from .solution import (
    Attempt,
    OptimizationResult,
    exact_entries,
    failed_summary,
    inexact_reason,
)
from .transcription import Transcription, path_of_event

#: A decision this close to a bound of its range (scaled to [0, 1]) is on it (the fast solve's
#: bound guard).
ON_BOUND = 1e-6
#: The phases of :func:`optimize` timed in its summary's ``phases`` [s]: building the NLP (and its
#: derivatives), the starting guesses (the batch-engine sweep, the IDAS simulation of each guess and
#: its interpolation), the global check's scan, IPOPT (in total, and of that the time in the NLP's
#: function evaluations), the IDAS re-simulation of the optimum and the 2N refinement check.
PHASES = ("build", "guess", "global_scan", "ipopt", "ipopt_functions", "resimulation", "refinement")
#: IPOPT's timers of the NLP's function evaluations (CasADi's ``solver.stats()``).
FUNCTION_TIMERS = ("t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g",
                   "t_wall_nlp_hess_l")

nlp_bounds = bounds_of  #: (lbw, ubw, lbg, ubg) of one scenario's transcription (:func:`.nlp.bounds_of`)


class Phases(dict):
    """Seconds by phase (of :data:`PHASES`) and IPOPT's counts, accumulated over a run."""

    def __init__(self):
        super().__init__({name: 0.0 for name in PHASES}, ipopt_calls=0)

    def ipopt(self, stats: dict, seconds: float) -> None:
        """Add one IPOPT call of ``seconds`` (wall) and its function timers (``solver.stats()``)."""
        self["ipopt"] += seconds
        self["ipopt_functions"] += sum(float(stats.get(k, 0.0)) for k in FUNCTION_TIMERS)
        self["ipopt_calls"] += 1


def violation(g, lbg, ubg) -> float:
    """Largest violation of lbg <= g <= ubg (0 when feasible)."""
    g = np.asarray(g).ravel()
    return float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))


class Run:
    """What one optimisation solves, derived once from its config and passed along (never from the
    config again): the design (K >= 1 scenarios), each scenario's config and problem, the weights,
    the decisions' order and ranges, the model's endings, and the NLPs and bounds built so far."""

    def __init__(self, cfg: Config, design: ScenarioProblem):
        self.cfg, self.design, self.settings = cfg, design, design.settings
        self.K = len(design.scenarios)
        self.cfgs = [design.config_of(cfg, i) for i in range(self.K)]
        self.problems = [design.problem_of(i) for i in range(self.K)]
        self.weights = design.weights
        self.keys = design.keys
        self.endings = build_model(ModelStructure.from_config(cfg)).takeoff_events
        by_key = {d.key: d for d in design.problem.decisions}
        self.ranges = tuple((by_key[k].lower, by_key[k].upper) for k in self.keys)
        #: the keys the scenarios set (a plausibility row implied for one value may not be for another)
        self.varied = tuple(dict.fromkeys(k for sc in design.scenarios for k, _ in sc.values))
        self._bounds: dict = {}

    @classmethod
    def of(cls, cfg: Config, problem: Problem | ScenarioProblem) -> Run:
        return cls(cfg, problem if isinstance(problem, ScenarioProblem) else single(problem))

    def nlp(self, endings, intervals: int | None = None) -> NLP:
        """The NLP with one ending per scenario on a mesh of ``intervals`` (default: the settings')."""
        return nlp_of(self.cfg, self.keys, len(self.design.shared), self.ranges, tuple(endings),
                      self.settings, self.design.problem.control_keys, intervals, self.varied)

    def bounds(self, nlp: NLP) -> tuple:
        """(lbw, ubw, lbg, ubg) of ``nlp`` for this run's scenarios (computed once per NLP)."""
        key = (nlp.endings, nlp.mesh)
        if key not in self._bounds:
            self._bounds[key] = stacked_bounds(nlp, self.cfgs, self.problems)
        return self._bounds[key]

    def parameters(self, nlp: NLP) -> np.ndarray:
        return nlp.parameters(self.cfgs, self.weights)

    def theta(self, guess: dict, i: int) -> np.ndarray:
        """Scenario ``i``'s decision values [config units] of a start ``guess`` ({"shared", "own"})."""
        values = {**guess["shared"], **guess["own"][i]}
        return np.array([values[k] for k in self.keys], dtype=float)

    def guess_of(self, decisions: list[dict]) -> dict:
        """A start ({"shared", "own"}) at each scenario's ``decisions``."""
        shared = self.design.shared
        return {"shared": {k: decisions[0][k] for k in shared},
                "own": [{k: d[k] for k in self.design.own} for d in decisions]}


def fast_solver(nlp: NLP, settings: Settings):
    """The IPOPT solver of :func:`solve_start`'s one free solve (options :data:`FAST_START`)."""
    return nlp.solver("fast", settings, FAST_START)


def problem_solvers(cfg: Config, problem: Problem, ending: str, intervals: int | None = None):
    """(transcription, square-problem solver, warm-start solver) of a single ``problem``'s NLP for one
    ending and a mesh of ``intervals`` (default: the settings'). The solvers' parameter is the model
    parameter vector followed by the weight 1 (:mod:`.nlp`)."""
    nlp = Run.of(cfg, problem).nlp((ending,), intervals)
    return nlp.scenarios[0], nlp.solver("square", problem.settings), nlp.solver("free", problem.settings)


def _failed(guess, endings, why, iters, g, lbg, ubg, t0) -> Attempt:
    viol = math.nan if g is None else violation(g, lbg, ubg)
    return Attempt(guess, list(endings), False, why, iters, viol, time.perf_counter() - t0)


def _series_of(tr: Transcription, w) -> tuple[dict, list, float]:
    """A collocation solution ``w`` of ``tr`` as a trajectory (series with t and the states, the
    algebraic unknowns on the same times, T), for :meth:`Transcription.guess_from` on another mesh."""
    sol = tr.unpack(w)
    keep = np.isfinite(sol[tr.model.algebraic_names[0]]) if tr.model.nz else np.ones(len(sol["t"]), bool)
    t = np.append(sol["t"][keep], sol["T"])
    X = np.concatenate([sol["X"][:, keep], np.asarray(sol["XN"])[:, None]], axis=1)
    series = {"t": t, **{n: X[i] for i, n in enumerate(tr.model.state_names)}}
    z = [np.append(sol[n][keep], sol[n][keep][-1]) for n in tr.model.algebraic_names]
    return series, z, sol["T"]


def round_bounds(lbw, ubw, th, sk, radius, r):
    """(lower, upper bounds on w, warm-start bound multipliers) of one trust-region round: the scaled
    decisions ``th`` confined to ``sk`` +- ``radius`` within [0, 1], their multipliers from the
    previous solution ``r`` reset (their bounds moved)."""
    b_lo, b_hi = lbw.copy(), ubw.copy()
    b_lo[th], b_hi[th] = np.maximum(0.0, sk - radius), np.minimum(1.0, sk + radius)
    lam_x = np.asarray(r["lam_x"]).ravel().copy()
    lam_x[th] = 0.0
    return b_lo, b_hi, lam_x


def _starting_point(run: Run, guess: dict, endings, intervals, start: Attempt | None, t0: float, ph):
    """(endings, NLP, w0, each scenario's guess simulation or None) of a start; or an Attempt that
    failed (a guess that does not take off)."""
    sims = [None] * run.K
    if start is None:  # (a starting trajectory: the optimum's own re-simulation is checked)
        chosen = []
        for i in range(run.K):
            sim = simulate_without_check(run.cfgs[i].replace(**dict(zip(run.keys, run.theta(guess, i),
                                                                         strict=True))))
            # a guess that leaves the ground, even backward, has the trajectory a warm start needs
            # (whether the optimum is a long jump is decided by its re-simulation in optimize)
            if not (sim.ok or sim.status == NOT_LONG_JUMP):
                where = f"scenario {run.design.names[i]!r}: " if run.K > 1 else ""
                return _failed(guess, endings or ["-"] * run.K, f"{where}guess does not take off: "
                               f"{sim.reason}", 0, None, None, None, t0)
            own = run.problems[i].ending
            chosen.append(endings[i] if endings else (sim.ending if own == "auto" else own))
            sims[i] = sim
        endings = chosen
    else:
        endings = list(endings or start.endings)
    ph["guess"] += time.perf_counter() - t0
    t1 = time.perf_counter()
    nlp = run.nlp(endings, intervals)
    ph["build"] += time.perf_counter() - t1
    t1 = time.perf_counter()
    u0 = [c.guess for c in run.design.problem.controls]
    parts = []
    for i, tr in enumerate(nlp.scenarios):
        theta = run.theta(guess, i)
        if start is None:
            sim = sims[i]
            parts.append(tr.guess_from(theta, sim.summary["contact_time"], sim.series,
                                       tr.model.algebraic_series(sim.series, run.cfgs[i]), u0))
            continue
        coarse = run.nlp(start.endings, start.intervals)
        series, z, T = _series_of(coarse.scenarios[i], coarse.part(start.w, i))
        w0 = tr.guess_from(theta, T, series, z, u0)
        if tr.controls:  # each fine interval takes the control of the coarse one it lies in
            knots = tr.times(T)[0]
            mid = 0.5 * (knots[:-1] + knots[1:])
            k = np.clip(np.searchsorted(np.asarray(start.scenario_knots[i]), mid) - 1, 0, start.intervals - 1)
            cu = coarse.unpack(start.w, i)["controls"]
            w0[tr.layout.w["controls"]] = np.stack([cu[key][k] for key in tr.controls], -1)
        parts.append(w0)
    ph["guess"] += time.perf_counter() - t1
    return endings, nlp, nlp.stack(parts), sims


def solve_start(run: Run, guess: dict, endings=None, intervals: int | None = None, log=None,
                phases: Phases | None = None, start: Attempt | None = None) -> Attempt:
    """Solve the problem of ``run`` from one ``guess`` ({"shared": {...}, "own": [{...} per
    scenario]}) with one ending per scenario (None: each scenario's own, or the one its guess's
    simulation takes).

    ``log(message)``, if given, is told about every trust-region round; ``phases``, if given,
    accumulates the time of each phase (``Phases``). ``start``, a converged solution of the
    same problem and endings on another mesh (the refinement check's coarse optimum), gives the
    starting trajectory instead of an IDAS simulation of the guess, interpolated onto this mesh.
    With ``Settings.fast_start`` (and no ``start``) one free solve from the guess comes first, taken
    only if it passes the checks of ``_fast_rejected`` and ``_bound_rejected``; otherwise
    the square problem and the trust region solve the start as without it."""
    t0 = time.perf_counter()
    ph = Phases() if phases is None else phases
    s = run.settings
    point = _starting_point(run, guess, endings, intervals, start, t0, ph)
    if isinstance(point, Attempt):
        return point
    endings, nlp, w0, sims = point
    lbw, ubw, lbg, ubg = run.bounds(nlp)
    p = run.parameters(nlp)
    th, ctrl = nlp.theta, nlp.control_index
    iters = 0
    s0 = w0[th].copy()  # decisions live in [0, 1] inside the NLP
    fixed_lo, fixed_hi = lbw.copy(), ubw.copy()
    fixed_lo[th] = fixed_hi[th] = s0
    fixed_lo[ctrl] = fixed_hi[ctrl] = w0[ctrl]  # the square problem fixes the controls too
    t1 = time.perf_counter()  # (the NLP's graph and its solvers: built, or loaded compiled)
    cold, warm = nlp.solver("square", s), nlp.solver("free", s)
    ph["build"] += time.perf_counter() - t1

    def call(solver, **kw):
        t1 = time.perf_counter()
        out = solver(lbg=lbg, ubg=ubg, p=p, **kw)
        stats = solver.stats()
        ph.ipopt(stats, time.perf_counter() - t1)
        return out, stats

    def done(r, st) -> Attempt:
        return _answer(run, nlp, guess, endings, r, st, lbg, ubg, p, iters, t0)

    square = None
    if s.fast_start and start is None:
        # the reference the optimum must not fall below: the guesses' own (IDAS) jumps
        jumps = [sim.summary.get("distance") if sim.ok else None for sim in sims]
        ref = None if None in jumps else float(np.dot(run.weights, jumps))
        t1 = time.perf_counter()
        one = fast_solver(nlp, s)
        ph["build"] += time.perf_counter() - t1
        r, st = call(one, x0=w0, lbx=lbw, ubx=ubw)
        iters += st["iter_count"]
        new = np.asarray(r["x"]).ravel()[th]
        why = _fast_rejected(st, -float(r["f"]), ref, s.verify_tolerance)
        if why is None and (landed := _new_bounds(s0, new)).any():
            # a decision that jumped onto a bound: the trust-region walk leaves the guess uphill,
            # so the distance at the guess must rise towards that bound (the sign of the square
            # problem's multiplier of the decision: d distance / d s at the guess, the trajectory
            # kept feasible); the square problem is the fallback's first step anyway
            square = call(cold, x0=w0, lbx=fixed_lo, ubx=fixed_hi)
            iters += square[1]["iter_count"]
            why = _bound_rejected(square, th, new, landed)
        if why is None:
            if log is not None:
                log(f"one solve: {st['return_status']}, {st['iter_count']} iterations, decision "
                    f"{np.round(nlp.scenarios[0].unscaled(new[:len(run.keys)]), 4)}, distance "
                    f"{-float(r['f']):.5f} m, violation {violation(r['g'], lbg, ubg):.1e}")
            return done(r, st)
        if log is not None:
            log(f"one solve not taken ({why}): the square problem and the trust region instead")
    if square is None:
        square = call(cold, x0=w0, lbx=fixed_lo, ubx=fixed_hi)
        iters += square[1]["iter_count"]
    r, st = square
    if not st["success"]:
        return _failed(guess, endings, f"square problem: {st['return_status']}", iters, r["g"], lbg, ubg, t0)
    sk, radius = s0.copy(), s.trust_region
    for round_ in range(1, s.trust_region_rounds + 1):
        b_lo, b_hi, lam_x = round_bounds(lbw, ubw, th, sk, radius, r)
        tlo, thi = b_lo[th], b_hi[th]
        trial, st = call(warm, x0=r["x"], lam_x0=lam_x, lam_g0=r["lam_g"], lbx=b_lo, ubx=b_hi)
        iters += st["iter_count"]
        if not st["success"] and st["return_status"] == "Error_In_Step_Computation":
            # the warm start's barrier (mu 1e-6, pushes 1e-9) can leave IPOPT no usable step;
            # the same round from the same point with the cold start's barrier often has one
            trial, st = call(cold, x0=r["x"], lbx=b_lo, ubx=b_hi)
            iters += st["iter_count"]
        where = f"round {round_}"
        if not st["success"]:
            # a failed round shrinks the region and retries from the last converged point
            smaller = radius / s.trust_region_shrink
            if log is not None:
                log(f"{where}: {st['return_status']}; trust radius {radius:g} -> {smaller:g}")
            radius = smaller
            if radius < s.trust_region_min:
                return _failed(guess, endings, st["return_status"], iters, trial["g"], lbg, ubg, t0)
            continue
        r = trial
        new = np.asarray(r["x"]).ravel()[th]
        if log is not None:
            what = "weighted distance" if run.K > 1 else (
                f"decision {np.round(nlp.scenarios[0].unscaled(new), 4)}, distance")
            log(f"{where}: {st['return_status']}, {st['iter_count']} iterations, {what} "
                f"{-float(r['f']):.5f} m, violation {violation(r['g'], lbg, ubg):.1e}")
        edge = s.trust_region_edge
        on_region = ((np.abs(new - tlo) < edge) & (tlo > 0)) | ((np.abs(new - thi) < edge) & (thi < 1))
        sk = new
        if not np.any(on_region):
            break
        radius = min(2 * radius, s.trust_region)  # a good round earns back the full radius
    else:
        return _failed(guess, endings, f"trust region did not settle in {s.trust_region_rounds} rounds",
                       iters, r["g"], lbg, ubg, t0)
    return done(r, st)


def _fast_rejected(st: dict, distance: float, ref: float | None, tolerance: float) -> str | None:
    """Why the one free solve is not an answer (None: it may be): IPOPT did not converge, there is
    no guess distance to hold it to, or its distance is below the guess's (beyond ``tolerance``,
    relative: collocation against IDAS), i.e. it climbed into another basin or not at all."""
    if not st["success"]:
        return f"IPOPT: {st['return_status']}"
    if ref is None or not math.isfinite(ref):
        return "the guess has no forward distance to compare with"
    if distance < ref - tolerance * abs(ref):
        return f"distance {distance:.5f} m below the guess's {ref:.5f} m"
    return None


def _new_bounds(s0, new) -> np.ndarray:
    """Which decisions (scaled to [0, 1]) ended on a bound of their range that the guess was not on:
    -1 on the lower, +1 on the upper, 0 elsewhere."""
    s0, new = np.asarray(s0), np.asarray(new)
    lo = (new < ON_BOUND) & (s0 >= ON_BOUND)
    hi = (new > 1 - ON_BOUND) & (s0 <= 1 - ON_BOUND)
    return hi.astype(int) - lo.astype(int)


def _bound_rejected(square, th, new, landed) -> str | None:
    """Why a one-solve optimum with decisions on new bounds (``landed``) is not an answer: the square
    problem failed, or at the guess the distance falls towards such a bound (the multiplier of the
    fixed decision, d distance / d s, has the other sign)."""
    r, st = square
    if not st["success"]:
        return f"square problem: {st['return_status']}"
    slope = np.asarray(r["lam_x"]).ravel()[th]
    wrong = (landed != 0) & (np.sign(slope) != landed)
    if np.any(wrong):
        return f"decision {int(np.flatnonzero(wrong)[0])} jumped to the bound the distance falls towards"
    return None


def _answer(run: Run, nlp: NLP, guess, endings, r, st, lbg, ubg, p, iters, t0) -> Attempt:
    """The converged solution ``r`` (IPOPT's result) as an Attempt: each scenario's decisions,
    collocation distance, contact time, controls and knots."""
    w = np.asarray(r["x"]).ravel()
    sols = [nlp.unpack(w, i) for i in range(nlp.K)]
    ranges = {c.key: (c.lower, c.upper) for c in run.design.problem.controls}
    return Attempt(guess, list(endings), True, st["return_status"], iters, violation(r["g"], lbg, ubg),
                   time.perf_counter() - t0, decisions=nlp.decisions(w),
                   # (one scenario: its distance is the objective itself, to the last digit)
                   distances=[-float(r["f"])] if nlp.K == 1 else [float(x) for x in nlp.distances(w, p)],
                   contact_times=[float(s["T"]) for s in sols], objective=-float(r["f"]), w=w,
                   lam_x=np.asarray(r["lam_x"]).ravel(), lam_g=np.asarray(r["lam_g"]).ravel(),
                   g=np.asarray(r["g"]).ravel(), intervals=nlp.mesh.intervals,
                   # IPOPT may leave a control a few 1e-9 outside its bounds (bound_relax_factor)
                   scenario_controls=[{k: list(map(float, np.clip(v, *ranges[k])))
                                       for k, v in s["controls"].items()} for s in sols],
                   scenario_knots=[list(map(float, s["knots"])) for s in sols])


# --------------------------------------------------------------------------- the starts

def grid_start(run: Run, n: int) -> dict:
    """The best point of an n-per-decision grid (inner points) on the batch kernel, zoomed once: for
    each grid point of the shared decisions, each scenario's best grid point of its own decisions
    within its path limits (and the plausibility limits the NLP keeps), and the shared point whose
    weighted mean of those is largest; then the same on a second grid of n points per decision
    across one spacing either side of it. A start near the global optimum for the cost of a few
    hundred jumps, where IPOPT from a hand-picked guess may crawl or find a local one. Unchecked
    jumps on purpose: this only picks IPOPT's start (the optimum is re-simulated by IDAS)."""
    design = run.design
    dec = {d.key: d for d in design.problem.decisions}
    axes = {k: np.linspace(dec[k].lower, dec[k].upper, n + 2)[1:-1] for k in run.keys}
    best = _grid_best(run, [axes] * run.K)
    if best is None:
        return design.guess()
    spacing = {k: (dec[k].upper - dec[k].lower) / (n + 1) for k in run.keys}

    def around(x, k):  # inner points only (a start on a bound sits 1e-9 from it in the warm start)
        margin = spacing[k] / 4
        return np.clip(np.linspace(x - spacing[k], x + spacing[k], n), dec[k].lower + margin,
                       dec[k].upper - margin)

    zoom = [{k: around(x, k) for k, x in {**best["shared"], **own}.items()} for own in best["own"]]
    return _grid_best(run, zoom) or best


def _grid_best(run: Run, per: list[dict]) -> dict | None:
    """The best point of the grids ``per`` ({key: values} per scenario, the shared axes alike); None
    when no grid point of some scenario takes off within its limits."""
    from ..batch import BatchEngine

    design = run.design
    n_sh = int(np.prod([len(per[0][k]) for k in design.shared]))
    total = np.zeros(n_sh)
    picks = []
    for i, ax in enumerate(per):
        ci, prob = run.cfgs[i], run.problems[i]
        grid = np.meshgrid(*(ax[k] for k in run.keys), indexing="ij")
        P = ci.columns({k: values.ravel() for k, values in zip(run.keys, grid, strict=True)})
        out = BatchEngine.for_config(ci).run(P, ci.simulation.t_max, ci.simulation.min_knee_angle)
        ok = ~np.isnan(out["distance"]) & (out["max_tendon_strain"] <= prob.max_tendon_strain)
        if ci.plausibility.constrain:  # a start inside the limits the NLP keeps
            ok &= plausibility.mask(ci, plausibility.batch_values(out), P.shape[1])[0]
        d = np.where(ok, out["distance"], -np.inf).reshape(n_sh, -1)  # (shared points, own points)
        j = np.argmax(d, axis=1)
        total = total + run.weights[i] * d[np.arange(n_sh), j]
        picks.append((P.reshape(len(PARAM_KEYS), n_sh, -1), j))
    if not np.any(np.isfinite(total)):
        return None
    b = int(np.argmax(total))
    column = [P[:, b, j[b]] for P, j in picks]
    return {"shared": {k: float(column[0][PARAM_KEYS.index(k)]) for k in design.shared},
            "own": [{k: float(c[PARAM_KEYS.index(k)]) for k in design.own} for c in column]}


def sweep_start(cfg: Config, problem: Problem, n: int) -> dict:
    """The :func:`grid_start` of a single problem, as its decision values by key."""
    run = Run.of(cfg, problem)
    return dict(grid_start(run, n)["own"][0])


def scan_start(run: Run, scanned) -> dict | None:
    """The global check's best plausible scanned point as a start ({"shared", "own"}), or None (no
    scan, or ``global_starts: 0``: no start from the scan at all)."""
    if scanned is None or not run.settings.global_starts:
        return None
    if not run.design.single:
        return global_check.scenario_start(scanned)
    i = scanned.best(plausible_only=True)
    if i is None:
        return None
    point = scanned.decision(i)  # (the scanned controls are constant profiles: they keep their guess)
    return run.guess_of([{k: point[k] for k in run.keys}])


def _guesses(run: Run, scanned_start: dict | None = None) -> list[dict]:
    """The first start (the batch-engine grid's best point with ``sweep_guess``, else
    ``scanned_start``, the global check's best plausible scanned point (:func:`scan_start`), else the
    problem's guess), then the multistart guesses."""
    s, design = run.settings, run.design
    first = grid_start(run, s.sweep_guess) if s.sweep_guess else scanned_start or design.guess()
    out = [first]
    for start in s.multistart:
        start = dict(start)
        shared = {k: v for k, v in start.items() if k in design.shared}
        own = {k: v for k, v in start.items() if k in design.own}
        out.append({"shared": {**first["shared"], **shared}, "own": [{**o, **own} for o in first["own"]]})
    return out


def boundary_endings(run: Run, a: Attempt, i: int = 0, tol: float = 1e-6) -> list[str]:
    """Scenario ``i``'s other take-off events whose path constraint is active in ``a``'s converged
    optimum.

    With the ending fixed, the NLP keeps every other take-off event from happening first (the tendon
    taut until the knee is straight, or the knee short of straight until the tendon goes slack). Where
    that constraint is active the optimum sits on the boundary between the two endings: a corner of the
    fixed-ending problem, not a maximum of the jump, whose distance may still rise across the boundary
    (seen: from a steep start, 74.57 deg and 6.116 m by knee extension, where the tendon-slack side
    reaches 66.81 deg and 6.699 m)."""
    nlp = run.nlp(a.endings, a.intervals)
    g = a.g if a.g is not None else np.asarray(nlp.g_function(a.w, run.parameters(nlp))).ravel()
    g = g[nlp.layout.g_of[i]]
    lbg = run.bounds(nlp)[2][nlp.layout.g_of[i]]
    tr = nlp.scenarios[i]
    out = []
    for other in tr.model.takeoff_events:
        name = path_of_event(tr.model, other)
        if other == a.endings[i] or name is None:
            continue
        rows = tr.layout.g["path"][..., tr.path.index(name)].ravel()
        if np.any(g[rows] - lbg[rows] <= tol * np.maximum(1.0, np.abs(lbg[rows]))):
            out.append(other)
    return out


def _across_boundaries(run: Run, attempts: list, tell, ph) -> list:
    """For every converged start whose optimum lies, in some scenario, on the boundary between
    endings (:func:`boundary_endings`), the problem solved again with that scenario's other ending,
    started at that boundary (where both endings coincide, so its fixed-decision solve is feasible)."""
    out = []
    for a in [a for a in attempts if a.success]:
        for i in range(run.K):
            if run.problems[i].ending != "auto":
                continue
            for other in boundary_endings(run, a, i):
                endings = [*a.endings[:i], other, *a.endings[i + 1:]]
                if any(b.success and b.endings == endings for b in attempts + out):
                    continue  # that side is solved already
                tell(f"{a.endings[i]} optimum on the boundary with {other}: solving for {other} from it")
                out.append(solve_start(run, run.guess_of(a.decisions), endings,
                                       log=lambda m, o=other: tell(f"({o}): {m}"), phases=ph))
    return out


def _other_endings(run: Run, a: Attempt) -> list[list[str]]:
    """The endings to try again with after the failed start ``a``: each other take-off event of the
    model for the scenarios whose ending is ``auto``."""
    if a.endings[0] not in run.endings or all(p.ending != "auto" for p in run.problems):
        return []
    return [[e if p.ending == "auto" else a.endings[i] for i, p in enumerate(run.problems)]
            for e in run.endings if e != a.endings[0]]


# --------------------------------------------------------------------------- the optimisation

@checked(cfg=check.config, problem=check.instance((Problem, ScenarioProblem),
                                                   "the second item of load_problem(path)"),
         progress=check.progress, warm=check.optional(check.instance(Attempt, "result.best")))
def optimize(cfg: Config, problem: Problem | ScenarioProblem, progress=None, warm: Attempt | None = None):
    """Solve ``problem`` (a single problem, or several scenarios sharing decisions) from its guess
    and every multistart guess, and from the global check's basins; keep the best converged optimum,
    re-simulate every scenario with IDAS and (``refine_check``) re-solve on twice the intervals.

    The status is ``optimal`` for an optimum that IDAS reproduces within ``verify_tolerance`` in
    every scenario, that the exact piecewise laws confirm within ``smoothing.tolerance`` (the
    summary's ``exact_distance`` and ``smoothing_error``, from :func:`~longjump_ocp.simulate`) and
    that no plausible point of the global check's scan beats; ``local_optimum`` or ``inexact``
    otherwise (the numbers kept, with the reason); ``failed`` when no start converged or IDAS does
    not reproduce it: an :class:`.OptimizationResult` (with a trajectory per scenario).

    ``cfg``: a Config, or the path or shipped name of a config file (its model sections).

    ``progress(done, total, text)``, if given, is told at every stage (starts, the re-simulation,
    the refinement) and after every trust-region round (IPOPT's status, iterations, decision,
    distance, constraint violation).

    ``warm``: a converged optimum of the same problem at other parameter values (a continuation's
    neighbour, the base of a finite change: ``result.best``). The first start then begins from its
    trajectory, the square problem solved at the problem's guess on its states, instead of from an
    IDAS simulation of the guess; every other start, the global check and the verification are
    as without it."""
    t0 = time.perf_counter()
    run = Run.of(cfg, problem)
    s, design = run.settings, run.design
    ph = Phases()
    tell = Stages(progress, 1 + len(s.multistart) + run.K + bool(s.refine_check) + bool(s.global_points)).tell
    attempts: list[Attempt] = []
    scanned = None
    if s.global_points:
        t1 = time.perf_counter()
        tell(f"scanning the decisions' box ({s.global_points} points, batch kernel)")
        scanned = (global_check.scan(run.cfgs[0], run.problems[0], s.global_points) if design.single else
                   global_check.scenario_scan(cfg, design, s.global_points))
        ph["global_scan"] += time.perf_counter() - t1
        tell("scanned", 1)
    usable = warm is not None and warm.success and warm.w is not None and len(warm.endings) == run.K
    t1 = time.perf_counter()
    # one start where one suffices: from the scan's best plausible point (a warm start keeps the
    # guess its caller predicted, which belongs to the trajectory it starts on)
    scanned_start = None if usable else scan_start(run, scanned)
    guesses = _guesses(run, scanned_start)
    from_scan = scanned_start is not None and not s.sweep_guess
    ph["guess"] += time.perf_counter() - t1

    def run_start(label: str, guess: dict, of: str = "", start: Attempt | None = None) -> None:
        tell(label + of)
        a = solve_start(run, guess, None if start is None else start.endings, start=start,
                        log=lambda m: tell(f"{label}: {m}"), phases=ph)
        if not a.success:
            for endings in _other_endings(run, a):  # the model's other take-offs
                attempts.append(a)
                a = solve_start(run, guess, endings, log=lambda m, e=endings[0]: tell(f"{label} ({e}): {m}"),
                                phases=ph)
                if a.success:
                    break
        attempts.append(a)
        tell(f"{label}: {a.status}", 1)

    def best_so_far() -> float:
        return max((a.objective for a in attempts if a.success), default=-np.inf)

    for i, guess in enumerate(guesses):
        run_start(f"start {i + 1}", guess, f"/{len(guesses)}", warm if usable and i == 0 else None)
    if scanned is not None and s.global_starts:
        beat = best_so_far() * (1 + s.global_tolerance)
        if design.single:  # every distinct plausible basin of the scan that jumps further
            near = [a.decision for a in attempts if a.success]
            near += [guesses[0]["own"][0]] if from_scan else []  # (that basin was a start already)
            basins = global_check.basin_starts(scanned, beat, near, s.global_starts)
        else:  # the scan's best point, unless the first start was it
            start = None if from_scan else global_check.scenario_start(scanned)
            best = np.nanmax(scanned.objective) if start is not None else -np.inf
            basins = [] if start is None else [(start, float(best))]
        for k, (guess, scanned_distance) in enumerate(basins):
            # (a basin that an earlier one's optimum already beats needs no start of its own)
            if scanned_distance > best_so_far() * (1 + s.global_tolerance):
                run_start(f"scan basin {k + 1}", guess if "own" in guess else run.guess_of([guess]))
    attempts += _across_boundaries(run, attempts, tell, ph)
    good = [a for a in attempts if a.success]
    iters = sum(a.iterations for a in attempts)
    if not good:
        reason = "; ".join(f"start {j + 1}: {a.status} after {a.iterations} iterations, constraint "
                           f"violation {a.constraint_violation:.2g}" for j, a in enumerate(attempts))
        return _result(run, "failed", reason, iters, t0, attempts)
    best = max(good, key=lambda a: a.objective)
    rows, trajectories = [], []
    for i, sc in enumerate(design.scenarios):
        label = sc.name if run.K > 1 else "the optimum"
        tell(f"re-simulating {label} with IDAS")
        t1 = time.perf_counter()
        decision = best.decisions[i]
        ranges = {c.key: (c.lower, c.upper) for c in design.problem.controls}
        profile = {k: (best.scenario_knots[i], np.clip(v, *ranges[k]))
                   for k, v in best.scenario_controls[i].items()}
        res = simulate(run.cfgs[i].replace(**decision), controls=profile or None)
        ph["resimulation"] += time.perf_counter() - t1
        tell(f"re-simulated {label}", 1)
        d, dist = res.summary["distance"], best.distances[i]
        if not res.ok or d is None or abs(d / dist - 1) > s.verify_tolerance:
            # a converged NLP whose trajectory IDAS does not reproduce (or that IDAS finds is no long
            # jump) is not an answer
            why = (f"re-simulates with IDAS at {d:.4f} m, beyond optimize.verify_tolerance = "
                   f"{s.verify_tolerance:g}" if res.ok else
                   f"re-simulates with IDAS as {res.status}: {res.reason}")
            what = f"scenario {sc.name!r} of the best converged optimum" if run.K > 1 else \
                "the best converged optimum"
            reason = f"{what} ({dist:.4f} m at {decision}, ending {best.endings[i]}) {why}"
            return _result(run, "failed", reason, iters, t0, attempts, d)
        trajectories.append(res)
        rows.append({"name": sc.name, "set": dict(sc.values), "weight": float(run.weights[i]),
                     "decision": {k: decision[k] for k in design.own}, "distance": dist,
                     "resimulated_distance": d, "resimulation_difference": d / dist - 1,
                     **exact_entries(res.summary), "ending": best.endings[i],
                     "contact_time": best.contact_times[i],
                     "max_tendon_strain": res.summary.get("max_tendon_strain"),
                     "plausibility": res.plausibility,
                     "on_bound": global_check.on_bound(design.problem, decision),
                     "inexact": inexact_reason(res.summary, res.config)})
    resim = float(np.dot(run.weights, [r["resimulated_distance"] for r in rows]))
    check = None
    if scanned is not None:
        check = (global_check.verdict(scanned, resim, s.global_tolerance) if design.single else
                 global_check.scenario_verdict(scanned, resim, s.global_tolerance))
    flagged = [r["inexact"] if run.K == 1 else f"scenario {r['name']!r}: {r['inexact']}"
               for r in rows if r["inexact"]]
    # beaten by the scan: a local optimum; the optimum of the smoothed laws, evaluated on the exact
    # ones, beyond smoothing.tolerance: inexact; either keeps its numbers but is not optimal
    status = global_check.status_of(check, resim, flagged, "jumps" if run.K == 1 else "averages")
    fine = None
    if s.refine_check:
        t1, fine_ph = time.perf_counter(), Phases()
        # from the coarse optimum interpolated onto the finer mesh (no IDAS simulation): 36 instead
        # of 89 iterations on configs/optimal_design.yaml
        fine = solve_start(run, run.guess_of(best.decisions), best.endings, intervals=2 * s.intervals,
                           log=lambda m: tell(f"refinement ({2 * s.intervals} intervals): {m}"),
                           phases=fine_ph, start=best if s.refine_from == "coarse" else None)
        ph["refinement"] += time.perf_counter() - t1
        ph["refinement_build"], ph["refinement_ipopt"] = fine_ph["build"], fine_ph["ipopt"]
        ph["refinement_functions"] = fine_ph["ipopt_functions"]
        tell("refined", 1)
    answer = {"status": status, "best": best, "rows": rows, "trajectories": trajectories, "check": check,
              "flagged": flagged, "fine": fine, "resimulated": resim, "iterations": iters,
              "starts": len(attempts), "converged": len(good)}
    return _result(run, status, None, iters, t0, attempts, answer=answer, phases=ph)


def _result(run: Run, status: str, reason: str | None, iters: int, t0: float, attempts: list,
            resimulated: float | None = None, answer: dict | None = None, phases: Phases | None = None):
    """The result of an optimisation of ``run``: sealed when it failed (``reason``), else from the
    ``answer`` of :func:`optimize` (its summary as the single problem or the scenarios write it)."""
    cfg, design = run.cfg, run.design
    if answer is None:
        summary = failed_summary(reason, iters, t0, resimulated, design.single)
        if design.single:
            return OptimizationResult(run.cfgs[0], run.problems[0], "failed", summary, attempts)
        return OptimizationResult(cfg, design, "failed", summary, attempts)
    best, rows, fine, check = answer["best"], answer["rows"], answer["fine"], answer["check"]
    reasons = "; ".join(answer["flagged"])
    refined = {} if fine is None else {
        "refinement_iterations": fine.iterations, "refinement_status": fine.status,
        "refinement_change": (fine.objective / best.objective - 1) if fine.success else None}
    if design.single:
        row = rows[0]
        summary = {
            "status": status, "distance": best.distance, "decision": best.decision,
            "ending": best.ending, "contact_time": best.contact_time,
            **({"controls": best.controls, "control_knots": best.knots} if best.controls else {}),
            "resimulated_distance": row["resimulated_distance"],
            "resimulation_difference": row["resimulation_difference"],
            **{k: row[k] for k in EXACT_ENTRIES},
            "iterations": iters, "solve_time": None, "starts": answer["starts"],
            "converged_starts": answer["converged"],
            "plausibility": row["plausibility"], "global_check": check, "on_bound": row["on_bound"],
            **({"reason": reasons} if reasons else {}),
        }
        if fine is not None:
            summary.update({"refinement_iterations": fine.iterations,
                            "refined_distance": fine.distance if fine.success else None,
                            "refinement_change": refined["refinement_change"],
                            "refined_decision": fine.decision if fine.success else None,
                            "refinement_status": fine.status})
        summary["solve_time"] = time.perf_counter() - t0
        summary["phases"] = dict(phases)
        traj = run.nlp(best.endings, best.intervals).unpack(best.w)
        tr = run.nlp(best.endings, best.intervals).scenarios[0]
        return OptimizationResult(run.cfgs[0].replace(**best.decision), run.problems[0], status, summary,
                                  attempts, answer["trajectories"], best=best,
                                  collocation={"t": traj["t"], "X": traj["X"], "T": traj["T"],
                                               **{z: traj[z] for z in tr.model.algebraic_names}})
    exact = [r["exact_distance"] for r in rows]
    summary = {"status": status, "objective": best.objective, "resimulated_objective": answer["resimulated"],
               "exact_objective": None if None in exact else float(np.dot(run.weights, exact)),
               "shared": {k: best.decisions[0][k] for k in design.shared},
               "scenarios": [{k: v for k, v in r.items() if k != "inexact"} for r in rows],
               "iterations": iters, "solve_time": None,
               "starts": answer["starts"], "converged_starts": answer["converged"],
               "plausible": all(r["plausibility"]["plausible"] for r in rows), "global_check": check,
               **({"reason": reasons} if reasons else {})}
    if fine is not None:
        summary.update({"refined_objective": fine.objective if fine.success else None,
                        "refinement_change": refined["refinement_change"],
                        "refined_shared": ({k: fine.decisions[0][k] for k in design.shared}
                                           if fine.success else None),
                        "refinement_status": fine.status})
    summary["solve_time"] = time.perf_counter() - t0
    summary["phases"] = dict(phases)
    return OptimizationResult(cfg, design, status, summary, attempts, answer["trajectories"], best)
