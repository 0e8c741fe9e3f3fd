"""A study streamed chunk by chunk to a Zarr store that a killed run resumes (every kind: a grid, a
one-at-a-time study, a factorial or sampled design).

A study numbers its jumps 0 .. N-1 and cuts them into chunks of ``study.chunk`` jumps. Each chunk is
a pure function of the study (:func:`~longjump_ocp.studies.run.run_chunk`), run by
:func:`~longjump_ocp.batch.run_checked` (every number under error control), so it can be computed
on its own, in any order, in any process, with the same numbers.

**The store** (:func:`run_to_store`, ``longjump-ocp sweep CONFIG --store DIR.zarr``): a Zarr group
of flat arrays along ``jump`` (chunked as the study), written chunk by chunk (memory is one chunk's),
with an array ``checksum`` (per chunk, the SHA-256 of its values and its place, :func:`chunk_digest`)
and an array ``done`` (one flag per chunk, written after that chunk's data and checksum), and the
config in its attributes. A grid along alpha0 keeps its ridge (alpha_opt per y value, computed once
every chunk is done) in the attribute ``ridge``. Zarr writes every file atomically, so a killed run
leaves whole chunks; running the same command again computes only the chunks not done, and ends
with the numbers of an uninterrupted run. A store made by another config, or by other versions, is
refused. A chunk whose flag is neither 0 nor 1, or whose values do not match its checksum (cut
short, a byte changed, its file exchanged with another chunk's or linked to one: links inside a
store are not followed), is damaged: named by :func:`open_study`, computed again by a run.
:func:`open_study` checks that every chunk is done and whole and that the stored design is the
config's, then returns the study's Dataset (:mod:`longjump_ocp.studies.dataset`).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import hashlib
import json
import os
import shutil
import time
import warnings
from pathlib import Path

import numpy as np
import yaml

from .. import arguments as check
from ..arguments import checked
from ..batch import METHODS, OUTPUTS
from ..config import Config, ConfigError, from_dict
from ..folders import ResultFolderError
from ..model import STATUS, TAKEOFF_CODES
from ..results import versions
from ..summary import SUMMARY_UNITS
from .alpha import ALPHA_OUTPUTS
from .dataset import alpha_summary, config_text, counts, dataset, variables
from .design import Study, design_points, parse_study
from .run import STUDY, check_runnable, chunks, has_ridge, ridge, run_chunk
from .scheduler import ClusterError, InProcess

#: The marker of a store's format (root attribute ``format``).
FORMAT = "longjump-ocp study store 4"
#: The versions that must agree for a store to be resumed (the kernel's numbers depend on them).
RESUME_VERSIONS = ("longjump_ocp", "casadi", "numpy")
#: Test hook: seconds to sleep after each chunk is recorded (lets a test kill a run between chunks).
_PAUSE_ENV = "LONGJUMP_OCP_STORE_PAUSE"


class StoreError(ResultFolderError):
    """A study store that cannot be written, resumed or read: one line naming the store."""

    def __init__(self, store, problem: str):
        ValueError.__init__(self, f"study store {store}: {problem}")
        self.folder, self.file, self.problem = Path(store), None, problem


def _stored_names(study: Study) -> tuple[str, ...]:
    """The per-jump arrays of a store: the :func:`variables`, and a sampled design's keys."""
    return (*variables(study), *(study.keys if study.sampled else ()))


# --------------------------------------------------------------------------- the store

def _zarr():
    try:
        import zarr
    except ImportError:  # zarr 3 needs Python >= 3.11: installed there only
        raise ConfigError("a study store needs zarr >= 3 (Python >= 3.11): pip install 'zarr>=3'; "
                          "without it, run the study in memory (no --store)") from None
    return zarr


def _local(path: Path, read_only: bool = False):
    """Zarr's local store of ``path``, not following a symbolic link inside it (:func:`_no_links`)."""
    return _no_links()(path, read_only=read_only)


