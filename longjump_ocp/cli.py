"""Command line of longjump-ocp.

    longjump-ocp --version
    longjump-ocp keys [PATTERN] [--json]
    longjump-ocp configs [--copy NAME FILE]
    longjump-ocp simulate CONFIG [--set KEY=VALUE ...] [--out DIR [--no-figures]] [--json] [--debug]
    longjump-ocp sweep CONFIG [--set KEY=VALUE ...] [--out DIR [--no-figures]] [--store DIR.zarr]
                       [--scheduler threads|local|tcp://HOST:PORT [--workers N]] [--json] [--debug]
    longjump-ocp optimize CONFIG [--set KEY=VALUE ...] [--out DIR [--no-figures]] [--json] [--debug]
    longjump-ocp sensitivity CONFIG [--set KEY=VALUE ...] [--out DIR [--no-figures]] [--json] [--debug]
    longjump-ocp gsa CONFIG [--set KEY=VALUE ...] [--out DIR [--no-figures]] [--json] [--debug]
    longjump-ocp fig7 CONFIG [--set KEY=VALUE ...] [--out DIR [--no-figures]] [--json] [--debug]
    longjump-ocp replicate [CONFIG] [--out DIR] [--alpha-step DEG] [--set KEY=VALUE ...] [--debug]
    longjump-ocp plot DIR [--format png|pdf|svg] [--json] [--debug]

CONFIG is a YAML file, or the name of a shipped config (``fig2``, ``fig5``, ...: ``longjump-ocp
configs`` lists them), which works from any folder.

Exit codes:
    0    success
    1    internal error (a bug): one line on standard error; ``--debug`` (or the environment variable
         ``LONGJUMP_OCP_DEBUG=1``) shows the traceback
    2    bad input: a config key or value, an ``--out`` folder that cannot be written (checked before
         the computation starts), a damaged result folder, a file that cannot be read or written,
         a Dask scheduler that cannot be reached or a chunk that raised on it (``sweep
         --scheduler``); one line on standard error
    3    ran, but there is no answer: ``simulate`` did not take off or the take-off is not a long jump,
         ``optimize``/``fig7`` found no converged optimum, or only a local one (``local_optimum``: a
         plausible point of the global check's scan jumps further; its numbers are printed and
         saved), ``sensitivity`` had nothing to differentiate,
         ``gsa`` had no analysis (jumps without take-off under ``failed: refuse``, a constant output)
         (status and reason are reported as usual), ``plot`` found no figures to draw (a failed
         optimum's folder, left as it was); ``sweep --scheduler``: the cluster stopped
         computing (its workers died, were stopped or are gone, its scheduler went away; a store
         keeps the chunks done, the same command resumes it): one line on standard error
    130  interrupted (Ctrl-C, SIGINT); 143 terminated (SIGTERM): a previous result folder at ``--out``
         is left as it was, nothing is written or printed on standard output (even when the signal
         arrived inside a solver that then returned), one line on standard error
    141  standard output was closed by its reader (``longjump-ocp ... | head -1``): nothing more is
         printed; a result folder at ``--out`` was written whole as usual

A command's standard output is printed when it has finished.

``--out`` folders are written whole or not at all and carry a manifest (see
:mod:`longjump_ocp.folders`): an existing result folder there is replaced, any other existing file or
folder is refused (exit 2) so that nothing of yours is deleted. Their figures are drawn after the data
files; ``--no-figures`` writes the data and config only, and ``longjump-ocp plot DIR`` draws the figures
of a result folder later (or again, in another format). A command that draws no figure never imports
matplotlib.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import signal
import socket
import sys
import traceback
import warnings
from pathlib import Path

import longjump_ocp as lj
from longjump_ocp import ConfigError, folders, load_config, shipped, simulate, studies
from longjump_ocp.config import SECTIONS, key_reference, read_config_file, task_sections
from longjump_ocp.console import DEBUG_ENV
from longjump_ocp.folders import ResultFolderError
from longjump_ocp.key_table import keys_markdown, keys_text
from longjump_ocp.plotting import style
from longjump_ocp.plotting.study import save_study_figures
from longjump_ocp.studies.scheduler import ClusterLost, parse_scheduler

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_NO_TAKEOFF = 0, 1, 2, 3
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


Terminated = folders.Terminated  # SIGTERM as an exception (a BaseException, like KeyboardInterrupt)
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: standard output was closed by its reader (``| head``)
#: How often [s] a signal that C code swallowed (CasADi turns it into an IPOPT status) is raised again.
REARM = 0.1


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``longjump-ocp: error: ... (longjump-ocp COMMAND --help)``."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"longjump-ocp: error: {message} ({self.prog} --help)\n")


class _Version(argparse.Action):
    """``--version``: the installed package's version, read when asked (not at every start-up)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"longjump-ocp {lj.__version__}")  # (on stdout, as argparse's own version action)
        parser.exit()


def _debug_flag(parser) -> None:
    """``--debug`` on a subcommand (absent unless given, so the top-level flag is not overwritten)."""
    parser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help=f"show the traceback of an error (or set {DEBUG_ENV}=1)")


