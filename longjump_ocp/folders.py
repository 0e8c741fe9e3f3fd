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

Which folders are replaced. A target that does not exist, is an empty folder, holds a
``manifest.json`` (a result folder), or holds only files that longjump-ocp writes with one of its
result files on top (a result folder of a version before manifests) is replaced whole. Anything else
(a file, a folder with any other file in it) is refused with :class:`ResultFolderError`, before any
computation when the command line checks ``--out``: nothing of the user's is deleted.

Reading. ``manifest.json`` lists every file of the folder (sub-folders included) with its size [bytes]
and SHA-256, the kind of result, the format and the package versions, and carries a hash of itself.
Readers check all of it, then the loaders check shapes and internal consistency. Folders without a
manifest (written by versions before it existed) are refused with a message saying so: their files
cannot be told apart from a half-written or mixed folder. Every problem is one
:class:`ResultFolderError` whose one-line message names the folder, the file and what is wrong.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import json
import os
import secrets
import shutil
import time
from collections.abc import Iterator
from datetime import datetime, timezone
from pathlib import Path

MANIFEST = "manifest.json"
FORMAT = 1
#: How long [s] a reader waits for a folder that is being swapped in before reading the ``.old`` one.
SWAP_WAIT = 2.0
_RETRIES = 5  # fresh starts of a read whose folder was swapped out under it


class ResultFolderError(ValueError):
    """A result folder that cannot be written or read: one line naming folder, file and problem."""

    def __init__(self, folder, problem: str, file: str | None = None):
        where = f"{folder}" if file is None else f"{folder}: {file}"
        super().__init__(f"result folder {where}: {problem}")
        self.folder, self.file, self.problem = Path(folder), file, problem


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _versions() -> dict:
    from .results import versions  # late: results imports this module

    return versions()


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
            "versions": _versions(), "files": files, **extra}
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
        if not (isinstance(entry, dict) and isinstance(entry.get("size"), int)
                and isinstance(entry.get("sha256"), str)):
            raise bad(f"entry of {rel!r} has no size and sha256")
    return doc


# --------------------------------------------------------------------------- reading

def _read_at(dir_fd: int, rel: str) -> bytes:
    """The bytes of ``rel`` under the open directory ``dir_fd`` (path components walked by fd)."""
    *parts, name = rel.split("/")
    fds = []
    try:
        fd = dir_fd
        for part in parts:
            fd = os.open(part, os.O_RDONLY | os.O_DIRECTORY, dir_fd=fd)
            fds.append(fd)
        with open(name, "rb", opener=lambda p, flags: os.open(p, flags, dir_fd=fd)) as f:
            return f.read()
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


def _read_once(folder: Path, fd: int, kinds: tuple[str, ...]) -> tuple[dict, dict[str, bytes]]:
    try:
        raw = _read_at(fd, MANIFEST)
    except FileNotFoundError:
        raise ResultFolderError(folder, "no manifest.json: written by a version of longjump-ocp before "
                                "result folders were verified, or never finished; re-run the command "
                                "to write it again") from None
    manifest = _check_manifest(folder, raw, kinds)
    files = {}
    for rel, entry in manifest["files"].items():
        try:
            data = _read_at(fd, rel)
        except FileNotFoundError:
            raise ResultFolderError(folder, "listed in the manifest but missing", rel) from None
        if len(data) != entry["size"]:
            raise ResultFolderError(folder, f"{len(data)} bytes, the manifest says {entry['size']} "
                                    "(cut short or edited)", rel)
        if sha256(data) != entry["sha256"]:
            raise ResultFolderError(folder, "content differs from the manifest's SHA-256 (edited or "
                                    "damaged)", rel)
        files[rel] = data
    return manifest, files