@functools.cache
def _no_links():
    """A ``zarr.storage.LocalStore`` that does not follow a symbolic link inside the store (the store's
    own path may be one). LocalStore reads through links: a chunk file linked to another chunk's
    would read as that chunk. Here reading a link is an error (a damaged chunk, or unreadable
    metadata: named, not followed), and a write refuses a linked folder (a linked file is replaced,
    as LocalStore renames a new file into place)."""
    from zarr.storage import LocalStore

    class NoLinkStore(LocalStore):
        async def get(self, key, prototype=None, byte_range=None):
            _refuse_link(self.root, key)
            return await super().get(key, prototype, byte_range)

        def get_sync(self, key, *, prototype=None, byte_range=None):
            _refuse_link(self.root, key)
            return super().get_sync(key, prototype=prototype, byte_range=byte_range)

        async def get_partial_values(self, prototype, key_ranges):
            key_ranges = list(key_ranges)
            for key, _ in key_ranges:
                _refuse_link(self.root, key)
            return await super().get_partial_values(prototype, key_ranges)

        async def _set(self, key, value, exclusive=False):
            _refuse_linked_folder(self.root, key)
            return await super()._set(key, value, exclusive)

        def set_sync(self, key, value):
            _refuse_linked_folder(self.root, key)
            return super().set_sync(key, value)

    return NoLinkStore


def _refuse_linked_folder(root: Path, key: str) -> None:
    """A :class:`StoreError` if a folder on the way to ``key`` is a symbolic link (a write would land
    in the folder it points to, perhaps another store's)."""
    try:
        _refuse_link(root, key.rpartition("/")[0])
    except OSError as exc:
        raise StoreError(root, f"{exc.filename}: a symbolic link inside the store (not followed); replace it "
                         "by the folder, or delete the store to start again") from None


def _refuse_link(root: Path, key: str) -> None:
    """An OSError (ELOOP) if ``key`` (a path inside the store ``root``) or a folder on its way is a
    symbolic link."""
    path = root
    for part in filter(None, key.split("/")):
        path = path / part
        if path.is_symlink():
            raise OSError(errno.ELOOP, "a symbolic link inside the store, not followed",
                          str(path.relative_to(root)))


@checked(cfg=check.config, study=STUDY, store=check.path, progress=check.progress)
def run_to_store(cfg: Config, study: Study, store: str | Path, progress=None, backend=None) -> dict:
    """Run the design into the Zarr store ``store`` chunk by chunk, computing only the chunks it does
    not have yet (a new store is created; an existing one must have been made by the same config and
    versions). Returns ``{"chunks", "computed", "already"}``: how many chunks the study has, how many
    this call computed, how many were in the store before.

    ``backend`` (from :func:`longjump_ocp.studies.scheduler.open_backend`; default: this process) computes
    the chunks, in any order; this process alone writes each finished chunk and then marks it done,
    so a store is resumed by any backend. A chunk that fails on a cluster is a one-line
    :class:`~longjump_ocp.studies.scheduler.ClusterError` naming it; the chunks done before it stay done."""
    check_runnable(cfg, study, in_memory=False)
    store = Path(store)
    with _writing(store):
        return _run_to_store(cfg, study, store, progress, backend)


@contextlib.contextmanager
def _writing(store: Path):
    """Hold the store's lock (``.<name>.lock`` beside it, ``fcntl.flock``) for a whole run: a second
    run on the same store is refused at once instead of computing the same chunks (or racing to
    create the store). The lock file stays, as a result folder's does; the lock dies with its process."""
    lock_path = store.parent / f".{store.name}.lock"
    try:
        lock = open(lock_path, "a")  # noqa: SIM115 - held for the whole run
    except OSError as exc:
        raise StoreError(store, f"cannot write beside it ({exc.strerror or exc})") from None
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StoreError(store, "another run is writing it; wait for that run to end, or give another "
                             "--store") from None
        yield
    finally:
        lock.close()  # releases the lock


def _run_to_store(cfg: Config, study: Study, store: Path, progress, backend) -> dict:
    text = config_text(cfg, study)
    root = _open(store, text) if store.exists() else _create(store, cfg, study, text)
    _check_layout(store, root, study)
    flags, bad = done_flags(store, root)
    spans = chunks(study)
    damaged = sorted(bad + damaged_chunks(root, study, flags))
    if damaged:
        warnings.warn(f"study store {store}: chunks {_ranges(damaged)} are damaged ({_DAMAGE}): computed "
                      "again", stacklevel=2)
        flags[damaged] = False
    already = int(flags.sum())
    pause = float(os.environ.get(_PAUSE_ENV, "0") or 0)
    arrays = {k: root[k] for k in (*_stored_names(study), "checksum", "done")}
    count = sum(stop - start for i, (start, stop) in enumerate(spans) if flags[i])
    todo = [(i, span) for i, span in enumerate(spans) if not flags[i]]
    backend = InProcess() if backend is None else backend
    recorded = [already]
    try:
        _write_chunks(backend.map(run_chunk, cfg, study, todo), study, _made_by(root), arrays, recorded,
                      count, progress, pause)
    except ClusterError as exc:
        raise type(exc)(f"{exc}; {store} keeps the {recorded[0]} of {len(spans)} chunks done: run the "
                        "same command again to compute the rest") from None
    if has_ridge(study) and "ridge" not in root.attrs:  # every chunk done: the grid's ridge, once
        line = ridge(cfg, study, np.asarray(root["distance"][:]), np.asarray(root["plausible"][:]))
        root.attrs["ridge"] = json.dumps(line)  # NaN where a row has no take-off (json reads it back)
    return {"chunks": len(spans), "computed": len(spans) - already, "already": already}


