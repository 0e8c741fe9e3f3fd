"""The on-disk cache of compiled batch kernels, which repairs itself.

A kernel's C source is hashed (with the CasADi version and the machine); the shared library
``<name>_<key>.so`` is built once by gcc and reused by later runs in any process. Beside it a sidecar
``<name>_<key>.so.json`` records the library's size [bytes] and SHA-256, the SHA-256 of the C source
it was built from, the machine and the CasADi version, written after the library is complete.

Before a cached library is loaded it is checked, and a library that fails any check is rebuilt with
one warning saying why, never handed to the dynamic loader:

* it must be a regular file in the cache folder: a symbolic link is not followed, a FIFO or device is
  not waited on (opened with ``O_NOFOLLOW | O_NONBLOCK``), and at most :data:`LIBRARY_LIMIT` bytes of
  it are read;
* it must match its sidecar (size, SHA-256, source, machine, CasADi version): a library cut short (a
  full disk, a killed copy), of another machine, edited, or without a sidecar is refused (one recorded
  by a version before the source hash was recorded is rebuilt without a warning);
* it must be a whole ELF shared library by its own headers (:func:`elf_problem`): every program
  segment and the section header table lie within the file. A library cut short whose sidecar was
  rewritten to match still fails here; mapped into memory it would kill the process with SIGBUS
  ("Bus error") when the loader touches the missing pages.

The loader is then given a private copy of the checked bytes (a new file in the cache folder, removed
once loaded), never the shared cache file: another process truncating or replacing that file while it
is mapped cannot crash this one. A library that passes the checks but still fails to load is rebuilt
once as well.

The record protects the cache's integrity, not its authenticity: accidental damage (a cut, a flipped
byte, a stale or foreign file) and edits by hand are detected; someone who writes a library and a
matching record is not (the record is a checksum anyone can recompute, not a signature), and that
library is loaded and run: the cache folder must be writable by you alone, like any folder of code
you run.

Concurrent runs are safe: each compiles into its own temporary files and publishes the library, then
its sidecar, with an atomic rename; a reader that meets a library newer than its sidecar finds them
disagree and rebuilds (an equivalent library) rather than trusting either.

``$LONGJUMP_OCP_CACHE``, when set, must be an absolute path of a folder that exists or can be created
and is writable; any other value (empty, relative, a file) is refused with one line (:class:`ConfigError`)
rather than compiling into the current folder.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import platform
import struct
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from .config import ConfigError, short
from .folders import NotRegularFile, open_regular, read_fd

#: The environment variable naming the cache folder.
CACHE_ENV = "LONGJUMP_OCP_CACHE"
#: At most this many bytes [B] of a cached library are read (a kernel is about 100 kB).
LIBRARY_LIMIT = 256 * 2**20
#: At most this many bytes [B] of a sidecar are read (a real one is about 250 B).
RECORD_LIMIT = 64 * 2**10


def cache_dir() -> Path:
    """Where compiled kernels are kept between runs: $LONGJUMP_OCP_CACHE or ~/.cache/longjump_ocp.

    A value of $LONGJUMP_OCP_CACHE that is not an absolute path of a writable folder (created if
    missing) raises :class:`ConfigError`."""
    value = os.environ.get(CACHE_ENV)
    if value is None:
        return Path.home() / ".cache" / "longjump_ocp"
    problem = _cache_folder_problem(Path(value))
    if problem:
        raise ConfigError(f"{CACHE_ENV}={short(value)}: {problem}; allowed: the absolute path of a writable "
                          f"folder (created if missing), or {CACHE_ENV} unset for ~/.cache/longjump_ocp")
    return Path(value)


def _cache_folder_problem(path: Path) -> str | None:
    """Why ``path`` cannot be the cache folder (creating it if missing), or None."""
    if not str(path).strip() or not path.is_absolute():
        return "not an absolute path"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return "exists and is not a folder"
    except OSError as exc:
        return f"cannot be created ({exc.strerror})"
    if not os.access(path, os.W_OK | os.X_OK):
        return "a folder that is not writable"
    return None


def _sidecar(lib: Path) -> Path:
    return lib.with_name(lib.name + ".json")


def _record(data: bytes, source: str) -> dict:
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest(),
            "source_sha256": hashlib.sha256(source.encode()).hexdigest(), "machine": platform.machine(),
            "casadi": ca.__version__}


# --------------------------------------------------------------------------- the ELF check

_ET_DYN, _SHT_NOBITS = 3, 8


def _elf_layout(wide: bool, order: str) -> tuple[struct.Struct, struct.Struct, struct.Struct]:
    """The ELF header, program header and section header layouts (ELF64 or ELF32)."""
    if wide:
        return (struct.Struct(order + "16sHHIQQQIHHHHHH"), struct.Struct(order + "IIQQQQQQ"),
                struct.Struct(order + "IIQQQQIIQQ"))
    return (struct.Struct(order + "16sHHIIIIIHHHHHH"), struct.Struct(order + "IIIIIIII"),
            struct.Struct(order + "IIIIIIIIII"))


def _entries(data: bytes, off: int, entsize: int, num: int, layout: struct.Struct) -> list[tuple]:
    """The fields of each entry of the header table at ``off``."""
    return [layout.unpack_from(data, off + i * entsize) for i in range(num)]


def elf_problem(data: bytes) -> str | None:
    """Why ``data`` is not a whole ELF shared library, or None.

    Checked from the file's own headers (no sidecar involved): the ELF header, the program header
    table and every segment it maps, the section header table and every section with contents lie
    within ``len(data)``. A library cut anywhere fails: gcc writes the section header table last."""
    n = len(data)
    if n < 16 or data[:4] != b"\x7fELF" or data[4] not in (1, 2) or data[5] not in (1, 2):
        return "not an ELF file"
    wide, order = data[4] == 2, "<" if data[5] == 1 else ">"
    header, program, section = _elf_layout(wide, order)
    if n < header.size:
        return f"{n} bytes, shorter than its ELF header"
    _, e_type, _, _, _, phoff, shoff, _, _, phentsize, phnum, shentsize, shnum, _ = header.unpack_from(data)
    if e_type != _ET_DYN:
        return f"ELF type {e_type}, not a shared library"
    for name, off, entsize, num, layout in (("program", phoff, phentsize, phnum, program),
                                             ("section", shoff, shentsize, shnum, section)):
        if num == 0 or entsize < layout.size:
            return f"no {name} header table"
        if off + entsize * num > n:
            return f"{n} bytes, but its {name} header table ends at byte {off + entsize * num} (cut short)"
    offset, size = (2, 5) if wide else (1, 4)  # p_offset, p_filesz of a program header
    extents = [("segment", i, f[offset], f[size])
               for i, f in enumerate(_entries(data, phoff, phentsize, phnum, program))]
    sections = _entries(data, shoff, shentsize, shnum, section)
    extents += [("section", i, f[4], f[5])  # sh_offset, sh_size; a NOBITS section has no bytes
                for i, f in enumerate(sections) if f[1] != _SHT_NOBITS]
    for what, i, off, length in extents:
        if off + length > n:
            return f"{n} bytes, but its {what} {i} ends at byte {off + length} (cut short)"
    return None


# --------------------------------------------------------------------------- checking and loading

class _Damaged(Exception):
    """A cached library that must not be loaded; the message says why."""


class _Stale(Exception):
    """A cached library recorded by an earlier version (no source hash): rebuilt without a warning."""


def _read_regular(path: Path, limit: int, what: str) -> bytes:
    """At most ``limit`` bytes of the regular file ``path``; FileNotFoundError when it is absent,
    :class:`_Damaged` when it is a symbolic link, FIFO or device or larger than ``limit``; a folder
    raises IsADirectoryError (it cannot be rebuilt over)."""
    try:
        fd = open_regular(path)
    except NotRegularFile as exc:
        if exc.errno == errno.EISDIR:
            raise IsADirectoryError(errno.EISDIR, f"{what} is a folder", str(path)) from None
        raise _Damaged(f"{what} is not a regular file (a FIFO or device; not read)") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _Damaged(f"{what} is a symbolic link (not followed)") from None
        raise
    try:
        data = read_fd(fd, limit)
    finally:
        os.close(fd)
    if len(data) > limit:
        raise _Damaged(f"{what} is larger than {limit} bytes")
    return data


def _checked(lib: Path, source: str | None) -> bytes:
    """The bytes of the cached ``lib`` once every check passed (see the module docstring).

    FileNotFoundError: no library; :class:`_Damaged`: why it must be rebuilt. ``source``: the C source
    it must have been built from (None: not checked)."""
    data = _read_regular(lib, LIBRARY_LIMIT, "the library")
    try:
        raw = _read_regular(_sidecar(lib), RECORD_LIMIT, "its record")
    except FileNotFoundError:
        raise _Damaged("no size/SHA-256 record beside it") from None
    try:
        recorded = json.loads(raw)
    except ValueError as exc:
        raise _Damaged(f"its record is unreadable ({exc})") from None
    if not isinstance(recorded, dict):
        raise _Damaged("its record is not a JSON object")
    if "source_sha256" not in recorded:
        raise _Stale()
    actual = _record(data, source if source is not None else "")
    keys = ("machine", "casadi", "size", "sha256") + (("source_sha256",) if source is not None else ())
    for key in keys:
        if recorded.get(key) != actual[key]:
            raise _Damaged(f"{key} is {actual[key]}, recorded {recorded.get(key)}")
    why = elf_problem(data)
    if why:
        raise _Damaged(why)
    return data


def damage(lib: Path, source: str | None = None) -> str | None:
    """Why the cached ``lib`` must not be loaded, or None when every check passes (``source``: the C
    source it must have been built from; None: not checked)."""
    try:
        _checked(Path(lib), source)
    except FileNotFoundError:
        return "absent"
    except _Stale:
        return "recorded by an earlier version"
    except _Damaged as exc:
        return str(exc)
    except OSError as exc:
        return f"unreadable ({exc.strerror})"
    return None


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


#: gcc's optimisation of the batch kernels (small functions: -O2 compiles them in seconds)
KERNEL_FLAGS = ("-O2",)


def _build(lib: Path, source: str, flags: tuple[str, ...] = KERNEL_FLAGS) -> bytes:
    """Compile ``source`` to ``lib`` (gcc with ``flags``) and record it; every file appears complete
    or not at all. Returns the library's bytes."""
    folder = lib.parent
    folder.mkdir(parents=True, exist_ok=True)
    stem = f".{lib.stem}.{os.getpid()}"
    c_file, tmp = folder / f"{stem}.c", folder / f"{stem}.so.tmp"
    try:
        c_file.write_text(source)  # per process: another run never truncates the file gcc is reading
        subprocess.run(["gcc", *flags, "-shared", "-fPIC", str(c_file), "-o", str(tmp), "-lm"],
                       check=True, capture_output=True, text=True)
        data = tmp.read_bytes()
        os.replace(tmp, lib)  # atomic: concurrent runs never load a half-written library
        _atomic_write(_sidecar(lib), json.dumps(_record(data, source)).encode())
    finally:
        for path in (c_file, tmp):
            path.unlink(missing_ok=True)
    return data


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it exists
        return True
    return True