def _command(sub, name: str, help: str, config_help: str, out_help: str, *, replicate: bool = False,
             figures: bool = True):
    """A subcommand with the common arguments: CONFIG, --set (repeatable), --out, --json, and
    --no-figures when its folder has figures (``replicate``: CONFIG optional, --out required, no
    --json, no --no-figures)."""
    cmd = sub.add_parser(name, help=help)  # a _Parser too (argparse uses the parent's class)
    cmd.add_argument("config", help=config_help, **({"nargs": "?"} if replicate else {}))
    cmd.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a model key, e.g. --set touchdown.angle_of_attack=65 (repeatable)")
    if replicate:  # a report is always written: its folder has a default
        cmd.add_argument("--out", metavar="DIR", default="replication",
                         help=out_help + " (default: replication)")
    else:
        cmd.add_argument("--out", metavar="DIR", help=out_help)
    if figures and not replicate:
        cmd.add_argument("--no-figures", action="store_true",
                         help="with --out: write the data and config only (no figures, matplotlib not "
                         "imported); longjump-ocp plot DIR draws them later")
    if not replicate:
        cmd.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    _debug_flag(cmd)
    return cmd


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="longjump-ocp", description="The long-jump take-off model of Seyfarth, Blickhan & "
                 "Van Leeuwen (2000): simulate a jump, sweep parameter studies, optimise technique and "
                 "muscle design, fit an athlete, explore live. 'longjump-ocp COMMAND --help' for a command; "
                 "the documentation: README.md and docs/ (pip install '.[docs]' && mkdocs serve).")
    ap.add_argument("--debug", action="store_true",
                    help=f"show the traceback of an error (or set {DEBUG_ENV}=1)")
    ap.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    sub = ap.add_subparsers(dest="command", required=True)
    keys = sub.add_parser("keys", help="list the config keys (default, allowed range, meaning); PATTERN "
                          "filters by name, e.g. longjump-ocp keys muscle")
    keys.add_argument("pattern", nargs="?", default="", help="show the keys whose name contains this")
    keys.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    keys.add_argument("--markdown", action="store_true",
                      help="print the table as a Markdown page (the documentation's key reference)")
    _debug_flag(keys)
    shipped_cmd = sub.add_parser("configs", help="list the shipped configs (each usable by name, e.g. "
                                 "longjump-ocp simulate fig2) or copy one out to edit")
    shipped_cmd.add_argument("--copy", nargs=2, metavar=("NAME", "FILE"),
                             help="copy the shipped config NAME to FILE (which must not exist)")
    _debug_flag(shipped_cmd)
    _command(sub, "simulate", "simulate one take-off with IDAS",
             "YAML config or a shipped config's name (longjump-ocp keys lists the keys; missing keys "
             "take defaults)",
             "write the result folder and the figures here")
    sweep = _command(sub, "sweep", "run a parameter study (configs/fig5.yaml, ...) on the batch engine",
                     "YAML config with a 'study' section",
                     "write the result folder: study.nc (the labelled Dataset, netCDF), config.yaml and "
                     "study.json; a grid or one-at-a-time study also its figures")
    sweep.add_argument("--table", action="store_true",
                       help="print the table of values even with --out (without --out it is printed)")
    sweep.add_argument("--store", metavar="DIR.zarr",
                       help="write the study chunk by chunk to this Zarr store (any kind); run the same "
                       "command again to compute only the chunks it does not have (a killed run "
                       "resumes); open it with longjump_ocp.studies.open_study")
    sweep.add_argument("--scheduler", default="threads", metavar="threads|local|tcp://HOST:PORT",
                       help="where the chunks of the study run: threads (default: this "
                       "process), local (a Dask cluster of worker processes started here, one per core) "
                       "or the address of a running Dask scheduler; the numbers are the same on each")
    sweep.add_argument("--workers", type=int, metavar="N",
                       help="with --scheduler local: the number of worker processes (default: one per "
                       "core; at most four per core)")
    _command(sub, "optimize", "optimal technique / muscle design by direct collocation",
             "YAML config with an 'optimize' section (and 'scenarios' for a design shared by several)",
             "write optimum.json, the optimal trajectory, figures (scenarios: optimum.json and each "
             "scenario's trajectory)")
    _command(sub, "sensitivity", "gradient report: which property buys how many centimetres",
             "YAML config with a 'sensitivity' section (and 'optimize' for optima)",
             "write sensitivity.md, sensitivity.json, tornado.png, config.yaml")
    _command(sub, "gsa", "global sensitivity: Sobol' indices or Morris screening over ranges of keys, "
             "beside the gradient ranking",
             "YAML config with a 'gsa' section (keys and ranges, method, samples, outputs)",
             "write gsa.md, gsa.json, gsa.png, config.yaml")
    _command(sub, "fig7", "the paper's Fig. 7: alpha_opt against v0 for three models",
             "YAML config with 'optimize' (continuation over speed) and 'fig7'",
             "write fig7.json, fig7.png and config.yaml")
    fit = _command(sub, "fit", "fit muscle and tendon properties to a measured take-off (force plate, "
                   "motion capture), with uncertainties, then the fitted athlete's optimal technique",
                   "YAML config with a 'fit' section (the data file, the parameters with bounds; "
                   "see configs/athlete.yaml)",
                   "write fit.json, channels.npz, the data, config.yaml, report.md and figures")
    fit.add_argument("--data", metavar="FILE.csv",
                     help="the take-off data to fit instead of the config's fit.data (relative to the "
                     "current folder; --set fit.data=FILE.csv is the same)")
    rep = _command(sub, "replicate", "report every result of the paper beside the project's value",
                   "base config (default: the paper's Fig. 2 defaults; a replication folder's config.yaml "
                   "re-runs it)", "folder for replication.md and figures", replicate=True)
    rep.add_argument("--alpha-step", type=float, metavar="DEG",
                     help="step of the alpha0 grids [deg] (default: the config's replicate section, "
                          "else 0.5)")
    synth = sub.add_parser(
        "synth", help="make synthetic take-off data (a CSV of forces and positions, marked synthetic): "
        "the config's jump sampled with Gaussian noise",
        description="Simulate the config's jump and write it as take-off data, sampled like a force plate "
        "at t = k / rate from touch-down to a little after take-off: t [s], the ground reaction force Fx, "
        "Fy [N] and optionally the hip position x, y [m] (relative to the foot), with Gaussian noise. The "
        "comment lines mark the file synthetic and say how it was made.")
    synth.add_argument("config", help="YAML config or a shipped config's name: the true parameters")
    synth.add_argument("--out", metavar="FILE.csv", required=True, help="write the CSV file here")
    synth.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="override a model key, e.g. --set muscle.max_stress=2.5e5 (repeatable)")
    synth.add_argument("--rate", type=float, metavar="HZ", help="sampling rate [Hz] (default: 1000)")
    synth.add_argument("--noise", type=float, metavar="FRACTION",
                       help="force noise: standard deviation as a fraction of the peak force (default: 0.03)")
    synth.add_argument("--position-noise", type=float, metavar="M",
                       help="position noise: standard deviation [m] of x and y (default: 0.002)")
    synth.add_argument("--channels", metavar="Fx,Fy,x,y",
                       help="the columns besides t: Fx and Fy, optionally x and y (default: Fx,Fy)")
    synth.add_argument("--after", type=float, metavar="S",
                       help="how long [s] to sample after take-off, force ~0 (default: 0.02)")
    synth.add_argument("--seed", type=int, metavar="N", help="seed of the noise (default: 0)")
    _debug_flag(synth)
    explore = sub.add_parser("explore", help="serve the live explorer: sliders over the run-up, the "
                             "technique and the muscle, the jump redrawn in the browser (needs Panel)")
    explore.add_argument("config", nargs="?", default=None,
                         help="the base config (default: the paper's Fig. 2 defaults)")
    explore.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                         help="override a model key of the base config (repeatable)")
    explore.add_argument("--port", type=int, default=5006, help="the port (default: 5006)")
    explore.add_argument("--address", default="127.0.0.1",
                         help="the address to listen on (default: 127.0.0.1, this machine only)")
    explore.add_argument("--show", action="store_true", help="open the page in a browser")
    _debug_flag(explore)
    export = sub.add_parser("export", help="write the take-offs of a result folder (a simulation, an "
                            "optimum, a continuation) as OpenSim files: <name>_states.sto and "
                            "<name>_grf.mot, <name> takeoff, optimum, scenario_<i> or <key>_<value>")
    export.add_argument("folder", metavar="DIR", help="a result folder written by simulate, or by optimize "
                        "(an optimum, several scenarios, a continuation)")
    export.add_argument("--to", required=True, metavar="FOLDER",
                        help="the folder the OpenSim files are written into (made if missing)")
    export.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    _debug_flag(export)
    plot = sub.add_parser("plot", help="draw the figures of a result folder (again, or for the first time "
                          "after --no-figures); the folder stays a verified result folder")
    plot.add_argument("folder", metavar="DIR", help="a result folder written by simulate, optimize, sweep, "
                      "sensitivity, gsa, fig7 or fit")
    plot.add_argument("--format", default="png", metavar="|".join(style.FORMATS),
                      help="file format of the figures (default: png); figures in other formats stay")
    plot.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    _debug_flag(plot)
    return ap


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _keys(args) -> int:
    """The key reference (generated from the config schema), filtered by name."""
    rows = key_reference(args.pattern)
    if not rows:
        raise ConfigError(f"keys {args.pattern!r}: no config key contains it; sections: "
                          f"{', '.join((*SECTIONS, *task_sections()))} (longjump-ocp keys lists every key)")
    if args.json:
        print(json.dumps({r.key: r._asdict() for r in rows}))
        return EXIT_OK
    if args.markdown:
        print(keys_markdown(rows), end="")
        return EXIT_OK
    print(keys_text(rows))
    return EXIT_OK


