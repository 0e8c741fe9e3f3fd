"""The Dask backend of studies: the same study on in-process threads and on a 2-worker LocalCluster
gives identical arrays (NaN positions, status and method included), in memory and in a store; a store
half done by threads is finished by the cluster with the numbers of an uninterrupted run; a chunk
that raises or whose worker dies is one line naming it, and the store keeps the chunks done; bad
``--scheduler`` values and an unreachable scheduler are one line, exit 2."""

from __future__ import annotations

import contextlib
import http.server
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import cloudpickle
import dask
import distributed
import numpy as np
import pytest
import xarray as xr
import yaml
import zarr

import longjump_ocp as lj
from longjump_ocp import load_config
from longjump_ocp.batch import OUTPUTS
from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError
from longjump_ocp.studies import (
    StoreError,
    chunk_counts,
    missing_chunks,
    open_study,
    parse_study,
    run_chunk,
    run_design,
    run_to_store,
    scheduler,
)
from longjump_ocp.studies.scheduler import ClusterError, open_backend, parse_scheduler

# the workers unpickle this module's task functions by value (they cannot import the test module)
cloudpickle.register_pickle_by_value(sys.modules[__name__])

BASE = load_config(None, ["touchdown.vertical_speed=0"])
# 64 jumps in 4 chunks: take-offs by two endings, three not long jumps (NaN), jumps settled at h/4
STUDY = {"kind": "sobol", "samples": 64, "seed": 4, "chunk": 16,
         "ranges": {"muscle.mass": {"min": 1, "max": 12}, "touchdown.speed": {"min": 3, "max": 11},
                    "touchdown.angle_of_attack": {"min": 35, "max": 85}}}


def same(a: xr.Dataset, b: xr.Dataset) -> None:
    xr.testing.assert_identical(a, b)
    for k in (*OUTPUTS, "status", "method"):
        assert np.array_equal(a[k].values, b[k].values, equal_nan=True), k


@pytest.fixture(scope="module")
def threads():
    """The study in memory on the default backend (this process), the reference."""
    return run_design(BASE, parse_study(STUDY))


@pytest.fixture(scope="module")
def cluster():
    with open_backend("local", workers=2) as backend:
        yield backend


class Swap:
    """A backend that runs ``fn`` in place of the chunk function it is given."""

    def __init__(self, backend, fn):
        self.backend, self.fn = backend, fn

    def map(self, fn, cfg, study, todo):
        return self.backend.map(self.fn, cfg, study, todo)


def raises_on_chunk_2(cfg, study, start, stop):
    if start == 2 * study.chunk:
        raise ValueError("a bug in chunk 2")
    return run_chunk(cfg, study, start, stop)


def dies_after_chunk_0(cfg, study, start, stop):
    if start >= study.chunk:
        time.sleep(1.0)  # chunk 0's result is fetched first (results die with their worker)
        os._exit(3)
    return run_chunk(cfg, study, start, stop)


def test_threads_and_a_two_worker_cluster_give_identical_arrays_in_memory(threads, cluster):
    assert cluster.workers == 2
    ds = run_design(BASE, parse_study(STUDY), backend=cluster)
    same(ds, threads)
    assert np.isnan(threads.distance.values).any()  # the comparison covers NaN positions ...
    assert len(np.unique(threads.method.values)) > 1 and len(np.unique(threads.status.values)) > 2
    # ... and every worker process mapped the kernel on one thread, the kernel loaded once in each
    assert set(cluster.client.run(lambda: __import__("longjump_ocp.batch").batch.MAP_THREADS).values()) == {1}


