"""Tests of the command line ``longjump-ocp simulate``: output, exit codes, result folders."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from longjump_ocp import SimulationResult, load_config
from longjump_ocp.cli import main

REPO = Path(__file__).parents[1]
FIG2 = str(REPO / "configs" / "fig2.yaml")
FIG2_DISTANCE = 6.194  # MODEL.md: an independent implementation of the exact laws [m]
SUMMARY_KEYS = ("distance", "flight_distance", "takeoff_angle_deg", "energy_ratio", "peak_grf",
                "contact_time", "status")
FIGURES = ("fig2a.png", "fig2b.png", "fig3a.png", "fig3b.png", "fig4.png")


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main(["simulate", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_json_prints_one_object_with_the_fig2_distance(capsys):
    code, out, _ = _run(capsys, FIG2, "--json")
    assert code == 0
    summary = json.loads(out)  # the whole of stdout is one JSON object
    assert isinstance(summary, dict)
    for key in SUMMARY_KEYS:
        assert key in summary
    assert summary["status"] == "takeoff"
    assert summary["distance"] == pytest.approx(FIG2_DISTANCE, rel=5e-3)


@pytest.mark.parametrize("args, key", [
    (["--set", "muscle.area_ratio=-1"], "muscle.area_ratio"),
    (["--set", "muscle.area_ratoi=50"], "muscle.area_ratoi"),
    (["--set", "touchdown.angle_of_attack=90"], "touchdown.angle_of_attack"),
])
def test_bad_override_exits_2_with_one_line_on_stderr(capsys, args, key):
    code, out, err = _run(capsys, FIG2, "--json", *args)
    assert code == 2
    assert out == ""
    assert len(err.splitlines()) == 1 and err.endswith("\n")
    assert key in err


def test_unknown_key_in_file_exits_2_naming_it(capsys, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("muscle:\n  area_ratoi: 50\n")
    code, out, err = _run(capsys, str(path))
    assert (code, out) == (2, "")
    assert len(err.splitlines()) == 1 and "muscle.area_ratoi" in err


def test_missing_config_file_exits_2_naming_it(capsys, tmp_path):
    path = tmp_path / "missing.yaml"
    code, out, err = _run(capsys, str(path), "--json")
    assert (code, out) == (2, "")
    assert len(err.splitlines()) == 1 and str(path) in err


def test_out_writes_a_folder_that_loads_back_and_reruns(capsys, tmp_path):
    folder = tmp_path / "fig2"
    code, out, _ = _run(capsys, FIG2, "--json", "--out", str(folder))
    assert code == 0
    printed = json.loads(out)
    for name in ("summary.json", "config.yaml", "timeseries.csv", "timeseries.npz", *FIGURES):
        assert (folder / name).is_file(), name
        assert (folder / name).stat().st_size > 0, name

    loaded = SimulationResult.load(folder)
    verdict = printed.pop("plausibility")  # beside the summary, recomputed from the series on load
    assert loaded.summary == printed and loaded.plausibility == verdict
    assert loaded.config == load_config(FIG2)
    assert load_config(folder / "config.yaml") == loaded.config
    assert len(loaded.series["t"]) > 1

    code, out, _ = _run(capsys, str(folder / "config.yaml"), "--json")
    assert code == 0
    assert json.loads(out)["distance"] == pytest.approx(printed["distance"], rel=1e-9, abs=0)


def test_out_without_json_prints_a_readable_summary(capsys, tmp_path):
    code, out, err = _run(capsys, FIG2, "--set", "touchdown.angle_of_attack=65", "--out", str(tmp_path))
    assert code == 0 and err == ""
    assert out.startswith("status: takeoff")
    assert "distance" in out and str(tmp_path) in out
    assert load_config(tmp_path / "config.yaml").touchdown.angle_of_attack == 65


def test_no_takeoff_exits_3_and_reports_status_and_reason(capsys):
    code, out, _ = _run(capsys, FIG2, "--json", "--set", "simulation.t_max=0.01")
    assert code == 3
    summary = json.loads(out)
    assert summary["status"] == "no_takeoff"
    assert "t_max" in summary["reason"]
    assert summary["distance"] is None


def test_module_entry_point_real_streams_and_exit_code():
    done = subprocess.run([sys.executable, "-m", "longjump_ocp.cli", "simulate", FIG2, "--json"],
                          capture_output=True, text=True, cwd=REPO, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    summary = json.loads(done.stdout)  # no solver chatter on the real stdout either
    assert summary["status"] == "takeoff"
    assert summary["distance"] == pytest.approx(FIG2_DISTANCE, rel=5e-3)


def test_spring_mass_model_runs_from_the_command_line_and_bad_models_are_errors(capsys):
    assert main(["simulate", FIG2, "--set", "model=spring_mass", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "takeoff" and doc["ending"] == "spring_release"
    assert main(["simulate", FIG2, "--set", "model=three_segment"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and "three_segment" in captured.err


def test_replicate_with_a_bad_config_is_a_one_line_error(tmp_path, capsys):
    assert main(["replicate", "--out", str(tmp_path / "r"), "--set", "muscle.area_ratio=0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "muscle.area_ratio = 0" in err
    assert not (tmp_path / "r" / "replication.md").exists()


# --------------------------------------------------------------------------- --out, errors, signals

def _fail_if_called(*args, **kwargs):
    raise AssertionError("the computation ran although --out cannot be written")


def _one_error_line(err: str) -> str:
    assert len(err.splitlines()) == 1 and err.endswith("\n") and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("command, config", [
    ("simulate", FIG2), ("sweep", str(REPO / "configs" / "fig5.yaml")),
    ("optimize", str(REPO / "configs" / "optimal_technique.yaml")),
    ("sensitivity", str(REPO / "configs" / "sensitivity_fig2.yaml")),
    ("fig7", str(REPO / "configs" / "fig7.yaml")), ("replicate", None)])
def test_an_out_that_is_a_file_is_refused_before_the_computation(capsys, tmp_path, monkeypatch,
                                                                  command, config):
    """Was: a traceback after the whole run had finished, and the result was lost."""
    import longjump_ocp as lj
    from longjump_ocp import cli

    for name in ("simulate", "run_study", "optimize", "continuation", "build_report", "run_fig7",
                 "replicate"):
        monkeypatch.setattr(lj, name, _fail_if_called)
    monkeypatch.setattr(cli, "simulate", _fail_if_called)
    (tmp_path / "afile").write_text("keep")
    code = main([command, *([config] if config else []), "--out", str(tmp_path / "afile")])
    err = _one_error_line(capsys.readouterr().err)
    assert code == 2 and "afile" in err and "not a folder" in err
    assert (tmp_path / "afile").read_text() == "keep"


def test_out_problems_are_one_line_exit_2(capsys, tmp_path, monkeypatch):
    from longjump_ocp import cli

    monkeypatch.setattr(cli, "simulate", _fail_if_called)
    (tmp_path / "afile").write_text("keep")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    for out, words in ((tmp_path / "afile" / "sub", "is a file"), (mine, "not a result folder")):
        assert main(["simulate", FIG2, "--out", str(out)]) == 2
        assert words in _one_error_line(capsys.readouterr().err)
    assert os.listdir(mine) == ["notes.txt"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_an_out_in_an_unwritable_folder_is_refused_before_the_computation(capsys, tmp_path, monkeypatch):
    from longjump_ocp import cli

    monkeypatch.setattr(cli, "simulate", _fail_if_called)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert main(["simulate", FIG2, "--out", str(locked / "r")]) == 2
    finally:
        locked.chmod(0o755)
    assert "cannot be created" in _one_error_line(capsys.readouterr().err)


def test_an_out_that_cannot_be_created_is_refused_before_the_computation(capsys, tmp_path, monkeypatch):
    """The unwritable case as root sees it: creating the entry fails (EACCES, read-only file system)."""
    from longjump_ocp import cli, folders

    monkeypatch.setattr(cli, "simulate", _fail_if_called)
    real_mkdir = os.mkdir

    def denied(path, *a, **kw):
        if str(path).startswith(str(tmp_path)):
            raise PermissionError(13, "Permission denied", str(path))
        return real_mkdir(path, *a, **kw)

    monkeypatch.setattr(folders.os, "mkdir", denied)
    assert main(["simulate", FIG2, "--out", str(tmp_path / "r")]) == 2
    err = _one_error_line(capsys.readouterr().err)
    assert "cannot be created" in err and "Permission denied" in err


def _saved_result(tmp_path, capsys) -> tuple[Path, dict]:
    folder = tmp_path / "r"
    assert main(["simulate", FIG2, "--json", "--out", str(folder)]) == 0
    capsys.readouterr()
    return folder, {p.name: p.read_bytes() for p in folder.iterdir()}


def _untouched(folder: Path, before: dict) -> None:
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert sorted(os.listdir(folder.parent)) == [".r.lock", "r"]  # no temporary folder left
    SimulationResult.load(folder)


@pytest.mark.parametrize("exc, code, words", [
    (KeyboardInterrupt, 130, "interrupted"), (None, 143, "terminated"),
    (ZeroDivisionError("float division by zero"), 1, "internal error"),
    (PermissionError(13, "Permission denied", "/some/file"), 2, "/some/file: Permission denied")])
def test_a_failure_while_writing_leaves_the_previous_result_and_one_line(capsys, tmp_path, monkeypatch,
                                                                         exc, code, words):
    from longjump_ocp import cli

    folder, before = _saved_result(tmp_path, capsys)

    def broken(res, where, *args, **kwargs):  # fails half-way through writing the figures (staged)
        (Path(where) / "fig2a.png").write_bytes(b"half")
        raise cli.Terminated if exc is None else exc

    from longjump_ocp.plotting import jump

    monkeypatch.setattr(jump, "save_figures", broken)
    assert main(["simulate", FIG2, "--set", "touchdown.angle_of_attack=65", "--out", str(folder)]) == code
    err = _one_error_line(capsys.readouterr().err)
    assert words in err
    _untouched(folder, before)


def test_an_internal_error_says_bug_and_debug_shows_the_traceback(capsys, monkeypatch):
    from longjump_ocp import cli

    def bug(cfg):
        return {}["missing"]

    monkeypatch.setattr(cli, "simulate", bug)
    assert main(["simulate", FIG2]) == 1
    err = _one_error_line(capsys.readouterr().err)
    assert "bug" in err and "KeyError" in err and "--debug" in err and "LONGJUMP_OCP_DEBUG=1" in err
    for argv, env in ((["--debug", "simulate", FIG2], None), (["simulate", FIG2, "--debug"], None),
                      (["simulate", FIG2], "1")):
        if env:
            monkeypatch.setenv("LONGJUMP_OCP_DEBUG", env)
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert "Traceback" in err and "in bug" in err
        assert err.rstrip().splitlines()[-1].startswith("longjump-ocp: internal error")


def test_a_damaged_result_folder_is_a_one_line_error(capsys, tmp_path, monkeypatch):
    from longjump_ocp import cli

    folder, _ = _saved_result(tmp_path, capsys)
    (folder / "summary.json").write_text("{}")

    def load_it(cfg):
        return SimulationResult.load(folder)

    monkeypatch.setattr(cli, "simulate", load_it)
    assert main(["simulate", FIG2]) == 2
    err = _one_error_line(capsys.readouterr().err)
    assert str(folder) in err and "summary.json" in err


WARNING = "cached kernel x.so is damaged (size is 3, recorded 9); rebuilding it"


def test_a_warning_is_one_line_on_stderr(capsys, monkeypatch):
    import warnings

    from longjump_ocp import cli

    real = cli.simulate

    def warn_then_run(cfg):
        warnings.warn(WARNING, stacklevel=1)
        return real(cfg)

    monkeypatch.setattr(cli, "simulate", warn_then_run)
    assert main(["simulate", FIG2, "--json"]) == 0
    err = capsys.readouterr().err
    assert err == f"longjump-ocp: warning: {WARNING}\n"


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has its SIGTERM handler installed (Linux: SigCgt in /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (15 - 1) & 1)
    return False


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig, code, words", [(signal.SIGTERM, 143, "terminated"),
                                              (signal.SIGINT, 130, "interrupted")])
def test_a_signal_during_a_sweep_leaves_the_previous_result(capsys, tmp_path, sig, code, words):
    folder, before = _saved_result(tmp_path, capsys)
    sweep = ["sweep", str(REPO / "configs" / "fig5.yaml"), "--out", str(folder)]
    proc = subprocess.Popen([sys.executable, "-m", "longjump_ocp.cli", *sweep], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO)
    deadline = time.monotonic() + 60
    while not _catches_sigterm(proc.pid):  # main() is running: the sweep is about to start
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert _one_error_line(err) == f"longjump-ocp: {words}; {folder} left as it was\n"
    _untouched(folder, before)


def test_two_simulate_runs_into_one_out_leave_one_whole_result(tmp_path):
    """Was: two ``simulate --out R`` at once left a CSV whose column count changed mid-file."""
    folder = tmp_path / "r"
    runs = [subprocess.Popen([sys.executable, "-m", "longjump_ocp.cli", "simulate", FIG2, "--json", "--out",
                              str(folder), "--set", f"touchdown.angle_of_attack={a}"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, cwd=REPO) for a in (60, 66)]
    printed = []
    for p in runs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        doc = json.loads(out)
        doc.pop("plausibility")  # (beside the summary in the JSON)
        printed.append(doc)
    loaded = SimulationResult.load(folder)  # checks the CSV's rows and columns against the arrays
    assert loaded.summary in printed
    assert sorted(os.listdir(tmp_path)) == [".r.lock", "r"]


class _FailedOptimum:
    """What CasADi hands back when it turned a signal into an IPOPT status: a "failed" result."""

    ok = False
    summary = {"status": "failed", "reason": "Restoration_Failed", "decision": None}

    def save(self, out):
        from longjump_ocp import folders

        with folders.staging(out) as tmp:
            (tmp / "optimum.json").write_text(json.dumps(self.summary))
            folders.finish(tmp, "optimum")


def _swallowed(sig, result):
    """A stand-in for a C solver that catches the exception a signal raised and returns ``result``."""
    def run(*args, **kwargs):
        try:
            os.kill(os.getpid(), sig)
            time.sleep(0.5)  # the handler raises in here; the solver swallows it
        except BaseException:  # noqa: BLE001 - exactly what CasADi does with KeyboardInterrupt
            pass
        return result
    return run


FIG7_DATA = {"muscle": {"speeds": [9.0], "optimisation": [20.0], "sweep": [20.0], "status": ["failed"],
                        "changes": {}, "alpha_range": [50, 80], "optimisation_distance": [None],
                        "ending": [None], "sweep_distance": [6.0]}}


@pytest.mark.parametrize("sig, code, words", [(signal.SIGINT, 130, "interrupted"),
                                              (signal.SIGTERM, 143, "terminated")])
@pytest.mark.parametrize("command", ["optimize", "fig7"])
def test_a_signal_swallowed_by_the_solver_still_wins_over_its_result(capsys, tmp_path, monkeypatch,
                                                                     sig, code, words, command):
    """Was: Ctrl-C or SIGTERM during ``optimize``/``fig7`` gave exit 3 (or 0) with a made-up IPOPT status,
    printed the result and replaced the previous folder."""
    from longjump_ocp import cli

    folder, before = _saved_result(tmp_path, capsys)
    if command == "optimize":
        monkeypatch.setattr(cli.lj, "optimize", _swallowed(sig, _FailedOptimum()))
        config = REPO / "configs" / "optimal_design.yaml"
    else:
        monkeypatch.setattr(cli.lj, "run_fig7", _swallowed(sig, FIG7_DATA))
        config = REPO / "configs" / "fig7.yaml"
    assert main([command, str(config), "--json", "--out", str(folder)]) == code
    out, err = capsys.readouterr()
    assert out == ""
    assert _one_error_line(err) == f"longjump-ocp: {words}; {folder} left as it was\n"
    _untouched(folder, before)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers restored


@pytest.mark.parametrize("argv, words", [
    (["simulate", FIG2, "--sett", "x=1"],
     "unrecognized arguments: --sett x=1 (longjump-ocp simulate --help)"),
    (["simulate"], "required: config (longjump-ocp simulate --help)"),
    (["jump", FIG2], "invalid choice: 'jump'"), ([], "required: command (longjump-ocp --help)"),
    (["sweep", FIG2, "--set"], "expected one argument (longjump-ocp sweep --help)"),
    (["simulate", FIG2, "--out", ""], "--out '': an empty folder name"),
    (["replicate", "--out", " "], "--out ' ': an empty folder name")])
def test_every_command_line_error_is_one_line_and_exit_2(capsys, argv, words):
    """Was: argparse errors were a 3-4 line usage block; ``--out ""`` exited 0 and wrote nothing."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert _one_error_line(err).startswith("longjump-ocp: error: ") and words in err, err


