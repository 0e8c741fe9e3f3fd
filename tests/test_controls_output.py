"""The excitation optimum's u(t): printed by ``optimize`` as a table and drawn as ``controls.png``,
on save and by ``plot``; its folder loads (the re-simulation has a sample at each control step)."""

from __future__ import annotations

import json
import re

import pytest

from longjump_ocp import OptimizationResult
from longjump_ocp.cli import main
from longjump_ocp.ocp.text import control_rows

#: The excitation a control (one value per interval) on a coarse mesh, no 2N check, no scan.
EXCITATION = """touchdown: {speed: 9.0, vertical_speed: 0.0}
activation: {dynamics: true, preactivation: 0.6, excitation: 0.8}
optimize:
  decision:
    touchdown.angle_of_attack: {min: 20, max: 89, guess: 66}
  controls:
    activation.excitation: {min: 0, max: 1}
  intervals: 12
  refine_check: false
  global_points: 0
"""
PAIR = re.compile(r"(\d+\.\d{3}) ms +(-?\d+\.\d{4})")


@pytest.fixture(scope="module")
def optimum(tmp_path_factory):
    """(the text optimize printed, its folder) for the excitation optimum."""
    import contextlib
    import io

    tmp = tmp_path_factory.mktemp("excitation")
    config = tmp / "excitation.yaml"
    config.write_text(EXCITATION)
    out = tmp / "out"
    held = io.StringIO()
    with contextlib.redirect_stdout(held):
        assert main(["optimize", str(config), "--out", str(out)]) == 0
    return held.getvalue(), out


def test_the_text_prints_u_at_each_interval_start(optimum):
    text, out = optimum
    summary = json.loads((out / "optimum.json").read_text())["summary"]
    controls, knots = summary["controls"]["activation.excitation"], summary["control_knots"]
    head = text.index("activation.excitation u(t)")
    block = text[head:].split("\n", 1)[1]
    lines = []
    for line in block.splitlines():
        if not PAIR.search(line):
            break
        lines.append(line)
    pairs = [(float(t), float(v)) for line in lines for t, v in PAIR.findall(line)]
    assert len(pairs) == len(controls) == len(knots) - 1
    for (t, v), start, value in zip(pairs, knots[:-1], controls, strict=True):
        assert t == pytest.approx(1e3 * start, abs=5e-4)
        assert v == pytest.approx(value, abs=5e-5)


def test_the_folder_loads_and_has_the_controls_figure(optimum):
    """Was: its re-simulation's samples at the control steps did not fit the output step, so the
    folder did not load."""
    _, out = optimum
    res = OptimizationResult.load(out)
    assert res.ok and res.summary["controls"]
    assert (out / "controls.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    listed = json.loads((out / "manifest.json").read_text())["files"]
    assert "controls.png" in listed


def test_plot_redraws_the_controls_figure_the_same(optimum, tmp_path):
    _, out = optimum
    copy = tmp_path / "copy"
    copy.mkdir()
    for file in out.iterdir():
        copy.joinpath(file.name).write_bytes(file.read_bytes())
    (copy / "controls.png").unlink()  # a damaged folder: plot refuses it, and says which file
    assert main(["plot", str(copy)]) == 2
    (copy / "controls.png").write_bytes((out / "controls.png").read_bytes())
    assert main(["plot", str(copy), "--format", "svg"]) == 0
    svg = (copy / "controls.svg").read_text()
    assert "activation.excitation" in svg and "activation a(t)" in svg
    assert main(["plot", str(copy)]) == 0
    assert (copy / "controls.png").read_bytes() == (out / "controls.png").read_bytes()
    OptimizationResult.load(copy)


def test_the_controls_figure_steps_over_the_knots():
    from longjump_ocp.plotting import jump as plots

    controls = {"activation.excitation": [0.2, 1.0, 0.5]}
    knots = [0.0, 0.01, 0.02, 0.04]
    fig = plots.controls_figure(controls, knots, {"t": [0.0, 0.04], "activation": [0.6, 0.7]})
    ax, = fig.axes
    steps, = [p for p in ax.patches if p.get_gid() == "activation.excitation"]
    assert list(steps.get_data().edges) == pytest.approx([0.0, 10.0, 20.0, 40.0])  # [ms]
    assert list(steps.get_data().values) == pytest.approx([0.2, 1.0, 0.5])
    line, = [ln for ln in ax.get_lines() if ln.get_gid() == "activation"]
    assert list(line.get_xdata()) == pytest.approx([0.0, 40.0])
    assert control_rows(controls, knots) == [("activation.excitation", 0.0, 0.2),
                                             ("activation.excitation", 10.0, 1.0),
                                             ("activation.excitation", 20.0, 0.5)]