def _write_chunks(results, study: Study, made_by: str, arrays: dict, recorded, count, progress,
                  pause) -> None:
    """Write each ``(index, result)`` of ``results`` into the store's ``arrays``, then its checksum
    (:func:`chunk_digest`), then mark it done."""
    spans, total = chunks(study), study.jumps
    for i, res in results:
        start, stop = spans[i]
        part = _stored(res, study)
        for k, values in part.items():
            arrays[k][start:stop] = values
        arrays["checksum"][i] = chunk_digest(made_by, i, start, stop, part)
        arrays["done"][i] = 1  # after the data and their checksum: a chunk marked done is whole
        recorded[0] += 1
        count += stop - start
        if progress is not None:
            progress(min(count, total), total)
        if pause:
            time.sleep(pause)


def _stored(res: dict, study: Study) -> dict:
    """A chunk's :func:`run_chunk` result as the store holds it: array name -> values."""
    part = {k: res[k] for k in variables(study)}
    if study.sampled:
        part.update({k: res["points"][:, j] for j, k in enumerate(study.keys)})
    return part


def _made_by(root) -> str:
    """What a store was made by, as its checksums hold it: its config text and versions (JSON)."""
    return f"{root.attrs.get('config', '')}\0{root.attrs.get('versions', '')}"


def chunk_digest(made_by: str, i: int, start: int, stop: int, part: dict) -> np.ndarray:
    """The checksum of chunk ``i`` (jumps ``start .. stop - 1``), kept in the store's ``checksum``
    array: SHA-256 over what the store was made by (``_made_by``: config and versions), the
    chunk's index and jump range, and each array's name, data type and values (little-endian bytes).
    It binds the values to their place: a chunk file exchanged with another chunk's, copied from
    another store, cut short, with a byte changed or read through a changed data type no longer
    matches."""
    h = hashlib.sha256(made_by.encode())
    h.update(f"\0chunk {i}: jumps {start}-{stop}".encode())
    for k in sorted(part):
        v = np.asarray(part[k])
        if v.dtype.kind in "OTU":  # text (the reasons): its characters, whatever the array's text type
            h.update(f"\0{k} text {v.shape}\0".encode())
            h.update("\0".join(str(t) for t in v.ravel()).encode())
            continue
        v = np.ascontiguousarray(v, dtype=v.dtype.newbyteorder("<"))
        h.update(f"\0{k} {v.dtype.str} {v.shape}\0".encode())
        h.update(v.tobytes())
    return np.frombuffer(h.digest(), dtype=np.uint8)


