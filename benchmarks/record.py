"""Run the benchmarks and keep what each printed in ``benchmarks/measured/NAME.txt``, headed by when,
where and on which commit it ran, and by a digest of the code it measures. The docs quote these
records (a test checks that each figure a page states is in the record it names, and that the code
each record measured has not changed since: tests/test_performance_page.py), so a figure in the docs
is always one a run of the present code printed.

    python benchmarks/record.py [NAME ...]     # default: every record
    python benchmarks/record.py --stale        # only the records whose measured code has changed
    python benchmarks/record.py --stamp NAME   # add the digest of the code at the record's own commit

What a benchmark measures is its module-level ``MEASURES``: the package's files and folders whose
code its figures depend on. The digest covers their code, not their comments or docstrings (a
reworded comment does not stale a record; a changed line of code does).
"""

from __future__ import annotations

import ast
import datetime
import hashlib
import io
import os
import platform
import re
import subprocess
import sys
import tokenize
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: the record's name -> the benchmark script that writes it and its arguments
SCRIPTS = {"bench_optimize_fast": "bench_optimize"}
ARGS = {"bench_output_step": ["configs/fig2.yaml"], "bench_optimize": ["--process"],
        "bench_stack": ["--before", "c4a01eb"],
        "bench_optimize_fast": ["--fast", "--no-golden"]}
_CODE_LINE = re.compile(r"^# code: (?P<paths>.+) sha256 (?P<digest>[0-9a-f]{16})$", re.M)
_COMMIT = re.compile(r"^# .*?, commit (?P<commit>[0-9a-f]+),", re.M)
#: A record kept as history: it measured the code of its own commit, since changed. Pages that quote
#: it must say so (name the commit); ``--stale`` re-makes it.
_HISTORY = re.compile(r"^# history: ", re.M)


def script(name: str) -> Path:
    """The benchmark that writes record ``name``."""
    return HERE / f"{SCRIPTS.get(name, name)}.py"


def records() -> list[str]:
    """Every record there is or should be: one per benchmark, and the extra ones of SCRIPTS."""
    return sorted({p.stem for p in HERE.glob("bench_*.py")} | set(SCRIPTS))


def measures(name: str, source: str | None = None) -> tuple[str, ...]:
    """The ``MEASURES`` of record ``name``'s benchmark (read without importing it)."""
    tree = ast.parse(source if source is not None else script(name).read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "MEASURES" for t in node.targets):
            return tuple(ast.literal_eval(node.value))
    raise LookupError(f"{script(name).name} has no MEASURES (the package files its figures depend on)")


def _code_tokens(source: str) -> str:
    """The code of a module without comments, blank lines and docstrings, one token a line."""
    docstrings = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None),
                                                                     ast.Constant):
                if isinstance(body[0].value.value, str):
                    docstrings.add(body[0].lineno)
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.ENCODING}
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type in skip or (tok.type == tokenize.STRING and tok.start[0] in docstrings):
            continue
        out.append(f"{tok.type} {tok.string}")
    return "\n".join(out)


def _files(paths: tuple[str, ...], listing: Callable[[str], list[str]]) -> list[str]:
    """The Python files of ``paths`` (files, or folders taken whole), sorted."""
    out = set()
    for p in paths:
        out |= {f for f in listing(p) if f.endswith(".py")}
    return sorted(out)


def digest(paths: tuple[str, ...], commit: str | None = None) -> str:
    """SHA-256 (first 16 hex digits) of the code of ``paths``, in the working tree or at ``commit``."""
    if commit is None:
        def listing(p):
            full = ROOT / p
            files = sorted(full.rglob("*.py")) if full.is_dir() else [full] if full.exists() else []
            return [f.relative_to(ROOT).as_posix() for f in files]

        def read(f):
            return (ROOT / f).read_text(encoding="utf-8")
    else:
        def listing(p):
            out = subprocess.run(["git", "ls-tree", "-r", "--name-only", commit, "--", p], cwd=ROOT,
                                 capture_output=True, text=True, check=True).stdout
            return out.split()

        def read(f):
            return subprocess.run(["git", "show", f"{commit}:{f}"], cwd=ROOT, capture_output=True,
                                  text=True, check=True).stdout
    h = hashlib.sha256()
    files = _files(paths, listing)
    if not files:
        raise LookupError(f"MEASURES {paths} names no Python file")
    for f in files:
        h.update(f.encode() + b"\0" + _code_tokens(read(f)).encode() + b"\0")
    return h.hexdigest()[:16]


def code_line(paths: tuple[str, ...], value: str) -> str:
    return f"# code: {' '.join(paths)} sha256 {value}\n"


def recorded(text: str) -> tuple[tuple[str, ...], str] | None:
    """The measured paths and the digest a record's header names, or None if it names none."""
    m = _CODE_LINE.search(text)
    return (tuple(m.group("paths").split()), m.group("digest")) if m else None


def commit_of(text: str) -> str:
    """The commit a record was made at (its first header line)."""
    return _COMMIT.search(text).group("commit")


def is_history(text: str) -> bool:
    return bool(_HISTORY.search(text))


def header(paths: tuple[str, ...]) -> str:
    import casadi

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=HERE).stdout.strip() or "unknown"
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return (f"# {when}, commit {commit}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"CasADi {casadi.__version__}\n" + code_line(paths, digest(paths)))


def stamp(name: str) -> None:
    """Give an existing record the digest of what its benchmark measured at the record's commit."""
    path = HERE / "measured" / f"{name}.txt"
    text = path.read_text(encoding="utf-8")
    commit = _COMMIT.search(text).group("commit")
    paths = measures(name)  # today's list, applied to the files as they were at that commit
    first, rest = text.split("\n", 1)
    rest = _CODE_LINE.sub("", rest).lstrip("\n") if recorded(text) else rest
    path.write_text(first + "\n" + code_line(paths, digest(paths, commit)) + rest, encoding="utf-8")


def stale() -> list[str]:
    """The records whose measured code has changed since they were made (or that name none)."""
    out = []
    for name in records():
        path = HERE / "measured" / f"{name}.txt"
        named = recorded(path.read_text(encoding="utf-8")) if path.exists() else None
        if named is None or named[0] != measures(name) or named[1] != digest(named[0]):
            out.append(name)
    return out


def main(argv: list[str]) -> None:
    if argv[:1] == ["--stale"]:
        argv = stale()
        print(f"stale: {' '.join(argv) or 'none'}", file=sys.stderr)
        if not argv:
            return
    if argv[:1] == ["--stamp"]:
        for name in argv[1:]:
            stamp(name)
        return
    names = argv or records()
    (HERE / "measured").mkdir(exist_ok=True)
    for name in names:
        cmd = [sys.executable, str(script(name)), *ARGS.get(name, [])]
        print(f"running {name} ...", file=sys.stderr, flush=True)
        out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True).stdout
        (HERE / "measured" / f"{name}.txt").write_text(header(measures(name)) + out, encoding="utf-8")


if __name__ == "__main__":
    main(sys.argv[1:])
