"""Every optimisation the command line runs, timed as a whole process, beside the rockit peer in
the same run.

    python benchmarks/bench_stack.py                 # each row once, then the peer
    python benchmarks/bench_stack.py --repeat 3      # best of three runs per row
    python benchmarks/bench_stack.py --only optimal_technique design_across_speeds
    python benchmarks/bench_stack.py --before c4a01eb  # and each row on that commit's code, same run

Each row is ``longjump-ocp COMMAND CONFIG --out DIR`` (and ``--json``), timed from the shell: the
imports, the NLP (built, or loaded from the compiled cache), the scan of the decisions' box, IPOPT,
the IDAS re-simulation with its exact-law check, the 2N check and the result folder with its data
and config (figures as the command draws them). A first run in a fresh cache directory
(``--cold``, the default compile policy ``background``) counts building the NLP symbolically and
starting its compiler. Before the timed runs each row runs once with the policy ``wait``, which
fills the cache with the compiled NLPs of the present code; the timed runs load them.

The peer: rockit (rockit-meco, on CasADi) solving the ``optimal_technique`` problem (alpha0 free,
Radau collocation of degree 3 on the same graded 40-interval mesh, the NLP expanded to SX, a
simulated guess, mu_init 1e-3; :mod:`bench_rockit`), once as a whole process from the shell and once
inside this one, and this project's ``optimize`` of the same config inside this process: wall time,
IPOPT iterations and the time per IPOPT iteration spent evaluating the NLP's functions.

``--before REV``: each row also run on the code of commit ``REV`` (a temporary git worktree of it,
imported in place of the installed package), alternating with the present code in the same run.

Times depend on the machine and its load: compare the rows with the peer's within one run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = ("longjump_ocp/ocp", "longjump_ocp/sensitivity.py", "longjump_ocp/sensitivity_report.py",
            "longjump_ocp/simulate.py", "longjump_ocp/model", "longjump_ocp/plotting",
            "longjump_ocp/compile_cache.py")

#: (command, config, target [s]) of each row.
ROWS = (
    ("optimize", "optimal_technique", 1.0),
    ("optimize", "technique_and_knee", 1.2),
    ("optimize", "optimal_design", 1.5),
    ("optimize", "optimal_excitation", 3.0),
    ("optimize", "optimal_speed_continuation", 3.0),
    ("sensitivity", "sensitivity_optimum", 3.0),
    ("optimize", "design_across_speeds", 5.0),
)


#: Runs the command line of the package at sys.argv[1] instead of the installed (editable) one.
BOOT = ("import sys; src = sys.argv.pop(1); "
        "sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]; "
        "sys.path.insert(0, src); import longjump_ocp.cli as cli; "
        "assert cli.__file__.startswith(src), cli.__file__; sys.exit(cli.main(sys.argv[1:]))")


def run_row(command: str, name: str, env: dict, src: str | None = None) -> tuple[float, dict]:
    """One whole process of ``longjump-ocp COMMAND CONFIG --out DIR --json`` (of the package at
    ``src``, if given): (wall [s], its JSON)."""
    head = [sys.executable, "-m", "longjump_ocp.cli"] if src is None else [sys.executable, "-c", BOOT, src]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = subprocess.run([*head, command, str(ROOT / "configs" / f"{name}.yaml"), "--out",
                              str(Path(tmp) / "out"), "--json"], capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
    try:
        doc = json.loads(out.stdout)
    except json.JSONDecodeError:
        doc = {"status": f"exit {out.returncode}: {out.stderr.strip().splitlines()[-1:]}"}
    return wall, doc


def phases_of(doc: dict) -> str:
    """The solve's phases [s] of a run's JSON, where it has them (a single optimum, scenarios)."""
    for where in (doc, doc.get("summary", {}), doc.get("optimum", {})):
        if isinstance(where, dict) and isinstance(where.get("phases"), dict):
            ph = where["phases"]
            return " / ".join(f"{ph.get(k, 0):.2f}" for k in ("build", "global_scan", "ipopt", "refinement"))
    return "-"


def status_of(doc: dict) -> str:
    for where in (doc, doc.get("summary", {}), doc.get("optimum", {})):
        if isinstance(where, dict) and "status" in where:
            return str(where["status"])
    return "?"


def peer_process() -> float:
    """The rockit solve of :func:`peer_rows` as a whole process from the shell [s]."""
    code = (f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import bench_rockit as b; "
            "from longjump_ocp.ocp import load_problem; cfg, p = load_problem(b.CONFIG); "
            "r = b.rockit_row(cfg, p, 40, True, True); assert r.status == 'ok', r.status")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return time.perf_counter() - t0


def peer_rows() -> list[str]:
    """rockit and this project's optimize on optimal_technique, in this process."""
    try:
        import rockit  # noqa: F401
    except ImportError:
        return ["rockit is not installed (pip install -e '.[peers]'): no peer rows"]
    import bench_rockit as b

    from longjump_ocp.ocp import load_problem, optimize

    cfg, problem = load_problem(b.CONFIG)
    r = b.rockit_row(cfg, problem, 40, True, True)
    t0 = time.perf_counter()
    res = optimize(cfg, problem)
    wall = time.perf_counter() - t0
    ph = res.summary["phases"]
    iters = res.summary["iterations"] + (res.summary.get("refinement_iterations") or 0)
    lines = ["| tool | whole process s | in this process s | IPOPT calls | iterations | IPOPT s "
             "| evaluations s | evaluations per iteration ms | distance m |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    lines.append(f"| rockit, geometric grid, expand, one solve | {peer_process():.2f} | "
                 f"{r.build + r.solve:.2f} "
                 f"| 1 | {r.iterations} | {r.ipopt:.3f} | {r.evals:.3f} | "
                 f"{1e3 * r.evals / max(r.iterations, 1):.2f} | {r.distance:.5f} |")
    lines.append(f"| longjump-ocp optimize (every start, scan, 2N check) | - | {wall:.2f} | "
                 f"{ph.get('ipopt_calls', 0) + ph.get('refinement_calls', 0)} | {iters} | "
                 f"{ph['ipopt'] + ph.get('refinement_ipopt', 0):.3f} | "
                 f"{ph['ipopt_functions'] + ph.get('refinement_functions', 0):.3f} | "
                 f"{1e3 * (ph['ipopt_functions'] + ph.get('refinement_functions', 0)) / max(iters, 1):.2f} | "
                 f"{res.distance:.5f} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=1, help="runs per row (the best is shown)")
    ap.add_argument("--only", nargs="*", help="these configs only (names without .yaml)")
    ap.add_argument("--cold", action="store_true", help="also a first run in an empty compiled cache")
    ap.add_argument("--no-peer", action="store_true", help="leave out the rockit rows")
    ap.add_argument("--before", metavar="REV", help="also run each row on the code of commit REV")
    args = ap.parse_args(argv)
    rows = [r for r in ROWS if not args.only or r[1] in args.only]
    with tempfile.TemporaryDirectory() as old:
        src = None
        if args.before:
            src = str(Path(old) / "tree")
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", src, args.before],
                           check=True, capture_output=True)
        try:
            table(rows, args, src)
        finally:
            if src:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", src],
                               capture_output=True)
    if not args.no_peer:
        print("\nThe peer, on configs/optimal_technique.yaml in this run:\n")
        print("\n".join(peer_rows()))
    return 0


