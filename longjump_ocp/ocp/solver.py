"""The collocation NLP of a problem solved by IPOPT, from simulated guesses, with multistart and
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

import dataclasses
import math
import os
import time
from functools import lru_cache

import casadi as ca
import numpy as np

from .. import arguments as check
from .. import plausibility
from ..arguments import checked
from ..config import PARAM_KEYS, Config
from ..console import DEBUG_ENV, Stages
from ..model import NOT_LONG_JUMP, ModelStructure, build_model
from ..simulate import simulate, simulate_without_check
from . import global_check
from .problem import Problem
from .settings import Settings
from .solution import Attempt, OptimizationResult, exact_entries, failed_summary, inexact_reason
from .transcription import CONTACT_TIME_RANGE, Mesh, Transcription, path_of_event

#: IPOPT options of the warm-started free problem: keep the square problem's primal-dual point
#: (bound pushes this small leave it where it is) and start the barrier near its end.
WARM_START = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
              "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-6}


#: IPOPT options of the one free solve that :func:`solve_start` tries first (``Settings.fast_start``),
#: from the simulated guess with the decisions within their whole range. IPOPT's default barrier
#: start (mu_init = 0.1) pushes the start off its nearly feasible trajectory, and IPOPT then wanders
#: (restorations, 150 iterations, or the local optimum near alpha0 = 24 deg); started at 1e-3 the
#: barrier keeps the guess and converges in 13-18 iterations on configs/optimal_technique.yaml.
FAST_START = {"mu_init": 1e-3}
FAST_EXPAND = False  #: the one solve on the MX NLP (True: the whole NLP expanded to SX; see docs)
#: A decision this close to a bound of its range (scaled to [0, 1]) is on it (the fast solve's
#: bound guard).
ON_BOUND = 1e-6


#: The phases of :func:`optimize` timed in its summary's ``phases`` [s]: building the NLP (and its
#: derivatives), the starting guesses (the batch-engine sweep, the IDAS simulation of each guess and
#: its interpolation), IPOPT (in total, and of that the time in the NLP's function evaluations), the
#: IDAS re-simulation of the optimum and the 2N refinement check.
PHASES = ("build", "guess", "global_scan", "ipopt", "ipopt_functions", "resimulation", "refinement")
#: IPOPT's timers of the NLP's function evaluations (CasADi's ``solver.stats()``).
FUNCTION_TIMERS = ("t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g",
                   "t_wall_nlp_hess_l")


class Phases(dict):
    """Seconds by phase (of :data:`PHASES`) and IPOPT's counts, accumulated over a run."""

    def __init__(self):
        super().__init__({name: 0.0 for name in PHASES}, ipopt_calls=0)

    def ipopt(self, stats: dict, seconds: float) -> None:
        """Add one IPOPT call of ``seconds`` (wall) and its function timers (``solver.stats()``)."""
        self["ipopt"] += seconds
        self["ipopt_functions"] += sum(float(stats.get(k, 0.0)) for k in FUNCTION_TIMERS)
        self["ipopt_calls"] += 1


def mesh_of(settings: Settings, intervals: int | None = None) -> Mesh:
    """The collocation mesh of ``settings`` (with ``intervals`` instead of its own, if given)."""
    return Mesh(intervals or settings.intervals, settings.degree, settings.grading, settings.end_grading)


@lru_cache(maxsize=32)
def _solvers(structure: ModelStructure, keys: tuple, ranges: tuple, ending: str, mesh: Mesh, max_iter: int,
             tol: float, controls: tuple = (), expand: bool = False, hessian: str = "exact",
             print_level: int = 0, limits: tuple = ()):
    tr = Transcription(structure, keys, ending, mesh, ranges, controls, expand=expand, limits=limits)
    nlp = {"x": tr.w, "f": -tr.distance, "g": tr.g, "p": tr.p_nlp}
    base = {"print_level": print_level, "tol": tol, "max_iter": max_iter, "sb": "yes"}
    # (CasADi's nlpsol expand, the whole NLP as SX, evaluates faster still but takes ~1 s to build
    # at N = 40 and ~3 s at 2N: more than it saves on these problems)
    opts = {"print_time": False}
    cold = ca.nlpsol("square", "ipopt", nlp, {"ipopt": base, **opts})
    free = dict(base, **WARM_START, hessian_approximation=hessian)
    warm = ca.nlpsol("free", "ipopt", nlp, {"ipopt": free, **opts})
    return tr, cold, warm


