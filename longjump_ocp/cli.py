"""Command line of longjump-ocp.

    longjump-ocp simulate CONFIG [--set KEY=VALUE ...] [--out DIR] [--json]
    longjump-ocp sweep CONFIG [--set KEY=VALUE ...] [--out DIR] [--json]
    longjump-ocp optimize CONFIG [--set KEY=VALUE ...] [--out DIR] [--json]
    longjump-ocp sensitivity CONFIG [--set KEY=VALUE ...] [--out DIR] [--json]
    longjump-ocp fig7 CONFIG [--set KEY=VALUE ...] [--out DIR] [--json]
    longjump-ocp replicate [CONFIG] --out DIR [--set KEY=VALUE ...]

Exit codes: 0 success; 2 bad input (the one-line error is on standard error); 3 ``simulate`` ran
but the jump did not take off, or ``optimize`` found no converged optimum (status and reason are
reported as usual).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import longjump_ocp as lj
from longjump_ocp import ConfigError, load_config, plots, simulate

EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_TAKEOFF = 0, 2, 3


def _command(sub, name: str, help: str, config_help: str, out_help: str, *, replicate: bool = False):
    """A subcommand with the common arguments: CONFIG, --set (repeatable), --out, --json
    (``replicate``: CONFIG optional, --out required, no --json)."""
    cmd = sub.add_parser(name, help=help)
    cmd.add_argument("config", help=config_help, **({"nargs": "?"} if replicate else {}))
    cmd.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a model key, e.g. --set touchdown.angle_of_attack=65 (repeatable)")
    cmd.add_argument("--out", metavar="DIR", help=out_help, required=replicate)
    if not replicate:
        cmd.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="longjump-ocp", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    _command(sub, "simulate", "simulate one take-off with IDAS",
             "YAML config (keys as in the README, 'Configs'; missing keys take defaults)",
             "write the result folder and the figures here")
    _command(sub, "sweep", "run a parameter study (configs/fig5.yaml, ...) on the batch engine",
             "YAML config with a 'study' section", "write study.json, study.npz, config.yaml, figures")
    _command(sub, "optimize", "optimal technique / muscle design by direct collocation",
             "YAML config with an 'optimize' section", "write optimum.json, the optimal trajectory, figures")
    _command(sub, "sensitivity", "gradient report: which property buys how many centimetres",
             "YAML config with a 'sensitivity' section (and 'optimize' for optima)",
             "write sensitivity.md, sensitivity.json, tornado.png")
    _command(sub, "fig7", "the paper's Fig. 7: alpha_opt against v0 for three models",
             "YAML config with 'optimize' (continuation over speed) and 'fig7'",
             "write fig7.json and fig7.png")
    _command(sub, "replicate", "report every result of the paper beside the project's value",
             "base config (default: the paper's Fig. 2 defaults)", "folder for replication.md and figures",
             replicate=True)
    return ap


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_summary(summary: dict) -> None:
    print(f"status: {summary['status']} ({summary['reason']})")
    rows = [("distance", "m", 1), ("flight_distance", "m", 1), ("x_E", "m", 1),
            ("takeoff_angle_deg", "deg", 1), ("energy_ratio", "-", 1), ("energy_lost", "J", 1),
            ("peak_grf", "kN", 1e-3), ("peak_mtc_force", "kN", 1e-3), ("contact_time", "ms", 1e3),
            ("min_knee_angle", "deg", 1), ("max_tendon_strain", "%", 1e2), ("max_fibre_strain", "%", 1e2)]
    for key, unit, scale in rows:
        v = summary.get(key)
        print(f"  {key:<20} {'-' if v is None else format(v * scale, '.4f'):>12} {unit}")


def _simulate(args) -> int:
    cfg = load_config(args.config, args.overrides)
    res = simulate(cfg)
    if args.out:
        res.save(args.out)
        plots.save_figures(res, args.out)
    if args.json:
        print(json.dumps({k: _jsonable(v) for k, v in res.summary.items()}))
    else:
        _print_summary(res.summary)
        if args.out:
            print(f"wrote {args.out}/ (summary.json, config.yaml, timeseries.csv/.npz, fig2a-fig4.png)")
    return EXIT_OK if res.ok else EXIT_NO_TAKEOFF


class _Progress:
    """Progress on standard error, only when it is a terminal (CI logs and --json stay clean)."""

    def __init__(self, label: str):
        self.label, self.on = label, sys.stderr.isatty()

    def __call__(self, done: int, total: int, what: str = "jumps") -> None:
        if self.on:
            bar = "#" * int(30 * done / max(total, 1))
            print(f"\r{self.label} [{bar:<30}] {done}/{total} {what:<30}", end="", file=sys.stderr,
                  flush=True)

    def close(self) -> None:
        if self.on:
            print(file=sys.stderr)


def _sweep(args) -> int:
    cfg, study = lj.load_study(args.config, args.overrides)
    progress = _Progress("sweep")
    res = lj.run_study(cfg, study, progress=progress)
    progress.close()
    if args.out:
        res.save(args.out)
        lj.study_plots.save_study_figures(res, args.out)
    doc = res.to_json_dict()
    if args.json:
        print(json.dumps(doc))
        return EXIT_OK
    axes = ", ".join(f"{n} = {a['key']} ({len(a['values'])} values)" for n, a in doc["axes"].items())
    print(f"{study.kind} study: {axes or len(doc['changes'])} ")
    if doc["alpha_opt"]:
        y_key = study.y.key if study.y else "-"
        print(f"  {y_key:<28} alpha_opt [deg]  distance [m]")
        for e in doc["alpha_opt"]:
            a, d = e["alpha_opt"], e["distance"]
            print(f"  {e['y'] if e['y'] is not None else '-':<28} {'-' if a is None else f'{a:.2f}':>14}"
                  f"  {'-' if d is None else f'{d:.3f}':>12}")
    if study.kind == "grid" and study.y is None:
        r = doc["results"]
        print(f"  {study.x.key:<28} distance [m]  take-off angle [deg]  energy ratio")
        for i, xv in enumerate(study.x.values):
            cells = [r["distance"][i], r["takeoff_angle_deg"][i], r["energy_ratio"][i]]
            text = ["-" if c is None else f"{c:.4f}" for c in cells]
            print(f"  {xv:<28g} {text[0]:>12}  {text[1]:>20}  {text[2]:>12}")
    if study.kind == "one_at_a_time":
        d = doc["results"]["distance"]
        for label, v in zip(doc["changes"], d, strict=True):
            change = "-" if v is None or d[0] is None else f"{100 * (v / d[0] - 1):+.1f} %"
            print(f"  {label:<40} {'-' if v is None else f'{v:.3f} m':>10}  {change}")
    if doc["no_takeoff_reasons"]:
        print(f"  cells without take-off: {doc['no_takeoff_reasons']}")
    if args.out:
        print(f"wrote {args.out}/")
    return EXIT_OK


def _continuation(cfg, problem, args) -> int:
    progress = _Progress("continuation")
    runs = lj.continuation(cfg, problem, problem.continuation_key, problem.continuation_values, progress)
    progress.close()
    key = problem.continuation_key
    rows = [dict(r.summary, **{key: float(r.config.get(key)) if r.ok else v})
            for r, v in zip(runs, problem.continuation_values, strict=True)]
    if args.out:
        from pathlib import Path

        for r, v in zip(runs, problem.continuation_values, strict=True):
            if r.ok:
                r.save(Path(args.out) / f"{key.split('.')[-1]}_{v:g}")
        Path(args.out).mkdir(parents=True, exist_ok=True)
        (Path(args.out) / "continuation.json").write_text(json.dumps(rows, indent=2, default=float))
    if args.json:
        print(json.dumps({"continuation": {"key": key, "values": list(problem.continuation_values)},
                          "results": rows}, default=float))
    else:
        names = list(problem.keys)
        print(f"  {key:<22} " + "  ".join(f"{n:>26}" for n in names) + "  distance [m]  ending  status")
        for row in rows:
            dec = row["decision"] or {}
            vals = "  ".join(f"{dec.get(n, float('nan')):>26.3f}" for n in names)
            dist = "-" if row["distance"] is None else f"{row['distance']:.4f}"
            print(f"  {row[key]:<22g} {vals}  {dist:>12}  {row.get('ending') or '-':<14} {row['status']}")
    return EXIT_OK if all(r.ok for r in runs) else EXIT_NO_TAKEOFF


def _optimize(args) -> int:
    cfg, problem = lj.load_problem(args.config, args.overrides)
    if problem.continuation_key:
        return _continuation(cfg, problem, args)
    res = lj.optimize(cfg, problem)
    if args.out:
        res.save(args.out)
    s = res.summary
    if args.json:
        print(json.dumps({k: _jsonable(v) for k, v in s.items()}, default=float))
    else:
        print(f"status: {s['status']}")
        if res.ok:
            for k, v in s["decision"].items():
                print(f"  {k:<32} {v:.4f}")
            print(f"  distance (collocation)           {s['distance']:.5f} m")
            print(f"  distance (IDAS re-simulation)    {s['resimulated_distance']:.5f} m"
                  f" ({100 * s['resimulation_difference']:+.4f} %)")
            if s.get("refinement_change") is not None:
                print(f"  2N intervals change the optimum  {100 * s['refinement_change']:+.4f} %")
            print(f"  contact time {1e3 * s['contact_time']:.2f} ms, ending {s['ending']}, "
                  f"{s['iterations']} IPOPT iterations, {s['solve_time']:.2f} s")
        else:
            print(f"  {s['reason']}")
        if args.out:
            print(f"wrote {args.out}/")
    return EXIT_OK if res.ok else EXIT_NO_TAKEOFF


def _sensitivity(args) -> int:
    cfg, spec = lj.load_sensitivity(args.config, args.overrides)
    try:
        doc = lj.build_report(cfg, spec, args.out)
    except ValueError as exc:  # no take-off or no optimum: nothing to differentiate
        print(f"longjump-ocp: {exc}", file=sys.stderr)
        return EXIT_NO_TAKEOFF
    if args.json:
        print(json.dumps({k: v for k, v in doc.items() if k != "markdown"}, default=float))
    else:
        print(doc["markdown"])
    return EXIT_OK


def _fig7(args) -> int:
    cfg, problem, variants = lj.load_fig7(args.config, args.overrides)
    progress = _Progress("fig7")
    data = lj.run_fig7(cfg, problem, variants, progress=progress)
    progress.close()
    if args.out:
        lj.save_fig7(data, args.out)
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
    ok = all(s == "optimal" for d in data.values() for s in d["status"])
    return EXIT_OK if ok else EXIT_NO_TAKEOFF


def _replicate(args) -> int:
    cfg = load_config(args.config, args.overrides)
    progress = _Progress("replicate")
    rows = lj.replicate(cfg, args.out, progress=progress)
    progress.close()
    print(f"wrote {args.out}/replication.md ({len(rows)} rows)")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        commands = {"simulate": _simulate, "sweep": _sweep, "optimize": _optimize,
                    "sensitivity": _sensitivity, "fig7": _fig7, "replicate": _replicate}
        return commands[args.command](args)
    except ConfigError as exc:
        print(f"longjump-ocp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
