"""Run the benchmarks and keep what each printed in ``benchmarks/measured/NAME.txt``, headed by when,
where and on which commit it ran. The docs' speed page quotes these records (a test checks that each
figure it states is in the record it names), so a figure on that page is always one a run printed.

    python benchmarks/record.py [NAME ...]     # default: every bench_*.py
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
from pathlib import Path

import casadi

HERE = Path(__file__).resolve().parent
ARGS = {"bench_output_step": ["configs/fig2.yaml"], "bench_optimize": ["--process"]}


def header() -> str:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=HERE).stdout.strip() or "unknown"
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return (f"# {when}, commit {commit}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"CasADi {casadi.__version__}\n")


def main(names: list[str]) -> None:
    names = names or sorted(p.stem for p in HERE.glob("bench_*.py"))
    (HERE / "measured").mkdir(exist_ok=True)
    for name in names:
        cmd = [sys.executable, str(HERE / f"{name}.py"), *ARGS.get(name, [])]
        print(f"running {name} ...", file=sys.stderr, flush=True)
        out = subprocess.run(cmd, capture_output=True, text=True, cwd=HERE.parent, check=True).stdout
        (HERE / "measured" / f"{name}.txt").write_text(header() + out, encoding="utf-8")


if __name__ == "__main__":
    main(sys.argv[1:])
