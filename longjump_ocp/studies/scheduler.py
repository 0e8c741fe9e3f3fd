"""Where the chunks of a study (any kind) run: in this process, or on a Dask cluster.

A study's chunks are pure functions of the study (:func:`~longjump_ocp.studies.run.run_chunk`), so
any process can compute any chunk and the numbers are the same. A *backend* takes the chunks still
to do and hands back each finished one, ``(index, result)``; the caller
(:func:`~longjump_ocp.studies.run_design`, :func:`~longjump_ocp.studies.run_to_store`) keeps
the results, or writes each to the store and marks it done: one writer, so the store's guarantees
(whole chunks, resume after a kill) hold whichever backend computed them.

``--scheduler`` (:func:`parse_scheduler`, :func:`open_backend`):

- ``threads`` (the default): the chunks run one after the other in this process; within a chunk the
  batch kernel maps over the jumps on :data:`~longjump_ocp.batch.MAP_THREADS` threads;
- ``local``: a ``distributed.LocalCluster`` started inside this process, its worker processes one per
  core (``--workers N`` to choose, at most :data:`WORKERS_PER_CORE` per core: :func:`check_workers`),
  one thread each;
- ``tcp://HOST:PORT``: a ``distributed.Client`` connected to a running Dask scheduler (``dask
  scheduler`` / ``dask worker``, dask-jobqueue, any Dask deployment).

On a cluster (:class:`DaskBackend`) each chunk is one task; at most :data:`IN_FLIGHT` tasks per worker
thread are submitted at a time, so the client's memory stays a few chunks' whatever the study's size.
Each worker process builds or loads the compiled kernel once (from the on-disk cache, see
``compile_cache.py``): the workers are warmed before the first chunk, the first one
alone so that a cold cache is compiled once. Inside a worker the kernel maps over the jumps on one
thread (the worker processes already fill the cores). Every chunk comes back with the versions of
the worker that computed it; a worker with another longjump-ocp, CasADi or NumPy is refused in one
line (its numbers would not be those of this process).

Errors are one line. :class:`ClusterError` (exit 2 on the command line): an address that is not
``tcp://HOST:PORT``, a scheduler that cannot be reached within :data:`CONNECT_TIMEOUT` seconds
(nothing answers there, or not a Dask scheduler: a web server, a worker), a worker of other
versions, a chunk whose task raised. :class:`ClusterLost` (exit 3: the cluster stopped computing):
a chunk whose worker died, a scheduler that went away, and a run in which no chunk finished and no
worker sent a heartbeat for :data:`STALL_TIMEOUT` seconds (its workers killed, stopped or gone with
their jobs; Dask itself would wait for new ones for ever). A chunk's error names it and its jumps;
a store keeps the chunks done before it, and the same command computes the rest.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import logging
import math
import os
import re
import time
import warnings
from collections.abc import Iterable, Iterator

from .. import batch
from ..config import Config, ConfigError
from ..results import versions

#: The values of ``--scheduler`` besides an address ``tcp://HOST:PORT``.
NAMED = ("threads", "local")
#: Tasks in flight per worker thread: enough that a worker never waits for the client, few enough
#: that the client holds only a few chunks' results.
IN_FLIGHT = 4
#: Seconds between two counts of the cluster's worker threads (the tasks in flight follow them).
RECOUNT = 5.0
#: Seconds to wait for a ``tcp://`` scheduler to answer before giving up (one line, exit 2); the
#: environment variable :data:`CONNECT_ENV` overrides it.
CONNECT_TIMEOUT = 10.0
#: Seconds without a sign of life (a finished chunk, a worker's heartbeat as the scheduler records it)
#: after which a run on a cluster ends (one line, exit 3): its workers were killed, stopped or are
#: gone; the environment variable :data:`STALL_ENV` overrides it.
STALL_TIMEOUT = 60.0
CONNECT_ENV, STALL_ENV = "LONGJUMP_OCP_DASK_CONNECT", "LONGJUMP_OCP_DASK_STALL"
#: Seconds to wait for a worker to load (or compile) the kernel before going on without it (a worker
#: busy with other work; a worker not warmed loads the kernel with its first chunk).
WARM_TIMEOUT = 300.0
#: Seconds between two looks at whether a result is ready (the client's own wait, no round trip).
POLL = 0.05
#: Worker processes per core a local cluster may have at most (``--workers``); more than one per core
#: only makes the processes take turns (the chunks compute, they do not wait).
WORKERS_PER_CORE = 4
#: The versions a worker must share with the client (the kernel's numbers depend on them).
SHARED_VERSIONS = ("longjump_ocp", "casadi", "numpy")

def _timeouts() -> tuple:
    """The timeouts of Dask's calls (distinct classes before Python 3.11); asyncio is imported here,
    when one is caught, not at start-up (~17 ms of every command's)."""
    import asyncio

    return (TimeoutError, asyncio.TimeoutError, concurrent.futures.TimeoutError)


_ADDRESS = re.compile(r"^tcp://(?P<host>[^\s:/]+|\[[0-9a-fA-F:]+\]):(?P<port>\d{1,5})$")


class ClusterError(ConfigError):
    """A scheduler that cannot be used, or a chunk that failed on it: one line."""


class ClusterLost(ClusterError):
    """A cluster that stopped computing during the run (its workers killed, stopped or gone, its
    scheduler gone): one line; the run finished without an answer (exit 3), a store resumes."""


def seconds(env: str, default: float) -> float:
    """A bound in seconds: the environment variable ``env`` if set, else ``default``."""
    text = os.environ.get(env, "").strip()
    if not text:
        return float(default)
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value < math.inf:
        raise ConfigError(f"{env}={text[:40]!r}: expected a number of seconds above 0 (default {default:g})")
    return value


def connect_timeout() -> float:
    return seconds(CONNECT_ENV, CONNECT_TIMEOUT)


def stall_timeout() -> float:
    return seconds(STALL_ENV, STALL_TIMEOUT)


def parse_scheduler(text: str) -> str:
    """``text`` checked: ``threads``, ``local`` or ``tcp://HOST:PORT``; else a one-line ConfigError."""
    value = str(text).strip()
    if value in NAMED:
        return value
    m = _ADDRESS.match(value)
    if m and 0 < int(m.group("port")) < 65536:
        return value
    raise ConfigError(f"--scheduler {text!r}: expected threads (this process), local (a Dask cluster "
                      "started here) or the address of a Dask scheduler, tcp://HOST:PORT")


def cores() -> int:
    """The cores this process may run on (the default number of local workers)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# --------------------------------------------------------------------------- backends

class InProcess:
    """The chunks one after the other in this process (``--scheduler threads``)."""

    name = "threads"
    workers = 1

    def map(self, fn, cfg: Config, study, todo: Iterable[tuple[int, tuple[int, int]]]) -> Iterator:
        for i, (start, stop) in todo:
            yield i, fn(cfg, study, start, stop)

    def close(self) -> None:
        pass


@functools.lru_cache(maxsize=1)
def _worker_versions() -> dict:
    v = versions()
    return {k: v.get(k) for k in SHARED_VERSIONS}


def _setup_worker() -> None:
    """What a worker process sets once: the kernel's map on one thread (the processes fill the
    cores; two threads each would oversubscribe them)."""
    if batch.MAP_THREADS != 1:
        batch.MAP_THREADS = 1
        batch._mapped.cache_clear()


def warm(cfg: Config) -> dict:
    """Run on a worker: build or load the compiled kernel of ``cfg`` once for the process; returns
    the worker's versions and how long the kernel took [s]."""
    _setup_worker()
    t0 = time.perf_counter()
    batch.BatchEngine.for_config(cfg)
    return {"versions": _worker_versions(), "pid": os.getpid(), "kernel_seconds": time.perf_counter() - t0}


