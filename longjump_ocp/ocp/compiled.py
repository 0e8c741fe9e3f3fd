"""The optimal-control NLP compiled to C once, kept in the compiled-kernel cache, loaded by later runs.

IPOPT spends much of its time in the NLP's functions (objective, constraints, their derivatives and
the Hessian of the Lagrangian). Evaluated by CasADi's virtual machine on the MX graph they cost
about 12 ms per iteration (configs/optimal_technique.yaml, N = 40, a 2-core machine); the whole NLP
expanded to SX about 3 ms, but it takes about 0.7 s to build in every process; the same functions as
C compiled by gcc about 1.2 ms, and the library loads in about 10 ms. Compiling it takes half a
minute or more, so a process never waits for it unless asked: :func:`nlp_solver` loads the library
of an NLP's structure when the cache has one (without building or tracing the NLP), and otherwise
builds the symbolic NLP as before and leaves the compilation to a detached background process,
whose library the next run loads.

The library ``nlp_<hash>.so`` lives in :func:`~longjump_ocp.compile_cache.cache_dir` beside the batch
kernels, with the same sidecar record and the same checks before it is loaded (a library cut short,
edited, of another machine or CasADi version, or without its record is rebuilt with one warning,
never handed to the dynamic loader), and the loader is given a private copy of the checked bytes.
``<hash>`` covers the caller's structural key, the digest of the package's code (any change to the
code that builds the NLP makes a new library), the CasADi version, the machine and the gcc flags.

The compile policy, ``$LONGJUMP_OCP_NLP_COMPILE`` (:func:`policy`):

* ``background`` (default): on a miss the NLP's function is serialised into the cache (~10 ms at
  N = 40) and ``python -m longjump_ocp.ocp.compiled GRAPH LIB`` is started in its own session at
  the lowest priority (``lowest_priority``); it generates the C code (under a second), compiles
  it and publishes the library and then its record with atomic renames. The process that started
  it solves on the symbolic NLP meanwhile and may exit at any time. The child's output goes to
  ``nlp_<hash>.log`` in the cache, removed when it succeeds (a failed compile leaves it, saying why,
  and the next run tries again).
* ``wait``: the compilation runs in the foreground and the solver is made from the library
  (benchmarks; the first run of a structure then takes the compile time).
* ``off``: neither loaded nor compiled: always the symbolic NLP (the test suite's default, so that
  its results do not depend on a cache and it does not start dozens of compilers).

A lock file ``nlp_<hash>.so.lock`` (created with ``O_EXCL``, holding the compiling process's id) keeps
two processes from compiling one NLP at once: a second one uses the symbolic NLP (``background``) or
waits for the first and loads its library (``wait``). A lock whose process is gone, or older than
``LOCK_STALE``, is stale and taken over. A reader that finds a library that fails its checks while
the lock is held takes it for one being published, not for damage.

The gcc flags, :data:`FLAGS` = ``-O1``, chosen by ``python benchmarks/bench_compiled_nlp.py`` (the
figures in docs/optimisation.md): at N = 40, -O0 compiles in a quarter of -O1's time (5.9 against
24.9 s) but its functions evaluate slower than the whole NLP expanded to SX (3.14 against 2.73 ms
per iteration), -O1's in 1.18 ms, and -O2 takes about twice -O1's compile (45.4 s; 111.7 against
51.4 s at N = 80) for no steady gain (1.17 ms). With -O1's library the evaluations are under a
tenth of IPOPT's wall time; the rest is IPOPT's own linear algebra.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import casadi as ca

from .. import compile_cache as cc
from ..config import ConfigError, short

#: The environment variable that chooses the compile policy (see the module docstring).
POLICY_ENV = "LONGJUMP_OCP_NLP_COMPILE"
#: The compile policies, the default first.
POLICIES = ("background", "wait", "off")
#: gcc's optimisation of the NLP's C code (see the module docstring for the measurements).
FLAGS = ("-O1",)
#: A lock older than this [s] is stale even if a process of its id runs (the id was reused).
LOCK_STALE = 3600.0
#: A lock without a process id yet is being written for at most this long [s].
LOCK_YOUNG = 10.0
#: How often [s] a process waiting for another's compilation looks again.
POLL = 0.2
#: The name of the generated C functions' prefix and of the cached libraries.
PREFIX = "nlp"


def policy() -> str:
    """The compile policy of $LONGJUMP_OCP_NLP_COMPILE (default ``background``); any other value than
    those of ``POLICIES`` raises :class:`ConfigError`."""
    value = os.environ.get(POLICY_ENV, POLICIES[0])
    if value not in POLICIES:
        raise ConfigError(f"{POLICY_ENV}={short(value)}: not a compile policy; allowed: "
                          f"{', '.join(POLICIES)} (default {POLICIES[0]})")
    return value


@lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of the package's Python files (names and bytes): the code that builds an NLP."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def compiled_path(key: str) -> Path:
    """Where the library of the NLP of structure ``key`` is cached (it may not exist)."""
    parts = (key, code_digest(), ca.__version__, platform.machine(), " ".join(FLAGS))
    digest = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]
    return cc.cache_dir() / f"{PREFIX}_{digest}.so"


def nlp_solver(name: str, key: str, build: Callable[[], dict], options: dict,
               source: Callable[[], dict] | None = None) -> ca.Function:
    """An IPOPT nlpsol for the NLP that ``build()`` returns (``{"x", "f", "g", "p"}``), with
    ``options`` (nlpsol's options). ``key`` identifies the NLP's structure: everything its graph
    depends on (this module adds the package's code, the CasADi version and the machine).

    If the cache holds the checked library of ``key`` the solver is made from it without calling
    ``build()``; otherwise ``build()`` is called, the solver is made from the symbolic NLP, and the
    NLP is compiled for later runs as :func:`policy` says (``wait``: first, and the solver made from
    the library). ``source()``, if given, is the same NLP written for compiling (e.g. without the
    expansion to SX that evaluates fastest uncompiled but makes C code too long to compile)."""
    mode = policy()
    if mode == "off":
        return ca.nlpsol(name, "ipopt", build(), options)
    lib = compiled_path(key)
    data, why = _library(lib)
    if data is not None:
        try:
            return _open(name, lib, data, options)
        except RuntimeError as exc:  # passed the checks and still not loadable
            why = f"does not load ({str(exc).strip().splitlines()[0]})"
    nlp = build()
    solver = ca.nlpsol(name, "ipopt", nlp, options)  # first: bad options raise here, not blame the library
    if why:
        cc._warn(f"cached NLP library {lib} {why}; rebuilding it", stacklevel=3)
    code = nlp if source is None else source()
    if mode == "wait" and compile_now(lib, code):
        data, _ = _library(lib)
        if data is not None:
            return _open(name, lib, data, options)
    elif mode == "background":
        compile_later(lib, code)
    return solver


# --------------------------------------------------------------------------- loading

def _library(lib: Path) -> tuple[bytes | None, str | None]:
    """(the checked bytes of ``lib``, None), or (None, why it must be rebuilt: None when it is
    merely absent, recorded by an earlier version or being published under its lock)."""
    for _ in (1, 2):
        try:
            return cc._checked(lib, None), None
        except (FileNotFoundError, cc._Stale):
            return None, None
        except cc._Damaged as exc:
            if _holder(_lock_path(lib)) is not None:  # being published: not damage
                return None, None
            why = f"is damaged ({exc})"
        except OSError as exc:
            why = f"is unreadable ({exc.strerror})"
        # and once more: its record may have been published between the two reads
    return None, why


def _open(name: str, lib: Path, data: bytes, options: dict) -> ca.Function:
    """The IPOPT solver of the library ``data`` (from ``lib``), loaded from a private copy; nlpsol's
    ``expand`` (which compiled functions cannot serve: they have no graph) left out."""
    options = {k: v for k, v in options.items() if k != "expand"}
    return cc._load(name, lib.parent, data, lambda n, path: ca.nlpsol(n, "ipopt", path, options))


# --------------------------------------------------------------------------- compiling

def source_of(nlp) -> str:
    """The C code of the NLP's functions as IPOPT calls them (``nlp``: the dict of :func:`nlp_solver`
    or its ``Function`` (x, p) -> (f, g)), the exact Hessian included whatever the options."""
    solver = ca.nlpsol(PREFIX, "ipopt", nlp, {})
    cg = ca.CodeGenerator(f"{PREFIX}.c")  # what solver.generate_dependencies writes, as a string
    cg.add(solver.oracle())
    for dependency in solver.get_function():
        cg.add(solver.get_function(dependency))
    return cg.dump()


def _graph(nlp: dict) -> ca.Function:
    """The NLP as one Function (x, p) -> (f, g), for serialising to the background compiler."""
    return ca.Function(PREFIX, [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])


def _compiler_found() -> bool:
    if cc._NO_COMPILER or shutil.which("gcc") is None:
        cc.no_compiler(stacklevel=6)
        return False
    return True


def compile_now(lib: Path, nlp) -> bool:
    """Compile ``nlp`` to ``lib`` in this process (or wait for the process compiling it); True when
    ``lib`` is then there. A failure is one warning and False (the symbolic NLP serves)."""
    if not _compiler_found():
        return False
    while not _lock(lib, os.getpid()):
        time.sleep(POLL)
        if _holder(_lock_path(lib)) is None and _library(lib)[0] is not None:
            return True  # the other process published it
    try:
        cc._build(lib, source_of(nlp), FLAGS)
        return True
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        detail = getattr(exc, "stderr", None) or str(exc)
        cc._warn(f"NLP {lib.name} not compiled ({detail.strip().splitlines()[0]}); evaluated symbolically",
                 stacklevel=4)
        return False
    finally:
        _unlock(lib, os.getpid())


#: The background compilers this process started (kept so that they are reaped and can be awaited).
_CHILDREN: list[subprocess.Popen] = []


def compile_later(lib: Path, nlp) -> subprocess.Popen | None:
    """Start the detached compilation of ``nlp`` to ``lib`` (see the module docstring); None when
    gcc is missing or another process holds the lock."""
    if not _compiler_found() or not _lock(lib, os.getpid()):
        return None
    graph = lib.with_name(f".{lib.stem}.{os.getpid()}.casadi")
    try:
        _graph(nlp).save(str(graph))
        with open(lib.with_suffix(".log"), "wb") as log:
            child = subprocess.Popen([sys.executable, "-m", __name__, str(graph), str(lib)],
                                     stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
    except BaseException:
        graph.unlink(missing_ok=True)
        _unlock(lib, os.getpid())
        raise
    lowest_priority(child.pid)
    _hand_over(lib, child.pid)
    _CHILDREN.append(child)
    return child


def wait_for_compiles(timeout: float | None = None) -> None:
    """Wait until the background compilers this process started have finished."""
    for child in _CHILDREN:
        child.wait(timeout)


def lowest_priority(pid: int) -> None:
    """Run process ``pid`` (and the gcc it will start) at the lowest priority, so that the foreground
    solve keeps the cores it needs; set from here, the moment it starts, so that its own start-up
    (importing CasADi) is already low. Linux schedules each session as a group ("autogroup"), and
    the compiler is a session of its own, so the group's nice value is lowered too (else nice 19
    would only rank it against itself)."""
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, pid, 19)
        Path(f"/proc/{pid}/autogroup").write_text("19")


def main(argv: list[str] | None = None) -> int:
    """``python -m longjump_ocp.ocp.compiled GRAPH LIB``: compile the serialised NLP ``GRAPH`` to
    ``LIB`` (removing ``GRAPH`` and the lock when done); the background compiler."""
    graph, lib = (Path(a) for a in (sys.argv[1:] if argv is None else argv))
    try:
        nlp = ca.Function.load(str(graph))
        graph.unlink()
        cc._build(lib, source_of(nlp), FLAGS)
    finally:
        graph.unlink(missing_ok=True)
        _unlock(lib, os.getpid())
    lib.with_suffix(".log").unlink(missing_ok=True)
    return 0


# --------------------------------------------------------------------------- the lock

def _lock_path(lib: Path) -> Path:
    return lib.with_name(lib.name + ".lock")


def _holder(lock: Path) -> int | None:
    """The id of the live process holding ``lock`` (0 while its id is being written), or None when
    it is absent or stale (its process gone, or older than ``LOCK_STALE``)."""
    try:
        text, age = lock.read_text(), time.time() - lock.stat().st_mtime
    except FileNotFoundError:
        return None
    if not text.strip().isdigit():
        return 0 if age < LOCK_YOUNG else None
    pid = int(text)
    return pid if age < LOCK_STALE and cc._alive(pid) else None


def _lock(lib: Path, pid: int) -> bool:
    """Take ``lib``'s lock for process ``pid``; False when a live process holds it."""
    lock = _lock_path(lib)
    lock.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            if _holder(lock) is not None:
                return False
            with contextlib.suppress(FileNotFoundError):
                lock.unlink()  # stale: take it over
            continue
        with os.fdopen(fd, "w") as out:
            out.write(str(pid))
        return True
    return False


def _hand_over(lib: Path, pid: int) -> None:
    """Make process ``pid`` (the background compiler) the holder of ``lib``'s lock, atomically."""
    cc._atomic_write(_lock_path(lib), str(pid).encode())


def _unlock(lib: Path, pid: int) -> None:
    """Remove ``lib``'s lock if process ``pid`` holds it."""
    lock = _lock_path(lib)
    with contextlib.suppress(FileNotFoundError):
        if lock.read_text().strip() == str(pid):
            lock.unlink()


if __name__ == "__main__":
    sys.exit(main())
