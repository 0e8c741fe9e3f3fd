"""Fault injection: writers that fail at every step, writers killed by signals, concurrent writers.

Afterwards every load returns one whole result (the old one or the new one) or raises the project's
ResultFolderError; never a mix, never a raw KeyError/BadZipFile/EOFError."""

from __future__ import annotations

import builtins
import io
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import longjump_ocp as lj
from longjump_ocp import folders
from longjump_ocp.folders import ResultFolderError
from longjump_ocp.ocp import OptimizationResult
from longjump_ocp.paper.fig7 import save as save_fig7
from longjump_ocp.studies import load_study

REPO = Path(__file__).parents[1]
FIG2 = REPO / "configs" / "fig2.yaml"
ALPHA = "touchdown.angle_of_attack"


class Injected(Exception):
    pass


@pytest.fixture(scope="module")
def pair():
    """Two different short take-offs."""
    a = lj.simulate(lj.load_config(FIG2))
    b = lj.simulate(lj.load_config(FIG2, [f"{ALPHA}=66"]))
    return a, b


@pytest.fixture(scope="module")
def study_pair():
    cfg = lj.load_config(FIG2)
    a = lj.run_study(cfg, lj.Study("grid", lj.Axis(ALPHA, (60, 65)), lj.Axis("touchdown.speed", (8.0, 9.0))))
    b = lj.run_study(cfg, lj.Study("grid", lj.Axis(ALPHA, (58, 62, 66))))
    return a, b


def _same_sim(x, y) -> bool:
    return (x.summary == y.summary and x.config == y.config and list(x.series) == list(y.series)
            and all(np.array_equal(x.series[k], y.series[k]) for k in x.series))


def _same_study(x, y) -> bool:
    return (x.study == y.study and np.array_equal(x.status, y.status)
            and all(np.array_equal(x.results[k], y.results[k], equal_nan=True) for k in x.results))


class FailAt:
    """Raise ``exc`` at the k-th file-system step of a save: opening a file for writing, a rename,
    a replace or a mkdir."""

    def __init__(self, monkeypatch, k: int, exc: type[BaseException]):
        self.k, self.exc, self.n = k, exc, 0
        real_open, real_rename, real_replace, real_mkdir = builtins.open, os.rename, os.replace, os.mkdir

        def step():
            self.n += 1
            if self.n == self.k:
                raise self.exc(f"injected fault at step {self.n}")

        def fake_open(file, mode="r", *a, **kw):
            if any(c in mode for c in "wax+"):
                step()
            return real_open(file, mode, *a, **kw)

        def wrap(real):
            def inner(*a, **kw):
                step()
                return real(*a, **kw)
            return inner

        monkeypatch.setattr(builtins, "open", fake_open)
        monkeypatch.setattr(io, "open", fake_open)
        monkeypatch.setattr(os, "rename", wrap(real_rename))
        monkeypatch.setattr(os, "replace", wrap(real_replace))
        monkeypatch.setattr(os, "mkdir", wrap(real_mkdir))


def _leftovers(parent: Path, name: str) -> set[str]:
    return {p for p in os.listdir(parent) if p not in (name, f".{name}.lock")}


def _inject_everywhere(monkeypatch, tmp_path, first, second, save, load, same):
    """Save ``second`` over ``first`` failing at step k = 1, 2, ... until a save passes every step."""
    target = tmp_path / "r"
    save(first, target)
    monkeypatch.setattr(folders, "SWAP_WAIT", 0.01)
    failures = 0
    for k in range(1, 500):
        with monkeypatch.context() as m:
            fault = FailAt(m, k, (Injected, KeyboardInterrupt, OSError)[k % 3])
            try:
                save(second, target)
                done = True
            except (Injected, KeyboardInterrupt, OSError, ResultFolderError):
                # (a fault in the pre-run check of the target refuses the save: nothing written)
                done, failures = False, failures + 1
            steps = fault.n
        got = load(target)  # whole: the old result after a failure, the new one after success
        assert same(got, second if done else first), k
        assert not [p for p in _leftovers(tmp_path, "r") if ".tmp-" in p], k  # no temporary folder
        if done and k > steps:  # passed every step: all points of failure were tried
            assert failures >= 3
            break
        save(first, target)  # back to the old result for the next k (a fault may have been absorbed,
        # e.g. mkdir(exist_ok=True) of an existing parent: then the save succeeded, as it should)
    else:
        pytest.fail("the save never succeeded")
    return failures