def test_alpha_opt_per_jump_is_identical_on_the_cluster(cluster):
    """A design that searches alpha_opt at every jump: its extra variables are the same too."""
    study = parse_study({"kind": "sobol", "samples": 16, "seed": 4, "chunk": 4, "alpha_opt": True,
                         "ranges": {"muscle.mass": {"min": 1, "max": 12},
                                    "touchdown.speed": {"min": 3, "max": 11}}})
    a, b = run_design(BASE, study), run_design(BASE, study, backend=cluster)
    xr.testing.assert_identical(a, b)
    for k in ("alpha_opt", "distance_opt", "alpha_opt_at_edge"):
        assert np.array_equal(a[k].values, b[k].values, equal_nan=True), k


def test_a_store_made_by_the_cluster_equals_one_made_by_threads(threads, cluster, tmp_path):
    study = parse_study(STUDY)
    assert run_to_store(BASE, study, tmp_path / "c.zarr", backend=cluster) == {
        "chunks": 4, "computed": 4, "already": 0}
    same(open_study(tmp_path / "c.zarr"), threads)


def test_a_store_half_done_by_threads_is_finished_by_the_cluster(threads, cluster, tmp_path):
    study = parse_study(STUDY)
    store = tmp_path / "half.zarr"
    run_to_store(BASE, study, store)
    root = zarr.open_group(str(store), mode="r+")
    root["done"][1] = root["done"][3] = 0  # as a killed run leaves it: chunks 1 and 3 not recorded
    root["distance"][16:32] = -1.0  # whatever an unrecorded chunk holds is overwritten
    assert run_to_store(BASE, study, store, backend=cluster) == {"chunks": 4, "computed": 2, "already": 2}
    same(open_study(store), threads)


def test_a_chunk_that_raises_is_one_line_naming_it_and_the_store_keeps_the_chunks_done(
        threads, cluster, tmp_path):
    study = parse_study(STUDY)
    store = tmp_path / "raised.zarr"
    with pytest.raises(ClusterError) as err:
        run_to_store(BASE, study, store, backend=Swap(cluster, raises_on_chunk_2))
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith("chunk 2 (jumps 32-47) failed on a Dask worker (ValueError: a bug in chunk 2); ")
    kept = 4 - len(missing_chunks(store))
    assert f"{store} keeps the {kept} of 4 chunks done: run the same command again" in text
    assert 2 in missing_chunks(store)
    with pytest.raises(StoreError, match="not computed"):
        open_study(store)
    assert run_to_store(BASE, study, store, backend=cluster)["computed"] == 4 - kept
    same(open_study(store), threads)


def test_a_worker_that_dies_is_one_line_naming_its_chunk(tmp_path):
    """One worker that computes chunk 0, then dies on the next: the chunks it held when it died fail
    (Dask retries none: allowed-failures 0), the first reported is named, chunk 0 is kept."""
    study = parse_study(STUDY)
    store = tmp_path / "died.zarr"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):  # no retries on other workers
        with open_backend("local", workers=1) as backend, pytest.raises(ClusterError) as err:
            run_to_store(BASE, study, store, backend=Swap(backend, dies_after_chunk_0))
    text = str(err.value)
    m = re.match(r"chunk ([123]) \(jumps (\d+)-(\d+)\): the Dask worker computing it died ", text)
    assert m and "\n" not in text, text
    i = int(m.group(1))
    assert (int(m.group(2)), int(m.group(3))) == (16 * i, 16 * i + 15)
    assert i in missing_chunks(store) and 0 not in missing_chunks(store)
    assert f"{store} keeps the 1 of 4 chunks done" in text


def test_a_worker_of_other_versions_is_refused(cluster):
    with pytest.raises(ClusterError, match=r"^the Dask worker tcp://w:1 has casadi 0\.0, this process "):
        cluster._check_versions("tcp://w:1", dict(cluster.own, casadi="0.0"))