def _remove_orphan_copies(name: str, folder: Path) -> None:
    """Remove the private copies (:func:`_load`) that a process killed while loading left behind."""
    for p in folder.glob(f".{name}.load-*-*.so"):
        pid = p.name[len(f".{name}.load-"):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                p.unlink()


def _load(name: str, folder: Path, data: bytes, opener=None) -> ca.Function:
    """``opener(name, path)`` (None: ``ca.external``) on a private copy ``path`` of ``data`` in
    ``folder``, removed once loaded: the mapped file is one no other process knows of, so none can
    truncate it under this one (SIGBUS)."""
    _remove_orphan_copies(name, folder)
    fd, path = tempfile.mkstemp(prefix=f".{name}.load-{os.getpid()}-", suffix=".so", dir=folder)
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(data)
        return (opener or ca.external)(name, path)
    finally:
        os.unlink(path)


def _warn(message: str, stacklevel: int = 4) -> None:
    warnings.warn(message, stacklevel=stacklevel)


#: Set when gcc was not found: later kernels run interpreted without another attempt or warning.
_NO_COMPILER: list[str] = []


def no_compiler(stacklevel: int = 5) -> None:
    """Remember that gcc was not found, and say so in one warning for the whole process."""
    if not _NO_COMPILER:
        _NO_COMPILER.append("gcc")
        _warn("gcc not found: the batch kernels and the optimal-control NLP run interpreted (the same "
              "numbers, several times slower); install gcc (e.g. apt install gcc) for compiled code",
              stacklevel)


def _cached_or_built(lib: Path, source: str) -> bytes:
    """The checked bytes of the cached ``lib``, built first if absent and rebuilt (one warning) if
    damaged."""
    try:
        return _checked(lib, source)
    except (FileNotFoundError, _Stale):
        return _build(lib, source)
    except _Damaged as exc:
        _warn(f"cached batch kernel {lib} is damaged ({exc}); rebuilding it")
        return _build(lib, source)


def _compile(f: ca.Function) -> ca.Function:
    """``f`` as C compiled by gcc (-O2), cached on disk by a hash of its source.

    The first run of a model structure compiles (a few seconds); later runs, in any process, load
    the shared library after checking it (see the module docstring). Without a working gcc the
    interpreted function is used (same numbers, slower) and a warning says so. A bad
    $LONGJUMP_OCP_CACHE raises :class:`ConfigError`.
    """
    cg = ca.CodeGenerator(f"{f.name()}.c")
    cg.add(f)
    source = cg.dump()
    key = hashlib.sha256((source + ca.__version__ + platform.machine()).encode()).hexdigest()[:20]
    lib = cache_dir() / f"{f.name()}_{key}.so"
    if _NO_COMPILER and not os.path.lexists(lib):
        return f
    try:
        data = _cached_or_built(lib, source)
        try:
            return _load(f.name(), lib.parent, data)
        except RuntimeError as exc:  # passed the check and still not loadable: rebuild once
            _warn(f"cached batch kernel {lib} does not load ({str(exc).strip().splitlines()[0]}); "
                  "rebuilding it")
            return _load(f.name(), lib.parent, _build(lib, source))
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        if isinstance(exc, FileNotFoundError) and exc.filename == "gcc":  # one line, once
            no_compiler()
            return f
        detail = getattr(exc, "stderr", None) or str(exc)
        _warn(f"batch kernel {f.name()} not compiled ({detail.strip().splitlines()[0]}); running interpreted")
        return f