def test_a_simulation_save_failing_at_any_step_leaves_the_old_result(pair, tmp_path, monkeypatch):
    n = _inject_everywhere(monkeypatch, tmp_path, *pair, lambda r, f: r.save(f),
                           lj.SimulationResult.load, _same_sim)
    assert n >= 6  # summary, config, npz, csv, manifest, renames: every one was a point of failure


def test_a_study_save_failing_at_any_step_leaves_the_old_result(study_pair, tmp_path, monkeypatch):
    _inject_everywhere(monkeypatch, tmp_path, *study_pair, lambda r, f: r.save(f), lj.StudyResult.load,
                       _same_study)


def test_an_optimum_save_failing_at_any_step_leaves_the_old_result(pair, tmp_path, monkeypatch):
    """Without its trajectory (the figures would make ~200 steps); the trajectory files are those of
    a simulation folder, tested above."""
    cfg, problem = lj.load_problem(REPO / "configs" / "optimal_technique.yaml")

    def opt(distance):
        return OptimizationResult(cfg, problem, "failed", {"status": "failed", "distance": distance}, [],
                                  collocation={"t": np.linspace(0, 0.1, 5)})

    def load(folder):
        _, files = lj.read_folder(folder, ("optimization",), ("optimum.json", "collocation.npz"))
        return folders.json_file(folder, files, "optimum.json")["summary"]

    _inject_everywhere(monkeypatch, tmp_path, opt(1.0), opt(2.0), lambda r, f: r.save(f), load,
                       lambda got, want: got == want.summary)


def test_a_fig7_save_failing_at_any_step_leaves_the_old_result(tmp_path, monkeypatch):
    def data(alpha):
        return {"m": {"changes": {}, "alpha_range": [50, 89], "speeds": [9.0], "optimisation": [alpha],
                      "sweep": [alpha]}}

    cfg, problem, _ = lj.load_fig7("fig7")
    _inject_everywhere(monkeypatch, tmp_path, data(60.0), data(61.0),
                       lambda d, f: save_fig7(d, f, cfg, problem),
                       lambda f: folders.json_file(f, lj.read_folder(f, ("fig7",))[1], "fig7.json"),
                       lambda got, want: got == want)


# --------------------------------------------------------------------------- processes

WRITER = """
import itertools, sys, time
import longjump_ocp as lj
a, b = lj.SimulationResult.load(sys.argv[1]), lj.SimulationResult.load(sys.argv[2])
stop = time.monotonic() + float(sys.argv[4])
print("ready", flush=True)
for r in itertools.cycle([a, b]):
    r.save(sys.argv[3])
    if time.monotonic() > stop:
        break
"""


def _writer(a_dir, b_dir, target, seconds=60.0):
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(a_dir), str(b_dir), str(target), str(seconds)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc


def _wait_ready(proc):
    line = proc.stdout.readline()
    assert line.strip() == "ready", proc.stderr.read()[-500:]


@pytest.fixture(scope="module")
def sources(pair, tmp_path_factory):
    root = tmp_path_factory.mktemp("sources")
    pair[0].save(root / "a")
    pair[1].save(root / "b")
    return root / "a", root / "b"


