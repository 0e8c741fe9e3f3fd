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


def _record_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("record", REPO / "benchmarks" / "record.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_record_measured_the_code_as_it_is_now():
    record = _record_module()
    for name in record.records():
        text = (REPO / "benchmarks" / "measured" / f"{name}.txt").read_text(encoding="utf-8")
        named = record.recorded(text)
        assert named is not None, f"{name}.txt names no measured code: python benchmarks/record.py {name}"
        paths, digest = named
        if record.is_history(text):
            # kept as history: it measured its own commit's code (the digest is that code's), and every
            # page that quotes it names that commit
            commit = record.commit_of(text)
            assert digest == record.digest(paths, commit), f"{name}.txt: not the code of commit {commit}"
            for path, prose in _all_sections():
                if path.endswith(f"/{name}.txt"):
                    assert commit in prose, f"a section quoting {name}.txt (history) does not name {commit}"
            continue
        assert paths == record.measures(name), f"{name}.txt measured {paths}; the benchmark now names others"
        assert digest == record.digest(paths), (
            f"the code {name} measures has changed since its record: python benchmarks/record.py {name}")


def test_the_code_digest_sees_code_and_not_comments(tmp_path, monkeypatch):
    record = _record_module()
    (tmp_path / "m.py").write_text('"""Doc."""\n\n\ndef f(x):\n    """Doc."""\n    return x + 1  # why\n')
    monkeypatch.setattr(record, "ROOT", tmp_path)
    before = record.digest(("m.py",))
    (tmp_path / "m.py").write_text('"""Other doc."""\n\n# a comment\ndef f(x):\n    """More."""\n'
                                   '    return x + 1  # another why\n')
    assert record.digest(("m.py",)) == before  # comments, docstrings and blank lines are not code
    (tmp_path / "m.py").write_text('"""Doc."""\n\n\ndef f(x):\n    """Doc."""\n    return x + 2\n')
    assert record.digest(("m.py",)) != before


def test_the_design_across_speeds_page_measured_the_code_as_it_is_now():
    import json

    record = _record_module()
    data = json.loads((REPO / "docs" / "design_across_speeds.json").read_text(encoding="utf-8"))
    code = data.get("code")
    paths = record.measures("design_across_speeds", (REPO / "benchmarks" / "design_across_speeds.py")
                            .read_text(encoding="utf-8"))
    assert code and tuple(code["measures"]) == paths, "python benchmarks/design_across_speeds.py"
    assert code["sha256"] == record.digest(paths), (
        "the code behind docs/design_across_speeds.md has changed: python benchmarks/design_across_speeds.py")


def test_stale_names_exactly_the_records_that_no_longer_measure_the_present_code():
    record = _record_module()
    measured = REPO / "benchmarks" / "measured"
    history = {n for n in record.records()
               if record.is_history((measured / f"{n}.txt").read_text(encoding="utf-8"))}
    assert set(record.stale()) == history  # every other record is of the present code (the test above)