def _configs(args) -> int:
    """List the shipped configs with their purpose, or copy one out (never over an existing file)."""
    if args.copy is None:
        names = shipped.names()
        if not names:
            raise ConfigError(f"no shipped configs in {shipped.folder()} (the installation is incomplete)")
        width = max(map(len, names))
        print(f"shipped configs (use a name in place of a file, e.g. longjump-ocp simulate fig2; "
              f"they are in {shipped.folder()}):")
        for name in names:
            print(f"  {name:<{width}}  {shipped.purpose(name)}")
        return EXIT_OK
    name, target = args.copy
    try:
        source = shipped.path(name)
    except ValueError as exc:
        raise ConfigError(f"configs --copy {name}: {exc}") from None
    files, present = _files_beside(name, source, target)
    _write_new(f"configs --copy {name} {target}", target, source.read_bytes())
    for src, dst in files:
        _write_new(f"configs --copy {name} {target}", dst, src.read_bytes())
    said = "".join([f", and {dst} beside it (the data file it reads)" for _, dst in files]
                   + [f"; the data file it reads, {dst}, is there already" for dst in present])
    print(f"wrote {target} (a copy of the shipped config {name}; edit it and run "
          f"longjump-ocp COMMAND {target}){said}")
    return EXIT_OK


def _files_beside(name: str, source, target: str) -> tuple[list, list]:
    """The files the shipped config ``name`` refers to (its fit data): (shipped file, copy beside
    ``target``) pairs to write, which keep its relative references valid, and the copies that are
    there already with the same bytes. An existing different file, or ``target`` itself, is refused
    before anything is written."""
    from pathlib import Path

    from .fit.section import referenced_files

    where = f"configs --copy {name} {target}"
    if os.path.lexists(target):
        raise ConfigError(f"{where}: {target} exists; not overwritten")
    pairs, present = [], []
    for ref in referenced_files(read_config_file(source)):
        src, dst = source.parent / ref, Path(target).parent / ref
        if not os.path.lexists(dst):
            pairs.append((src, dst))
        elif dst.is_file() and dst.read_bytes() == src.read_bytes():
            present.append(dst)
        else:
            raise ConfigError(f"{where}: {dst} exists and differs from the shipped {ref} (the data the "
                              "config reads); not overwritten")
    return pairs, present


