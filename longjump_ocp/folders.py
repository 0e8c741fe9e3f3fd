"""Result folders that are whole or absent: atomic writing, a manifest, verified reading.

Writing. Every result folder is written into a temporary folder beside the target
(``.<name>.tmp-<pid>-<random>``), its ``manifest.json`` last, and only then moved into place, under an
exclusive lock on ``.<name>.lock`` beside the target (``fcntl.flock``), so concurrent writers of the same
folder take turns and the last one wins whole. A missing target is one rename. An existing target is
replaced in three steps: rename it to ``.<name>.old``, rename the new folder in, delete the old one.

The guarantee. A reader (the ``load`` methods, :func:`read_folder`) sees the old folder or the new
one, never a mix: it opens the folder once and reads every file relative to that open directory, so a
swap during the read cannot hand it files of two runs; if the folder it opened was swapped out and
deleted under it, it starts again on the new one. In the instant between the two renames, and after a
writer died exactly there, the target is missing and ``.<name>.old`` holds the previous, whole result:
the reader waits briefly for the new folder and otherwise reads the ``.old`` one. A writer killed at
any other point leaves the previous folder untouched and at most a temporary folder, which the next
writer of that target removes when its process is gone. Not covered: power loss (no fsync) and writers
on other machines sharing a network file system.

The lock file ``.<name>.lock`` stays beside the target after the write: deleting it would let a
writer that already opened it and one that creates a new one hold "the" lock at the same time, so it
is left in place (it is empty; deleting it by hand when no longjump-ocp runs is harmless).

Signals. A process that received SIGINT or SIGTERM (recorded by :func:`note_signal`, which the
command line's handlers call) never moves a result into place: :func:`staging` checks before its
commit and raises :class:`KeyboardInterrupt` or :class:`Terminated` instead. This matters when the
signal arrived while C code ran (CasADi turns an interrupt into an IPOPT status and returns).

Which folders are replaced. A target that does not exist, is an empty folder, or is a result folder
whose manifest checks out is replaced whole: its ``manifest.json`` passes its own checksum, every
file it lists is there with the recorded size and SHA-256, and the folder holds nothing the manifest
does not list (apart from this package's own ``.<name>.lock``, ``.<name>.tmp-*``, ``.<name>.old`` and
``.manifest.json.tmp`` names). Anything else (a file, a folder with any other file in it, a symbolic
link, a result folder with a file edited, cut short or missing, or without its manifest, such as one
written by a version before manifests) is refused with :class:`ResultFolderError` naming the first
offending file, before any computation when the command line checks ``--out``, and again under the
lock when the result is moved in: nothing of the user's is deleted.

Reading. ``manifest.json`` lists every file of the folder (sub-folders included) with its size [bytes]
and SHA-256, the kind of result, the format and the package versions, and carries a hash of itself.
Readers check all of it, then the loaders check shapes and internal consistency. Only regular
files are read (a symbolic link, FIFO or device in the folder is refused, never followed or waited
on), and never more than the manifest's size of each (one byte more detects a file that grew).
Folders without a manifest (written by versions before it existed) are refused with a message
saying so: their files cannot be told apart from a half-written or mixed folder. Every problem is one
:class:`ResultFolderError` whose one-line message names the folder, the file and what is wrong.

What the manifest protects: the folder's integrity (accidental damage, a file cut short, grown,
missing or added, edits by hand that do not update the manifest), not its authenticity. Anyone who
can write the folder can rewrite files and manifest consistently; the manifest's own hash is a
checksum anyone can recompute, not a signature. The loaders' consistency checks (the derived numbers
against the series, see :func:`longjump_ocp.results.derived_problem`) narrow what such a rewrite can
change unnoticed, but do not make a folder from an untrusted source trustworthy.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import io
import json
import os
import re
import secrets
import shutil
import stat
import time
from collections.abc import Iterator
from datetime import datetime, timezone
from pathlib import Path

from . import arguments
from .versions import versions

MANIFEST = "manifest.json"
FORMAT = 1
#: How long [s] a reader waits for a folder that is being swapped in before reading the ``.old`` one.
SWAP_WAIT = 2.0
_RETRIES = 5  # fresh starts of a read whose folder was swapped out under it


class ResultFolderError(ValueError):
    """A result folder that cannot be written or read: one line naming folder, file and problem."""

    def __init__(self, folder, problem: str, file: str | None = None):
        shown = str(folder) if str(folder).isprintable() else repr(str(folder))  # one line, whatever the name
        where = shown if file is None else f"{shown}: {file}"
        super().__init__(f"result folder {where}: {problem}")
        self.folder, self.file, self.problem = Path(folder), file, problem


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so every ``finally`` and staging cleanup runs.

    A BaseException, like KeyboardInterrupt, so no ``except Exception`` swallows it."""


