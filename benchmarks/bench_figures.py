"""What the figures of a result folder cost, and what each change of their drawing path buys.

    python benchmarks/bench_figures.py               # each measurement best of 3
    python benchmarks/bench_figures.py --repeat 5

Measured, in one run:

(a) ``import longjump_ocp`` and ``import longjump_ocp.cli`` as fresh processes (wall time, best of
    ``--repeat``), and what importing matplotlib's Figure and Agg canvas would add to them (a
    process that imports both), i.e. the import time a run that draws no figure saves;
(b) writing the result folder of an optimum (``optimal_technique`` with ``refine_check: false``,
    ``global_points: 0`` and no multistart, solved once here) and of a simulation (``fig2``), with
    and without figures; the first folder with figures in each fresh worker process also pays for
    importing matplotlib and loading its fonts, so both the first and the best later write are given;
(c) each of the five figures (Figs. 2A-4 of the ``fig2`` jump): building it and saving it as PNG,
    in a fresh process per path, first and best later save: the present path of the package
    (:func:`longjump_ocp.plotting.jump.save_figures`: Agg canvas, fixed layout, plain-text labels, at
    most :data:`~longjump_ocp.plotting.style.TICKS` tick intervals, :data:`~longjump_ocp.plotting.style.DPI`)
    against the path it replaced (constrained layout, mathtext labels, matplotlib's default ticks,
    150 dpi), and each of those four changes alone undone, so that what each one buys is measured;
    and two candidates on top of the present path that are kept only if they pay: legends at a
    fixed corner instead of placed "best", PNG compression level 1. Matplotlib is imported
    before the figures are timed (its import is in (a)).

Times depend on the machine and its load (the figures are ratios within one run).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = ("longjump_ocp/plotting", "longjump_ocp/results.py", "longjump_ocp/ocp/solution.py",
            "longjump_ocp/__init__.py", "longjump_ocp/cli.py", "longjump_ocp/redraw.py")

#: The drawing paths of (c): name -> the changes of the present path undone (see :func:`_undo`).
PATHS = {
    "present": (),
    "constrained layout": ("layout",),
    "mathtext labels": ("mathtext",),
    "150 dpi": ("dpi",),
    "default ticks": ("ticks",),
    "replaced (all four)": ("layout", "mathtext", "dpi", "ticks"),
    "present + legend corner": ("legend",),
    "present + png compress 1": ("compress",),
}
#: The mathtext labels of the replaced path, by figure: (legend texts, x label).
MATHTEXT = {"fig2a": (("$F_G$ (ground)", "$F_{MTC}$ (muscle–tendon)"), None),
            "fig3b": ((), "leg shortening $l_{LEG,0} - l_{LEG}$ [cm]")}


def _best_process(code: str, repeat: int) -> float:
    """The best wall time [s] of ``python -c code`` as a fresh process."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
        best = min(best, time.perf_counter() - t0)
    return best


def imports(repeat: int) -> dict:
    """(a): the imports as fresh processes [s]."""
    mpl = "import matplotlib.figure, matplotlib.backends.backend_agg"
    out = {"python": _best_process("pass", repeat)}
    for name in ("longjump_ocp", "longjump_ocp.cli"):
        bare = f"import {name}; import sys; assert 'matplotlib' not in sys.modules"
        out[name] = _best_process(bare, repeat)
        out[f"{name} + matplotlib"] = _best_process(f"import {name}; {mpl}", repeat)
    return out


def _undo(fig, name: str, changes: tuple[str, ...]) -> dict:
    """Undo ``changes`` of the present path on the figure ``fig`` (figure ``name``), or apply a
    candidate (``legend``, ``compress``); returns the savefig arguments of the path."""
    kwargs = {"dpi": 150 if "dpi" in changes else None}
    if "layout" in changes:
        fig.set_layout_engine("constrained")
    for ax in fig.axes:
        if "ticks" in changes:
            ax.locator_params(nbins="auto")
        legend = ax.get_legend()
        if legend is not None and "legend" in changes:
            legend.set_loc("upper right")
        if "mathtext" in changes and name in MATHTEXT:
            texts, xlabel = MATHTEXT[name]
            for text, label in zip(legend.get_texts(), texts, strict=False):
                text.set_text(label)
            if xlabel:
                ax.set_xlabel(xlabel)
    if "compress" in changes:
        kwargs["pil_kwargs"] = {"compress_level": 1}
    return kwargs


def figure_worker(path: str, rounds: int) -> dict:
    """(c) in this process: {figure: [(build [s], save [s]) per round]} on the path ``path``."""
    import matplotlib.backends.backend_agg  # noqa: F401 - imported before the timing (see (a))
    import matplotlib.figure  # noqa: F401

    from longjump_ocp import load_config, simulate
    from longjump_ocp.plotting import jump as plots

    res = simulate(load_config("fig2"))
    drawers = dict(zip(plots._SAVED, (plots.fig2a_forces, plots.fig2b_strains, plots.fig3a_mtc_work_loops,
                                      plots.fig3b_leg_work_loop, plots.fig4_power), strict=True))
    out = {name: [] for name in drawers}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(rounds):
            for name, draw in drawers.items():
                t0 = time.perf_counter()
                fig = draw(res)
                kwargs = _undo(fig, name, PATHS[path])
                t1 = time.perf_counter()
                dpi = kwargs.pop("dpi") or plots.DPI
                file = Path(tmp) / f"{name}.png"
                fig.savefig(file, format="png", dpi=dpi, **kwargs)
                out[name].append((t1 - t0, time.perf_counter() - t1, file.stat().st_size))
    return out