def test_writers_killed_at_random_moments_leave_a_whole_result(pair, sources, tmp_path):
    rng = random.Random(7)
    kills = [signal.SIGINT, signal.SIGTERM, signal.SIGKILL] * 2
    targets = [tmp_path / f"t{i}" / "r" for i in range(len(kills))]
    procs = []
    for t in targets:
        t.parent.mkdir()
        pair[0].save(t)
        procs.append(_writer(*sources, t))
    for proc in procs:
        _wait_ready(proc)
    for proc, sig in zip(procs, kills, strict=True):
        time.sleep(rng.uniform(0.0, 0.25))
        proc.send_signal(sig)
    for proc, sig, t in zip(procs, kills, targets, strict=True):
        assert proc.wait(timeout=60) != 0
        got = lj.SimulationResult.load(t)
        assert _same_sim(got, pair[0]) or _same_sim(got, pair[1]), sig
        if sig == signal.SIGINT:  # KeyboardInterrupt: the staging folder is removed on the way out
            assert not [p for p in _leftovers(t.parent, "r") if ".tmp-" in p]
        pair[1].save(t)  # the next writer removes what a killed one left (its process is gone)
        assert _leftovers(t.parent, "r") == set(), sig
        assert _same_sim(lj.SimulationResult.load(t), pair[1])


def test_concurrent_writers_and_a_reader_only_ever_see_whole_results(pair, sources, tmp_path):
    """Was: two ``simulate --out R`` at once left a CSV whose column count changed mid-file."""
    target = tmp_path / "r"
    pair[0].save(target)
    procs = [_writer(*sources, target, seconds=1.5) for _ in range(3)]
    for proc in procs:
        _wait_ready(proc)
    loads, errors = 0, []
    while any(p.poll() is None for p in procs):
        try:
            got = lj.SimulationResult.load(target)
        except ResultFolderError as exc:  # allowed, though the reader retries across swaps
            errors.append(str(exc))
            continue
        loads += 1
        assert _same_sim(got, pair[0]) or _same_sim(got, pair[1])
    for proc in procs:
        assert proc.wait(timeout=30) == 0, proc.stderr.read()[-500:]
    assert loads >= 5 and errors == []
    got = lj.SimulationResult.load(target)
    assert _same_sim(got, pair[0]) or _same_sim(got, pair[1])
    assert _leftovers(tmp_path, "r") == set()


def test_a_replication_report_failing_half_way_leaves_the_previous_report(pair, tmp_path, monkeypatch):
    """Was: a killed ``replicate`` left replication.json and replication.md that disagree. The stages
    are replaced by one short simulation (the rows they feed say "not computed")."""
    from longjump_ocp.paper import markdown, replicate
    from longjump_ocp.paper.cases import Data

    monkeypatch.setattr(replicate, "compute", lambda cfg, step, tick: Data(cfg, {"fig2": pair[0]}))
    out = tmp_path / "rep"
    rows = lj.replicate(None, out)
    _, before = lj.read_folder(out, ("replication",), ("replication.md", "replication.json"))
    assert json.loads(before["replication.json"]) == rows
    assert "fig2/fig2a.png" in before  # the figures are part of the same verified folder

    def fail(*args, **kwargs):
        raise Injected("killed while writing the markdown")

    monkeypatch.setattr(markdown, "report", fail)
    with pytest.raises(Injected):
        lj.replicate(None, out)
    _, after = lj.read_folder(out, ("replication",))
    assert after == before
    assert _leftovers(tmp_path, "rep") == set()