def read_folder(folder: str | Path, kinds: tuple[str, ...] = (), need: tuple[str, ...] = ()
                ) -> tuple[dict, dict[str, bytes]]:
    """Read and verify a whole result folder: ``(manifest, {relative path: bytes})``.

    ``kinds``: accepted manifest kinds (empty: any); ``need``: files that must be listed. Every file is
    checked against the manifest. Raises :class:`ResultFolderError`.
    """
    folder = Path(folder)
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

#: Files that versions before manifests wrote into result folders (and nothing else did).
LEGACY_FILES = ("summary.json", "config.yaml", "timeseries.csv", "timeseries.npz", "study.json", "study.npz",
                "optimum.json", "collocation.npz", "continuation.json", "sensitivity.md", "sensitivity.json",
                "tornado.png", "fig7.json", "fig7.png", "replication.md", "replication.json", "fig2a.png",
                "fig2b.png", "fig3a.png", "fig3b.png", "fig4.png", "distance.png", "energy_ratio.png",
                "takeoff_angle.png", "alpha_opt.png", "one_at_a_time.png", "alpha_opt_vs_v0.png",
                "fig6_distance_default.png", "fig6_distance_literal_pe.png")
_LEGACY_MARKERS = ("summary.json", "study.json", "optimum.json", "continuation.json", "sensitivity.json",
                   "fig7.json", "replication.json")


def _only_result_files(folder: Path) -> bool:
    """Every entry under ``folder`` is a file longjump-ocp writes (sub-folders alike)."""
    for entry in os.scandir(folder):
        if entry.is_symlink():
            return False
        if entry.is_dir():
            if not _only_result_files(Path(entry.path)):
                return False
        elif entry.name not in LEGACY_FILES and entry.name != MANIFEST and not entry.name.endswith(".lock"):
            return False
    return True


def replaceable(folder: Path) -> bool:
    """Whether the existing folder may be replaced whole: empty, a result folder (manifest), or a result
    folder of a version before manifests (only files longjump-ocp writes, one of its result files on
    top). Anything else might hold the user's own files."""
    entries = set(os.listdir(folder))
    if not entries or MANIFEST in entries:
        return True
    return bool(entries & set(_LEGACY_MARKERS)) and _only_result_files(folder)


def check_target(target: str | Path) -> Path:
    """Check that ``target`` can be written as a result folder, before any computation.

    It must not exist, or be an empty folder or a result folder (with a manifest); the nearest existing
    ancestor must be a folder we can create entries in (tested by creating and removing a probe).
    Raises :class:`ResultFolderError`; returns the absolute path.
    """
    target = Path(target).absolute()
    if target.is_symlink():
        raise ResultFolderError(target, "is a symbolic link: give the folder itself (it is replaced whole)")
    if target.exists() and not target.is_dir():
        raise ResultFolderError(target, "exists and is not a folder; choose another output folder")
    if target.is_dir():
        try:
            ok = replaceable(target)
        except OSError as exc:
            raise ResultFolderError(target, f"cannot be listed ({exc.strerror})") from None
        if not ok:
            raise ResultFolderError(target, "exists and is not a result folder (it holds other files): "
                                    "not replaced, so nothing in it is lost; choose another output folder")
    parent = target.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ResultFolderError(target, f"cannot be created: {parent} is a file")
    probe = parent / f".longjump-ocp-probe-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        os.mkdir(probe)
    except OSError as exc:
        raise ResultFolderError(target, f"cannot be created in {parent} ({exc.strerror})") from None
    os.rmdir(probe)
    return target


@contextlib.contextmanager
def _locked(target: Path) -> Iterator[None]:
    with open(target.parent / f".{target.name}.lock", "a") as lock:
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
    """Temporary folders of writers of ``target`` that were killed (their process is gone)."""
    prefix = f".{target.name}.tmp-"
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
        if target.is_dir():
            if not replaceable(target):
                raise ResultFolderError(target, "exists and is not a result folder (it holds other files); "
                                        "not replaced")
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
        _commit(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


__all__ = ["MANIFEST", "ResultFolderError", "check_target", "finish", "json_file", "npz_file", "read_folder",
           "staging"]