def _write_new(where: str, target, data: bytes) -> None:
    """Write ``data`` to a new file ``target``; an existing one is refused, never overwritten."""
    try:
        with open(target, "xb") as f:  # "x": an existing file is refused, never overwritten
            f.write(data)
    except FileExistsError:
        raise ConfigError(f"{where}: {target} exists; not overwritten") from None


def _study_figures(res):
    """What draws a study's figures into its folder (matplotlib imported only then)."""
    def draw(folder):
        save_study_figures(res, folder)
    return draw


def _simulate(args) -> int:
    cfg = load_config(args.config, args.overrides)
    _check_out(args)
    res = simulate(cfg)
    if args.out:  # data, then figures: one folder, whole or not at all
        lj.save_result(res, args.out, figures=not args.no_figures)
    if args.json:
        print(json.dumps({**{k: _jsonable(v) for k, v in res.summary.items()},
                          "plausibility": res.plausibility}))
    else:
        print(res.text())
        if args.out:
            figures = _figures_said(args, "fig2a-fig4.png")
            print(f"wrote {args.out}/ (summary.json, config.yaml, timeseries.csv/.npz{figures})")
    return EXIT_OK if res.ok else EXIT_NO_TAKEOFF


class _Progress:
    """A progress bar on standard error (tqdm), only on a terminal and never with ``--json`` (CI logs
    and JSON output stay clean). Called as ``progress(done, total, text)`` by the long runs."""

    def __init__(self, label: str, args=None):
        self.label, self.bar = label, None
        self.on = sys.stderr.isatty() and not getattr(args, "json", False)

    def __call__(self, done: int, total: int, what: str = "jumps") -> None:
        if not self.on:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.label, file=sys.stderr, leave=False, dynamic_ncols=True,
                            bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed}] {postfix}")
        self.bar.total = total
        self.bar.n = done
        self.bar.set_postfix_str(what, refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _computed(label: str, args, run):
    """``run(progress)`` with a progress bar, its result saved to ``--out`` if given (with its
    figures unless ``--no-figures``) by :func:`longjump_ocp.save_result`."""
    progress = _Progress(label, args)
    try:
        res = run(progress)
    finally:
        progress.close()
    if args.out:
        lj.save_result(res, args.out, figures=not args.no_figures)
    return res


def _figures_said(args, names: str) -> str:
    """The figures in a "wrote DIR/ (...)" line: their names, or how to draw them later."""
    return f"; no figures: longjump-ocp plot {args.out} draws them" if args.no_figures else f", {names}"


def _sweep(args) -> int:
    """Any study, one pipeline: in memory or chunk by chunk into ``--store`` (resumable), on
    ``--scheduler``; ``--out`` writes its result folder (the Dataset as study.nc)."""
    parse_scheduler(args.scheduler)  # a bad value is refused before any computation
    cfg, study = lj.load_study(args.config, args.overrides)
    _check_out(args)
    # a store that cannot be resumed is refused before a cluster is started; a complete one needs none
    complete = bool(args.store) and studies.check_resumable(cfg, study, args.store)
    where = ("threads", None) if complete else (args.scheduler, args.workers)
    progress = _Progress("sweep", args)
    run = {}
    try:
        with studies.open_backend(*where) as backend:
            if args.store:
                run = {"store": args.store, **studies.run_to_store(cfg, study, args.store, progress, backend)}
            elif study.designed:
                ds = studies.run_design(cfg, study, progress, backend)
            else:  # (its Dataset is built for --out only: xarray is most of a small grid's time)
                res = lj.run_study(cfg, study, progress, backend)
    finally:
        progress.close()
    if study.designed:
        return _design_sweep(cfg, study, args, run, None if args.store else ds)
    if args.store:
        res = lj.StudyResult.from_xarray(studies.open_study(args.store))
    if args.out:
        res.save(args.out, draw=None if args.no_figures else _study_figures(res))
    doc = {**res.to_json_dict(), **run, **({"out": args.out} if args.out else {})}
    if args.json:
        print(json.dumps(doc))
        return EXIT_OK
    print(res.text(table=bool(args.table or not args.out), doc=doc))
    _print_written(args, run, f"study.json, study.nc, config.yaml{_figures_said(args, 'figures')}")
    return EXIT_OK


def _print_written(args, run: dict, files: str) -> None:
    """The lines that say what a sweep wrote: its store's chunks, its result folder's files."""
    if args.store:
        print(f"wrote {args.store} ({run['computed']} of {run['chunks']} chunks computed now, "
              f"{run['already']} already there)")
    if args.out:
        print(f"wrote {args.out}/ ({files})")


def _design_sweep(cfg, study, args, run: dict, ds) -> int:
    """The summary of a factorial or sampled design (``ds``: its Dataset, None when it is in the
    store: a design of up to 10^8 jumps is summarised from its store and read whole only for
    ``--out``)."""
    if args.store:
        doc = studies.store_summary(args.store)
        if args.out:
            ds = studies.open_study(args.store)
    else:
        doc = studies.summary(ds)
    doc = {"kind": study.kind, "keys": list(study.keys), "shape": list(study.shape), **run, **doc}
    if args.out:
        studies.save_dataset(ds, args.out, doc)
        doc["out"] = args.out
    if args.json:
        print(json.dumps(doc))
        return EXIT_OK
    print("\n".join(studies.design_lines(study, doc, cfg.batch.step)))
    _print_written(args, run, "study.nc, study.json, config.yaml")
    return EXIT_OK


def _continuation(cfg, problem, args) -> int:
    from .ocp.continuation_result import ContinuationResult

    progress = _Progress("continuation", args)
    runs = lj.continuation(cfg, problem, problem.continuation_key, problem.continuation_values, progress)
    progress.close()
    res = ContinuationResult(cfg, problem, runs)
    if args.out:  # one result folder, whole or not at all, with every value's optimum in it
        lj.save_result(res, args.out, figures=not args.no_figures)
    key = problem.continuation_key
    if args.json:
        rows = [dict(r.summary, **{key: float(v)}) for r, v in zip(runs, res.values, strict=True)]
        print(json.dumps({"continuation": {"key": key, "values": list(res.values)}, "results": rows},
                         default=float))
    else:
        print(res.text())
        if args.out:
            print(f"wrote {args.out}/ (continuation.json, config.yaml, each value's optimum in run_N/"
                  f"{_figures_said(args, 'continuation.png')})")
    return EXIT_OK if res.ok else EXIT_NO_TAKEOFF


def _optimize_scenarios(args) -> int:
    """``optimize`` of a config with a ``scenarios`` section: shared decisions over several
    scenarios (see :mod:`longjump_ocp.ocp.scenarios`)."""
    from .ocp import scenarios

    cfg, design = scenarios.load_scenarios(args.config, args.overrides)
    _check_out(args)
    if design.continuation_key:
        return _continuation(cfg, design, args)
    res = _computed("optimize", args, lambda progress: scenarios.optimize_scenarios(cfg, design,
                                                                                     progress=progress))
    if args.json:
        print(json.dumps(_jsonable_tree(res.summary), default=float))
        return EXIT_OK if res.ok else EXIT_NO_TAKEOFF
    print(res.text())
    if args.out:
        print(f"wrote {args.out}/ (optimum.json, collocation.npz, config.yaml, each scenario's "
              "re-simulation in scenario_N/)")
    return EXIT_OK if res.ok else EXIT_NO_TAKEOFF


def _jsonable_tree(value):
    if isinstance(value, dict):
        return {k: _jsonable_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_jsonable_tree(v) for v in value]
    return _jsonable(value)


def _optimize(args) -> int:
    from .ocp import scenarios

    if scenarios.has_scenarios(args.config):
        return _optimize_scenarios(args)
    cfg, problem = lj.load_problem(args.config, args.overrides)
    _check_out(args)
    if problem.continuation_key:
        return _continuation(cfg, problem, args)
    res = _computed("optimize", args, lambda progress: lj.optimize(cfg, problem, progress=progress))
    if args.json:
        print(json.dumps({k: _jsonable(v) for k, v in res.summary.items()}, default=float))
    else:
        print(res.text())
        if args.out:
            print(f"wrote {args.out}/ (optimum.json, collocation.npz, config.yaml, the re-simulation"
                  f"{_figures_said(args, 'its figures')})")
    return EXIT_OK if res.ok else EXIT_NO_TAKEOFF


def _report(args, label: str, build, failure, files: str, figure: str) -> int:
    """A report command: ``build(progress)`` -> the report document (its markdown printed, the rest
    with ``--json``); ``failure`` (no answer to report) is one line and exit code 3. ``files`` and
    ``figure``: what its folder holds."""
    _check_out(args)
    progress = _Progress(label, args)
    try:
        doc = build(progress)
    except failure as exc:
        print(f"longjump-ocp: {exc}", file=sys.stderr)
        return EXIT_NO_TAKEOFF
    finally:
        progress.close()
    if args.json:
        print(json.dumps({k: v for k, v in doc.items() if k != "markdown"}, default=float))
    else:
        print(doc["markdown"])
        if args.out:
            print(f"wrote {args.out}/ ({files}{_figures_said(args, figure)})")
    return EXIT_OK


def _sensitivity(args) -> int:
    cfg, spec = lj.load_sensitivity(args.config, args.overrides)
    from longjump_ocp.sensitivity import NothingToDifferentiate

    # NothingToDifferentiate: no take-off or no optimum (any other error is a bug)
    return _report(args, "sensitivity",
                   lambda progress: lj.build_report(cfg, spec, args.out, progress=progress,
                                                    figures=not args.no_figures),
                   NothingToDifferentiate, "sensitivity.md, sensitivity.json, config.yaml", "tornado.png")


def _gsa(args) -> int:
    cfg, spec = lj.load_gsa(args.config, args.overrides)
    # GsaFailed: no take-offs to analyse, or a constant output
    return _report(args, "gsa",
                   lambda progress: lj.build_gsa_report(cfg, spec, args.out, progress=progress,
                                                        figures=not args.no_figures),
                   lj.GsaFailed, "gsa.md, gsa.json, config.yaml", "gsa.png")


def _fig7(args) -> int:
    cfg, problem, variants = lj.load_fig7(args.config, args.overrides)
    _check_out(args)
    progress = _Progress("fig7", args)
    data = lj.run_fig7(cfg, problem, variants, progress=progress)
    progress.close()
    if args.out:
        lj.save_fig7(data, args.out, cfg, problem, figures=not args.no_figures)
    if args.json:
        print(json.dumps(data, default=float))
    else:
        speeds = next(iter(data.values()))["speeds"]
        print("  v0 [m/s]  " + "  ".join(f"{n + ' opt/sweep':>26}" for n in data))
        for i, v in enumerate(speeds):
            cells = []
            for d in data.values():
                a, b = d["optimisation"][i], d["sweep"][i]
                ta, tb = ("-" if x is None else f"{x:.2f}" for x in (a, b))
                cells.append(f"{ta:>12} / {tb:<11}")
            print(f"  {v:<9g} " + "  ".join(cells))
        if args.out:
            print(f"wrote {args.out}/ (fig7.json, config.yaml{_figures_said(args, 'fig7.png')})")
    ok = all(s == "optimal" for d in data.values() for s in d["status"])
    return EXIT_OK if ok else EXIT_NO_TAKEOFF


def _replicate(args) -> int:
    # (the paper's layer is imported by the commands that use it: not by a sweep's start-up)
    from longjump_ocp.paper.cases import READING_TITLES, READINGS
    from longjump_ocp.paper.compare import count_verdicts, verdict_kind
    from longjump_ocp.paper.replicate import load_replicate
    from longjump_ocp.paper.replicate import parse_section as parse_replicate

    cfg, settings = load_replicate(args.config, args.overrides)
    if args.alpha_step is not None:
        settings = parse_replicate({**settings, "alpha_step": args.alpha_step})
    _check_out(args)
    progress = _Progress("replicate", args)
    rows = lj.replicate(cfg, args.out, progress=progress, alpha_step=settings["alpha_step"])
    progress.close()
    for reading in READINGS:
        n = count_verdicts(rows, reading)
        print(f"{READING_TITLES[reading]}: {n['agrees']} of {len(rows)} rows agree with the paper, "
              f"{n['differs']} differ" + (f", {n['not computed']} not computed" if n["not computed"] else ""))
    differ = [rid for rid, row in rows.items() if verdict_kind(row[f"verdict_{READINGS[0]}"]) == "differs"]
    if differ:
        print(f"differ in the {READING_TITLES[READINGS[0]]}: {', '.join(differ)}")
    print(f"wrote {args.out}/ (replication.md with every row and its difference, replication.json, "
          "figures, studies, config.yaml)")
    return EXIT_OK


def _synth(args) -> int:
    """Synthetic take-off data from the config's jump, written atomically to ``--out``; the command
    that made them is the last comment line."""
    from pathlib import Path

    from .fit.data import write_measured
    from .fit.synthetic import NoTakeoff, synthesize

    cfg = load_config(args.config, args.overrides)
    out = Path(args.out)
    if out.is_dir():
        raise ConfigError(f"--out {args.out}: a folder; give the CSV file to write")
    if not out.resolve().parent.is_dir():
        raise ConfigError(f"--out {args.out}: its folder does not exist")
    options = {"rate": args.rate, "noise": args.noise, "position_noise": args.position_noise,
               "channels": args.channels, "after": args.after, "seed": args.seed}
    given = {k: v for k, v in options.items() if v is not None}
    try:
        data = synthesize(cfg, **given)
    except NoTakeoff as exc:
        print(f"longjump-ocp: {exc}", file=sys.stderr)
        return EXIT_NO_TAKEOFF
    words = ["longjump-ocp synth", args.config, "--out", args.out, *(f"--set {s}" for s in args.overrides)]
    for k, v in given.items():
        words.append(f"--{k.replace('_', '-')} " + (f"{v:.10g}" if isinstance(v, float) else str(v)))
    write_measured(out, data, comments=(*data.comments, f"made with: {' '.join(words)}"))
    print(f"wrote {args.out} (synthetic take-off data, marked so in its comments: "
          f"t,{','.join(data.channels)}, {len(data.t)} samples from t = 0 to {data.t[-1]:.6g} s)")
    return EXIT_OK


def _fit(args) -> int:
    """Fit, then the athlete's optimum with propagated error bars (and the bootstrap, if asked)."""
    from .fit import load_fit
    from .fit.athlete import fit_athlete
    from .fit.lab import read_fit_data

    cfg, spec, problem = load_fit(args.config, args.overrides, data=args.data)
    # the data are read and checked before anything is computed, like the --out folder
    cfg, measured = read_fit_data(cfg, spec)
    _check_out(args)
    res = _computed("fit", args,
                    lambda progress: fit_athlete(cfg, spec, problem, measured, progress=progress))
    s = res.summary
    if args.json:
        print(json.dumps(_jsonable_tree(s), default=float))
    else:
        print(res.text())
        if args.out:
            print(f"wrote {args.out}/ (fit.json, channels.npz, the data, config.yaml, report.md"
                  f"{_figures_said(args, 'figures')})")
    return EXIT_OK if res.ok else EXIT_NO_TAKEOFF


def _plot(args) -> int:
    """The figures of a result folder drawn (again) from its verified data (:mod:`.redraw`)."""
    from .redraw import NoFigures, redraw

    try:
        kind, paths = redraw(args.folder, args.format)
    except NoFigures as exc:
        print(f"longjump-ocp: {exc}", file=sys.stderr)
        return EXIT_NO_TAKEOFF
    if args.json:
        print(json.dumps({"folder": args.folder, "kind": kind, "format": args.format, "figures": paths}))
    else:
        print(f"drew {len(paths)} figures into {args.folder}/ ({kind} result: {', '.join(paths)}); "
              "its manifest lists them")
    return EXIT_OK


def _explore(args) -> int:
    """Serve the explorer until interrupted (its output is not held back: it runs until stopped)."""
    try:
        import panel  # noqa: F401
    except ImportError:
        _error("explore needs Panel: pip install 'longjump-ocp[explore]'")
        return EXIT_BAD_INPUT
    from .explorer import serve

    if not 0 < args.port < 65536:
        _error(f"error: --port {args.port}: must be a port number in 1-65535 (0, any free port, is not "
               "taken: the page's address must be known)")
        return EXIT_BAD_INPUT
    cfg = load_config(args.config, args.overrides)
    try:  # refused in one line before anything is served: a port in use, an address not of this machine
        with socket.create_server((args.address, args.port)):
            pass
    except OSError as exc:
        _error(f"error: --address {args.address} --port {args.port}: cannot listen there "
               f"({exc.strerror or exc}); choose another --port, or an address of this machine")
        return EXIT_BAD_INPUT
    print(f"longjump-ocp explorer at http://{args.address}:{args.port}/ (Ctrl-C stops it)", flush=True)
    try:
        serve(cfg, port=args.port, address=args.address, show=args.show)
    except KeyboardInterrupt:
        pass
    return EXIT_OK


def _export(args) -> int:
    """A result folder's take-offs as OpenSim .sto (states) and .mot (ground reaction) files."""
    from .result_kinds import export_opensim

    try:
        paths = export_opensim(args.folder, args.to)
    except ValueError as exc:  # a result without a take-off (the folder's own problems: raised)
        if isinstance(exc, ResultFolderError | ConfigError):
            raise
        _error(f"error: {exc}")
        return EXIT_NO_TAKEOFF
    if args.json:
        print(json.dumps({"folder": args.folder, "to": args.to, "files": [str(p) for p in paths]}))
    else:
        print(f"wrote {len(paths)} OpenSim files into {Path(args.to)}/: {', '.join(p.name for p in paths)}")
    return EXIT_OK


def _check_out(args) -> None:
    """``--out`` problems found before the computation, not after it (ResultFolderError)."""
    if args.out:
        folders.check_target(args.out)


def _error(message: str) -> None:
    print(f"longjump-ocp: {message}", file=sys.stderr)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _os_error(exc: OSError) -> str:
    names = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f)
    what = exc.strerror or _one_line(exc)
    return f"error: {names}: {what}" if names else f"error: {what}"