@lru_cache(maxsize=32)
def _fast_solver(key: tuple, options: tuple, expand: bool):
    """The IPOPT solver of the one free solve (:data:`FAST_START` as ``options``) of the NLP that
    :func:`_solvers` builds for ``key`` (its arguments): built once per structure, as the others."""
    tr = _solvers(*key)[0]
    *_, max_iter, tol, _controls, _expand, hessian, print_level, _limits = key
    nlp = {"x": tr.w, "f": -tr.distance, "g": tr.g, "p": tr.p_nlp}
    base = {"print_level": print_level, "tol": tol, "max_iter": max_iter, "sb": "yes",
            "hessian_approximation": hessian, **dict(options)}
    return ca.nlpsol("one", "ipopt", nlp, {"ipopt": base, "print_time": False, "expand": expand})


def _solver_key(cfg: Config, problem: Problem, ending: str, intervals: int | None) -> tuple:
    s = problem.settings
    structure = dataclasses.replace(ModelStructure.from_config(cfg), algebraic="force")
    return (structure, problem.keys, tuple((d.lower, d.upper) for d in problem.decisions), ending,
            mesh_of(s, intervals), s.max_iter, s.tol, problem.control_keys, s.expand, s.hessian,
            5 if os.environ.get(DEBUG_ENV, "") not in ("", "0") else 0,
            limit_rows(cfg, structure, problem.keys + problem.control_keys))


#: The plausibility limits that are rows of their own in the NLP (the model writes each,
#: ``Model.limit_row``); the others bound existing path constraints (:func:`nlp_bounds`).
LIMIT_ROWS = ("mtc_force",)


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
                 and not model.limit_implied(k, cfg, free))


def fast_solver(cfg: Config, problem: Problem, ending: str, intervals: int | None = None):
    """The IPOPT solver of :func:`solve_start`'s one free solve of the NLP of
    :func:`problem_solvers` (the same transcription; IPOPT options :data:`FAST_START`)."""
    return _fast_solver(_solver_key(cfg, problem, ending, intervals), tuple(sorted(FAST_START.items())),
                        FAST_EXPAND)


def problem_solvers(cfg: Config, problem: Problem, ending: str, intervals: int | None = None):
    """(transcription, cold-start solver, warm-start solver) of ``problem`` for ``cfg``'s model
    structure, one ending and a mesh of ``intervals`` (default: the settings'): the one place the NLP
    of a problem is built, so that its solve, its trajectory and its sensitivities share one layout
    (controls included). With ``--debug`` (:data:`~longjump_ocp.console.DEBUG_ENV` set) IPOPT prints
    its iterations (print_level 5)."""
    return _solvers(*_solver_key(cfg, problem, ending, intervals))


def violation(g, lbg, ubg) -> float:
    """Largest violation of lbg <= g <= ubg (0 when feasible)."""
    g = np.asarray(g).ravel()
    return float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))


def nlp_bounds(tr: Transcription, cfg: Config, problem: Problem):
    """(lbw, ubw, lbg, ubg) of the problem's NLP: decisions in [0, 1], controls in their range, the
    path limits (those of them the model has), and the algebraic unknowns within the model's range
    (the fibre force within the open range of the force-velocity law).

    With ``plausibility.constrain`` (the default) the physiological limits are constraints too:
    the knee angle, the fibre and tendon strains and the muscle force at every collocation point,
    the contact time on T; the tighter of each and the problem's own path limit holds. (The ground
    reaction force is not one: F_G = r F_SE / d is singular at full knee extension; the verdict
    checks it on the IDAS re-simulation.)"""
    min_knee = cfg.simulation.min_knee_angle if problem.min_knee_angle is None else problem.min_knee_angle
    ranges = {"tendon_strain": (0.0, problem.max_tendon_strain), "knee_gap": (0.0, np.inf),
              "knee_angle_deg": (min_knee, 180.0),
              "fibre_strain": (problem.min_fibre_strain, problem.max_fibre_strain),
              **{"limit_" + name: (-np.inf, 0.0) for name, _ in tr.limits}}
    T_range = CONTACT_TIME_RANGE
    pl = cfg.plausibility
    if pl.constrain:
        has = tr.model.measure_expr  # (the "tendon_strain" path row is the model's take-off event:
        for name, limit in (("tendon_strain", pl.tendon_strain), ("fibre_strain", pl.fibre_strain)):
            if limit is not None and name in has:  # a spring's compression is no tendon strain)
                ranges[name] = (ranges[name][0], min(ranges[name][1], limit))
        if pl.knee_angle is not None:
            ranges["knee_angle_deg"] = (max(min_knee, pl.knee_angle), 180.0)
        if pl.contact_time is not None:
            T_range = (T_range[0], min(T_range[1], pl.contact_time))
    return tr.bounds(ranges, T_range=T_range, control_ranges=[(c.lower, c.upper) for c in problem.controls],
                     z_range=tr.model.algebraic_range(cfg))


