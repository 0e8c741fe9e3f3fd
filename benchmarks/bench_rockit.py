"""The optimal angle of attack written in rockit (a peer toolkit on CasADi), solved side by side
with this project's collocation in the same process.

    python benchmarks/bench_rockit.py            # N = 20 and N = 40
    python benchmarks/bench_rockit.py --quick    # N = 20 only (under a minute)

rockit is an optional extra (``pip install -e ".[peers]"``, i.e. rockit-meco); without it this
script says so in one line and exits 0.

The problem is that of configs/optimal_technique.yaml: the angle of attack alpha0 [deg] free in
[20, 89], the contact time T [s] free, the knee extensor's DAE of the two-segment model in its force
form (algebraic unknown f_CE = F_CE / (F_max f_L)), take-off when the tendon strain eps_SE returns
to 0 (eps_SE >= 0 on the way), Radau collocation of degree 3, IPOPT, started from the IDAS
simulation of alpha0 = 62 deg; the objective is the jump distance x_JD from the take-off state
(the paper's A10 plus the hip's lead over the foot). The rockit problem takes every equation from
this project's one model definition, ``longjump_ocp.model.build_model`` (its DAE Function, its
touch-down state, its tendon-slack event, its fibre-force range, and ``takeoff_quantities`` for the
distance): nothing is typed again here.

Rows of the table:

- ``rockit`` on rockit's default uniform grid and on ``GeometricGrid(4)``, the same graded mesh as
  this project's (first interval 4x shorter than the last), each with CasADi's ``expand`` (the MX
  graph expanded to SX before IPOPT) on and off: one IPOPT solve from the simulated guess.
- ``optimize``: this project's ``longjump_ocp.ocp.optimize`` with one start, no multistart and no
  refinement check (square problem, then trust-region rounds on alpha0, then the IDAS check);
  built once (first call) and timed on a second call with the NLP cached.
- ``project NLP``: this project's NLP (``problem_solvers``: the same transcription ``optimize``
  solves) handed to IPOPT once from the same guess, as rockit is, expand on and off: the
  formulation without the solution strategy around it.

Columns: build [s] (problem definition, transcription, guess, solver object), solve [s] (the
solve call's wall time), in IPOPT [s] (CasADi's ``t_wall_total`` of the IPOPT calls: IPOPT's own
work plus the function evaluations it asks for), evals [s] (the part of that spent evaluating the
NLP's functions and derivatives), iterations, alpha_opt [deg], the collocation distance [m] and
the distance IDAS gives when it simulates the found alpha0 [m]. All times come from one process;
compare them as ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from importlib.metadata import version
from pathlib import Path

import casadi as ca
import numpy as np

from longjump_ocp import simulate
from longjump_ocp.config import PARAM_KEYS
from longjump_ocp.model import ModelStructure, build_model, takeoff_quantities
from longjump_ocp.ocp import load_problem, optimize
from longjump_ocp.ocp.transcription import KNEE_GAP, Mesh, path_sources

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/ocp",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "optimal_technique.yaml"
ALPHA = "touchdown.angle_of_attack"
ENDING = "tendon_slack"
#: Contact-time bounds [s], as this project's collocation uses.
T_RANGE = (0.005, 0.6)
TOL = 1e-8
#: IPOPT options of the one-solve rows beside tol and max_iter. From a simulated guess IPOPT's default
#: mu_init = 0.1 pushes the start off its (nearly feasible) trajectory and IPOPT wanders (restoration
#: failures, 150 iterations and a wrong alpha0, on rockit's NLP and on this project's alike); a
#: barrier started at 1e-3 keeps the guess and converges. {} gives IPOPT's defaults.
START_OPTIONS = {"mu_init": 1e-3}
EVAL_STATS = ("t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g", "t_wall_nlp_hess_l",
              "t_wall_nlp_grad")


@dataclasses.dataclass
class Row:
    tool: str
    N: int
    expand: str
    build: float
    solve: float
    ipopt: float
    evals: float
    iterations: int
    alpha: float
    distance: float
    status: str = "ok"
    idas: float = math.nan
    detail: str = ""
    size: str = "-"  #: NLP variables / constraints (bounds on variables not counted as constraints)


def options_name(options: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in options.items()) or "IPOPT defaults"


def evals_of(stats: dict) -> float:
    return float(sum(stats.get(k, 0.0) for k in EVAL_STATS))


def idas_distance(cfg, alpha: float) -> float:
    d = simulate(cfg.replace(**{ALPHA: alpha})).summary["distance"]
    return math.nan if d is None else float(d)


# --------------------------------------------------------------------------- rockit

def path_limits(cfg, problem) -> dict:
    """(lower, upper) of each path constraint of :data:`PATH`, as ``optimize`` bounds them
    (``longjump_ocp.ocp.solver.nlp_bounds``): the knee keeps KNEE_GAP of room to full extension."""
    min_knee = cfg.simulation.min_knee_angle if problem.min_knee_angle is None else problem.min_knee_angle
    return {"tendon_strain": (0.0, problem.max_tendon_strain), "knee_gap": (KNEE_GAP, math.inf),
            "knee_angle_deg": (min_knee, 180.0),
            "fibre_strain": (problem.min_fibre_strain, problem.max_fibre_strain)}


def rockit_row(cfg, problem, N: int, expand: bool, graded: bool, options=START_OPTIONS,
               guess: str = "points", solver_options=None, scale: bool = False) -> Row:
    """One rockit solve. ``guess``: "points" interpolates the simulation at every collocation point
    (as this project's guess does), "knots" gives rockit the simulation at the N + 1 interval
    boundaries only (rockit then starts each interval's Radau points at its first knot);
    ``solver_options`` go to CasADi's nlpsol beside expand; ``scale`` gives alpha0 its range as
    rockit's scale (as this project scales its decisions to [0, 1])."""
    import rockit

    t0 = time.perf_counter()
    (dec,) = problem.decisions
    structure = dataclasses.replace(ModelStructure.from_config(cfg), algebraic="force")
    m = build_model(structure)
    sim = simulate(cfg.replace(**{ALPHA: dec.guess}))
    T0 = float(sim.summary["contact_time"])

    ocp = rockit.Ocp(T=rockit.FreeTime(T0))
    x = ocp.state(m.nx)
    z = ocp.algebraic(m.nz)
    alpha = ocp.variable(scale=dec.upper - dec.lower if scale else 1)
    entries = [float(v) for v in cfg.vector()]
    p = ca.vertcat(*[alpha if k == ALPHA else v for k, v in zip(PARAM_KEYS, entries, strict=True)])
    ode, alg = m.dae_function(x, z, p)
    ocp.set_der(x, ode)
    ocp.add_alg(alg)
    ocp.subject_to(ocp.at_t0(x) == m.initial(p)[0])
    ocp.subject_to(dec.lower <= (alpha <= dec.upper))
    ocp.subject_to(T_RANGE[0] <= (ocp.T <= T_RANGE[1]))
    # the model's path constraints (eps_SE, room to full knee extension, knee angle, fibre strain)
    # at every Radau point, within the problem's limits; eps_SE = 0 at take-off (tendon slack)
    for name, expr in path_sources(m).items():
        lo, hi = path_limits(cfg, problem)[name]
        f = ca.Function(name, [m.x, m.z, m.p], [expr])(x, z, p)
        ocp.subject_to(lo <= (f <= hi) if hi < math.inf else f >= lo, grid="integrator_roots")
    strain = ca.Function("strain", [m.x, m.z, m.p], [m.event_expression(ENDING)])
    ocp.subject_to(ocp.at_tf(strain(x, ca.DM.zeros(m.nz), p)) == 0)
    z_lo, z_hi = m.algebraic_range(cfg)
    ocp.subject_to(z_lo <= (z <= z_hi), grid="integrator_roots")
    ocp.add_objective(-takeoff_quantities(ocp.at_tf(x), p)["distance"])

    grid = rockit.GeometricGrid(problem.settings.grading) if graded else rockit.UniformGrid()
    ocp.method(rockit.DirectCollocation(N=N, degree=problem.settings.degree, scheme="radau", grid=grid))
    ocp.solver("ipopt", {"expand": expand, "print_time": False, "record_time": True, **(solver_options or {}),
                         "ipopt": {"print_level": 0, "sb": "yes", "tol": TOL,
                                   "max_iter": problem.settings.max_iter, **options}})
    t_define = time.perf_counter()
    # the guess: the simulated trajectory, interpolated at every collocation point
    t = np.asarray(sim.series["t"], dtype=float)
    states = np.stack([np.asarray(sim.series[n], dtype=float) for n in m.state_names])
    zs = np.stack([np.asarray(v, dtype=float) for v in m.algebraic_series(sim.series, cfg)])
    xi = ca.interpolant("x_guess", "linear", [t], states.T.ravel().tolist())
    zi = ca.interpolant("z_guess", "linear", [t], zs.T.ravel().tolist())
    ocp.set_initial(alpha, dec.guess)
    if guess == "points":
        ocp.set_initial(x, xi(ocp.t))
        ocp.set_initial(z, zi(ocp.t))
    elif guess == "none":
        pass
    t_guess = time.perf_counter()
    ocp._transcribe()  # builds the NLP and evaluates the guess expressions at every point
    t1 = time.perf_counter()
    try:
        sol = ocp.solve()
        status = "ok"
    except RuntimeError as exc:  # rockit raises on an unconverged solve
        sol, status = ocp.non_converged_solution, f"failed: {str(exc).splitlines()[-1][:60]}"
    t2 = time.perf_counter()
    st = sol.stats
    a = float(sol.value(alpha))
    dist = float(sol.value(takeoff_quantities(ocp.at_tf(x), p)["distance"]))
    grid_name = f"geometric {problem.settings.grading:g}" if graded else "uniform"
    opti = ocp._method.opti
    size = f"{opti.nx} / {opti.ng}"
    scaled = ", alpha0 scaled" if scale else ""
    return Row(f"rockit, {grid_name} grid{scaled}, {options_name(options)}", N, "on" if expand else "off",
               t1 - t0, t2 - t1,
               float(st.get("t_wall_total", math.nan)), evals_of(st), int(st["iter_count"]), a, dist,
               status if st.get("success") else f"failed: {st.get('return_status')}",
               detail=f"build = {t_define - t0:.2f} s defining (incl. the IDAS guess) + "
                      f"{t1 - t_guess:.2f} s transcribing and evaluating the guess; solve = "
                      f"{t2 - t1 - float(st.get('t_wall_total', 0.0)):.2f} s creating the solver"
                      f"{' (expanding to SX)' if expand else ''} + IPOPT", size=size)


# --------------------------------------------------------------------------- this project

def project_optimize_rows(cfg, problem, N: int) -> list[Row]:
    """``optimize`` with one start and no refinement check: the first call builds the NLP, the
    second (timed) reuses it. Where the settings have ``expand``, both ways; where the summary has
    ``phases``, their build and IPOPT times."""
    fields = {f.name for f in dataclasses.fields(type(problem.settings))}
    rows = []
    for expand in ((True, False) if "expand" in fields else (None,)):
        changes = {"intervals": N, "multistart": (), "refine_check": False}
        if expand is not None:
            changes["expand"] = expand
        single = problem.with_settings(**changes)
        t0 = time.perf_counter()
        first = optimize(cfg, single)
        t1 = time.perf_counter()
        again = optimize(cfg, single)
        t2 = time.perf_counter()
        s = again.summary
        ph, ph1 = s.get("phases") or {}, first.summary.get("phases") or {}
        build = float(ph1["build"]) if "build" in ph1 else max(0.0, (t1 - t0) - (t2 - t1))
        ok = first.ok and again.ok
        row = Row("optimize (square problem + trust region)", N,
                  "default" if expand is None else ("on" if expand else "off"), build, t2 - t1,
                  float(ph.get("ipopt", math.nan)), float(ph.get("ipopt_functions", math.nan)),
                  int(s.get("iterations") or 0), float(s["decision"][ALPHA]) if ok else math.nan,
                  float(s["distance"]) if ok else math.nan, "ok" if ok else str(s["status"]))
        row.idas = float(s.get("resimulated_distance") or math.nan)
        detail = ", ".join(f"{k} {v:.3f} s" if isinstance(v, float) else f"{k} {v}" for k, v in ph.items())
        row.detail = (f"phases of the timed call: {detail}" if detail else
                      "build = first call - second call; solve includes the IDAS guess and re-simulation")
        rows.append(row)
    return rows


def project_nlp(cfg, problem, N: int):
    """This project's NLP of ``problem`` on N intervals (``problem_solvers``: the transcription that
    ``optimize`` solves) as nlpsol's dict, its transcription, and the arguments of one IPOPT solve
    from the IDAS simulation of the decision's guess."""
    from longjump_ocp.ocp.solver import nlp_bounds, problem_solvers

    (dec,) = problem.decisions
    single = problem.with_settings(intervals=N)
    sim = simulate(cfg.replace(**{ALPHA: dec.guess}))
    tr = problem_solvers(cfg, single, ENDING)[0]
    lbw, ubw, lbg, ubg = nlp_bounds(tr, cfg, single)
    w0 = tr.guess_from([dec.guess], sim.summary["contact_time"], sim.series,
                       tr.model.algebraic_series(sim.series, cfg))
    nlp = {"x": tr.w, "f": -tr.distance, "g": tr.g, "p": tr.p_nlp}
    return nlp, tr, dict(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, p=np.asarray(cfg.vector()))


def solver_options(problem, options=START_OPTIONS, **extra) -> dict:
    """nlpsol's options of the one-solve rows (IPOPT quiet, :data:`TOL`, ``options``), and ``extra``."""
    return {"print_time": False, "record_time": True, **extra,
            "ipopt": {"print_level": 0, "sb": "yes", "tol": TOL, "max_iter": problem.settings.max_iter,
                      **options}}


def project_nlp_row(cfg, problem, N: int, expand: bool, options=START_OPTIONS) -> Row:
    t0 = time.perf_counter()
    nlp, tr, args = project_nlp(cfg, problem, N)
    solver = ca.nlpsol("direct", "ipopt", nlp, solver_options(problem, options, expand=expand))
    t1 = time.perf_counter()
    r = solver(**args)
    t2 = time.perf_counter()
    st = solver.stats()
    a = float(tr.unscaled(np.asarray(r["x"]).ravel()[tr.layout.w["theta"]])[0])
    return Row(f"project NLP, one IPOPT solve, {options_name(options)}", N, "on" if expand else "off",
               t1 - t0, t2 - t1, float(st.get("t_wall_total", math.nan)), evals_of(st),
               int(st["iter_count"]), a, -float(r["f"]),
               "ok" if st["success"] else f"failed: {st['return_status']}",
               size=f"{tr.layout.nw} / {tr.layout.ng}")


# --------------------------------------------------------------------------- the table

def fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def table(rows: list[Row]) -> str:
    head = ("| tool | N | expand | NLP vars / constraints | build s | solve s | in IPOPT s | evals s "
            "| iterations | alpha_opt deg | distance m | IDAS distance m | IDAS - collocation mm | status |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in rows:
        diff = (r.idas - r.distance) * 1e3
        cells = [r.tool, r.N, r.expand, r.size, fmt(r.build, ".2f"), fmt(r.solve, ".3f"), fmt(r.ipopt, ".3f"),
                 fmt(r.evals, ".3f"), r.iterations, fmt(r.alpha, ".3f"), fmt(r.distance, ".5f"),
                 fmt(r.idas, ".5f"), fmt(diff, "+.2f"), r.status]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    return "\n".join(lines)


def footer(rows: list[Row], reference: tuple[float, float] | None, grading: float) -> str:
    """Which answers IDAS confirms best, from the rows' numbers (and the golden section on IDAS)."""
    ok = [r for r in rows if r.status == "ok" and not math.isnan(r.idas)]
    if not ok:
        return "No converged row to compare against IDAS."
    out = ["Against IDAS (converged rows at the best optimum only):"]
    for n in sorted({r.N for r in ok}):
        first = {}
        for mesh in ("uniform", "graded"):
            group = [r for r in ok if r.N == n and ("uniform" in r.tool) == (mesh == "uniform")]
            if not group:
                continue
            first[mesh] = group[0]
            a = [r.alpha for r in group]
            d = [r.distance for r in group]
            e = [(r.idas - r.distance) * 1e3 for r in group]
            vs = f" ({a[0] - reference[0]:+.3f} deg from IDAS's own)" if reference else ""
            out.append(f"- N = {n}, {mesh} mesh, {len(group)} rows: alpha_opt {min(a):.4f}-{max(a):.4f} deg"
                       f"{vs}, distance {min(d):.6f}-{max(d):.6f} m, IDAS minus collocation "
                       f"{min(e):+.2f} to {max(e):+.2f} mm")
        if len(first) == 2:
            u, g = first["uniform"], first["graded"]
            closer = "graded" if abs(g.idas - g.distance) < abs(u.idas - u.distance) else "uniform"
            out.append(f"- N = {n}: the {closer} mesh's distance is the closer to its IDAS re-simulation")
    if reference is not None:
        out.append(f"- IDAS's own alpha_opt (golden section on IDAS simulations, to 0.01 deg): "
                   f"{reference[0]:.3f} deg, {reference[1]:.5f} m")
    fr = {n: Mesh(n, 3, grading).fractions() for n in sorted({r.N for r in ok})}
    sizes = "; ".join(f"N = {n}: first {f[0]:.1%} of T, last {f[-1]:.1%}, uniform {1 / n:.1%}"
                      for n, f in fr.items())
    out.append(
        "\nWhy: every row integrates the same DAE (the model's one definition) to the same ending, the "
        "tendon strain = 0 at the take-off state X_N, so rows on one mesh give one answer (the ranges above) "
        "and what separates it from IDAS is the mesh. The meshes put their resolution at opposite ends of "
        f"the contact ({sizes}): the graded one resolves the fibre-force rise after touch-down, the uniform "
        "one the last milliseconds before take-off, which fix the take-off state and so the distance; "
        "which weighs more changes with N (above). The one formulation difference, eps_SE >= 0 kept at "
        "the last Radau point (rockit; it duplicates the ending there) or dropped (this project), does not "
        "move the optimum: on the graded mesh rockit and this project agree.")
    return "\n".join(out)


def run(cfg, problem, N: int, quick: bool) -> list[Row]:
    rows = project_optimize_rows(cfg, problem, N)  # first: its first call builds its NLP cold
    rows += [rockit_row(cfg, problem, N, expand=True, graded=False),
             rockit_row(cfg, problem, N, expand=False, graded=False),
             rockit_row(cfg, problem, N, expand=True, graded=True, scale=True)]
    if not quick:
        rows += [rockit_row(cfg, problem, N, expand=True, graded=True),
                 rockit_row(cfg, problem, N, expand=True, graded=False, options={})]
    rows += [project_nlp_row(cfg, problem, N, expand=True), project_nlp_row(cfg, problem, N, expand=False)]
    if not quick:
        rows.append(project_nlp_row(cfg, problem, N, expand=True, options={}))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 20 only (under a minute)")
    args = ap.parse_args(argv)
    try:
        import rockit  # noqa: F401
    except ImportError:
        print("bench_rockit: rockit is not installed (pip install rockit-meco, or the 'peers' extra); "
              "skipped.")
        return 0

    cfg, problem = load_problem(CONFIG)
    if problem.keys != (ALPHA,):
        print(f"bench_rockit: {CONFIG.name} no longer has alpha0 as its one decision; skipped.")
        return 0
    rows = []
    for N in (20,) if args.quick else (20, 40):
        rows += run(cfg, problem, N, args.quick)
    for r in rows:
        if math.isnan(r.idas) and not math.isnan(r.alpha):
            r.idas = idas_distance(cfg, r.alpha)
    for n in {r.N for r in rows}:  # a converged answer 1 cm or more short of the best: a local optimum
        best = max((r.distance for r in rows if r.N == n and r.status == "ok"), default=math.nan)
        for r in rows:
            if r.N == n and r.status == "ok" and r.distance < best - 0.01:
                r.status = "ok: a local optimum"
    t0 = time.perf_counter()
    simulate(cfg.replace(**{ALPHA: problem.decisions[0].guess}))
    t_sim = time.perf_counter() - t0
    reference = None
    if not args.quick:  # alpha_opt of IDAS itself, as benchmarks/bench_optimize.py finds it
        from bench_optimize import golden

        a_ref, d_ref, _ = golden(cfg, lo=60.0, hi=72.0)
        reference = (a_ref, d_ref)
    print(f"alpha_opt of {CONFIG.relative_to(ROOT)} (rockit {version('rockit-meco')}, "
          f"CasADi {ca.__version__}; one process, times as ratios):\n")
    print(table(rows))
    print()
    for i, r in enumerate(rows, 1):
        if r.detail:
            print(f"{i}. {r.tool}, N = {r.N}, expand {r.expand}: {r.detail}")
    print(f"\nOne IDAS simulation (the guess; the re-simulation costs the same): {t_sim:.3f} s.\n")
    print(footer(rows, reference, problem.settings.grading))
    return 0


if __name__ == "__main__":
    sys.exit(main())