def _create(store: Path, cfg: Config, study: Study, text: str):
    """A new, empty store for ``study``, made in a sibling folder and renamed (whole or not at all)."""
    zarr = _zarr()
    tmp = store.with_name(f".{store.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        root = zarr.open_group(_local(tmp), mode="w-")
        for k, spec in _layout(study).items():
            root.create_array(k, **spec)
        root.attrs.update({"format": FORMAT, "config": text, "kind": study.kind, "jumps": study.jumps,
                           "chunk": study.chunk, "versions": json.dumps(versions())})
        os.replace(tmp, store)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return zarr.open_group(_local(store), mode="r+")


#: The data type of a text array (the reasons): NumPy's variable-width strings, Zarr's string type.
_TEXT = np.dtypes.StringDType()


def _layout(study: Study) -> dict[str, dict]:
    """Every array of a study's store, as :func:`_create` makes it and a run and :func:`open_study`
    check it: name -> ``zarr.Group.create_array`` arguments (shape, chunks, dtype, fill value, ...)."""
    n, c, m = study.jumps, study.chunk, len(chunks(study))
    units = {**SUMMARY_UNITS, **ALPHA_OUTPUTS}
    per_jump = {"shape": (n,), "chunks": (c,), "dimension_names": ["jump"]}
    out = {k: {**per_jump, "dtype": _TEXT if dtype == "str" else dtype, "fill_value": fill,
               "attributes": {"units": units[k]} if k in units else {}}
           for k, (dtype, fill) in variables(study).items()}
    for k in study.keys if study.sampled else ():
        out[k] = {**per_jump, "dtype": "f8", "fill_value": np.nan}
    per_chunk = {"dtype": "u1", "fill_value": 0, "compressors": None}
    out["checksum"] = {**per_chunk, "shape": (m, 32), "chunks": (1, 32),
                       "dimension_names": ["chunk", "sha256"],
                       "chunk_key_encoding": {"name": "default", "separator": "."}}  # files beside zarr.json
    out["done"] = {**per_chunk, "shape": (m,), "chunks": (1,), "dimension_names": ["chunk"]}
    return out


def _open(store: Path, text: str | None = None, mode: str = "r+"):
    """An existing store, checked: its format, and (``text`` given) that it was made by that config
    and by this version of the toolkit."""
    zarr = _zarr()
    try:
        root = zarr.open_group(_local(store, read_only=mode == "r"), mode=mode)
        attrs = dict(root.attrs)
    except Exception as exc:  # noqa: BLE001 - any unreadable store is one line
        if (store / "zarr.json").is_file():  # a study store's own metadata, damaged
            raise StoreError(store, _unreadable("zarr.json", exc)) from None
        raise StoreError(store, f"not a study store ({_reason(exc)})") from None
    if attrs.get("format") != FORMAT:
        raise StoreError(store, f"not a study store (format {attrs.get('format')!r}, expected {FORMAT!r})")
    if text is not None:
        if attrs.get("config") != text:
            raise StoreError(store, f"made by a different config ({_difference(attrs.get('config'), text)}); "
                             "give another --store, or delete this one to start again")
        made = json.loads(attrs.get("versions", "{}"))
        now = versions()
        other = [k for k in RESUME_VERSIONS if made.get(k) != now.get(k)]
        if other:
            k = other[0]
            raise StoreError(store, f"made by {k} {made.get(k)}, this is {k} {now.get(k)}: its chunks would "
                             "not be comparable; give another --store, or delete this one")
    return root


def _difference(stored, text: str) -> str:
    """The first key whose value differs between two config texts (for the refusal)."""
    def flat(d, prefix=""):
        out = {}
        for k, v in (d or {}).items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    try:
        a, b = flat(yaml.safe_load(stored)), flat(yaml.safe_load(text))
    except (yaml.YAMLError, AttributeError):
        return "its config is not readable"
    for k in list(a) + [k for k in b if k not in a]:
        if a.get(k) != b.get(k):
            there = _short(a[k]) if k in a else "absent"
            now = _short(b[k]) if k in b else "absent"
            return f"{k}: {there} in the store, {now} now"
    return "the texts differ"


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_layout(store: Path, root, study: Study) -> None:
    """Every array of the study's :func:`_layout` is in the store, with its data type, shape and chunks
    (an edited zarr.json would have a run write, or a reader read, other numbers), and no folder of
    the store is a symbolic link."""
    arrays = _layout(study)
    for k in arrays:
        _refuse_linked_folder(store, f"{k}/c/0")  # before a run computes a chunk it could not write
    for k, spec in arrays.items():
        arr = _array(store, root, k)
        if arr is None:
            raise StoreError(store, f"array {k!r} missing; delete the store to start again")
        for what, found, expected in (("data type", str(arr.dtype), str(np.dtype(spec["dtype"]))),
                                      ("shape", arr.shape, spec["shape"]),
                                      ("chunks", arr.chunks, spec["chunks"])):
            if found != expected:
                raise StoreError(store, f"array {k!r}: {what} {found} in the store, {expected} expected "
                                 f"for this study; restore {k}/zarr.json, or delete the store to start again")


def _array(store: Path, root, name: str):
    """The store's array ``name``, None if it has none; a one-line :class:`StoreError` naming the
    array's metadata file when that is there but cannot be read (not JSON, not Zarr metadata)."""
    try:
        return root[name]
    except Exception as exc:  # noqa: BLE001 - whatever zarr raises for damaged metadata is one line
        if not os.path.lexists(store / name / "zarr.json"):
            return None
        raise StoreError(store, _unreadable(f"{name}/zarr.json", exc)) from None


def _unreadable(file: str, exc: Exception) -> str:
    return f"{file} is not readable ({_reason(exc)}); restore it, or delete the store to start again"


def _reason(exc: Exception) -> str:
    """An exception as a short one-line text."""
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= 100 else text[:97] + "..."


#: What a damaged chunk is (:func:`done_flags`, :func:`damaged_chunks`), as the messages say it.
_DAMAGE = "done flag neither 0 nor 1, or data missing, unreadable or not matching the chunk's checksum"


def done_flags(store: Path, root) -> tuple[np.ndarray, list[int]]:
    """The one reading of a store's ``done`` array, for every reader (a run, :func:`open_study`,
    :func:`missing_chunks`, :func:`chunk_counts`): ``(done, bad)``, where ``done`` is True for a chunk
    whose flag is 1 and ``bad`` lists the chunks whose flag is neither 0 (not computed) nor 1, or
    cannot be read: damaged, so computed again by a run."""
    arr = _array(store, root, "done")
    if arr is None:
        raise StoreError(store, "array 'done' missing; delete the store to start again")
    flags = _per_chunk(arr, -1)
    done = flags == 1
    return done, [int(i) for i in np.nonzero(~done & (flags != 0))[0]]


def _per_chunk(arr, unreadable) -> np.ndarray:
    """An array of one entry (``done``) or row (``checksum``) per chunk, read whole; if some of its
    files cannot be read (cut short, garbage, a link), read row by row, ``unreadable`` for those."""
    try:
        return np.asarray(arr[:])
    except Exception:  # noqa: BLE001 - an unreadable entry is a damaged chunk
        rows = []
        for i in range(arr.shape[0]):
            try:
                rows.append(np.asarray(arr[i]).astype(int))
            except Exception:  # noqa: BLE001 - likewise
                rows.append(np.broadcast_to(unreadable, arr.shape[1:]))
        return np.array(rows)


def damaged_chunks(root, study: Study, flags: np.ndarray, parts: list | None = None) -> list[int]:
    """The chunks recorded as done (``flags``) whose data are unreadable or not whole: values that
    do not match the chunk's checksum (:func:`chunk_digest`), a status or
    method code outside its vocabulary (a missing chunk file reads as the fill value -1), outputs
    that are not all finite where the jump took off and all NaN where it did not (the batch engine
    gives every output of a take-off and none of a jump without one), alpha_opt and distance_opt
    not finite together, or the samples of a sampled design not the design's. Read chunk by chunk
    (memory flat); ``parts``, if given, collects each chunk's arrays (with ``points``), so that a
    reader of the whole store reads it once."""
    spans = chunks(study)
    made_by = _made_by(root)
    sums = _per_chunk(root["checksum"], 0)
    bad = []
    for i in np.nonzero(flags)[0]:
        start, stop = spans[i]
        try:
            part = {k: np.asarray(root[k][start:stop]) for k in _stored_names(study)}
        except Exception:  # noqa: BLE001 - a chunk that cannot be read (cut short, garbage) is damaged
            bad.append(int(i))
            continue
        if not np.array_equal(sums[i], chunk_digest(made_by, int(i), start, stop, part)):
            bad.append(int(i))
            continue
        if study.sampled:
            part["points"] = np.column_stack([part.pop(k) for k in study.keys])
        took = np.isin(part["status"], TAKEOFF_CODES)
        finite = np.isfinite(np.column_stack([part[k] for k in OUTPUTS]))
        ok = (set(np.unique(part["status"]).tolist()) <= set(STATUS)
              and set(np.unique(part["method"]).tolist()) <= set(range(len(METHODS)))
              and set(np.unique(part["plausible"]).tolist()) <= {0, 1}
              and not np.any((part["plausible"] == 1) & ~took)
              and np.array_equal(finite, np.broadcast_to(took[:, None], finite.shape)))
        if ok and "alpha_opt" in part:
            ok = (set(np.unique(part["alpha_opt_at_edge"]).tolist()) <= {0, 1}
                  and np.array_equal(np.isfinite(part["alpha_opt"]), np.isfinite(part["distance_opt"])))
        if ok and study.sampled:
            ok = np.array_equal(part["points"], design_points(study, start, stop))
        if not ok:
            bad.append(int(i))
        elif parts is not None:
            parts.append(part)
    return bad


def check_resumable(cfg: Config, study: Study, store: str | Path) -> bool:
    """Before a backend is started: an existing ``store`` is checked as a run would check it (its
    format, config, versions and arrays; a one-line :class:`StoreError` otherwise). Returns whether
    every chunk is recorded as done (nothing left to compute: no cluster needed)."""
    store = Path(store)
    if not store.exists():
        return False
    root = _open(store, config_text(cfg, study))
    _check_layout(store, root, study)
    return bool(done_flags(store, root)[0].all()) and (not has_ridge(study) or "ridge" in root.attrs)


@checked(store=check.path)
def chunk_counts(store: str | Path) -> tuple[int, int]:
    """(chunks done, chunks of the design) of a store."""
    done, _ = done_flags(Path(store), _open(Path(store), mode="r"))
    return int(done.sum()), int(done.size)


@checked(store=check.path)
def missing_chunks(store: str | Path) -> list[int]:
    """The chunks of a store a run would compute for their flags: not computed yet, or with a done
    flag neither 0 nor 1 (empty when every chunk is recorded as done)."""
    done, _ = done_flags(Path(store), _open(Path(store), mode="r"))
    return [int(i) for i in np.nonzero(~done)[0]]


def _ranges(idx: list[int]) -> str:
    """[0, 1, 2, 5] -> '0-2, 5'."""
    out, i = [], 0
    while i < len(idx):
        j = i
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1:
            j += 1
        out.append(f"{idx[i]}" if i == j else f"{idx[i]}-{idx[j]}")
        i = j + 1
    return ", ".join(out[:8]) + (", ..." if len(out) > 8 else "")


@checked(store=check.path)
def open_study(store: str | Path):
    """The Dataset of a complete store (see the module docstring), after checking it: its format, that
    its config is valid and its arrays have the design's length, that every chunk is done (else a
    one-line :class:`StoreError` naming the missing chunks), and, for a sampled design, that the
    stored samples are the config's design (recomputed chunk by chunk)."""
    store = Path(store)
    if not store.exists():
        raise StoreError(store, "no such store")
    root = _open(store, mode="r")
    attrs = dict(root.attrs)
    try:
        d = yaml.safe_load(attrs["config"])
        study = parse_study(d.pop("study"))
        cfg = from_dict(d)
    except (ConfigError, KeyError, AttributeError, yaml.YAMLError) as exc:
        raise StoreError(store, f"its config is not valid ({exc})") from None
    _check_layout(store, root, study)
    spans = chunks(study)
    flags, bad = done_flags(store, root)
    missing = [int(i) for i in np.nonzero(~flags)[0] if i not in bad]  # flag 0
    if missing:
        raise StoreError(store, f"chunks {_ranges(missing)} of {len(spans)} not computed; run the same "
                         "sweep --store again to compute them")
    parts: list[dict] = []
    damaged = sorted(bad + damaged_chunks(root, study, flags, parts))
    if damaged:
        raise StoreError(store, f"chunks {_ranges(damaged)} of {len(spans)} are damaged ({_DAMAGE}); run the "
                         "same sweep --store again to compute them again")
    flat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}  # every chunk, in order
    meta = json.loads(attrs.get("versions", "{}"))
    return dataset(cfg, study, flat, meta, ridge=_ridge(store, attrs, study))