_rearmed = [False]  # whether the SIGALRM timer of :func:`_on_signal` is running


def _on_signal(signum, frame):
    """SIGINT/SIGTERM: record it (no result is committed or printed after it), raise its exception, and
    raise it again every ``REARM`` seconds until it gets through: C code (CasADi's IPOPT) that catches
    it returns a made-up status instead."""
    folders.note_signal(signum)
    if not _rearmed[0]:
        _rearmed[0] = True
        signal.signal(signal.SIGALRM, _on_rearm)
        signal.setitimer(signal.ITIMER_REAL, REARM, REARM)
    if not isinstance(sys.exc_info()[1], KeyboardInterrupt | Terminated):  # else one is on its way out
        raise folders.signal_exception(signum)


def _on_rearm(signum, frame):
    """Raise the recorded signal's exception again, unless one is already on its way out (cleanups in
    ``except``/``finally`` blocks, such as removing the staging folder, are not cut short)."""
    first = folders.signal_received()
    handling = sys.exc_info()[1]
    if not _rearmed[0] or first is None or isinstance(handling, KeyboardInterrupt | Terminated):
        return
    raise folders.signal_exception(first)


def _disarm() -> None:
    if _rearmed[0]:
        _rearmed[0] = False
        signal.setitimer(signal.ITIMER_REAL, 0, 0)
        signal.signal(signal.SIGALRM, signal.SIG_DFL)


