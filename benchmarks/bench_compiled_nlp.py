"""What the compiled NLP (longjump_ocp/ocp/compiled.py) saves: IPOPT's function evaluations per
iteration and the solver's making, on configs/optimal_technique.yaml's NLP, beside the MX graph
and the whole NLP expanded to SX.

    python benchmarks/bench_compiled_nlp.py                     # N = 40 and 80, gcc -O0, -O1, -O2
    python benchmarks/bench_compiled_nlp.py --intervals 40 --flags=-O1

For each N: the NLP that ``optimize`` solves (``problem_solvers``), one IPOPT solve from the IDAS
simulation of the guess (the options of benchmarks/bench_rockit.py's one-solve rows) with

- ``MX``: the NLP as built (N calls of the expanded interval function in an MX graph);
- ``expand``: nlpsol's ``expand``, the whole NLP as one SX graph;
- ``C -Ox``: the C code of the NLP's functions (:func:`~longjump_ocp.ocp.compiled.source_of`)
  compiled by gcc with that flag, loaded with ``ca.nlpsol(name, "ipopt", library, options)``;
- ``cache hit``: :func:`~longjump_ocp.ocp.compiled.nlp_solver` finding the library of
  :data:`~longjump_ocp.ocp.compiled.FLAGS` in the cache (what a later process does: the code digest,
  the checks, the private copy, nlpsol; the NLP neither built nor traced);
- ``background``: :func:`~longjump_ocp.ocp.compiled.nlp_solver` on a miss (the symbolic solver
  made, the NLP serialised, the compiler started), and how long the detached compiler then took.

Columns: making the solver [s] (for the C rows: generating the C code + gcc + loading), IPOPT's wall
time [s], iterations, the NLP's function evaluations in IPOPT [s] (CasADi's ``t_wall_nlp_*``) and
per iteration [ms], the distance [m] and its difference from the MX row's. Times depend on the
machine and its load (gcc on a shared machine above all): compare them as ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
from bench_rockit import CONFIG, evals_of, project_nlp, solver_options

from longjump_ocp import compile_cache
from longjump_ocp.ocp import compiled, load_problem

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/ocp",
    "longjump_ocp/compile_cache.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)


@dataclasses.dataclass
class Row:
    N: int
    how: str
    make: float
    wall: float = float("nan")
    iterations: int = 0
    evals: float = float("nan")
    distance: float = float("nan")
    status: str = "-"


def timed(make):
    """(``make()``, its wall time [s])."""
    t0 = time.perf_counter()
    value = make()
    return value, time.perf_counter() - t0


def row(N: int, how: str, make, args: dict, before: float = 0.0) -> Row:
    """One IPOPT solve with the solver that ``make()`` makes (``before`` [s]: what making it took
    before that call)."""
    solver, t_make = timed(make)
    r, wall = timed(lambda: solver(**args))
    st = solver.stats()
    return Row(N, how, before + t_make, wall, int(st["iter_count"]), evals_of(st), -float(r["f"]),
               st["return_status"])


def unbuilt() -> dict:
    raise AssertionError("the NLP was built on a cache hit")


def rows_of(N: int, flags: list[str], cache: Path) -> tuple[list[Row], list[str]]:
    """The rows of one N, and notes (the transcription's time, the C code's size and its making)."""
    cfg, problem = load_problem(CONFIG)
    (nlp, tr, args), t_tr = timed(lambda: project_nlp(cfg, problem, N))
    options = solver_options(problem)
    rows = [row(N, "MX", lambda: ca.nlpsol("mx", "ipopt", nlp, options), args),
            row(N, "expand", lambda: ca.nlpsol("sx", "ipopt", nlp, {**options, "expand": True}), args)]
    source, t_gen = timed(lambda: compiled.source_of(nlp))
    notes = [f"N = {N}: {tr.layout.nw} unknowns, {tr.layout.ng} constraints; transcription (with the IDAS "
             f"guess) {t_tr:.2f} s; C code {len(source) / 1e6:.2f} MB generated in {t_gen:.2f} s"]
    key = f"bench N={N} {time.time()}"
    for flag in flags:
        # the library of FLAGS where nlp_solver looks for it, the others beside it
        lib = compiled.compiled_path(key) if (flag,) == compiled.FLAGS else cache / f"nlp_bench{flag}.so"
        _, t_gcc = timed(lambda: compile_cache._build(lib, source, (flag,)))  # noqa: B023
        rows.append(row(N, f"C {flag}", lambda: ca.nlpsol("c", "ipopt", str(lib), options), args,  # noqa: B023
                        t_gen + t_gcc))
        notes.append(f"gcc {flag}: {t_gcc:.1f} s, {lib.stat().st_size / 1e6:.2f} MB")
        if (flag,) == compiled.FLAGS:
            compiled.code_digest.cache_clear()  # as in a new process
            rows.append(row(N, "cache hit", lambda: compiled.nlp_solver("hit", key, unbuilt, options), args))
    os.environ[compiled.POLICY_ENV] = "background"
    rows.append(row(N, "background", lambda: compiled.nlp_solver("first", key + " new", lambda: nlp, options),
                    args))
    _, t_child = timed(compiled.wait_for_compiles)
    ok = compile_cache.damage(compiled.compiled_path(key + " new")) is None
    notes.append(f"the background compiler finished {t_child:.1f} s after that solve "
                 f"(library {'checked' if ok else 'MISSING'})")
    return rows, notes


def table(rows: list[Row]) -> str:
    lines = ["| N | NLP functions | making the solver s | IPOPT wall s | iterations | evaluations s "
             "| per iteration ms | distance m | minus MX m | status |",
             "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    mx = {r.N: r.distance for r in rows if r.how == "MX"}
    for r in rows:
        lines.append(f"| {r.N} | {r.how} | {r.make:.3f} | {r.wall:.3f} | {r.iterations} | {r.evals:.3f} | "
                     f"{1e3 * r.evals / max(r.iterations, 1):.2f} | {r.distance:.10f} | "
                     f"{r.distance - mx[r.N]:+.1e} | {r.status} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, nargs="+", default=[40, 80])
    ap.add_argument("--flags", type=lambda s: s.split(","), default=["-O0", "-O1", "-O2"],
                    help="gcc's optimisation flags to compare, comma-separated (--flags=-O0,-O1)")
    a = ap.parse_args()
    rows, notes = [], []
    with tempfile.TemporaryDirectory() as cache:
        os.environ[compile_cache.CACHE_ENV] = cache
        for N in a.intervals:
            os.environ[compiled.POLICY_ENV] = "wait"
            r, n = rows_of(N, a.flags, Path(cache))
            rows += r
            notes += n
            print(table(r), *n, sep="\n", flush=True, file=sys.stderr)
    print(table(rows))
    print(*(f"- {n}" for n in notes), sep="\n")


if __name__ == "__main__":
    main()
