"""The Dask backend of studies (``sweep --scheduler local``): strong scaling from 1 to 2 worker
processes, the start-up of a LocalCluster, the overhead per task, the rate at which the client writes
finished chunks to a store, and from those, on paper, a 10^8-jump map on 100 workers.

    python benchmarks/bench_dask.py          # ~1-2 min on 2 cores

Every figure is measured in this one process, best of REPEAT; the machine's load average is printed
before and after, since the cores may be shared with other work.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from longjump_ocp import load_config
from longjump_ocp.batch import OUTPUTS
from longjump_ocp.studies import chunks, design_points, open_study, parse_study, run_design, run_to_store
from longjump_ocp.studies.scheduler import IN_FLIGHT, cores, open_backend

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/studies",
    "longjump_ocp/batch.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

REPEAT = 3
SCALING_REPEAT = 5  # the scaling runs, alternated between the two clusters
BASE = load_config(None, ["touchdown.vertical_speed=0"])
# the Fig. 5 ranges at eight times its resolution along v0: 80000 jumps in 20 chunks of 4000 (about
# the default chunk: a task of a few hundred ms, against a few ms of overhead per task)
SCALING = {"kind": "factorial", "chunk": 4000,
           "axes": [{"key": "touchdown.speed", "start": 3, "stop": 12, "num": 800},
                    {"key": "touchdown.angle_of_attack", "start": 50, "stop": 85, "num": 100}]}
TINY = {"kind": "random", "samples": 400, "chunk": 1, "seed": 1,
        "ranges": {"touchdown.speed": {"min": 8, "max": 10}}}
# a sampled design of 2^18 jumps over four keys: the client's store-write rate, in two chunk sizes
WRITES_CHUNKS = (4096, 65536)  # the default chunk, and 16 times it
WRITES = {"kind": "random", "samples": 2 ** 18, "seed": 1,
          "ranges": {"muscle.mass": {"min": 2, "max": 8}, "muscle.max_stress": {"min": 1.5e5, "max": 6e5},
                     "touchdown.speed": {"min": 7, "max": 11},
                     "touchdown.angle_of_attack": {"min": 55, "max": 70}}}
PAPER = {"jumps": 10 ** 8, "workers": 100}


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def best(f, repeat: int = REPEAT) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def noop_chunk(cfg, study, start, stop):
    """A chunk's result without its computation (the overhead of a task alone)."""
    n = stop - start
    res = {k: np.full(n, 1.0) for k in OUTPUTS}
    res["status"] = np.ones(n, dtype=np.int16)
    res["method"] = np.zeros(n, dtype=np.int8)
    res["points"] = np.zeros((n, len(study.keys)))
    return res


def timed_chunk(cfg, study, start, stop):
    """A chunk with the CPU time and the wall time of its task on the worker [s]: where the CPU time
    falls short of the wall time, the task waited for a core (other work on the machine)."""
    from longjump_ocp.studies import run_chunk

    c0, t0 = time.thread_time(), time.perf_counter()
    res = run_chunk(cfg, study, start, stop)
    res["_times"] = (time.thread_time() - c0, time.perf_counter() - t0)
    return res


class Timed:
    """A backend running :func:`timed_chunk`, keeping the times of every task of the last run."""

    def __init__(self, backend):
        self.backend, self.times = backend, []

    def map(self, fn, cfg, study, todo):
        self.times = []
        for i, res in self.backend.map(timed_chunk, cfg, study, todo):
            self.times.append(res.pop("_times"))
            yield i, res


class Precomputed:
    """A backend that hands out ready results: what is timed is the client writing them."""

    def __init__(self, results: dict):
        self.results = results

    def map(self, fn, cfg, study, todo):
        for i, _ in todo:
            yield i, self.results[i]


def synthetic(study) -> dict:
    rng = np.random.default_rng(0)
    out = {}
    for i, (a, b) in enumerate(chunks(study)):
        n = b - a
        res = {k: rng.random(n) for k in OUTPUTS}
        res["status"] = rng.integers(1, 3, n).astype(np.int16)
        res["method"] = np.zeros(n, dtype=np.int8)
        res["points"] = design_points(study, a, b)
        out[i] = res
    return out