def folder_worker(rounds: int) -> dict:
    """(b) in this process: [s] of each write of the optimum's and the simulation's folder."""
    from longjump_ocp import load_config, save_result, simulate
    from longjump_ocp.ocp import load_problem, optimize

    cfg, problem = load_problem("optimal_technique")
    problem = problem.with_settings(refine_check=False, global_points=0, multistart=())
    opt = optimize(cfg, problem)
    assert opt.ok, opt.summary.get("reason")
    sim = simulate(load_config("fig2"))
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, res, kw in (("optimum", opt, {}), ("simulation", sim, {})):
            for figures in (False, True):
                times = []
                for i in range(rounds):
                    t0 = time.perf_counter()
                    save_result(res, Path(tmp) / f"{label}{figures}{i}", figures=figures, **kw)
                    times.append(time.perf_counter() - t0)
                out[f"{label} folder, {'with' if figures else 'without'} figures"] = times
    return out


def _worker(args: list[str]) -> dict:
    """Run a worker of this file as a fresh process and read its JSON."""
    done = subprocess.run([sys.executable, __file__, *args], check=True, capture_output=True, text=True,
                          cwd=ROOT)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _best(runs: list[dict], key: str, index: int | None = None) -> tuple[float, float]:
    """(first, best of the later rounds) of ``key`` over the worker ``runs`` (the best first round
    of each fresh process, and the best of all later rounds)."""
    pick = (lambda x: x) if index is None else (lambda x: x[index])
    first = min(pick(r[key][0]) for r in runs)
    later = min(pick(x) for r in runs for x in r[key][1:])
    return first, later


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3, help="fresh processes per measurement (best of)")
    ap.add_argument("--figure-worker", metavar="PATH", help=argparse.SUPPRESS)
    ap.add_argument("--folder-worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.figure_worker:
        print(json.dumps(figure_worker(args.figure_worker, 3)))
        return
    if args.folder_worker:
        print(json.dumps(folder_worker(3)))
        return
    # without a bytecode cache every import compiles the package's sources (about half a second)
    pyc = "present" if any((ROOT / "longjump_ocp" / "__pycache__").glob("*.pyc")) else "absent"
    print(f"(a) imports, fresh processes, best of {args.repeat} [s] (the package's bytecode cache: {pyc})")
    imp = imports(args.repeat)
    for name, t in imp.items():
        print(f"  {name:<34} {t:6.3f}")
    for name in ("longjump_ocp", "longjump_ocp.cli"):
        print(f"  matplotlib would add to {name:<16} {imp[f'{name} + matplotlib'] - imp[name]:6.3f}")

    print(f"\n(b) result folders, {args.repeat} fresh processes, 3 writes each [s]: first write, best later")
    runs = [_worker(["--folder-worker"]) for _ in range(args.repeat)]
    for key in runs[0]:
        first, later = _best(runs, key)
        print(f"  {key:<40} {first:6.3f}  {later:6.3f}")
    for label in ("optimum", "simulation"):
        with_, without = (_best(runs, f"{label} folder, {w} figures") for w in ("with", "without"))
        print(f"  {label}: the figures cost {with_[0] - without[0]:.3f} s in a fresh process, "
              f"{with_[1] - without[1]:.3f} s later ({with_[1] / without[1]:.1f}x the folder without)")

    print(f"\n(c) each figure, a fresh process per path, best of {args.repeat}: build + save PNG [s], first "
          "round / best later round, file size")
    totals = {}
    for path in PATHS:
        runs = [_worker(["--figure-worker", path]) for _ in range(args.repeat)]
        cells, first_total, later_total = [], 0.0, 0.0
        for name in runs[0]:
            build = _best(runs, name, 0)
            save = _best(runs, name, 1)
            first_total += build[0] + save[0]
            later_total += build[1] + save[1]
            cells.append(f"{name} {build[0] + save[0]:.3f}/{build[1] + save[1]:.3f} "
                         f"{runs[0][name][0][2] / 1e3:.0f}kB")
        totals[path] = (first_total, later_total)
        print(f"  {path:<26} all five {first_total:.3f}/{later_total:.3f}   " + "  ".join(cells))
    present = totals["present"]
    print("\n  ratio to the present path (first round / later rounds): what undoing each change costs")
    for path, (first, later) in totals.items():
        print(f"  {path:<26} {first / present[0]:5.2f}x / {later / present[1]:5.2f}x")


if __name__ == "__main__":
    main()
