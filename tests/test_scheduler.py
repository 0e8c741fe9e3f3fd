"""The Dask backend of studies: the same study on in-process threads and on a 2-worker LocalCluster
gives identical arrays (NaN positions, status and method included), in memory and in a store; a store
half done by threads is finished by the cluster with the numbers of an uninterrupted run; a chunk
that raises or whose worker dies is one line naming it, and the store keeps the chunks done; bad
``--scheduler`` values and an unreachable scheduler are one line, exit 2."""

from __future__ import annotations

import json
import os
import re
import socket
import sys
import time

import cloudpickle
import dask
import distributed  # noqa: F401 - registers the distributed.* config keys
import numpy as np
import pytest
import xarray as xr
import yaml
import zarr

from longjump_ocp import load_config, scheduler
from longjump_ocp.batch import OUTPUTS
from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError
from longjump_ocp.scheduler import ClusterError, open_backend, parse_scheduler
from longjump_ocp.studies import parse_study
from longjump_ocp.study_store import (
    StoreError,
    missing_chunks,
    open_study,
    run_chunk,
    run_design,
    run_to_store,
)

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


def test_the_command_line_on_a_local_cluster_gives_the_numbers_of_threads(threads, tmp_path, capsys):
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump({"touchdown": {"vertical_speed": 0.0}, "study": STUDY}, sort_keys=False))
    store = tmp_path / "cli.zarr"
    assert main(["sweep", str(config), "--store", str(store), "--scheduler", "local", "--workers", "2",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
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
    (["sweep", "fig5", "--scheduler", "local"],
     "--scheduler: for factorial and sampled designs, not kind: grid"),
])
def test_options_that_do_not_apply_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_an_unreachable_scheduler_is_one_line_exit_2(monkeypatch, capsys):
    monkeypatch.setattr(scheduler, "CONNECT_TIMEOUT", 0.5)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["sweep", "monte_carlo", "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert err == (f"longjump-ocp: error: --scheduler tcp://127.0.0.1:{port}: no Dask scheduler answered "
                   "there within 0.5 s; start one (dask scheduler) or give its address\n")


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
    assert f"a scheduler that does not answer within {scheduler.CONNECT_TIMEOUT:g} s" in text
    assert f"worker deaths, {dask.config.get('distributed.scheduler.allowed-failures')} by default" in text
    assert "the versions of longjump-ocp, CasADi and NumPy" in text
    assert scheduler.SHARED_VERSIONS == ("longjump_ocp", "casadi", "numpy")
    assert f"`{scheduler.NAMED[0]}` (default)" in text and f"| `{scheduler.NAMED[1]}` |" in text


def test_a_running_scheduler_is_reached_by_its_address(threads, cluster, capsys):
    """``--scheduler tcp://HOST:PORT``: the fixture's cluster, reached as any running scheduler is."""
    address = cluster.cluster.scheduler_address
    assert parse_scheduler(address) == address
    with open_backend(address) as remote:
        assert remote.cluster is None and remote.workers == 2
        same(run_design(BASE, parse_study(STUDY), backend=remote), threads)
    assert cluster.workers == 2  # closing a client leaves the cluster it reached running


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
