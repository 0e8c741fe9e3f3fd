"""The on-disk cache of compiled batch kernels, which repairs itself.

A kernel's C source is hashed (with the CasADi version and the machine); the shared library
``<name>_<key>.so`` is built once by gcc and reused by later runs in any process. Beside it a sidecar
``<name>_<key>.so.json`` records the library's size [bytes] and SHA-256, the machine and the CasADi
version, written after the library is complete. Before a cached library is loaded it is checked
against its sidecar: a library cut short (a full disk, a killed copy), of another machine, edited, or
without a sidecar is never handed to the dynamic loader (a truncated ELF file mapped into memory
kills the process with SIGBUS, "Bus error"); it is rebuilt with one warning saying why. A library
that passes the check but still fails to load is rebuilt once as well.

Concurrent runs are safe: each compiles into its own temporary files and publishes the library, then
its sidecar, with an atomic rename; a reader that meets a library newer than its sidecar finds them
disagree and rebuilds (the same bytes) rather than trusting either.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import warnings
from pathlib import Path

import casadi as ca


def cache_dir() -> Path:
    """Where compiled kernels are kept between runs: $LONGJUMP_OCP_CACHE or ~/.cache/longjump_ocp."""
    return Path(os.environ.get("LONGJUMP_OCP_CACHE", Path.home() / ".cache" / "longjump_ocp"))


def _sidecar(lib: Path) -> Path:
    return lib.with_name(lib.name + ".json")


def _record(data: bytes) -> dict:
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest(), "machine": platform.machine(),
            "casadi": ca.__version__}


def damage(lib: Path) -> str | None:
    """Why the cached ``lib`` must not be loaded, or None when it matches its sidecar."""
    try:
        recorded = json.loads(_sidecar(lib).read_text())
    except FileNotFoundError:
        return "no size/SHA-256 record beside it"
    except (OSError, ValueError) as exc:
        return f"its record is unreadable ({exc})"
    try:
        data = lib.read_bytes()
    except OSError as exc:
        return f"unreadable ({exc.strerror})"
    actual = _record(data)
    if not isinstance(recorded, dict):
        return "its record is not a JSON object"
    for key in ("machine", "casadi", "size", "sha256"):
        if recorded.get(key) != actual[key]:
            return f"{key} is {actual[key]}, recorded {recorded.get(key)}"
    return None


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _build(lib: Path, source: str) -> None:
    """Compile ``source`` to ``lib`` and record it; every file appears complete or not at all."""
    folder = lib.parent
    folder.mkdir(parents=True, exist_ok=True)
    stem = f".{lib.stem}.{os.getpid()}"
    c_file, tmp = folder / f"{stem}.c", folder / f"{stem}.so.tmp"
    try:
        c_file.write_text(source)  # per process: another run never truncates the file gcc is reading
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", str(c_file), "-o", str(tmp), "-lm"],
                       check=True, capture_output=True, text=True)
        record = _record(tmp.read_bytes())
        os.replace(tmp, lib)  # atomic: concurrent runs never load a half-written library
        _atomic_write(_sidecar(lib), json.dumps(record).encode())
    finally:
        for path in (c_file, tmp):
            path.unlink(missing_ok=True)


def _warn(message: str) -> None:
    warnings.warn(message, stacklevel=4)


#: Set when gcc was not found: later kernels run interpreted without another attempt or warning.
_NO_COMPILER: list[str] = []


def _compile(f: ca.Function) -> ca.Function:
    """``f`` as C compiled by gcc (-O2), cached on disk by a hash of its source.

    The first run of a model structure compiles (a few seconds); later runs, in any process, load
    the shared library after checking it (see the module docstring). Without a working gcc the
    interpreted function is used (same numbers, slower) and a warning says so.
    """
    cg = ca.CodeGenerator(f"{f.name()}.c")
    cg.add(f)
    source = cg.dump()
    key = hashlib.sha256((source + ca.__version__ + platform.machine()).encode()).hexdigest()[:20]
    lib = cache_dir() / f"{f.name()}_{key}.so"
    if _NO_COMPILER and not lib.exists():
        return f
    try:
        if not lib.exists():
            _build(lib, source)
        elif (why := damage(lib)) is not None:
            _warn(f"cached batch kernel {lib} is damaged ({why}); rebuilding it")
            _build(lib, source)
        try:
            return ca.external(f.name(), str(lib))
        except RuntimeError as exc:  # passed the check and still not loadable: rebuild once
            _warn(f"cached batch kernel {lib} does not load ({str(exc).strip().splitlines()[0]}); "
                  "rebuilding it")
            _build(lib, source)
            return ca.external(f.name(), str(lib))
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        if isinstance(exc, FileNotFoundError) and exc.filename == "gcc":  # one line, once
            _NO_COMPILER.append("gcc")
            _warn("gcc not found: the batch kernels run interpreted (the same numbers, several times "
                  "slower); install gcc (e.g. apt install gcc) for compiled kernels")
            return f
        detail = getattr(exc, "stderr", None) or str(exc)
        _warn(f"batch kernel {f.name()} not compiled ({detail.strip().splitlines()[0]}); running interpreted")
        return f