_received: list[int] = []  # the signals this process received (SIGINT/SIGTERM), in order


def note_signal(signum: int) -> None:
    """Record that ``signum`` (SIGINT or SIGTERM) arrived: no result is committed after it."""
    _received.append(int(signum))


def signal_received() -> int | None:
    """The first signal recorded by :func:`note_signal` (None: none)."""
    return _received[0] if _received else None


def clear_signal() -> None:
    """Forget recorded signals (the command line calls it when a command has ended)."""
    _received.clear()


def signal_exception(signum: int) -> BaseException:
    """The exception a signal stands for: KeyboardInterrupt (SIGINT) or :class:`Terminated`."""
    import signal

    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def raise_if_signalled() -> None:
    """Raise the exception of a recorded signal, if any: call it before committing or printing."""
    signum = signal_received()
    if signum is not None:
        raise signal_exception(signum)


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# --------------------------------------------------------------------------- the manifest

def _canonical(doc: dict) -> bytes:
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode()


def _files_under(folder: Path) -> list[str]:
    """Every file under ``folder`` as a relative POSIX path, the top manifest left out."""
    out = []
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder).as_posix()
        if path.is_file() and rel != MANIFEST:
            out.append(rel)
    return out


def finish(folder: str | Path, kind: str, **extra) -> Path:
    """Write ``manifest.json`` for every file now under ``folder``: call it last.

    ``kind`` names the result ("simulation", "study", ...); ``extra`` goes into the manifest as is.
    """
    folder = Path(folder)
    files = {}
    for rel in _files_under(folder):
        data = (folder / rel).read_bytes()
        files[rel] = {"size": len(data), "sha256": sha256(data)}
    written = datetime.now(timezone.utc).isoformat(timespec="seconds")
    body = {"format": FORMAT, "kind": kind, "written": written,
            "versions": versions(), "files": files, **extra}
    body["manifest_sha256"] = sha256(_canonical(body))
    tmp = folder / f".{MANIFEST}.tmp"
    tmp.write_bytes(_canonical(body))
    os.replace(tmp, folder / MANIFEST)
    return folder / MANIFEST