@contextlib.contextmanager
def _signals_and_warnings():
    """SIGINT and SIGTERM are recorded and raise (:func:`_on_signal`); warnings print as one line;
    everything restored afterwards."""
    previous = {}
    with contextlib.suppress(ValueError):  # not the main thread: leave the signals alone
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, _on_signal)
    show = warnings.showwarning

    def one_line(message, category, filename, lineno, file=None, line=None):
        print(f"longjump-ocp: warning: {message}", file=sys.stderr)

    warnings.showwarning = one_line
    try:
        yield
    finally:
        _disarm()
        warnings.showwarning = show
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        folders.clear_signal()


class _QuietAfterSignal:
    """Standard error that goes silent once a signal was recorded: what libraries print while the
    signal unwinds them (CasADi: ``WARNING("KeyboardInterruptException")``) is not the one line."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        if folders.signal_received() is None:
            return self._stream.write(text)
        return len(text)

    def __getattr__(self, name):  # flush, isatty, fileno, encoding, ... of the real stream
        return getattr(self._stream, name)


def _run(args) -> tuple[int, str]:
    """Run the command with its standard output held back: ``(exit code, what it printed)``. A signal
    received meanwhile raises here, so nothing of an interrupted run is printed."""
    if args.command == "explore":  # a server: its lines are shown as they come, not held back
        return _explore(args), ""
    commands = {"keys": _keys, "configs": _configs, "simulate": _simulate, "sweep": _sweep,
                "optimize": _optimize, "sensitivity": _sensitivity, "fig7": _fig7, "replicate": _replicate,
                "synth": _synth, "fit": _fit, "gsa": _gsa, "plot": _plot, "export": _export}
    held = io.StringIO()
    with contextlib.redirect_stdout(held), contextlib.redirect_stderr(_QuietAfterSignal(sys.stderr)):
        code = commands[args.command](args)
    folders.raise_if_signalled()
    return code, held.getvalue()


def _print_out(text: str) -> int:
    """Write ``text`` to standard output; a reader that closed it (``| head -1``) ends the run quietly
    with :data:`EXIT_BROKEN_PIPE`, not an error."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        with contextlib.suppress(OSError, ValueError):  # no second error when Python flushes at exit
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    return EXIT_OK