def _ridge(store: Path, attrs: dict, study: Study) -> list | None:
    """A complete grid store's ridge (``ridge`` attribute), None for a study without one; a one-line
    :class:`StoreError` when it is missing (a run killed after its last chunk) or not readable."""
    if not has_ridge(study):
        return None
    if "ridge" not in attrs:
        raise StoreError(store, "every chunk is done but the grid's alpha_opt ridge is not computed; run "
                         "the same sweep --store again to compute it")
    try:
        line = json.loads(attrs["ridge"])
    except (TypeError, ValueError) as exc:
        raise StoreError(store, f"its ridge attribute is not readable ({_reason(exc)}); run the same sweep "
                         "--store again") from None
    if not isinstance(line, list) or len(line) != (len(study.y.values) if study.y else 1):
        raise StoreError(store, "its ridge attribute does not have one entry per y value; run the same "
                         "sweep --store again")
    return line


@checked(store=check.path)
def store_summary(store: str | Path) -> dict:
    """The :func:`~longjump_ocp.studies.dataset.summary` of a complete store, reading only its
    distance, status, method and plausible arrays (12 bytes per jump)."""
    root = _open(Path(store), mode="r")
    status = np.asarray(root["status"][:])
    method = np.asarray(root["method"][:])
    dist = np.asarray(root["distance"][:])
    doc = counts(status, method, dist, np.asarray(root["plausible"][:]))
    if "alpha_opt_at_edge" in root:
        doc["alpha_opt"] = alpha_summary(*(np.asarray(root[k][:]) for k in ALPHA_OUTPUTS))
    return doc
