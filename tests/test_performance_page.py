"""The docs state only what a benchmark printed: every figure in a section of a docs page that names
a record (``(record: `benchmarks/measured/NAME.txt`)``, written by ``benchmarks/record.py``) is in
that record; every benchmark has a record, and the speed page quotes the core ones."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGE = (REPO / "docs" / "performance.md").read_text(encoding="utf-8")
CORE = {"bench_simulate", "bench_batch", "bench_output_step", "bench_optimize", "bench_sensitivity"}
FIGURE = r"(?<![\w.])\d(?:[\d.]|e[+-]?\d)*(?:x\b)?"  # a figure, not a symbol's index (v0, D*)


def _sections(page: str) -> list[tuple[str, str]]:
    """(record path, prose) of each section of ``page`` that names a record."""
    out = []
    for sec in page.split("\n## ")[1:]:
        m = re.search(r"\(record:\s+`(benchmarks/measured/[\w.]+\.txt)`\)", sec)
        if m:
            out.append((m.group(1), sec[m.end():]))
    return out


def _all_sections() -> list[tuple[str, str]]:
    pages = sorted((REPO / "docs").glob("*.md"))
    return [s for page in pages for s in _sections(page.read_text(encoding="utf-8"))]


def test_every_benchmark_has_a_record_and_the_speed_page_quotes_the_core_ones():
    assert {Path(r).stem for r, _ in _sections(PAGE)} == CORE
    benches = {p.stem for p in (REPO / "benchmarks").glob("bench_*.py")}
    assert CORE <= benches
    for name in benches:
        record = REPO / "benchmarks" / "measured" / f"{name}.txt"
        assert record.read_text(encoding="utf-8").startswith("# "), record  # the header: when, where


def test_every_figure_of_a_section_is_in_its_record():
    for record, prose in _all_sections():
        text = (REPO / record).read_text(encoding="utf-8")
        flat = " ".join(text.split())
        for fig in re.findall(FIGURE, " ".join(prose.split())):
            fig = fig.rstrip(".")
            assert fig in flat, f"{record}: the page states {fig!r}, the record does not print it"


def test_the_check_finds_a_figure_no_run_printed():
    text = "4118.0 jumps/s 524x faster"
    assert [f for f in re.findall(FIGURE, "4118.0 jumps/s and 600x") if f not in text] == ["600x"]