def chunk_task(fn, cfg: Config, study, start: int, stop: int) -> tuple[dict, dict]:
    """The task of one chunk on a worker: ``({"versions", "worker"}, fn(cfg, study, start, stop))``."""
    from distributed import get_worker

    _setup_worker()
    res = fn(cfg, study, start, stop)
    return {"versions": _worker_versions(), "worker": get_worker().address}, res


class DaskBackend:
    """The chunks as tasks on a Dask cluster, through ``client`` (a ``distributed.Client``);
    ``cluster`` (a LocalCluster started here) is closed with the backend."""

    def __init__(self, client, cluster=None, name: str = "local"):
        self.client, self.cluster, self.name = client, cluster, name
        self._warmed: set[str] = set()
        self.watch = _Watch(client, name)
        self.own = _worker_versions()
        self.startup: dict = {}

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def _threads(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def _check_versions(self, where: str, theirs: dict) -> None:
        other = [k for k in SHARED_VERSIONS if theirs.get(k) != self.own.get(k)]
        if other:
            k = other[0]
            raise ClusterError(f"the Dask worker {where} has {k} {theirs.get(k)}, this process {k} "
                               f"{self.own.get(k)}: its numbers would not be comparable; install the "
                               "same versions on every worker")

    def warm(self, cfg: Config) -> None:
        """Load the kernel on every worker not warmed yet (the first alone: a cold cache is compiled
        once), and check their versions."""
        t0 = time.perf_counter()
        addresses = sorted(self.client.scheduler_info(n_workers=-1)["workers"])
        if not addresses:
            addresses = self._wait_for_a_worker()
        new = [a for a in addresses if a not in self._warmed]
        for group in (new[:1], new[1:]):
            futures = {a: self.client.submit(warm, cfg, workers=[a], allow_other_workers=False, pure=False)
                       for a in group}
            for a, f in futures.items():
                # a worker gone, stopped or busy meanwhile: any other loads the kernel on its first chunk
                if not self.watch.wait(f.done, worker=a, limit=WARM_TIMEOUT):
                    f.cancel()
                    continue
                if f.cancelled():
                    raise ClusterLost(f"the Dask scheduler at {self.name} went away")
                try:
                    info = f.result()
                except Exception as exc:  # noqa: BLE001 - a worker that cannot load the kernel: one line
                    raise ClusterError(f"the Dask worker {a} could not load the kernel "
                                       f"({type(exc).__name__}: {_first_line(exc)})") from None
                self._check_versions(a, info["versions"])
                self._warmed.add(a)
        self.startup["warm_seconds"] = time.perf_counter() - t0

    def _wait_for_a_worker(self) -> list[str]:
        """The workers of a scheduler that had none, once one joined (ClusterLost if none does within
        the stall bound)."""
        bound = stall_timeout()
        warnings.warn(f"the Dask scheduler at {self.name} has no workers yet: waiting up to {bound:g} s "
                      "for one", stacklevel=3)
        try:
            self.client.wait_for_workers(1, timeout=bound)
        except _timeouts():
            raise ClusterLost(f"the Dask scheduler at {self.name} has no workers: none joined within "
                              f"{bound:g} s; start some (dask worker {self.name})") from None
        return sorted(self.client.scheduler_info(n_workers=-1)["workers"])

    def map(self, fn, cfg: Config, study, todo: Iterable[tuple[int, tuple[int, int]]]) -> Iterator:
        """Submit the chunks ``todo`` (``(index, (start, stop))``), a bounded number at a time, and
        yield ``(index, result)`` as each finishes (in any order). Dask's own log lines are silenced
        meanwhile (a scheduler that goes away logs reconnection errors and tracebacks): a failure is
        the one line of :class:`ClusterError`."""
        with _quiet_logs():
            yield from self._map(fn, cfg, study, todo)

    def _map(self, fn, cfg: Config, study, todo) -> Iterator:
        from distributed import as_completed

        self.warm(cfg)
        pending = iter(todo)
        spans: dict = {}

        def submit(k: int):
            for _ in range(k):
                item = next(pending, None)
                if item is None:
                    return
                i, (start, stop) = item
                f = self.client.submit(chunk_task, fn, cfg, study, start, stop, pure=False,
                                       key=f"longjump-ocp-chunk-{i}-{os.urandom(4).hex()}")
                spans[f.key] = (i, start, stop)
                running.add(f)

        # results gathered in the background as tasks finish (not one round trip per task here)
        running = as_completed([], loop=self.client.loop, with_results=True, raise_errors=False)
        limit, asked = IN_FLIGHT * self._threads(), time.monotonic()
        submit(limit)
        try:
            while not running.is_empty():
                if not self.watch.wait(running.has_ready):
                    raise ClusterLost(self.watch.lost())
                f, result = next(running)
                self.watch.progress = time.monotonic()
                i, start, stop = spans.pop(f.key)
                # the result was gathered when its task finished: a worker that died since (the
                # status now "lost") took only its copy with it
                if f.status in ("error", "cancelled"):
                    raise _failure(f, i, start, stop)
                info, res = result
                self._check_versions(info["worker"], info["versions"])
                f.release()
                yield i, res
                # top up, to the threads of the workers present (a cluster can grow or shrink: asked
                # again every few seconds, not per task, which would cost a round trip each)
                if time.monotonic() - asked > RECOUNT:
                    limit, asked = IN_FLIGHT * self._threads(), time.monotonic()
                submit(max(0, limit - running.count()))
        finally:
            for f in list(running.futures):
                f.cancel()

    def close(self) -> None:
        with _quiet_logs():
            with contextlib.suppress(Exception):
                self.client.close()
            if self.cluster is not None:
                with contextlib.suppress(Exception):
                    self.cluster.close()


class _Watch:
    """Whether a cluster still computes, by the last sign of life of its workers: a finished chunk, or
    a change in the scheduler's record of a worker's last heartbeat (Dask's own: every worker sends
    one twice a second on a small cluster, every few seconds on a large one, also while it computes).
    Records are compared between two looks, so the clocks of the machines do not matter."""

    def __init__(self, client, name: str):
        self.client, self.name = client, name
        self.beats: dict[str, float] = {}  # worker -> its last heartbeat, as the scheduler recorded it
        self.alive: dict[str, float] = {}  # worker -> when (time.monotonic here) it was last seen alive
        self.present: set[str] = set()
        self.progress = time.monotonic()  # when a chunk last finished (at first: when the backend started)
        self.looked = -math.inf

    def look(self, bound: float) -> None:
        """Ask the scheduler for its workers and their heartbeats (ClusterLost if it does not answer
        within ``bound`` seconds)."""
        try:
            info = self.client.sync(self.client.scheduler.identity, n_workers=-1, callback_timeout=bound)
        except _timeouts():
            raise ClusterLost(f"the Dask scheduler at {self.name} did not answer within {bound:g} s (stopped "
                              "or overloaded): stopped waiting") from None
        except OSError as exc:
            raise ClusterLost(f"the Dask scheduler at {self.name} went away ({type(exc).__name__}: "
                              f"{_first_line(exc)})") from None
        now = self.looked = time.monotonic()
        workers = info.get("workers", {})
        self.present = set(workers)
        for a, w in workers.items():
            if a not in self.beats or self.beats[a] != w.get("last_seen"):
                self.beats[a], self.alive[a] = w.get("last_seen"), now

    def last_sign(self, worker: str | None = None) -> float:
        """When ``worker`` (None: any worker, or a finished chunk) was last seen alive."""
        if worker is not None:
            return self.alive.get(worker, -math.inf) if worker in self.present else -math.inf
        return max([self.progress, *self.alive.values()])

    def wait(self, ready, worker: str | None = None, limit: float = math.inf) -> bool:
        """Wait until ``ready()``: True; False once ``worker`` (None: every worker) gave no sign of
        life for :func:`stall_timeout` seconds, or after ``limit`` seconds. The scheduler is asked
        four times per bound, only while nothing is ready (a run whose chunks flow costs nothing)."""
        bound, start = stall_timeout(), time.monotonic()
        while not ready():
            now = time.monotonic()
            if now - self.looked >= bound / 4:
                self.look(bound)
            if now - self.last_sign(worker) >= bound or now - start >= limit:
                return False
            time.sleep(POLL)
        return True

    def lost(self) -> str:
        """The one line of a run whose workers gave no sign of life for the stall bound."""
        n = len(self.present)
        why = (f"the scheduler at {self.name} has no workers left: killed or gone" if not n else
               f"the scheduler at {self.name} has {n} worker{'s' * (n != 1)}, none sending heartbeats: "
               "stopped or hung")
        return (f"no chunk finished and no Dask worker answered for {stall_timeout():g} s ({why}): "
                "stopped waiting")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "no message"


def _failure(future, i: int, start: int, stop: int) -> ClusterError:
    """The error of a chunk whose task did not finish: it raised (ClusterError), or its worker died or
    the scheduler went away (ClusterLost)."""
    what = f"chunk {i} (jumps {start}-{stop - 1})"
    if future.status == "cancelled":
        return ClusterLost(f"{what} was cancelled: the Dask scheduler went away")
    try:
        exc = future.exception()
    except Exception as err:  # noqa: BLE001 - the scheduler itself is gone
        return ClusterLost(f"{what} was lost: the Dask scheduler went away ({type(err).__name__}: "
                           f"{_first_line(err)})")
    if type(exc).__name__ == "KilledWorker":
        return ClusterLost(f"{what}: the Dask worker computing it died (out of memory, killed or crashed; "
                           "Dask gives a task up after distributed.scheduler.allowed-failures such deaths)")
    return ClusterError(f"{what} failed on a Dask worker ({type(exc).__name__}: {_first_line(exc)})")


#: The loggers :func:`_quiet_logs` silences, with every logger below them.
_NOISY = ("distributed", "tornado", "asyncio")


@contextlib.contextmanager
def _quiet_logs(level: int = logging.CRITICAL):
    """Dask's loggers silenced (its own INFO/WARNING lines, and the noise of a cluster closing or of a
    scheduler gone): the loggers of :data:`_NOISY` and those below them, since Dask gives some their
    own level (``distributed.client``: its reconnection tracebacks)."""
    loggers = [logging.getLogger(n) for n in _NOISY]
    loggers += [lg for name, lg in list(logging.Logger.manager.loggerDict.items())
                if isinstance(lg, logging.Logger) and name.startswith(tuple(f"{n}." for n in _NOISY))]
    before = {lg: lg.level for lg in loggers}
    for lg in loggers:
        lg.setLevel(level)
    try:
        yield
    finally:
        for lg, lv in before.items():
            lg.setLevel(lv)


def check_workers(workers: int) -> None:
    """A local cluster's number of worker processes: refused beyond :data:`WORKERS_PER_CORE` per core
    (each is a process with its own memory, and they only take turns on the cores), a warning beyond
    one per core (the run is slower than with one per core)."""
    n = cores()
    most = WORKERS_PER_CORE * n
    if workers < 1:
        raise ConfigError(f"--workers {workers}: expected a number of worker processes from 1 to {most} (the "
                          "default is one per core)")
    if workers > most:
        raise ConfigError(f"--workers {workers}: at most {most} on this machine ({n} core{'s' * (n != 1)}, "
                          f"{WORKERS_PER_CORE} worker processes per core; the default is one per core)")
    if workers > n:
        it = "it" if n == 1 else "them"
        warnings.warn(f"--workers {workers}: more worker processes than the {n} core{'s' * (n != 1)} of this "
                      f"machine: they take turns on {it}, and the study runs slower than with --workers {n}",
                      stacklevel=3)


def _dask():
    try:
        import distributed
    except ImportError:  # pragma: no cover - a dependency; one line if it was removed
        raise ClusterError("a Dask scheduler needs the distributed package: pip install 'dask[distributed]'; "
                           "without it, use --scheduler threads") from None
    return distributed


def local_cluster(workers: int | None = None):
    """A ``distributed.LocalCluster`` in this process: ``workers`` worker processes (default: one per
    core), one thread each, its HTTP endpoint on a free port (no fixed 8787), its logs silenced."""
    distributed = _dask()
    n = cores() if workers is None else int(workers)
    with _quiet_logs():
        return distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=":0", silence_logs=logging.CRITICAL)