def _failed(guess, ending, why, iters, g, lbg, ubg, t0) -> Attempt:
    return Attempt(guess, ending, False, why, iters, violation(g, lbg, ubg), time.perf_counter() - t0)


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


def solve_start(cfg: Config, problem: Problem, guess: dict, ending: str | None = None,
                intervals: int | None = None, log=None, phases: Phases | None = None,
                start: Attempt | None = None) -> Attempt:
    """Solve the problem from one guess (decision values by key) for one ending.

    ``log(message)``, if given, is told about every trust-region round; ``phases``, if given,
    accumulates the time of each phase (:class:`Phases`). ``start``, a converged solution of the
    same problem and ending on another mesh (the refinement check's coarse optimum), gives the
    starting trajectory instead of an IDAS simulation of the guess, interpolated onto this mesh.
    With ``Settings.fast_start`` (and no ``start``) one free solve from the guess comes first, taken
    only if it passes the checks of :func:`_fast_rejected` and :func:`_bound_rejected`; otherwise
    the square problem and the trust region solve the start as without it."""
    t0 = time.perf_counter()
    ph = Phases() if phases is None else phases
    s = problem.settings
    keys = problem.keys
    theta0 = np.array([guess[k] for k in keys], dtype=float)
    if start is None:  # (a starting trajectory: the optimum's own re-simulation is checked)
        sim = simulate_without_check(cfg.replace(**dict(zip(keys, theta0, strict=True))))
        ph["guess"] += time.perf_counter() - t0
        # a guess that leaves the ground, even backward, has the trajectory a warm start needs
        # (whether the optimum is a long jump is decided by its re-simulation in optimize)
        if not (sim.ok or sim.status == NOT_LONG_JUMP):
            return Attempt(guess, ending or "-", False, f"guess does not take off: {sim.reason}", 0,
                           math.nan, time.perf_counter() - t0)
    else:
        sim = None
    auto = start.ending if start is not None else sim.ending  # the ending the trajectory took
    ending = ending or (auto if problem.ending == "auto" else problem.ending)
    t1 = time.perf_counter()
    tr, cold, warm = problem_solvers(cfg, problem, ending, intervals)
    ph["build"] += time.perf_counter() - t1
    t1 = time.perf_counter()
    lay = tr.layout
    th, ctrl = lay.w["theta"], lay.w["controls"]

    lbw, ubw, lbg, ubg = nlp_bounds(tr, cfg, problem)
    u0 = [c.guess for c in problem.controls]
    if start is None:
        w0 = tr.guess_from(theta0, sim.summary["contact_time"], sim.series,
                           tr.model.algebraic_series(sim.series, cfg), u0)
    else:
        coarse = problem_solvers(cfg, problem, start.ending, start.intervals)[0]
        series, z, T = _series_of(coarse, start.w)
        w0 = tr.guess_from(theta0, T, series, z, u0)
        if problem.controls:  # each fine interval takes the control of the coarse one it lies in
            mid = 0.5 * (tr.times(T)[0][:-1] + tr.times(T)[0][1:])
            k = np.clip(np.searchsorted(np.asarray(start.knots), mid) - 1, 0, start.intervals - 1)
            cu = coarse.unpack(start.w)["controls"]
            w0[lay.w["controls"]] = np.stack([cu[key][k] for key in tr.controls], -1)
    p = np.asarray(cfg.vector())
    ph["guess"] += time.perf_counter() - t1

    iters = 0
    fixed_lo, fixed_hi = lbw.copy(), ubw.copy()
    s0 = tr.scaled(theta0)  # decisions live in [0, 1] inside the NLP
    fixed_lo[th] = fixed_hi[th] = s0
    fixed_lo[ctrl] = fixed_hi[ctrl] = np.asarray(u0, dtype=float)  # the square problem fixes the controls too

    def square_problem():
        t1 = time.perf_counter()
        out = cold(x0=w0, lbx=fixed_lo, ubx=fixed_hi, lbg=lbg, ubg=ubg, p=p)
        stats = cold.stats()
        ph.ipopt(stats, time.perf_counter() - t1)
        return out, stats

    square = None
    if s.fast_start and start is None:
        # the reference the optimum must not fall below: the guess's own jump (IDAS), or the
        # coarse optimum the trajectory comes from
        ref = start.distance if start is not None else sim.summary.get("distance") if sim.ok else None
        t1 = time.perf_counter()
        one = fast_solver(cfg, problem, ending, intervals)
        ph["build"] += time.perf_counter() - t1
        t1 = time.perf_counter()
        r = one(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, p=p)
        st = one.stats()
        ph.ipopt(st, time.perf_counter() - t1)
        iters += st["iter_count"]
        new = np.asarray(r["x"]).ravel()[th]
        why = _fast_rejected(st, -float(r["f"]), ref, s.verify_tolerance)
        if why is None and (landed := _new_bounds(s0, new)).any():
            # a decision that jumped onto a bound: the trust-region walk leaves the guess uphill,
            # so the distance at the guess must rise towards that bound (the sign of the square
            # problem's multiplier of the decision: d distance / d s at the guess, the trajectory
            # kept feasible); the square problem is the fallback's first step anyway
            square = square_problem()
            iters += square[1]["iter_count"]
            why = _bound_rejected(square, th, new, landed)
        if why is None:
            if log is not None:
                log(f"one solve: {st['return_status']}, {st['iter_count']} iterations, decision "
                    f"{np.round(tr.unscaled(new), 4)}, distance {-float(r['f']):.5f} m, "
                    f"violation {violation(r['g'], lbg, ubg):.1e}")
            return _answer(guess, ending, tr, r, st, new, lbg, ubg, iters, t0, keys)
        if log is not None:
            log(f"one solve not taken ({why}): the square problem and the trust region instead")
    if square is None:
        square = square_problem()
        iters += square[1]["iter_count"]
    r, st = square
    if not st["success"]:
        return _failed(guess, ending, f"square problem: {st['return_status']}", iters, r["g"], lbg, ubg, t0)
    sk, radius = s0.copy(), s.trust_region
    for round_ in range(1, s.trust_region_rounds + 1):
        b_lo, b_hi, lam_x = round_bounds(lbw, ubw, th, sk, radius, r)
        tlo, thi = b_lo[th], b_hi[th]
        t1 = time.perf_counter()
        trial = warm(x0=r["x"], lam_x0=lam_x, lam_g0=r["lam_g"], lbx=b_lo, ubx=b_hi, lbg=lbg, ubg=ubg, p=p)
        st = warm.stats()
        ph.ipopt(st, time.perf_counter() - t1)
        iters += st["iter_count"]
        where = f"round {round_}"
        if not st["success"]:
            # a failed round shrinks the region and retries from the last converged point
            smaller = radius / s.trust_region_shrink
            if log is not None:
                log(f"{where}: {st['return_status']}; trust radius {radius:g} -> {smaller:g}")
            radius = smaller
            if radius < s.trust_region_min:
                return _failed(guess, ending, st["return_status"], iters, trial["g"], lbg, ubg, t0)
            continue
        r = trial
        new = np.asarray(r["x"]).ravel()[th]
        if log is not None:
            log(f"{where}: {st['return_status']}, {st['iter_count']} iterations, decision "
                f"{np.round(tr.unscaled(new), 4)}, distance {-float(r['f']):.5f} m, "
                f"violation {violation(r['g'], lbg, ubg):.1e}")
        edge = s.trust_region_edge
        on_region = ((np.abs(new - tlo) < edge) & (tlo > 0)) | ((np.abs(new - thi) < edge) & (thi < 1))
        sk = new
        if not np.any(on_region):
            break
        radius = min(2 * radius, s.trust_region)  # a good round earns back the full radius
    else:
        return _failed(guess, ending, f"trust region did not settle in {s.trust_region_rounds} rounds",
                       iters, r["g"], lbg, ubg, t0)
    return _answer(guess, ending, tr, r, st, sk, lbg, ubg, iters, t0, keys)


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


