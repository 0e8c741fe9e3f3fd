"""Command line: ``longjump-ocp simulate CONFIG [--set KEY=VALUE ...] [--out DIR] [--json]``.

Exit codes: 0 the jump took off; 2 bad input (the one-line error is on standard error); 3 the
simulation ran but the jump did not take off (the status and reason are reported as usual).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from . import plots
from .config import ConfigError, load_config
from .simulate import simulate

EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_TAKEOFF = 0, 2, 3


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="longjump-ocp", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="simulate one take-off with IDAS")
    sim.add_argument("config", help="YAML config (keys as in MODEL.md; missing keys take defaults)")
    sim.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config key, e.g. --set touchdown.angle_of_attack=65 (repeatable)")
    sim.add_argument("--out", metavar="DIR", help="write the result folder and the figures here")
    sim.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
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


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"simulate": _simulate}[args.command](args)
    except ConfigError as exc:
        print(f"longjump-ocp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
