"""A continuation as one result folder: config.yaml that re-runs it, continuation.json, each
value's optimum in run_N/, one summary figure; ContinuationResult.load reads it back verified."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import shutil

import pytest

from longjump_ocp import OptimizationResult, ResultFolderError, folders
from longjump_ocp.cli import main
from longjump_ocp.ocp import continuation, load_problem
from longjump_ocp.ocp.continuation_result import ContinuationResult
from longjump_ocp.plotting.continuation import continuation_figure as figure

#: Two speeds on a coarse mesh (continuation solves have no multistart and no 2N check).
SHORT = """touchdown: {speed: 9.0, vertical_speed: 0.0}
optimize:
  decision:
    touchdown.angle_of_attack: {min: 20, max: 89, guess: 66}
  continuation: {key: touchdown.speed, values: [9, 8]}
  intervals: 12
  global_points: 0
"""
KEY = "touchdown.speed"


def _run(argv: list[str]) -> tuple[int, str]:
    held = io.StringIO()
    with contextlib.redirect_stdout(held):
        code = main(argv)
    return code, held.getvalue()


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """(config path, the folder optimize --out wrote, its text output)."""
    tmp = tmp_path_factory.mktemp("continuation")
    config = tmp / "short.yaml"
    config.write_text(SHORT)
    code, text = _run(["optimize", str(config), "--out", str(tmp / "out")])
    assert code == 0, text
    return config, tmp / "out", text


def test_one_folder_with_every_value_and_one_figure(written):
    _, out, text = written
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml", "continuation.json", "continuation.png",
                                                     "manifest.json", "run_1", "run_2"]
    assert not list(out.glob("run_*/*.png"))  # the optima's own figures are not drawn: one figure
    manifest, files = folders.read_folder(out, ("continuation",))
    assert "run_1/optimum.json" in files and "continuation.png" in files
    doc = json.loads(files["continuation.json"])
    assert doc["key"] == KEY and doc["values"] == [9.0, 8.0]
    for i, row in enumerate(doc["results"]):
        run = OptimizationResult.load(out / row["folder"])  # each optimum loads on its own
        assert row[KEY] == run.config.touchdown.speed == doc["values"][i]
        assert row["status"] == run.status == "optimal"
        assert row["decision"] == run.decision and row["distance"] == run.distance
        assert row["resimulated_distance"] == run.summary["resimulated_distance"]
        assert row["plausibility"] == run.summary["plausibility"] and "plausible" in row["plausibility"]
        assert f"{row['distance']:.4f}" in text


def test_load_gives_the_same_optima_and_plot_redraws_the_figure(written, tmp_path):
    _, out, _ = written
    res = ContinuationResult.load(out)
    assert res.key == KEY and res.values == (9.0, 8.0) and res.ok
    rows = json.loads((out / "continuation.json").read_text())["results"]
    assert res.rows() == rows
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    figure = (copy / "continuation.png").read_bytes()
    assert _run(["plot", str(copy)])[0] == 0
    assert (copy / "continuation.png").read_bytes() == figure  # the same data draw the same figure
    assert _run(["plot", str(copy), "--format", "pdf"])[0] == 0
    assert (copy / "continuation.pdf").read_bytes()[:4] == b"%PDF"
    assert ContinuationResult.load(copy).rows() == rows


def test_its_config_re_runs_the_continuation(written, tmp_path):
    _, out, _ = written
    code, text = _run(["optimize", str(out / "config.yaml"), "--json"])
    assert code == 0
    again = json.loads(text)["results"]
    rows = json.loads((out / "continuation.json").read_text())["results"]
    assert [r[KEY] for r in again] == [r[KEY] for r in rows]
    for a, b in zip(again, rows, strict=True):
        assert a["decision"] == pytest.approx(b["decision"], abs=1e-6)
        assert a["distance"] == pytest.approx(b["distance"], abs=1e-7)


def test_a_damaged_run_is_refused(written, tmp_path):
    _, out, _ = written
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    doc = json.loads((copy / "run_2" / "optimum.json").read_text())
    doc["summary"]["distance"] += 0.1
    (copy / "run_2" / "optimum.json").write_text(json.dumps(doc))
    with pytest.raises(ResultFolderError, match="run_2/optimum.json"):
        ContinuationResult.load(copy)


def test_the_python_result_saves_and_loads_with_failed_values_marked(tmp_path, written):
    """lj.continuation's list wrapped, saved and loaded; a value without an optimum keeps its status
    and reason in the folder, and the figure marks it."""
    config, _, _ = written
    cfg, problem = load_problem(config)
    runs = continuation(cfg, problem, KEY, [9.0])
    short = dataclasses.replace(problem, continuation_values=(9.0,))
    res = ContinuationResult(cfg, short, runs)
    res.save(tmp_path / "one")
    back = ContinuationResult.load(tmp_path / "one")
    assert back.rows() == res.rows() and back.runs[0].decision == runs[0].decision
    failed = OptimizationResult(cfg, short, "failed", {"status": "failed", "reason": "no start converged",
                                                       "distance": None, "decision": None}, [])
    res = ContinuationResult(cfg, short, [failed])
    res.save(tmp_path / "failed")
    back = ContinuationResult.load(tmp_path / "failed")
    assert back.rows()[0]["status"] == "failed" and back.rows()[0]["reason"] == "no start converged"
    assert not back.ok
    fig = figure(KEY, back.rows(), list(short.keys))
    marks, = [ln for ln in fig.axes[-1].get_lines() if ln.get_gid() == "not optimal"]
    assert list(marks.get_xdata()) == [9.0]