def _parse(argv: list[str] | None) -> argparse.Namespace:
    """The command line, every error one line (exit 2); ``--out ""`` is an error too."""
    ap = _parser()
    args, extra = ap.parse_known_args(argv)
    if extra:
        ap.exit(EXIT_BAD_INPUT, f"longjump-ocp: error: unrecognized arguments: {' '.join(extra)} "
                f"(longjump-ocp {args.command} --help)\n")
    out = getattr(args, "out", None)
    if out is not None and not out.strip():
        ap.exit(EXIT_BAD_INPUT, f"longjump-ocp: error: --out {out!r}: an empty folder name; give the "
                f"folder to write the result into (longjump-ocp {args.command} --help)\n")
    store = getattr(args, "store", None)
    if store is not None and not store.strip():
        ap.exit(EXIT_BAD_INPUT, f"longjump-ocp: error: --store {store!r}: an empty store name; give the "
                f"Zarr store to write the study into (longjump-ocp {args.command} --help)\n")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    debug = bool(getattr(args, "debug", False)) or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    untouched = f"; {args.out} left as it was" if getattr(args, "out", None) else ""
    with _signals_and_warnings(), _debug_environment(debug):
        try:
            code, text = _run(args)
        except BaseException as exc:  # noqa: BLE001 - the one place that turns any error into one line
            _disarm()
            code, message = _classify(exc, untouched)
            if code in (EXIT_SIGINT, EXIT_SIGTERM) and getattr(args, "store", None):
                message += _store_kept(args.store)
            if debug:
                traceback.print_exception(exc)
            _error(message)
            return code
    return _print_out(text) or code