def _answer(guess, ending, tr, r, st, sk, lbg, ubg, iters, t0, keys) -> Attempt:
    """The converged solution ``r`` (IPOPT's result, ``sk`` its scaled decisions) as an Attempt."""
    w = np.asarray(r["x"]).ravel()
    sol = tr.unpack(w)
    return Attempt(guess, ending, True, st["return_status"], iters, violation(r["g"], lbg, ubg),
                   time.perf_counter() - t0,
                   # IPOPT may end a few 1e-9 outside [0, 1] (bound_relax_factor); the decision
                   # must be a valid config value even when its bound is the key's own limit
                   decision=dict(zip(keys, map(float, tr.unscaled(np.clip(sk, 0.0, 1.0))), strict=True)),
                   distance=-float(r["f"]), contact_time=sol["T"], w=w,
                   controls={k: list(map(float, v)) for k, v in sol["controls"].items()},
                   knots=list(map(float, sol["knots"])),
                   lam_x=np.asarray(r["lam_x"]).ravel(), lam_g=np.asarray(r["lam_g"]).ravel(),
                   intervals=tr.mesh.intervals)


def sweep_start(cfg: Config, problem: Problem, n: int) -> dict:
    """The best jump of an n-per-decision grid over the decision ranges (inner points, so no
    start sits on a bound), run on the batch engine: a start near the global optimum for the cost
    of a few hundred jumps, where IPOPT from a hand-picked guess may crawl or find a local one."""
    from ..batch import BatchEngine

    axes = [np.linspace(d.lower, d.upper, n + 2)[1:-1] for d in problem.decisions]
    mesh = np.meshgrid(*axes, indexing="ij")
    P = np.tile(np.asarray(cfg.vector(), dtype=float)[:, None], (1, mesh[0].size))
    for d, values in zip(problem.decisions, mesh, strict=True):
        P[PARAM_KEYS.index(d.key)] = values.ravel()
    # unchecked on purpose: this only picks a starting guess for IPOPT, and the optimum it leads
    # to is re-simulated by IDAS before it is reported; the checks would cost more than the sweep
    out = BatchEngine.for_config(cfg).run(P, cfg.simulation.t_max, cfg.simulation.min_knee_angle)
    ok = ~np.isnan(out["distance"]) & (out["max_tendon_strain"] <= problem.max_tendon_strain)
    if cfg.plausibility.constrain:  # a start inside the limits the NLP keeps
        ok &= plausibility.mask(cfg, plausibility.batch_values(out), P.shape[1])[0]
    if not np.any(ok):
        return problem.guess()
    best = int(np.argmax(np.where(ok, out["distance"], -np.inf)))
    return {d.key: float(P[PARAM_KEYS.index(d.key), best]) for d in problem.decisions}