def table(rows, args, src: str | None) -> None:
    """The table of whole-process times (and, with ``src``, the same rows on that code)."""
    before = f"{args.before} | " if src else ""
    print("Whole processes, `longjump-ocp COMMAND CONFIG --out DIR --json`, best of "
          f"{args.repeat} [s]:\n")
    print("| command | config | target | " + ("before: commit " + before if src else "")
          + ("first run, empty cache | " if args.cold else "")
          + "wall | build / scan / IPOPT / 2N check | status |")
    print("| --- | --- | ---: | " + ("---: | " if src else "") + ("---: | " if args.cold else "")
          + "---: | --- | --- |")
    for command, name, target in rows:
        env = dict(os.environ)
        cold = ""
        if args.cold:
            with tempfile.TemporaryDirectory() as cache:
                wall, _ = run_row(command, name, {**env, "LONGJUMP_OCP_CACHE": cache})
            cold = f"{wall:.2f} | "
        run_row(command, name, {**env, "LONGJUMP_OCP_NLP_COMPILE": "wait"})  # fills the compiled cache
        best, doc, old = math.inf, {}, math.inf
        for _ in range(args.repeat):  # (alternating with the old code, if any)
            if src:
                old = min(old, run_row(command, name, env, src)[0])
            wall, doc = run_row(command, name, env)
            best = min(best, wall)
        was = f"{old:.2f} | " if src else ""
        print(f"| {command} | {name} | < {target:g} | {was}{cold}{best:.2f} | {phases_of(doc)} "
              f"| {status_of(doc)} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