def test_the_command_line_on_a_local_cluster_gives_the_numbers_of_threads(threads, tmp_path, capsys,
                                                                         monkeypatch):
    """... and more worker processes than cores (here: a machine of one core) is one warning, once
    (was: --workers 8 on 2 cores ran 9 times slower than threads without a word)."""
    monkeypatch.setattr(scheduler, "cores", lambda: 1)
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump({"touchdown": {"vertical_speed": 0.0}, "study": STUDY}, sort_keys=False))
    store = tmp_path / "cli.zarr"
    assert main(["sweep", str(config), "--store", str(store), "--scheduler", "local", "--workers", "2",
                 "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == ("longjump-ocp: warning: --workers 2: more worker processes than the 1 core of this "
                   "machine: they take turns on it, and the study runs slower than with --workers 1\n")
    doc = json.loads(out)
    assert (doc["computed"], doc["takeoffs"]) == (4, int(np.isfinite(threads.distance.values).sum()))
    same(open_study(store), threads)


@pytest.mark.parametrize("value", ["thread", "Local", "tcp://host", "tcp://:8786", "tcp://h:0",
                                   "tcp://h:99999", "http://h:8786", "tcp://h:8786/x", ""])
def test_bad_scheduler_values_are_one_line(value, capsys):
    with pytest.raises(ConfigError, match=r"^--scheduler .*expected threads .*tcp://HOST:PORT$"):
        parse_scheduler(value)
    assert main(["sweep", "monte_carlo", "--scheduler", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("longjump-ocp: error: --scheduler ")


def test_good_scheduler_values_parse():
    for value in ("threads", "local", "tcp://127.0.0.1:8786", "tcp://node-7.cluster:8786", "tcp://[::1]:8786"):
        assert parse_scheduler(value) == value


@pytest.mark.parametrize("argv, message", [
    (["sweep", "monte_carlo", "--workers", "2"], "--workers 2: only with --scheduler local"),
    (["sweep", "monte_carlo", "--scheduler", "local", "--workers", "0"], "--workers 0: expected a number"),
])
def test_options_that_do_not_apply_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


@pytest.mark.parametrize("workers, message", [
    ("1000", "--workers 1000: at most 8 on this machine (2 cores, 4 worker processes per core; the "
             "default is one per core)"),
    ("9", "--workers 9: at most 8 on this machine (2 cores, 4 worker processes per core; the default is "
          "one per core)"),
    ("0", "--workers 0: expected a number of worker processes from 1 to 8 (the default is one per core)"),
])
def test_a_number_of_workers_out_of_proportion_to_the_cores_is_refused(workers, message, monkeypatch, capsys):
    """Was: --workers 1000 on 2 cores was accepted (the cap was 1024 whatever the machine)."""
    monkeypatch.setattr(scheduler, "cores", lambda: 2)
    monkeypatch.setattr(scheduler, "local_cluster", lambda *a: pytest.fail("a cluster was started"))
    assert main(["sweep", "monte_carlo", "--scheduler", "local", "--workers", workers]) == 2
    assert capsys.readouterr().err == f"longjump-ocp: error: {message}\n"


def test_an_unreachable_scheduler_is_one_line_exit_2(monkeypatch, capsys):
    monkeypatch.setattr(scheduler, "CONNECT_TIMEOUT", 0.5)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["sweep", "monte_carlo", "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert err == (f"longjump-ocp: error: --scheduler tcp://127.0.0.1:{port}: no Dask scheduler answered "
                   "there within 0.5 s; start one (dask scheduler) or give its address\n")


@pytest.mark.parametrize("value", ["soon", "0", "-1", "nan", "inf"])
def test_a_bad_bound_in_the_environment_is_one_line(value, monkeypatch, capsys):
    monkeypatch.setenv(scheduler.STALL_ENV, value)
    monkeypatch.setattr(scheduler, "local_cluster", lambda *a: pytest.fail("a cluster was started"))
    assert main(["sweep", "monte_carlo", "--scheduler", "local"]) == 2
    assert capsys.readouterr().err == (f"longjump-ocp: error: {scheduler.STALL_ENV}={value!r}: expected a "
                                       f"number of seconds above 0 (default {scheduler.STALL_TIMEOUT:g})\n")


@pytest.fixture
def web_server():
    """The port of a plain HTTP server (what listens on a dashboard's port, 8787, say)."""
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server.server_address[1]
    finally:
        server.shutdown()
        server.server_close()


def test_a_web_server_at_the_address_is_one_line_exit_2_within_the_bound(web_server):
    """Was: Dask's handshake waited for ever for an answer that never came (past 400 s)."""
    address = f"tcp://127.0.0.1:{web_server}"
    env = dict(os.environ, LONGJUMP_OCP_DASK_CONNECT="2")
    try:
        run = subprocess.run([sys.executable, "-m", "longjump_ocp.cli", "sweep", "monte_carlo", "--scheduler",
                              address], env=env, capture_output=True, text=True, timeout=40)
    except subprocess.TimeoutExpired:
        pytest.fail("the sweep still ran 40 s after it reached a web server")
    assert run.returncode == 2, run.stderr
    assert run.stderr == (f"longjump-ocp: error: --scheduler {address}: what listens there is not a Dask "
                          "scheduler (no answer to Dask's handshake within 2 s; the dashboard's port is "
                          "not the scheduler's); give the scheduler's address\n")


def test_the_cluster_page_states_the_code_s_numbers():
    """Every setting docs/cluster.md states is the code's (the costs are the benchmark's record,
    checked by tests/test_performance_page.py)."""
    from pathlib import Path

    from longjump_ocp import batch

    page = (Path(__file__).resolve().parents[1] / "docs" / "cluster.md").read_text(encoding="utf-8")
    text = " ".join(page.split())
    words = {2: "two", 4: "four"}
    assert f"maps each chunk's jumps over {words[batch.MAP_THREADS]} threads" in text
    assert f"at most {words[scheduler.IN_FLIGHT]} per worker thread are in flight" in text
    assert f"(`--workers N` to choose, at most {words[scheduler.WORKERS_PER_CORE]} per core;" in text
    assert f"a scheduler that does not answer within {scheduler.CONNECT_TIMEOUT:g} s" in text
    assert f"worker deaths, {dask.config.get('distributed.scheduler.allowed-failures')} by default" in text
    stall = scheduler.STALL_TIMEOUT
    assert f"no worker gave a sign of life for {stall:g} s" in text
    assert f"ends between {stall:g} and {stall * 1.25:g} s after the last sign of life" in text
    assert f"(the scheduler is asked every {stall / 4:g} s)" in text
    assert f"waits {stall:g} s for the first one to join" in text
    assert f"`{scheduler.CONNECT_ENV}` (default {scheduler.CONNECT_TIMEOUT:g})" in text
    assert f"`{scheduler.STALL_ENV}` (default {stall:g})" in text
    assert "the versions of longjump-ocp, CasADi and NumPy" in text
    assert scheduler.SHARED_VERSIONS == ("longjump_ocp", "casadi", "numpy")
    assert f"`{scheduler.NAMED[0]}` (default)" in text and f"| `{scheduler.NAMED[1]}` |" in text


def test_fig5_and_a_one_at_a_time_study_on_the_cluster_give_the_numbers_in_process(cluster, tmp_path, capsys):
    """Was: ``sweep fig5 --scheduler local`` was refused (a grid ran in this process only). The grid
    on the cluster's workers, into a store: the numbers of the run in this process, its alpha_opt
    ridge included; a one-at-a-time study's Dataset likewise."""
    cfg, study = lj.load_study("fig5")
    here = lj.run_study(cfg, study).to_json_dict()
    store = tmp_path / "fig5.zarr"
    address = cluster.cluster.scheduler_address
    assert main(["sweep", "fig5", "--scheduler", address, "--store", str(store), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["computed"] == 3 and doc["results"] == here["results"] and doc["status"] == here["status"]
    assert doc["alpha_opt"] == here["alpha_opt"] and doc["method"] == here["method"]
    cfg, study = lj.load_study("one_at_a_time")
    xr.testing.assert_identical(run_design(cfg, study, backend=cluster), run_design(cfg, study))


def test_a_running_scheduler_is_reached_by_its_address(threads, cluster, capsys):
    """``--scheduler tcp://HOST:PORT``: the fixture's cluster, reached as any running scheduler is."""
    address = cluster.cluster.scheduler_address
    assert parse_scheduler(address) == address
    with open_backend(address) as remote:
        assert remote.cluster is None and remote.workers == 2
        same(run_design(BASE, parse_study(STUDY), backend=remote), threads)
    assert cluster.workers == 2  # closing a client leaves the cluster it reached running


def test_a_worker_s_address_is_one_line(cluster):
    address = sorted(cluster.client.scheduler_info(n_workers=-1)["workers"])[0]
    with pytest.raises(ClusterError) as err, open_backend(address):
        pass
    assert str(err.value) == (f"--scheduler {address}: what answers there is a Dask worker, not its "
                              "scheduler; give the scheduler's address")


def test_a_store_is_checked_before_a_cluster_starts(tmp_path, monkeypatch, capsys):
    """Was: --scheduler local started the cluster (seconds) before refusing a store made by another
    config, and for a store with nothing left to compute."""
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    store = tmp_path / "mc.zarr"
    assert main(["sweep", "monte_carlo", "--store", str(store), "--json"]) == 0
    capsys.readouterr()
    monkeypatch.setattr(scheduler, "local_cluster", no_cluster)
    assert main(["sweep", "monte_carlo", "--store", str(store), "--scheduler", "local", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["computed"] == 0
    assert main(["sweep", "latin_hypercube", "--store", str(store), "--scheduler", "local"]) == 2
    assert "made by a different config" in capsys.readouterr().err


# --------------------------------------------------------------------------- a cluster that fails mid-run
# real `dask scheduler` / `dask worker` processes, killed or stopped while `longjump-ocp sweep` runs in
# another process; the bounds are a few seconds here (the environment variables of scheduler.py)

BOUND = 3.0


def dask_process(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def stop(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(proc.pid, signal.SIGKILL)  # also a stopped process
    proc.wait(timeout=30)


@pytest.fixture
def dask_scheduler(tmp_path):
    """The address of a `dask scheduler` process, and its process."""
    file = tmp_path / "scheduler.json"
    proc = dask_process("scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(file))
    try:
        deadline = time.monotonic() + 40
        while not file.exists() or not file.read_text().strip().endswith("}"):
            assert proc.poll() is None and time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        yield json.loads(file.read_text())["address"], proc
    finally:
        stop(proc)


def dask_worker(address: str) -> subprocess.Popen:
    """One `dask worker` process (no nanny: a signal to it reaches the only process), registered."""
    proc = dask_process("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard")
    with distributed.Client(address, timeout=30, set_as_default=False) as client:
        client.wait_for_workers(1, timeout=40)
    return proc


def sweep_process(config, store, address: str) -> subprocess.Popen:
    """``longjump-ocp sweep`` in a process of its own, slowed to a chunk every 0.2 s (its store writes)."""
    env = dict(os.environ, LONGJUMP_OCP_DASK_STALL=str(BOUND), LONGJUMP_OCP_DASK_CONNECT=str(BOUND),
               LONGJUMP_OCP_STORE_PAUSE="0.2")
    return subprocess.Popen([sys.executable, "-m", "longjump_ocp.cli", "sweep", str(config), "--store",
                             str(store), "--scheduler", address], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for_chunks(store, proc: subprocess.Popen, n: int = 2) -> None:
    deadline = time.monotonic() + 40
    while True:
        with contextlib.suppress(Exception):  # the store is being created
            if chunk_counts(store)[0] >= n:
                return
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)


ONE_BY_ONE = dict(STUDY, samples=16, chunk=1)  # 16 chunks of one jump, slowed: a run long enough to cut


@pytest.fixture
def one_by_one(tmp_path):
    """The config file of the study in chunks of one jump, and its numbers from threads."""
    config = tmp_path / "one.yaml"
    config.write_text(yaml.safe_dump({"touchdown": {"vertical_speed": 0.0}, "study": ONE_BY_ONE},
                                     sort_keys=False))
    return config, run_design(BASE, parse_study(ONE_BY_ONE))


def finished(proc: subprocess.Popen) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=40)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"the sweep still ran {40} s after its only worker was lost: {proc.communicate()}")
    return proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGSTOP], ids=["SIGKILL", "SIGSTOP"])
def test_the_only_worker_killed_or_stopped_ends_the_run_in_one_line_exit_3(
        how, dask_scheduler, one_by_one, tmp_path):
    """Was: the sweep waited for ever, without a word. Now: no chunk finished and no worker answered
    for the bound -> one line, exit 3, and the store resumes to the numbers of an uninterrupted run."""
    address, _ = dask_scheduler
    config, reference = one_by_one
    store = tmp_path / "cut.zarr"
    worker = dask_worker(address)
    try:
        proc = sweep_process(config, store, address)
        wait_for_chunks(store, proc)
        os.kill(worker.pid, how)
        code, err = finished(proc)
    finally:
        stop(worker)
    kept, total = chunk_counts(store)
    assert code == 3, err
    assert re.fullmatch(rf"longjump-ocp: error: no chunk finished and no Dask worker answered for "
                        rf"{BOUND:g} s \(.*\): stopped waiting; {re.escape(str(store))} keeps the "
                        rf"{kept} of {total} chunks done: run the same command again to compute the rest\n",
                        err), err
    assert 2 <= kept < total
    assert run_to_store(BASE, parse_study(ONE_BY_ONE), store)["computed"] == total - kept
    same(open_study(store), reference)


def test_a_scheduler_killed_mid_run_is_one_line_exit_3_and_nothing_else(dask_scheduler, one_by_one, tmp_path):
    """Was: two 'distributed.client - ERROR' tracebacks before the line (a logger of its own level)."""
    address, scheduler_proc = dask_scheduler
    config, reference = one_by_one
    store = tmp_path / "gone.zarr"
    worker = dask_worker(address)
    try:
        proc = sweep_process(config, store, address)
        wait_for_chunks(store, proc)
        os.kill(scheduler_proc.pid, signal.SIGKILL)
        code, err = finished(proc)
    finally:
        stop(worker)
    kept, total = chunk_counts(store)
    assert code == 3, err
    assert re.fullmatch(rf"longjump-ocp: error: [^\n]*the Dask scheduler[^\n]* went away[^\n]*; "
                        rf"{re.escape(str(store))} keeps the {kept} of {total} chunks done: run the same "
                        rf"command again to compute the rest\n", err), err
    assert run_to_store(BASE, parse_study(ONE_BY_ONE), store)["computed"] == total - kept
    same(open_study(store), reference)


def test_a_scheduler_without_workers_is_one_line_exit_3(dask_scheduler, one_by_one, tmp_path):
    """Was: 'waiting for one', for ever."""
    address, _ = dask_scheduler
    proc = sweep_process(one_by_one[0], tmp_path / "none.zarr", address)
    code, err = finished(proc)
    assert code == 3, err
    warning, error = err.splitlines()  # what it waits for, then why it stopped
    assert warning == (f"longjump-ocp: warning: the Dask scheduler at {address} has no workers yet: "
                       f"waiting up to {BOUND:g} s for one")
    assert error.startswith(f"longjump-ocp: error: the Dask scheduler at {address} has no workers: none "
                            f"joined within {BOUND:g} s; start some (dask worker {address}); ")
