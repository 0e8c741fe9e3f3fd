"""`longjump-ocp plot DIR` and `--no-figures`: figures drawn later from a folder's verified data, the
folder still a verified result folder; matplotlib imported only where a figure is drawn."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from longjump_ocp import SimulationResult, folders
from longjump_ocp.cli import main

REPO = Path(__file__).resolve().parents[1]
FIGURES = ("fig2a", "fig2b", "fig3a", "fig3b", "fig4")
PNG = b"\x89PNG\r\n\x1a\n"
#: A quick optimum: alpha0 free on a coarse mesh, no 2N check, no scan of the box.
QUICK_OPTIMUM = """touchdown: {speed: 9.0, vertical_speed: 0.0}
optimize:
  decision:
    touchdown.angle_of_attack: {min: 20, max: 89, guess: 66}
  intervals: 12
  refine_check: false
  global_points: 0
"""


def _png_size(data: bytes) -> tuple[int, int]:
    """(width, height) [pixels] from a PNG's IHDR chunk."""
    assert data[:8] == PNG and data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _listed(folder: Path) -> set[str]:
    return set(json.loads((folder / "manifest.json").read_text())["files"])


def _run_clean(code: str) -> str:
    """Run ``code`` in a fresh interpreter; its last line of standard output."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1]


@pytest.fixture(scope="module")
def bare(tmp_path_factory) -> Path:
    """A simulation folder written with --no-figures."""
    out = tmp_path_factory.mktemp("bare") / "fig2"
    assert main(["simulate", "fig2", "--out", str(out), "--no-figures"]) == 0
    return out


def test_no_figures_writes_the_data_and_config_only(bare):
    assert not list(bare.glob("*.png"))
    assert _listed(bare) == {"summary.json", "config.yaml", "timeseries.csv", "timeseries.npz"}
    assert SimulationResult.load(bare).ok


def test_plot_draws_the_figures_the_folder_would_have_had(bare, tmp_path, capsys):
    """The figures `plot` draws are byte for byte those `simulate --out` draws, and the folder loads."""
    folder = tmp_path / "later"
    folders.read_folder(bare)  # (the fixture's folder is verified before it is copied)
    for file in bare.iterdir():
        folder.mkdir(exist_ok=True)
        (folder / file.name).write_bytes(file.read_bytes())
    capsys.readouterr()
    assert main(["plot", str(folder), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "simulation" and doc["figures"] == [f"{n}.png" for n in FIGURES]
    direct = tmp_path / "direct"
    assert main(["simulate", "fig2", "--out", str(direct)]) == 0
    for name in FIGURES:
        data = (folder / f"{name}.png").read_bytes()
        assert _png_size(data) == (600, 400)  # 6 x 4 inches at 100 dpi
        assert data == (direct / f"{name}.png").read_bytes()
    assert _listed(folder) == _listed(direct)
    res = SimulationResult.load(folder)  # manifest, hashes and consistency checks still pass
    assert res.summary == SimulationResult.load(direct).summary


@pytest.mark.parametrize(("fmt", "magic"), [("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_plot_in_another_format_adds_it_and_keeps_the_png(tmp_path, fmt, magic):
    folder = tmp_path / "both"
    assert main(["simulate", "fig2", "--out", str(folder)]) == 0
    png = {n: (folder / f"{n}.png").read_bytes() for n in FIGURES}
    assert main(["plot", str(folder), "--format", fmt]) == 0
    for name in FIGURES:
        assert (folder / f"{name}.{fmt}").read_bytes()[:len(magic)] == magic
        assert (folder / f"{name}.png").read_bytes() == png[name]
    assert {f"{n}.{fmt}" for n in FIGURES} <= _listed(folder)
    manifest, files = folders.read_folder(folder)  # every listed file checks out
    assert set(files) == {p.name for p in folder.iterdir()} - {"manifest.json"}
    SimulationResult.load(folder)
    # and the folder may still be replaced by a new run (it is a result folder whose manifest checks out)
    assert main(["simulate", "fig2", "--out", str(folder), "--no-figures"]) == 0


def _copy(bare, folder):
    """A copy of the folder ``bare`` at ``folder``."""
    folder.mkdir()
    for file in bare.iterdir():
        (folder / file.name).write_bytes(file.read_bytes())
    return folder


def test_plot_refuses_a_folder_with_a_file_of_the_users(bare, tmp_path, capsys):
    folder = _copy(bare, tmp_path / "mine")
    (folder / "notes.txt").write_text("keep")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert main(["plot", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "notes.txt" in err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_plot_refuses_a_damaged_folder_and_leaves_it(bare, tmp_path, capsys):
    folder = _copy(bare, tmp_path / "damaged")
    (folder / "timeseries.csv").write_text("t [s]\n0\n")
    assert main(["plot", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert "timeseries.csv" in err and len(err.splitlines()) == 1
    assert not list(folder.glob("*.png"))


def test_plot_refuses_a_kind_without_figures_and_a_bad_format(tmp_path, bare, capsys):
    folder = tmp_path / "other"
    folder.mkdir()
    (folder / "replication.json").write_text("{}")
    folders.finish(folder, "replication")
    assert main(["plot", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "'replication'" in err and "no figures" in err
    assert main(["plot", str(bare), "--format", "jpeg"]) == 2
    err = capsys.readouterr().err
    assert "plot --format" in err and "jpeg" in err and "png" in err
    assert main(["plot", str(tmp_path / "missing")]) == 2


def test_importing_the_package_and_the_cli_imports_no_matplotlib():
    code = "import sys, longjump_ocp, longjump_ocp.cli; print('matplotlib' in sys.modules)"
    assert _run_clean(code) == "False"


@pytest.mark.parametrize("extra", [["--json"], ["--no-figures", "--out", "OUT"], ["--out", "OUT"]])
def test_matplotlib_is_imported_only_when_a_figure_is_drawn(tmp_path, extra):
    """optimize --json (no folder) and --no-figures draw nothing and import no matplotlib; a folder
    with figures does (the check can tell)."""
    config = tmp_path / "quick.yaml"
    config.write_text(QUICK_OPTIMUM)
    argv = ["optimize", str(config), *[str(tmp_path / "out") if a == "OUT" else a for a in extra]]
    code = (f"import sys, contextlib, io\nfrom longjump_ocp.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    code = main({argv!r})\n"
            "print(code, 'matplotlib' in sys.modules)")
    drawn = "--out" in extra and "--no-figures" not in extra
    assert _run_clean(code) == f"0 {drawn}"


def test_an_optimum_written_without_figures_gets_them_from_plot(tmp_path, capsys):
    from longjump_ocp import OptimizationResult

    config = tmp_path / "quick.yaml"
    config.write_text(QUICK_OPTIMUM)
    out = tmp_path / "opt"
    assert main(["optimize", str(config), "--out", str(out), "--no-figures"]) == 0
    assert "longjump-ocp plot" in capsys.readouterr().out
    assert not list(out.glob("*.png"))
    before = OptimizationResult.load(out)
    assert main(["plot", str(out)]) == 0
    assert {f"{n}.png" for n in FIGURES} <= _listed(out)
    after = OptimizationResult.load(out)
    assert after.summary == before.summary and after.decision == before.decision
    # the folder's config.yaml still re-runs it
    assert main(["optimize", str(out / "config.yaml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["decision"] == pytest.approx(before.decision)


def test_a_study_written_without_figures_gets_them_from_plot(tmp_path):
    from longjump_ocp import StudyResult

    config = tmp_path / "grid.yaml"
    config.write_text("touchdown: {speed: 9.0, vertical_speed: 0.0}\nstudy:\n  kind: grid\n"
                      "  x: {key: touchdown.angle_of_attack, values: [60, 65, 70]}\n")
    out = tmp_path / "study"
    assert main(["sweep", str(config), "--out", str(out), "--no-figures"]) == 0
    assert not list(out.glob("*.png"))
    assert main(["plot", str(out)]) == 0
    drawn = sorted(p.name for p in out.glob("*.png"))
    assert drawn == ["distance.png", "energy_ratio.png", "takeoff_angle.png"]
    assert set(drawn) <= _listed(out)
    for name in drawn:
        assert (out / name).read_bytes()[:8] == PNG
    StudyResult.load(out)


def test_a_sensitivity_report_written_without_figures_gets_its_tornado_from_plot(tmp_path):
    from longjump_ocp.sensitivity_report import load_report

    out = tmp_path / "sens"
    assert main(["sensitivity", "sensitivity_fig2", "--out", str(out), "--no-figures"]) == 0
    assert not (out / "tornado.png").exists()
    doc = load_report(out)
    assert main(["plot", str(out)]) == 0
    assert (out / "tornado.png").read_bytes()[:8] == PNG and "tornado.png" in _listed(out)
    assert load_report(out) == doc


def test_a_failed_optimum_has_no_figures_and_plot_leaves_it(tmp_path, capsys):
    import time

    from longjump_ocp import OptimizationResult, load_problem
    from longjump_ocp.ocp.solution import failed_summary

    config = tmp_path / "quick.yaml"
    config.write_text(QUICK_OPTIMUM)
    cfg, problem = load_problem(config)
    summary = failed_summary("no start converged", 3, time.perf_counter())
    failed = OptimizationResult(cfg, problem, "failed", summary, [])
    out = failed.save(tmp_path / "failed")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["plot", str(out)]) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no figures" in err and "failed" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_fig7_folder_written_without_figures_gets_its_figure_from_plot(tmp_path):
    """The paper's folders register their figures with plot (the core does not import the paper)."""
    import longjump_ocp as lj

    cfg, problem, _ = lj.load_fig7("fig7")
    data = {"muscle": {"changes": {}, "alpha_range": [50, 89], "speeds": [9.0, 8.0],
                       "optimisation": [66.0, 67.0], "sweep": [66.2, None]}}
    out = lj.save_fig7(data, tmp_path / "fig7", cfg, problem, figures=False)
    assert not (out / "fig7.png").exists()
    assert main(["plot", str(out)]) == 0
    assert (out / "fig7.png").read_bytes()[:8] == PNG and "fig7.png" in _listed(out)
    assert lj.paper.fig7.load(out) == data