def _guesses(cfg: Config, problem: Problem) -> list[dict]:
    s = problem.settings
    first = sweep_start(cfg, problem, s.sweep_guess) if s.sweep_guess else problem.guess()
    return [first] + [{**first, **dict(start)} for start in s.multistart]


def _g_function(tr: Transcription) -> ca.Function:
    """g(w, p) of ``tr``'s NLP (built once per transcription)."""
    if not hasattr(tr, "_g_fn"):
        tr._g_fn = ca.Function("g", [tr.w, tr.p_nlp], [tr.g])
    return tr._g_fn


def boundary_endings(cfg: Config, problem: Problem, a: Attempt, tol: float = 1e-6) -> list[str]:
    """The model's other take-off events whose path constraint is active in ``a``'s converged optimum.

    With the ending fixed, the NLP keeps every other take-off event from happening first (the tendon
    taut until the knee is straight, or the knee short of straight until the tendon goes slack). Where
    that constraint is active the optimum sits on the boundary between the two endings: a corner of the
    fixed-ending problem, not a maximum of the jump, whose distance may still rise across the boundary
    (seen: from a steep start, 74.57 deg and 6.116 m by knee extension, where the tendon-slack side
    reaches 66.81 deg and 6.699 m)."""
    tr = problem_solvers(cfg, problem, a.ending, a.intervals)[0]
    g = np.asarray(_g_function(tr)(a.w, np.asarray(cfg.vector()))).ravel()
    _, _, lbg, _ = nlp_bounds(tr, cfg, problem)
    out = []
    for other in tr.model.takeoff_events:
        name = path_of_event(tr.model, other)
        if other == a.ending or name is None:
            continue
        rows = tr.layout.g["path"][..., tr.path.index(name)].ravel()
        if np.any(g[rows] - lbg[rows] <= tol * np.maximum(1.0, np.abs(lbg[rows]))):
            out.append(other)
    return out