def test_help_is_still_the_full_usage(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["simulate", "--help"])
    assert stop.value.code == 0
    assert "--set KEY=VALUE" in capsys.readouterr().out


def test_a_closed_stdout_ends_the_run_quietly(capsys, monkeypatch, tmp_path):
    """Was: ``simulate ... | head -1`` exited 2 with "error: Broken pipe" when head had gone."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader (head) has exited
    closed = os.fdopen(write_end, "w")
    monkeypatch.setattr(sys, "stdout", closed)
    folder = tmp_path / "r"
    assert main(["simulate", FIG2, "--out", str(folder)]) == 141
    assert capsys.readouterr().err == ""
    SimulationResult.load(folder)  # the result folder was written whole before the printing


@pytest.mark.parametrize("extra, named", [("manifest.json", "chapters/ch1.tex"), (None, "chapters/ch1.tex")])
def test_out_refuses_a_folder_of_the_users_before_the_computation(capsys, tmp_path, monkeypatch,
                                                                  extra, named):
    """Was: ``simulate --out T`` deleted T/thesis.tex and T/chapters/ because T held a manifest.json."""
    from longjump_ocp import cli

    target = tmp_path / "T"
    (target / "chapters").mkdir(parents=True)
    (target / "thesis.tex").write_text("x")
    (target / "chapters" / "ch1.tex").write_text("x")
    if extra:
        (target / extra).write_text("{}")
    monkeypatch.setattr(cli, "simulate", lambda cfg: pytest.fail("computed before checking --out"))
    assert main(["simulate", FIG2, "--out", str(target)]) == 2
    err = _one_error_line(capsys.readouterr().err)
    assert str(target) in err and named in err
    assert sorted(p.relative_to(target).as_posix() for p in target.rglob("*")) == sorted(
        ["chapters", "chapters/ch1.tex", "thesis.tex"] + ([extra] if extra else []))


def test_out_refuses_a_result_folder_the_user_added_a_file_to(capsys, tmp_path):
    folder, before = _saved_result(tmp_path, capsys)
    (folder / "mywork").mkdir()
    (folder / "mywork" / "data.csv").write_text("1,2\n")
    assert main(["simulate", FIG2, "--set", "touchdown.angle_of_attack=65", "--out", str(folder)]) == 2
    assert "mywork/" in _one_error_line(capsys.readouterr().err)
    assert (folder / "mywork" / "data.csv").read_text() == "1,2\n"
    (folder / "mywork" / "data.csv").unlink()
    (folder / "mywork").rmdir()
    _untouched(folder, before)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _small_optimum_config(tmp_path):
    text = (REPO / "configs" / "optimal_technique.yaml").read_text().replace("intervals: 40", "intervals: 16")
    path = tmp_path / "small.yaml"
    path.write_text(text + "  refine_check: false\n")
    return path


def test_optimize_shows_its_rounds_on_a_terminal_and_nothing_with_json(tmp_path, capsys, monkeypatch):
    """Was: ``optimize`` ran for up to 20 s in silence."""
    config = _small_optimum_config(tmp_path)
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(["optimize", str(config)]) == 0
    shown = terminal.getvalue()
    assert "optimize" in shown and "start 1" in shown and "iterations" in shown and "violation" in shown
    assert "re-simulat" in shown
    capsys.readouterr()
    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main(["optimize", str(config), "--json"]) == 0
    assert quiet.getvalue() == ""
    assert json.loads(capsys.readouterr().out)["status"] == "optimal"


def test_sweep_rounds_its_table_and_leaves_it_out_with_out_unless_asked(tmp_path, capsys):
    """Was: 100 rows of raw floats (3.090909090909091), printed even with --out."""
    config = tmp_path / "s.yaml"
    config.write_text("study:\n  kind: grid\n"
                      "  x: {key: touchdown.angle_of_attack, start: 55, stop: 75, num: 5}\n"
                      "  y: {key: touchdown.speed, start: 3, stop: 12, num: 12}\n")
    assert main(["sweep", str(config)]) == 0
    table = capsys.readouterr().out
    assert "3.818" in table and "3.8181818" not in table  # 3 + 9/11 m/s, rounded
    assert main(["sweep", str(config), "--out", str(tmp_path / "a")]) == 0
    quiet = capsys.readouterr().out
    assert "alpha_opt [deg]" not in quiet and "wrote" in quiet
    assert main(["sweep", str(config), "--out", str(tmp_path / "b"), "--table"]) == 0
    assert "alpha_opt [deg]" in capsys.readouterr().out


def test_sensitivity_shows_its_stages_on_a_terminal_and_says_what_it_wrote(tmp_path, capsys, monkeypatch):
    """Was: the sensitivity commands ran in silence and did not say what they wrote."""
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(["sensitivity", "sensitivity_fig2", "--out", str(tmp_path / "s")]) == 0
    shown = terminal.getvalue()
    assert "sensitivity" in shown and "derivatives" in shown and "finite change 1/" in shown
    assert f"wrote {tmp_path / 's'}/ (sensitivity.md" in capsys.readouterr().out


def test_gsa_at_8_base_samples_announces_no_finding(capsys, tmp_path):
    """Was: the shipped analysis at 8 base samples printed S1 above 1 and "acts through interactions"
    (ST - S1 = 0.22, 0.006 at 1024): now the indices come with their intervals and no finding."""
    shipped = (Path(__file__).parent.parent / "configs" / "global_sensitivity.yaml").read_text()
    path = tmp_path / "g8.yaml"
    path.write_text(shipped.replace("samples: 1024", "samples: 8"))
    assert main(["gsa", str(path)]) == 0
    out, err = capsys.readouterr()
    assert out.count("**No findings: too few samples**: 8 base samples analysed; findings need 64") == 2
    for claim in ("acts through interactions", "matters more", "matters less", "No effect", "Ranked by",
                  "name the same most important key", "misleads"):
        assert claim not in out, claim
    assert "| muscle.area_ratio | " in out and " ± " in out
    assert "no findings for distance, takeoff_angle_deg: too few samples" in err