def _check_manifest(folder: Path, raw: bytes, kinds: tuple[str, ...]) -> dict:
    """The parsed manifest, after checking it is exactly what :func:`finish` wrote."""
    def bad(problem: str):
        return ResultFolderError(folder, problem, MANIFEST)

    try:
        doc = json.loads(raw.decode())
    except (UnicodeDecodeError, ValueError) as exc:
        raise bad(f"not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("files"), dict):
        raise bad("no 'files' table")
    body = {k: v for k, v in doc.items() if k != "manifest_sha256"}
    if doc.get("manifest_sha256") != sha256(_canonical(body)) or raw != _canonical(doc):
        raise bad("edited or damaged (its own checksum does not match)")
    if doc.get("format") != FORMAT:
        raise bad(f"format {doc.get('format')!r}, this version reads format {FORMAT}")
    if kinds and doc.get("kind") not in kinds:
        raise bad(f"holds a {doc.get('kind')!r} result, expected {' or '.join(map(repr, kinds))}")
    for rel, entry in doc["files"].items():
        if rel.startswith("/") or ".." in rel.split("/") or rel == MANIFEST:
            raise bad(f"lists {rel!r}, a path outside the folder")
        if not (isinstance(entry, dict) and type(entry.get("size")) is int and entry["size"] >= 0
                and isinstance(entry.get("sha256"), str)):
            raise bad(f"entry of {rel!r} has no size and sha256")
    return doc


# --------------------------------------------------------------------------- reading

#: At most this many bytes [B] of a manifest are read (a real one is a few kB per file listed).
MANIFEST_LIMIT = 64 * 2**20


class NotRegularFile(OSError):
    """A path that is a folder, FIFO, socket or device where a regular file was expected."""


def open_regular(name: str | Path, dir_fd: int | None = None) -> int:
    """An fd of the regular file ``name`` (under ``dir_fd`` if given): a symbolic link is not followed
    (OSError ELOOP) and a FIFO or device is not waited on (O_NONBLOCK); anything but a regular file
    raises :class:`NotRegularFile`."""
    fd = os.open(name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK, dir_fd=dir_fd)
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise NotRegularFile(errno.EISDIR if stat.S_ISDIR(mode) else errno.EINVAL,
                             "not a regular file (a folder, FIFO or device)", str(name))
    return fd


def read_fd(fd: int, limit: int) -> bytes:
    """At most ``limit + 1`` bytes from ``fd`` (one byte more tells a file larger than ``limit``)."""
    chunks, left = [], limit + 1
    while left > 0:
        chunk = os.read(fd, min(left, 2**20))
        if not chunk:
            break
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _open_regular(name: str, dir_fd: int, folder, rel: str) -> int:
    """:func:`open_regular`, its refusals as :class:`ResultFolderError`."""
    try:
        return open_regular(name, dir_fd)
    except NotRegularFile:
        raise ResultFolderError(folder, "is not a regular file (a folder, FIFO or device)", rel) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ResultFolderError(folder, "is a symbolic link, not a file (not followed)", rel) from None
        raise


def _read_at(dir_fd: int, rel: str, limit: int, folder="") -> bytes:
    """At most ``limit + 1`` bytes of the regular file ``rel`` under the open directory ``dir_fd``
    (path components walked by fd, none of them a symbolic link)."""
    *parts, name = rel.split("/")
    fds = []
    try:
        fd = dir_fd
        for part in parts:
            try:
                fd = os.open(part, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=fd)
            except OSError as exc:
                if exc.errno in (errno.ELOOP, errno.ENOTDIR):
                    raise ResultFolderError(folder, f"{part!r} is not a folder (a symbolic link or file)",
                                            rel) from None
                raise
            fds.append(fd)
        fds.append(_open_regular(name, fd, folder, rel))
        return read_fd(fds[-1], limit)
    finally:
        for fd in fds:
            os.close(fd)


def _same_inode(path: Path, fd: int) -> bool:
    try:
        st = os.stat(path)
    except OSError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def _old(target: Path) -> Path:
    return target.parent / f".{target.name}.old"


def _open_folder(folder: Path) -> tuple[int, Path]:
    """An open fd of ``folder``, waiting out a swap in progress; the ``.old`` folder when a writer
    died between its two renames."""
    deadline = time.monotonic() + SWAP_WAIT
    while True:
        try:
            return os.open(folder, os.O_RDONLY | os.O_DIRECTORY), folder
        except FileNotFoundError:
            old = _old(folder)
            if not old.is_dir():
                raise ResultFolderError(folder, "does not exist") from None
            if time.monotonic() > deadline:
                try:
                    return os.open(old, os.O_RDONLY | os.O_DIRECTORY), old
                except FileNotFoundError:
                    deadline = time.monotonic() + SWAP_WAIT
            time.sleep(0.01)
        except NotADirectoryError:
            raise ResultFolderError(folder, "is a file, not a result folder") from None
        except OSError as exc:
            raise ResultFolderError(folder, f"cannot be opened ({exc.strerror})") from None


def _manifest_at(folder: Path, fd: int, kinds: tuple[str, ...]) -> dict:
    """The checked manifest of the folder open as ``fd``."""
    try:
        raw = _read_at(fd, MANIFEST, MANIFEST_LIMIT, folder)
    except FileNotFoundError:
        raise ResultFolderError(folder, "no manifest.json: written by a version of longjump-ocp before "
                                "result folders were verified, or never finished; re-run the command "
                                "to write it again") from None
    if len(raw) > MANIFEST_LIMIT:
        raise ResultFolderError(folder, f"larger than {MANIFEST_LIMIT} bytes: not a manifest", MANIFEST)
    return _check_manifest(folder, raw, kinds)


def _listed_file(folder: Path, fd: int, rel: str, entry: dict) -> bytes:
    """The bytes of the file ``rel`` of the folder open as ``fd``, checked against its manifest
    ``entry`` (size and SHA-256)."""
    try:
        data = _read_at(fd, rel, entry["size"], folder)
    except FileNotFoundError:
        raise ResultFolderError(folder, "listed in the manifest but missing", rel) from None
    if len(data) != entry["size"]:
        size = f"more than {entry['size']}" if len(data) > entry["size"] else f"{len(data)}"
        raise ResultFolderError(folder, f"{size} bytes, the manifest says {entry['size']} "
                                "(cut short, grown or edited)", rel)
    if sha256(data) != entry["sha256"]:
        raise ResultFolderError(folder, "content differs from the manifest's SHA-256 (edited or "
                                "damaged)", rel)
    return data


def _read_once(folder: Path, fd: int, kinds: tuple[str, ...]) -> tuple[dict, dict[str, bytes]]:
    manifest = _manifest_at(folder, fd, kinds)
    return manifest, {rel: _listed_file(folder, fd, rel, entry) for rel, entry in manifest["files"].items()}


def read_folder(folder: str | Path, kinds: tuple[str, ...] = (), need: tuple[str, ...] = ()
                ) -> tuple[dict, dict[str, bytes]]:
    """Read and verify a whole result folder: ``(manifest, {relative path: bytes})``.

    ``kinds``: accepted manifest kinds (empty: any); ``need``: files that must be listed. Every file is
    checked against the manifest. Raises :class:`ResultFolderError`.
    """
    folder = Path(arguments.path("result folder", folder))
    for attempt in range(_RETRIES):
        fd, opened = _open_folder(folder)
        try:
            manifest, files = _read_once(folder, fd, kinds)
            break
        except (ResultFolderError, OSError) as exc:
            # Swapped out and deleted while we read: start again on the new folder.
            if opened == folder and not _same_inode(folder, fd) and attempt < _RETRIES - 1:
                continue
            if isinstance(exc, ResultFolderError):
                raise
            raise ResultFolderError(folder, f"cannot be read ({exc})") from None
        finally:
            os.close(fd)
    for rel in need:
        if rel not in files:
            raise ResultFolderError(folder, "missing: not listed in the manifest", rel)
    return manifest, files


def json_file(folder, files: dict[str, bytes], rel: str, keys: tuple[str, ...] = ()) -> dict:
    """A verified JSON object file with the given top-level ``keys``."""
    try:
        doc = json.loads(files[rel].decode())
    except (UnicodeDecodeError, ValueError) as exc:
        raise ResultFolderError(folder, f"not valid JSON ({exc})", rel) from None
    if not isinstance(doc, dict):
        raise ResultFolderError(folder, "not a JSON object", rel)
    missing = [k for k in keys if k not in doc]
    if missing:
        raise ResultFolderError(folder, f"missing keys {', '.join(missing)}", rel)
    return doc


def npz_file(folder, files: dict[str, bytes], rel: str) -> dict:
    """The arrays of a verified ``.npz`` file (no pickles)."""
    import numpy as np

    try:
        with np.load(io.BytesIO(files[rel]), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - zip, pickle and format errors alike mean a bad file
        raise ResultFolderError(folder, f"not a readable .npz file ({type(exc).__name__}: {exc})",
                                rel) from None


# --------------------------------------------------------------------------- writing

#: Files that versions before manifests wrote into result folders: a refusal names the first other
#: file of a folder as the user's.
LEGACY_FILES = ("summary.json", "config.yaml", "timeseries.csv", "timeseries.npz", "study.json", "study.npz",
                "optimum.json", "collocation.npz", "continuation.json", "sensitivity.md", "sensitivity.json",
                "tornado.png", "fig7.json", "fig7.png", "replication.md", "replication.json", "fig2a.png",
                "fig2b.png", "fig3a.png", "fig3b.png", "fig4.png", "distance.png", "energy_ratio.png",
                "takeoff_angle.png", "alpha_opt.png", "one_at_a_time.png", "alpha_opt_vs_v0.png",
                "fig6_distance_default.png", "fig6_distance_literal_pe.png")

#: Names this package itself leaves in or beside a result folder: locks, temporary and old folders,
#: the manifest being written.
_OWN_NAMES = re.compile(r"\.(.+\.lock|.+\.tmp-\d+-[0-9a-f]+|.+\.old|manifest\.json\.tmp)")


def _own_name(name: str) -> bool:
    return _OWN_NAMES.fullmatch(name) is not None


def _unlisted(folder: Path, listed: set[str], prefix: str = "") -> str | None:
    """The first entry under ``folder`` (relative path) that is neither listed nor one of the package's
    own names; a symbolic link or special file always counts. None: there is none."""
    dirs = {rel.rsplit("/", 1)[0] for rel in listed if "/" in rel}
    dirs |= {d.rsplit("/", i)[0] for d in list(dirs) for i in range(1, d.count("/") + 1)}
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        rel = prefix + entry.name
        if _own_name(entry.name) and not entry.is_symlink():
            continue
        if entry.is_dir(follow_symlinks=False):
            if rel not in dirs:
                return rel + "/"
            found = _unlisted(Path(entry.path), listed, rel + "/")
            if found:
                return found
        elif not (entry.is_file(follow_symlinks=False) and (rel in listed or rel == MANIFEST)):
            return rel
    return None


def _first_unknown(folder: Path, prefix: str = "") -> str | None:
    """The first entry under ``folder`` (relative path, sub-folders alike) that is not a file name
    longjump-ocp writes (:data:`LEGACY_FILES`): what a refusal names as the user's. None: there is
    none."""
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        rel = prefix + entry.name
        if _own_name(entry.name) and not entry.is_symlink():
            continue
        if entry.is_dir(follow_symlinks=False):
            found = _first_unknown(Path(entry.path), rel + "/")
            if found:
                return found
        elif not (entry.is_file(follow_symlinks=False) and entry.name in LEGACY_FILES):
            return rel
    return None


def _first_foreign(folder: Path) -> str | None:
    """Why the existing ``folder`` may not be replaced whole: the first file in it that is not part of
    its result (relative path), or None when it is empty or a result folder whose manifest checks out
    (see the module docstring). A missing, edited or damaged manifest, or a listed file that is
    missing, cut short or edited, raises :class:`ResultFolderError` naming it."""
    entries = [e for e in os.listdir(folder) if not _own_name(e)]
    if not entries:
        return None
    if MANIFEST not in entries:
        raise ResultFolderError(folder, "absent", MANIFEST)
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        manifest = _manifest_at(folder, fd, ())
        first = _unlisted(folder, set(manifest["files"]))  # a file of the user's is named first
        if first is None:
            for rel, entry in manifest["files"].items():
                _listed_file(folder, fd, rel, entry)  # read to check, one at a time, not kept
    finally:
        os.close(fd)
    return first


def _refuse_foreign(target: Path, when: str = "") -> None:
    """Raise :class:`ResultFolderError` unless the existing folder ``target`` may be replaced whole."""
    try:
        first = _first_foreign(target)
    except ResultFolderError as exc:
        other = None
        with contextlib.suppress(OSError):
            other = _first_unknown(target)
        other = f", and it holds {other!r}" if other else ""
        raise ResultFolderError(target, f"exists and is not a result folder whose manifest checks out "
                                f"({exc.file}: {exc.problem}{other}){when}: not replaced, so nothing in it "
                                "is lost; move it or choose another output folder") from None
    except OSError as exc:
        raise ResultFolderError(target, f"cannot be listed ({exc.strerror})") from None
    if first is not None:
        raise ResultFolderError(target, f"exists and holds {first!r}, which is not part of a result{when}: "
                                "not replaced, so nothing in it is lost; move it or choose another "
                                "output folder")


def _refuse_foreign_locked(target: Path) -> None:
    """:func:`_refuse_foreign` under the writers' lock: a concurrent writer swaps the folder under that
    lock, so without it the listing can meet the moment between its two renames (ENOENT).

    The lock is taken only to confirm a refusal where a writer has been: without a lock file no
    writer of ours ever swapped this folder, so the unlocked verdict stands and a refused target
    leaves nothing behind (not even a lock file beside it)."""
    try:
        _refuse_foreign(target)
        return
    except ResultFolderError:
        if not _lock_file(target).exists():
            raise
    with contextlib.ExitStack() as stack:
        with contextlib.suppress(OSError):  # no lock (read-only parent): then no writer can swap it
            stack.enter_context(_locked(target))
        if target.is_dir():
            _refuse_foreign(target)


PROBE = ".longjump-ocp-probe-"  #: name prefix of check_target's writability probe (then pid-random)


def check_target(target: str | Path) -> Path:
    """Check that ``target`` can be written as a result folder, before any computation.

    It must not exist, or be an empty folder or a result folder (see the module docstring); the
    nearest existing ancestor must be a folder we can create entries in (tested by creating and
    removing a probe).
    Raises :class:`ResultFolderError`; returns the absolute path.
    """
    target = Path(arguments.path("output folder", target)).absolute()
    if not target.name or target.name == "..":
        raise ResultFolderError(target, "is a file system root or a parent reference, not a folder of its "
                                "own: give the result folder's name")
    if target.is_symlink():
        raise ResultFolderError(target, "is a symbolic link: give the folder itself (it is replaced whole)")
    if target.exists() and not target.is_dir():
        raise ResultFolderError(target, "exists and is not a folder; choose another output folder")
    if target.is_dir():
        _refuse_foreign_locked(target)
    parent = target.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ResultFolderError(target, f"cannot be created: {parent} is a file")
    probe = parent / f"{PROBE}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        os.mkdir(probe)
    except OSError as exc:
        raise ResultFolderError(target, f"cannot be created in {parent} ({exc.strerror})") from None
    finally:  # also when a signal's exception arrives between the two calls: no probe is left behind
        with contextlib.suppress(OSError):
            os.rmdir(probe)
    return target


def _lock_file(target: Path) -> Path:
    return target.parent / f".{target.name}.lock"


@contextlib.contextmanager
def _locked(target: Path) -> Iterator[None]:
    with open(_lock_file(target), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_orphans(target: Path) -> None:
    """Temporary folders of writers of ``target`` that were killed (their process is gone), and the
    writability probes of :func:`check_target` that a writer killed between creating and removing
    one left beside it."""
    for prefix in (f".{target.name}.tmp-", PROBE):
        for path in target.parent.glob(prefix + "*"):
            pid = path.name[len(prefix):].split("-")[0]
            if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
                shutil.rmtree(path, ignore_errors=True)


def _commit(tmp: Path, target: Path) -> None:
    """Move the finished ``tmp`` to ``target`` (see the module docstring), under the lock."""
    with _locked(target):
        _remove_orphans(target)
        old = _old(target)
        if old.exists() and target.exists():
            shutil.rmtree(old)  # left by a writer that died after its second rename
        if target.is_symlink() or (target.exists() and not target.is_dir()):
            raise ResultFolderError(target, "exists and is not a folder; not replaced")
        raise_if_signalled()  # the lock may have taken a while: a signal since then still wins
        if target.is_dir():
            _refuse_foreign(target, " now")
            if old.exists():
                shutil.rmtree(old)
            os.rename(target, old)
        elif old.exists():
            shutil.rmtree(old)  # a writer died between its renames: the new folder supersedes it
        try:
            os.rename(tmp, target)
        except BaseException:
            if old.is_dir() and not target.exists():
                os.rename(old, target)  # put the previous result back
            raise
        shutil.rmtree(old, ignore_errors=True)


def save(result, folder: str | Path, **options) -> Path:
    """The generic save of a result: ``result.write(tmp, **options)`` (its files and manifest) into a
    staged folder that becomes ``folder`` whole or not at all (:func:`staging`); returns ``folder``."""
    with staging(folder) as tmp:
        result.write(tmp, **options)
    return Path(folder)


@contextlib.contextmanager
def staging(target: str | Path) -> Iterator[Path]:
    """A temporary folder to write the result into; moved to ``target`` when the block ends.

    The block must end by calling :func:`finish` on the folder. On an exception (KeyboardInterrupt
    and SystemExit included) the temporary folder is removed and ``target`` is left as it was.
    """
    target = check_target(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.parent / f".{target.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
    tmp.mkdir()
    try:
        yield tmp
        if not (tmp / MANIFEST).is_file():
            raise RuntimeError(f"result for {target} written without a manifest (a bug)")
        raise_if_signalled()  # interrupted while C code ran: whatever came back is not a result
        _commit(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


#: Manifest entries :func:`finish` writes itself; a result's own entries (``samples``, ...) are kept
#: when :func:`rewrite` writes its folder again.
_FINISH_ENTRIES = ("format", "kind", "written", "versions", "files", "manifest_sha256")


def read_manifest(folder: str | Path) -> dict:
    """The verified manifest of the result folder ``folder`` alone (its files are not read)."""
    folder = Path(arguments.path("result folder", folder))
    fd, _ = _open_folder(folder)
    try:
        return _manifest_at(folder, fd, ())
    finally:
        os.close(fd)


def rewrite(folder: str | Path, manifest: dict, files: dict[str, bytes], add):
    """Write the result folder ``folder`` again, whole (atomically, as :func:`staging` does): its
    verified ``files`` as :func:`read_folder` returned them with ``manifest``, then what
    ``add(tmp)`` writes into the staged folder (new files, or listed ones replaced), and a manifest
    of the same kind and entries over all of it. An exception in ``add`` leaves the folder as it
    was. Returns what ``add`` returned."""
    with staging(folder) as tmp:
        for rel, data in files.items():
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        added = add(tmp)
        finish(tmp, manifest["kind"], **{k: v for k, v in manifest.items() if k not in _FINISH_ENTRIES})
    return added


__all__ = ["MANIFEST", "ResultFolderError", "Terminated", "check_target", "clear_signal", "note_signal",
           "raise_if_signalled", "signal_received", "finish", "json_file", "npz_file", "read_folder",
           "read_manifest", "rewrite", "save", "staging"]