@contextlib.contextmanager
def _debug_environment(debug: bool):
    """With ``--debug``, :data:`DEBUG_ENV` set for the run (the solvers' console output is shown)."""
    before = os.environ.get(DEBUG_ENV)
    if debug:
        os.environ[DEBUG_ENV] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(DEBUG_ENV, None)
        else:
            os.environ[DEBUG_ENV] = before


def _store_kept(store: str) -> str:
    """What an interrupted ``sweep --store`` leaves: "; STORE keeps N of M chunks done: ...", or
    nothing when the store is not there or not readable."""
    try:
        done, total = studies.chunk_counts(store)
    except Exception:  # noqa: BLE001 - the message of an interruption must not fail
        return ""
    return (f"; {store} keeps the {done} of {total} chunks done: run the same command again to compute "
            "the rest")


def _classify(exc: BaseException, untouched: str) -> tuple[int, str]:
    """Exit code and one-line message of an error that reached :func:`main`. A signal received during
    the run wins over the error it caused: C code interrupted by it (CasADi's IPOPT callbacks) may
    turn it into its own ``RuntimeError``."""
    received = folders.signal_received()
    if received is not None and not isinstance(exc, KeyboardInterrupt | Terminated):
        exc = folders.signal_exception(received)
    if isinstance(exc, ClusterLost):  # a ConfigError too, but not the input's fault
        return EXIT_NO_TAKEOFF, f"error: {_one_line(exc)}"
    if isinstance(exc, ConfigError | ResultFolderError):
        return EXIT_BAD_INPUT, f"error: {_one_line(exc)}"
    if isinstance(exc, OSError):
        return EXIT_BAD_INPUT, _os_error(exc)
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_SIGINT, f"interrupted{untouched}"
    if isinstance(exc, Terminated):
        return EXIT_SIGTERM, f"terminated{untouched}"
    if isinstance(exc, SystemExit):
        raise exc
    return EXIT_INTERNAL, (f"internal error (a bug in longjump-ocp): {type(exc).__name__}: {_one_line(exc)}; "
                           f"run again with --debug or {DEBUG_ENV}=1 for the traceback")

if __name__ == "__main__":
    sys.exit(main())
