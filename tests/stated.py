"""What the README and the docs pages say about the project's own results, as runs: each function
runs a command once (cached for the session) and returns its JSON, so that a test can set every
stated number beside the run that gives it. ``python tests/stated.py`` prints the values."""

from __future__ import annotations

import contextlib
import io
import json
import re
import sys
import tempfile
from functools import cache
from pathlib import Path

from longjump_ocp.cli import main

REPO = Path(__file__).resolve().parents[1]
NUMBER = r"[-+−]?\d+(?:\.\d+)?"


@cache
def run(*args: str) -> dict:
    """The JSON object that ``longjump-ocp ARGS --json`` prints (the command must succeed)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main([*args, "--json"])
    assert code == 0, (args, code)
    return json.loads(buf.getvalue())


@cache
def folder(*args: str) -> Path:
    """The result folder that ``longjump-ocp ARGS --out DIR`` writes (the command must succeed)."""
    out = Path(tempfile.mkdtemp(prefix="stated-")) / "out"
    with contextlib.redirect_stdout(io.StringIO()):
        code = main([*args, "--out", str(out)])
    assert code == 0, (args, code)
    return out


@cache
def reference_fig2() -> dict:
    """The independent implementation (scipy LSODA over the exact laws) at the Fig. 2 jump."""
    sys.path.insert(0, str(Path(__file__).parent))
    from reference_impl import reference_jump

    return reference_jump()


@cache
def replication_run() -> tuple[Path, list]:
    """The replication report with the defaults (as ``longjump-ocp replicate``): its folder and the
    progress calls it made."""
    from longjump_ocp import load_config
    from longjump_ocp.paper import replicate

    out = Path(tempfile.mkdtemp(prefix="stated-")) / "rep"
    calls: list = []
    replicate.replicate(load_config(None), out, progress=lambda *a: calls.append(a))
    return out, calls


def replication() -> dict:
    return json.loads((replication_run()[0] / "replication.json").read_text(encoding="utf-8"))


def sensitivity_at_optimum() -> dict:
    return json.loads((folder("sensitivity", "sensitivity_optimum") / "sensitivity.json").read_text())


def fig7() -> dict:
    return run("fig7", "fig7")


def counts(rows: dict, reading: str) -> tuple[int, int]:
    """(rows that agree, rows) of a replication in one reading ("default" or "literal_pe")."""
    verdicts = [r[f"verdict_{reading}"] for r in rows.values()]
    return sum(v == "agrees" for v in verdicts), len(verdicts)


def shown(text: str) -> tuple[float, int]:
    """A number as printed: its value and its decimals."""
    text = text.replace("−", "-")
    return float(text), len(text.split(".")[1]) if "." in text else 0


def find(page: str, template: str) -> tuple[list[str], re.Match]:
    """The numbers at the ``{}`` of ``template`` in ``page`` (whitespace-insensitive), and the match."""
    flat = re.sub(r"\s+", " ", page)
    parts = [re.escape(re.sub(r"\s+", " ", p)) for p in template.split("{}")]
    pattern = f"({NUMBER})".join(parts)
    m = re.search(pattern, flat)
    assert m, f"not found on the page: {template!r}"
    return list(m.groups()), m


if __name__ == "__main__":
    print(json.dumps(run("simulate", "fig2"), indent=1))