def _handles_sigterm(pid: int) -> bool:
    """Whether the process has its SIGTERM handler installed (Linux: SigCgt in /proc): main() runs."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig, code, words", [(signal.SIGINT, 130, "interrupted"),
                                              (signal.SIGTERM, 143, "terminated")])
def test_a_signal_inside_ipopt_is_not_reported_as_an_optimum(pair, tmp_path, sig, code, words):
    """Was: Ctrl-C/SIGTERM while IPOPT ran gave exit 3 with a made-up IPOPT status ("Restoration_Failed"),
    CasADi's WARNING("KeyboardInterruptException") lines, and replaced the previous result folder. The
    signal is sent 2 s after main() started: inside the solve of the muscle design (it takes far longer)
    or before it; either way it must win."""
    target = tmp_path / "od"
    pair[0].save(target)
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    proc = subprocess.Popen([sys.executable, "-m", "longjump_ocp.cli", "optimize",
                             str(REPO / "configs" / "optimal_design.yaml"), "--json", "--out", str(target)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    deadline = time.monotonic() + 60
    while not _handles_sigterm(proc.pid):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    time.sleep(2.0)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert (proc.returncode, out) == (code, ""), err
    assert err == f"longjump-ocp: {words}; {target} left as it was\n"
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    assert sorted(os.listdir(tmp_path)) == [".od.lock", "od"]
    assert _same_sim(lj.SimulationResult.load(target), pair[0])


@pytest.mark.parametrize("sig, code, words", [(signal.SIGINT, 130, "interrupted"),
                                              (signal.SIGTERM, 143, "terminated")])
def test_a_signal_that_c_code_turned_into_its_own_error_still_wins(monkeypatch, capsys, sig, code, words):
    """Was (seen once in CI): SIGTERM inside IPOPT came out of CasADi as ``RuntimeError: Error in
    Function::call for 'free' [IpoptInterface]`` and was reported as an internal error, exit 1."""
    from longjump_ocp import cli

    def interrupted_solve(args):
        folders.note_signal(sig)
        raise RuntimeError("Error in Function::call for 'free' [IpoptInterface]")

    monkeypatch.setattr(cli, "_run", interrupted_solve)
    assert cli.main(["simulate", str(REPO / "configs" / "fig2.yaml")]) == code
    assert capsys.readouterr().err == f"longjump-ocp: {words}\n"
    assert folders.signal_received() is None  # cleared for the next run in this process


# --------------------------------------------------------------------------- study stores

STORE_STUDY = {"kind": "sobol", "samples": 96, "seed": 4, "chunk": 16,
               "ranges": {"muscle.mass": {"min": 2, "max": 8}, "touchdown.speed": {"min": 7, "max": 11}}}


@pytest.fixture(scope="module")
def whole_store(tmp_path_factory):
    """A complete study store of 6 chunks, its config file and its Dataset (copied by each test)."""
    pytest.importorskip("zarr")
    import yaml

    from longjump_ocp.studies import open_study, run_to_store

    home = tmp_path_factory.mktemp("store")
    config = home / "study.yaml"
    config.write_text(yaml.safe_dump({"touchdown": {"vertical_speed": 0.0}, "study": STORE_STUDY}))
    cfg, study = load_study(config)
    run_to_store(cfg, study, home / "whole.zarr")
    return home / "whole.zarr", config, open_study(home / "whole.zarr")


def _copy_store(whole_store, tmp_path) -> Path:
    import shutil

    store = tmp_path / "s.zarr"
    shutil.copytree(whole_store[0], store, symlinks=True)
    return store


def _sweep(config, store, capsys) -> tuple[int, str]:
    """``sweep CONFIG --store STORE``: its exit code and standard error."""
    from longjump_ocp.cli import main

    capsys.readouterr()
    code = main(["sweep", str(config), "--store", str(store), "--json"])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("file", ["distance/zarr.json", "done/zarr.json", "muscle.mass/zarr.json",
                                  "zarr.json"])
@pytest.mark.parametrize("damage", ["{not json", '{"zarr_format": 3, "node_type": "array"}'])
def test_a_store_whose_metadata_is_damaged_is_one_line_naming_the_file(whole_store, file, damage, tmp_path,
                                                                         capsys):
    """Was: invalid JSON in an array's zarr.json was a raw JSONDecodeError from open_study, and an
    internal error (exit 1) from ``sweep --store``."""
    from longjump_ocp.studies import StoreError, open_study

    store = _copy_store(whole_store, tmp_path)
    (store / file).write_text(damage)
    with pytest.raises(StoreError, match=rf"^study store {store}: {file} is not readable \(.+\); restore it, "
                                         r"or delete the store to start again$"):
        open_study(store)
    code, err = _sweep(whole_store[1], store, capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"longjump-ocp: error: study store {store}: {file} is not readable (")


@pytest.mark.parametrize("flag", [b"\x07", b"\xff", b"\x01\x01", b""])
def test_a_done_flag_neither_0_nor_1_is_a_damaged_chunk_computed_again(whole_store, flag, tmp_path, capsys):
    """Was: with a flag byte of 7, ``sweep --store`` took every chunk as there while open_study said
    one was missing, so the store could never be completed; an unreadable flag was an internal error."""
    from longjump_ocp.studies import StoreError, chunk_counts, missing_chunks, open_study

    store = _copy_store(whole_store, tmp_path)
    (store / "done" / "c" / "2").write_bytes(flag)
    assert missing_chunks(store) == [2] and chunk_counts(store) == (5, 6)
    with pytest.raises(StoreError, match=r": chunks 2 of 6 are damaged \(done flag neither 0 nor 1, or "):
        open_study(store)
    code, err = _sweep(whole_store[1], store, capsys)
    assert code == 0, err
    assert err == (f"longjump-ocp: warning: study store {store}: chunks 2 are damaged (done flag neither 0 "
                   "nor 1, or data missing, unreadable or not matching the chunk's checksum): computed "
                   "again\n")
    assert missing_chunks(store) == [] and chunk_counts(store) == (6, 6)
    xr_same(open_study(store), whole_store[2])


def xr_same(a, b) -> None:
    """Equal Datasets: arrays (NaN where NaN), coordinates and attributes."""
    import xarray as xr

    xr.testing.assert_identical(a, b)


def _swap(a: Path, b: Path) -> None:
    tmp = a.with_name("swap")
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)


def _damage(store: Path, how: str, outside: Path) -> None:
    """Chunks 1 and 2 of ``distance`` (or of every array) exchanged, chunk 2 copied from a store of
    another config (every array's), a link to chunk 1 or to a copy of itself outside the store, or a
    byte of it changed."""
    c = store / "distance" / "c"
    if how == "swap distance":
        _swap(c / "1", c / "2")
    elif how == "swap every array":  # the data, the checksums and the flags of the two chunks
        for folder in store.iterdir():
            if folder.is_dir():
                one = folder / "c.1.0" if folder.name == "checksum" else folder / "c" / "1"
                _swap(one, one.with_name(one.name.replace("1", "2")))
    elif how == "copy from another store":  # the whole chunk, its checksum and its flag
        from longjump_ocp.studies import parse_study, run_to_store

        other = outside / "other.zarr"
        cfg = lj.load_config(None, ["touchdown.vertical_speed=0"])
        run_to_store(cfg, parse_study(dict(STORE_STUDY, seed=5)), other)
        for folder in store.iterdir():
            if folder.is_dir():
                name = "c.2.0" if folder.name == "checksum" else "c/2"
                (folder / name).write_bytes((other / folder.name / name).read_bytes())
    elif how == "link to chunk 1":
        (c / "2").unlink()
        (c / "2").symlink_to("1")
    elif how == "link to a copy outside":
        (outside / "2").write_bytes((c / "2").read_bytes())  # the right bytes, but not in the store
        (c / "2").unlink()
        (c / "2").symlink_to(outside / "2")
    else:  # a byte changed
        data = bytearray((c / "2").read_bytes())
        data[-3] ^= 0x10
        (c / "2").write_bytes(bytes(data))


@pytest.mark.parametrize("how, chunks", [("swap distance", "1-2"), ("swap every array", "1-2"),
                                         ("copy from another store", "2"), ("link to chunk 1", "2"),
                                         ("link to a copy outside", "2"), ("flip a byte", "2")])
def test_a_chunk_exchanged_linked_or_changed_is_named_and_computed_again(whole_store, how, chunks, tmp_path):
    """Was: two chunks' files exchanged, or a chunk file linked to another's, loaded and resumed with
    the other chunk's values. Each chunk's values are bound to its place by its checksum, and links
    inside the store are not followed."""
    from longjump_ocp.studies import StoreError, open_study, run_to_store

    store = _copy_store(whole_store, tmp_path)
    _damage(store, how, tmp_path)
    with pytest.raises(StoreError, match=rf": chunks {chunks} of 6 are damaged \(done flag neither 0 nor "
                                         r"1, or data missing, unreadable or not matching the chunk's "
                                         r"checksum\)"):
        open_study(store)
    computed = 2 if chunks == "1-2" else 1
    cfg, study = load_study(whole_store[1])
    with pytest.warns(UserWarning, match=rf": chunks {chunks} are damaged \("):
        assert run_to_store(cfg, study, store) == {"chunks": 6, "computed": computed, "already": 6 - computed}
    xr_same(open_study(store), whole_store[2])
    assert not [p for p in store.rglob("*") if p.is_symlink()]  # a linked chunk file was replaced


@pytest.mark.parametrize("link", ["distance", "distance/c"])
def test_a_linked_folder_inside_a_store_is_one_line_before_anything_is_computed(whole_store, link, tmp_path,
                                                                                 capsys):
    """A write through a linked folder would land in the folder it points to (perhaps another
    store's): refused, in one line naming it, before a chunk is computed."""
    import shutil

    from longjump_ocp.studies import StoreError, open_study

    store = _copy_store(whole_store, tmp_path)
    shutil.move(store / link, tmp_path / "elsewhere")
    (store / link).symlink_to(tmp_path / "elsewhere")
    before = {p: p.read_bytes() for p in (tmp_path / "elsewhere").rglob("*") if p.is_file()}
    message = f"study store {store}: {link}: a symbolic link inside the store (not followed); replace it"
    with pytest.raises(StoreError, match=f"^{re.escape(message)}"):
        open_study(store)
    code, err = _sweep(whole_store[1], store, capsys)
    assert (code, err.count("\n")) == (2, 1) and err.startswith(f"longjump-ocp: error: {message}"), err
    assert {p: p.read_bytes() for p in (tmp_path / "elsewhere").rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("array, key, value, said", [
    ("distance", "data_type", "float32", "data type float32 in the store, float64 expected"),
    ("status", "data_type", "int32", "data type int32 in the store, int16 expected"),
    ("muscle.mass", "shape", [90], "shape (90,) in the store, (96,) expected"),
    ("done", "chunk_grid", {"name": "regular", "configuration": {"chunk_shape": [2]}},
     "chunks (2,) in the store, (1,) expected"),
])
def test_an_edited_array_layout_is_one_line_and_nothing_is_written(whole_store, array, key, value, said,
                                                                   tmp_path, capsys):
    """Was: distance's data type edited to float32 in its zarr.json made a resume round the
    distances it computed again, silently."""
    from longjump_ocp.studies import StoreError, open_study

    store = _copy_store(whole_store, tmp_path)
    meta = store / array / "zarr.json"
    doc = json.loads(meta.read_text())
    doc[key] = value
    meta.write_text(json.dumps(doc))
    before = {p: p.read_bytes() for p in store.rglob("*") if p.is_file()}
    message = (f"study store {store}: array {array!r}: {said} for this study; restore {array}/zarr.json, or "
               "delete the store to start again")
    with pytest.raises(StoreError, match=f"^{re.escape(message)}$"):
        open_study(store)
    assert _sweep(whole_store[1], store, capsys) == (2, f"longjump-ocp: error: {message}\n")
    assert {p: p.read_bytes() for p in store.rglob("*") if p.is_file()} == before