def main() -> None:
    study = parse_study(SCALING)
    n = study.jumps
    print(f"{cores()} cores; {load()} at the start")
    print(f"strong scaling: a factorial study of {n} jumps (v0 3-12 m/s x alpha0 50-85 deg) in "
          f"{len(chunks(study))} chunks of {study.chunk}, best of {REPEAT} (threads) and "
          f"{SCALING_REPEAT} (clusters):")
    run_design(BASE, study)  # the kernel compiled (or loaded) here first: every worker then loads it
    t_threads, ref = best(lambda: run_design(BASE, study))
    print(f"  threads (this process, 2-thread map): {t_threads:.2f} s  ({1e6 * t_threads / n:.0f} us/jump)")
    # both clusters up at once (idle workers cost nothing), their runs alternated 1, 2, 1, 2, ...:
    # load that other work puts on the machine meanwhile falls on both alike
    timed, startup, same = {1: [], 2: []}, {}, True
    with contextlib.ExitStack() as stack:
        backends = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            b = stack.enter_context(open_backend("local", workers=workers))
            b.warm(BASE)
            backends[workers] = Timed(b)
            startup[workers] = (b.startup["cluster_seconds"], b.startup["warm_seconds"],
                                time.perf_counter() - t0)
        share, work = {1: [], 2: []}, {1: [], 2: []}
        for _ in range(SCALING_REPEAT):
            for workers, b in backends.items():
                t0 = time.perf_counter()
                ds = run_design(BASE, study, backend=b)
                timed[workers].append(time.perf_counter() - t0)
                cpu, wall = np.sum(b.times, axis=0)
                share[workers].append(cpu / wall)
                work[workers].append(cpu)
                same &= all(np.array_equal(ds[k].values, ref[k].values, equal_nan=True)
                            for k in (*OUTPUTS, "status", "method"))
    for workers in (1, 2):
        t, runs = min(timed[workers]), ", ".join(f"{x:.2f}" for x in timed[workers])
        print(f"  local cluster, {workers} worker process{'es' if workers > 1 else ''} x 1 thread: {t:.2f} s "
              f"({1e6 * t / n:.0f} us/jump, {n / t:.0f} jumps/s; runs {runs} s)")
    print(f"  arrays identical to threads on every run: {same}")
    for workers in (1, 2):
        print(f"  CPU time / wall time of the tasks on the workers, {workers} worker(s): "
              + ", ".join(f"{100 * x:.0f} %" for x in share[workers])
              + " (below 100 %: a task waited for a core)")
    speedup = min(timed[1]) / min(timed[2])
    median = float(np.median(timed[1]) / np.median(timed[2]))
    print(f"  speed-up 1 -> 2 workers: {speedup:.2f}x best against best (target 1.7x), {median:.2f}x "
          f"median against median; {load()}")
    ideal = 2 * min(work[1]) / min(work[2])
    print(f"  CPU time of the study's tasks: {min(work[1]):.2f} s on 1 worker, {min(work[2]):.2f} s on 2 "
          f"(least of the runs): with two free cores 2 workers would give {ideal:.2f}x")
    timed = {k: min(v) for k, v in timed.items()}
    for workers, (cl, warm, total) in startup.items():
        print(f"  start-up, {workers} worker(s): cluster {cl:.2f} s + kernel loaded on every worker "
              f"{warm:.2f} s = {total:.2f} s")

    tiny = parse_study(TINY)
    with open_backend("local", workers=2) as backend:
        backend.warm(BASE)
        from longjump_ocp.studies.scheduler import chunk_task  # noqa: F401 - the tasks' wrapper, imported warm

        def tasks():
            c0 = time.process_time()
            count = sum(1 for _ in backend.map(noop_chunk, BASE, tiny, enumerate(chunks(tiny))))
            return count, time.process_time() - c0

        t_tiny, (count, cpu) = best(tasks)
    per_task, central = t_tiny / count, cpu / count
    print(f"overhead per task: {count} empty tasks on 2 workers ({IN_FLIGHT} in flight per worker "
          f"thread): {t_tiny:.2f} s, {1e3 * per_task:.2f} ms per task (wall); CPU of this process (the "
          f"client and the cluster's scheduler) {1e3 * central:.2f} ms per task")

    rates = {}
    for chunk in (WRITES_CHUNKS):
        writes = parse_study(dict(WRITES, chunk=chunk))
        results = synthetic(writes)
        folder = Path(tempfile.mkdtemp())
        try:
            def write(writes=writes, results=results, folder=folder):
                store = folder / "w.zarr"
                shutil.rmtree(store, ignore_errors=True)
                run_to_store(BASE, writes, store, backend=Precomputed(results))
                return store

            t_write, store = best(write)
            assert open_study(store).distance.size == writes.jumps
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        n_chunks = len(chunks(writes))
        rates[chunk] = writes.jumps / t_write
        print(f"store writes by the client: {writes.jumps} jumps ({n_chunks} chunks of {chunk}, "
              f"{len(writes.keys)} sampled keys) in {t_write:.2f} s: {rates[chunk]:.3g} jumps/s, "
              f"{1e3 * t_write / n_chunks:.1f} ms per chunk")

    # on paper: 10^8 jumps on 100 workers, each as fast as one worker here
    per_worker = n / timed[1]
    J, W = PAPER["jumps"], PAPER["workers"]
    compute = J / (W * per_worker)
    print(f"on paper, {J:.0e} jumps on {W} workers, each at {per_worker:.0f} jumps/s (one worker here):")
    print(f"  compute: {J:.0e} / ({W} x {per_worker:.0f} jumps/s) = {compute / 60:.1f} min")
    for chunk, rate in rates.items():
        tasks_n = -(-J // chunk)
        central_s = tasks_n * central
        writes_s = J / rate
        who = "the single writer" if central_s + writes_s > compute else "the workers"
        print(f"  chunks of {chunk}: {tasks_n} tasks x {1e3 * central:.2f} ms at the client and scheduler = "
              f"{central_s / 60:.2f} min; store writes by the one client {J:.0e} / {rate:.3g} jumps/s = "
              f"{writes_s / 60:.1f} min ({100 * writes_s / compute:.0f} % of the compute time): wall time "
              f"about {max(compute, central_s + writes_s) / 60:.1f} min, set by {who}")
    print(f"{load()} at the end")

if __name__ == "__main__":
    main()