def connect(address: str):
    """A ``distributed.Client`` of the scheduler at ``address``; a one-line ClusterError if none answers
    within :func:`connect_timeout` seconds, or what answers is not a Dask scheduler."""
    distributed = _dask()
    bound = connect_timeout()
    with _quiet_logs():
        _check_scheduler(address, bound)
        try:
            return distributed.Client(address, timeout=bound, set_as_default=False)
        except (OSError, *_timeouts()) as exc:
            raise _unreachable(address, bound, exc) from None


def _unreachable(address: str, bound: float, exc: BaseException) -> ClusterError:
    why = "" if "timed out" in str(exc).lower() else f" ({type(exc).__name__}: {_first_line(exc)})"
    return ClusterError(f"--scheduler {address}: no Dask scheduler answered there within {bound:g} s{why}; "
                        "start one (dask scheduler) or give its address")


def _check_scheduler(address: str, bound: float) -> None:
    """Dask's handshake with ``address``, and the question who it is, answered within ``bound`` seconds
    (the connection itself tried for half of it); else a one-line ClusterError. ``Client`` alone waits
    for ever for a handshake that never comes (from a web server, say: a dashboard's port)."""
    from distributed.comm import connect as open_comm

    async def identity():
        comm = await open_comm(address, timeout=bound / 2)
        try:
            await comm.write({"op": "identity"})  # what any Dask server answers
            return await comm.read()
        finally:
            comm.abort()

    import asyncio

    async def bounded():
        return await asyncio.wait_for(identity(), bound)

    try:  # on a thread of its own: also from a program whose own event loop runs (a notebook)
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            answer = pool.submit(asyncio.run, bounded()).result()
    except _timeouts():
        raise ClusterError(f"--scheduler {address}: what listens there is not a Dask scheduler (no answer to "
                           f"Dask's handshake within {bound:g} s; the dashboard's port is not the "
                           "scheduler's); give the scheduler's address") from None
    except OSError as exc:
        raise _unreachable(address, bound, exc) from None
    kind = answer.get("type") if isinstance(answer, dict) else None
    if kind != "Scheduler":
        what = f"a Dask {kind.lower()}, not its scheduler" if isinstance(kind, str) else "no Dask scheduler"
        raise ClusterError(f"--scheduler {address}: what answers there is {what}; give the scheduler's "
                           "address")


@contextlib.contextmanager
def open_backend(scheduler: str = "threads", workers: int | None = None):
    """The backend of a ``--scheduler`` value (:func:`parse_scheduler`), closed afterwards (a local
    cluster is shut down with it). ``workers``: the local cluster's worker processes."""
    scheduler = parse_scheduler(scheduler)
    if workers is not None and scheduler != "local":
        raise ConfigError(f"--workers {workers}: only with --scheduler local (threads runs in this "
                          "process; a tcp:// scheduler has its own workers)")
    if workers is not None:
        check_workers(int(workers))
    if scheduler != "threads":  # a bad bound is refused before a cluster starts
        connect_timeout(), stall_timeout()
    if scheduler == "threads":
        backend = InProcess()
    elif scheduler == "local":
        t0 = time.perf_counter()
        cluster = local_cluster(workers)
        try:
            client = _dask().Client(cluster, set_as_default=False)
        except BaseException:
            cluster.close()
            raise
        backend = DaskBackend(client, cluster, "local")
        backend.startup["cluster_seconds"] = time.perf_counter() - t0
    else:
        backend = DaskBackend(connect(scheduler), None, scheduler)
    try:
        with _quiet_logs(logging.ERROR):
            yield backend
    finally:
        backend.close()