def _across_boundaries(cfg: Config, problem: Problem, attempts: list, tell, ph) -> list:
    """For every converged start whose optimum lies on the boundary between endings
    (:func:`boundary_endings`), the problem solved again with the other ending, started at that
    boundary (where both endings coincide, so its first, fixed-decision solve is feasible)."""
    out = []
    for a in [a for a in attempts if a.success]:
        for other in boundary_endings(cfg, problem, a):
            if any(b.success and b.ending == other for b in attempts + out):
                continue  # that side is solved already
            tell(f"{a.ending} optimum on the boundary with {other}: solving for {other} from it")
            out.append(solve_start(cfg, problem, a.decision, ending=other,
                                   log=lambda m, o=other: tell(f"({o}): {m}"), phases=ph))
    return out


@checked(cfg=check.config, problem=check.instance(Problem, "the second item of load_problem(path)"),
         progress=check.progress)
def optimize(cfg: Config, problem: Problem, progress=None) -> OptimizationResult:
    """Solve ``problem`` from its guess and every multistart guess; keep the best converged optimum,
    re-simulate it with IDAS and (``refine_check``) re-solve on twice the intervals.

    The status is ``optimal`` for an optimum that IDAS reproduces within ``verify_tolerance`` and
    that the exact piecewise laws confirm within ``smoothing.tolerance`` (the summary's
    ``exact_distance`` and ``smoothing_error``, from :func:`~longjump_ocp.simulate`); ``inexact``
    where only the exact laws do not (the numbers kept, with the reason); ``failed`` otherwise.

    ``cfg``: a Config, or the path or shipped name of a config file (its model sections).

    ``progress(done, total, text)``, if given, is told at every stage (starts, the re-simulation,
    the refinement) and after every trust-region round (IPOPT's status, iterations, decision,
    distance, constraint violation)."""
    t0 = time.perf_counter()
    s = problem.settings
    ph = Phases()
    endings = build_model(ModelStructure.from_config(cfg)).takeoff_events
    guesses = _guesses(cfg, problem)
    ph["guess"] += time.perf_counter() - t0
    tell = Stages(progress, len(guesses) + 1 + bool(s.refine_check) + bool(s.global_points)).tell
    scanned = None
    if s.global_points:
        t1 = time.perf_counter()
        tell(f"scanning the decisions' box ({s.global_points} points, batch kernel)")
        scanned = global_check.scan(cfg, problem, s.global_points)
        ph["global_scan"] += time.perf_counter() - t1
        tell("scanned", 1)

    attempts = []

    def run_start(label: str, guess: dict, of: str = "") -> None:
        tell(label + of)
        a = solve_start(cfg, problem, guess, log=lambda m: tell(f"{label}: {m}"), phases=ph)
        if not a.success and problem.ending == "auto" and a.ending in endings:
            # the model's other take-offs (a list: the loop rebinds ``a``, and a lazy filter on
            # a.ending tried the first ending again)
            for other in [e for e in endings if e != a.ending]:
                attempts.append(a)
                a = solve_start(cfg, problem, guess, ending=other,
                                log=lambda m, o=other: tell(f"{label} ({o}): {m}"), phases=ph)
                if a.success:
                    break
        attempts.append(a)
        tell(f"{label}: {a.status}", 1)

    for i, guess in enumerate(guesses):
        run_start(f"start {i + 1}", guess, f"/{len(guesses)}")
    if scanned is not None:
        # every distinct plausible basin of the scan that jumps further than the best answer so far
        def best_so_far() -> float:
            return max((a.distance for a in attempts if a.success), default=-np.inf)

        good = [a for a in attempts if a.success]
        basins = global_check.basin_starts(scanned, best_so_far() * (1 + s.global_tolerance),
                                           [a.decision for a in good], s.global_starts)
        for k, (guess, scanned_distance) in enumerate(basins):
            # (a basin that an earlier one's optimum already beats needs no start of its own)
            if scanned_distance > best_so_far() * (1 + s.global_tolerance):
                run_start(f"scan basin {k + 1}", guess)
    if problem.ending == "auto":
        attempts += _across_boundaries(cfg, problem, attempts, tell, ph)
    good = [a for a in attempts if a.success]
    iters = sum(a.iterations for a in attempts)
    if not good:
        reason = "; ".join(f"start {a.guess}: {a.status} after {a.iterations} iterations, "
                           f"constraint violation {a.constraint_violation:.2g}" for a in attempts)
        return OptimizationResult(cfg, problem, "failed", failed_summary(reason, iters, t0), attempts)
    best = max(good, key=lambda a: a.distance)
    opt_cfg = cfg.replace(**best.decision)
    # IPOPT may leave a control a few 1e-9 outside its bounds (bound_relax_factor): clip to them
    ranges = {c.key: (c.lower, c.upper) for c in problem.controls}
    profile = {k: (best.knots, np.clip(v, *ranges[k])) for k, v in best.controls.items()}
    tell("re-simulating the optimum with IDAS")
    t1 = time.perf_counter()
    resim = simulate(opt_cfg, controls=profile or None)
    ph["resimulation"] += time.perf_counter() - t1
    tell("re-simulated", 1)
    resim_d = resim.summary["distance"]
    if not resim.ok or resim_d is None or abs(resim_d / best.distance - 1) > s.verify_tolerance:
        # a converged NLP whose trajectory IDAS does not reproduce (or that IDAS finds is no long
        # jump) is not an answer
        why = (f"re-simulates with IDAS at {resim_d:.4f} m, beyond optimize.verify_tolerance = "
               f"{s.verify_tolerance:g}" if resim.ok else
               f"re-simulates with IDAS as {resim.status}: {resim.reason}")
        reason = (f"the best converged optimum ({best.distance:.4f} m at {best.decision}, ending "
                  f"{best.ending}) {why}")
        summary = failed_summary(reason, iters, t0, resim_d)
        return OptimizationResult(cfg, problem, "failed", summary, attempts)
    check = None if scanned is None else global_check.verdict(scanned, resim_d, s.global_tolerance)
    # beaten by the scan: a local optimum; the optimum of the smoothed laws, evaluated on the exact
    # ones, beyond smoothing.tolerance: inexact; either keeps its numbers but is not optimal
    inexact = inexact_reason(resim.summary, opt_cfg)
    reasons = [] if inexact is None else [inexact]
    status = global_check.status_of(check, resim_d, reasons)
    summary = {
        "status": status, "distance": best.distance, "decision": best.decision,
        "ending": best.ending, "contact_time": best.contact_time,
        **({"controls": best.controls, "control_knots": best.knots} if best.controls else {}),
        "resimulated_distance": resim_d, "resimulation_difference": resim_d / best.distance - 1,
        **exact_entries(resim.summary),
        "iterations": iters, "solve_time": None, "starts": len(attempts),
        "converged_starts": len(good),
        "plausibility": resim.plausibility, "global_check": check,
        "on_bound": global_check.on_bound(problem, best.decision),
        **({"reason": "; ".join(reasons)} if reasons else {}),
    }
    if s.refine_check:
        t1, fine_ph = time.perf_counter(), Phases()
        # from the coarse optimum interpolated onto the finer mesh (no IDAS simulation): 36 instead
        # of 89 iterations on configs/optimal_design.yaml
        fine = solve_start(cfg, problem, best.decision, ending=best.ending, intervals=2 * s.intervals,
                           log=lambda m: tell(f"refinement ({2 * s.intervals} intervals): {m}"),
                           phases=fine_ph, start=best if s.refine_from == "coarse" else None)
        ph["refinement"] += time.perf_counter() - t1
        ph["refinement_build"], ph["refinement_ipopt"] = fine_ph["build"], fine_ph["ipopt"]
        summary["refinement_iterations"] = fine.iterations
        tell("refined", 1)
        summary["refined_distance"] = fine.distance if fine.success else None
        summary["refinement_change"] = (fine.distance / best.distance - 1) if fine.success else None
        summary["refined_decision"] = fine.decision if fine.success else None
        summary["refinement_status"] = fine.status
    summary["solve_time"] = time.perf_counter() - t0
    summary["phases"] = dict(ph)
    tr = problem_solvers(cfg, problem, best.ending, best.intervals)[0]
    traj = tr.unpack(best.w)
    return OptimizationResult(opt_cfg, problem, status, summary, attempts, trajectory=resim, best=best,
                              collocation={"t": traj["t"], "X": traj["X"], "T": traj["T"],
                                           **{z: traj[z] for z in tr.model.algebraic_names}})
