"""A grid or one-at-a-time study's result, :class:`StudyResult`: its arrays as the figures, the
tables and the result folder read them, a view of the study's Dataset
(:mod:`longjump_ocp.studies.dataset`: :meth:`StudyResult.from_xarray` and
:meth:`StudyResult.to_xarray` go both ways, number for number).

A result folder (``sweep --out DIR``) holds ``study.json`` (the numbers, readable, and the config),
``study.nc`` (the arrays: the Dataset, netCDF, ``xarray.open_dataset``), ``config.yaml`` (re-runs
the study) and the figures. (A folder written before study.nc held the arrays has them in
``study.npz``; it loads as it is.)
"""

from __future__ import annotations

import io
import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .. import arguments as check
from .. import folders
from ..batch import METHODS, OUTPUTS
from ..config import PARAM_KEYS, Config, ConfigError, from_dict
from ..model import STATUS, TAKEOFF_CODES, Status
from ..results import DERIVED_RTOL, versions
from .alpha import ALPHA_OUTPUTS
from .dataset import coordinates, dataset, from_dataset, ridge_entries, ridge_of, xarray_module
from .design import Axis, Study, change_labels, parse_study
from .text import study_lines


@dataclass
class StudyResult:
    """Arrays of a study (shape (ny, nx) for a grid; (n_changes + 1,) for one-at-a-time)."""

    config: Config
    study: Study
    results: dict  # OUTPUTS -> array
    status: np.ndarray  # STATUS codes
    alpha_opt: list = field(default_factory=list)  # [{y, alpha_opt, distance, ...}] per y value
    meta: dict = field(default_factory=versions)
    #: per cell, which integration the numbers come from (index into batch.METHODS); None if unknown
    method: np.ndarray | None = None
    #: per cell, one readable line: how the jump ended and how it was integrated
    reasons: list | None = None
    #: per cell, 1 for a take-off within the config's plausibility limits, else 0; None if unknown
    plausible: np.ndarray | None = None

    def __post_init__(self):
        check.attributes(self, config=check.instance(Config, "load_config(...)"),
                         study=check.instance(Study, "Study(...)"), results=check.mapping())

    def implausible_count(self) -> tuple[int, int]:
        """(take-offs outside the plausibility limits, take-offs); (0, n) when unknown."""
        took = np.isin(np.asarray(self.status), TAKEOFF_CODES)
        if self.plausible is None:
            return 0, int(took.sum())
        return int(np.sum(took & (np.asarray(self.plausible) == 0))), int(took.sum())

    def reason_counts(self) -> dict:
        """How many cells did not take off, by reason."""
        counts = Counter(STATUS[int(c)] for c in np.ravel(self.status) if int(c) not in TAKEOFF_CODES)
        return dict(counts)

    def method_counts(self) -> dict:
        """How many cells each integration settled (``batch`` on the paper's ranges; a step
        refinement or IDAS where the fixed step lost control of its error)."""
        if self.method is None:
            return {}
        return dict(Counter(METHODS[int(m)] for m in np.ravel(self.method)))

    def method_names(self) -> list | None:
        """Per cell, the name of the integration its numbers come from (:data:`METHODS`), in the
        study's shape as nested lists; None if unknown (a folder saved before methods were kept)."""
        if self.method is None:
            return None
        names = np.array(METHODS, dtype=object)[np.asarray(self.method, dtype=int)]
        return names.reshape(self.shape()).tolist()

    def reasons_array(self) -> np.ndarray:
        """The per-cell reasons in the study's shape (an object array of str)."""
        flat = np.empty(int(np.prod(self.shape())), dtype=object)
        flat[:] = list(_flatten(self.reasons))
        return flat.reshape(self.shape())

    def text(self, table: bool = True, doc: dict | None = None) -> str:
        """The study on the terminal (:func:`~longjump_ocp.studies.text.study_lines`): what was
        varied, the table (α_opt per y value, a 1-D grid's cells or the one-at-a-time changes) when
        ``table``, the cells without take-off and those outside the plausibility limits; ``doc``:
        its :meth:`to_json_dict` if already made."""
        return "\n".join(study_lines(self, doc, table))

    def to_json_dict(self) -> dict:
        def clean(a):  # NaN and inf as None, element-wise in numpy (60000 numbers for Fig. 5)
            a = np.asarray(a, dtype=float)
            return np.where(np.isfinite(a), a, None).tolist()

        d = {"kind": self.study.kind,
             "axes": {n: ax.to_dict() for n, ax in (("x", self.study.x), ("y", self.study.y)) if ax},
             "results": {k: clean(v) for k, v in self.results.items()},
             "status": np.asarray(self.status).tolist(),
             "status_names": STATUS, "no_takeoff_reasons": self.reason_counts(),
             "method_counts": self.method_counts(), "method": self.method_names(),
             "reasons": self.reasons_array().tolist() if self.reasons is not None else None,
             "plausible": None if self.plausible is None else np.asarray(self.plausible).tolist(),
             "alpha_opt": _nan_to_none(self.alpha_opt)}
        if self.study.kind == "one_at_a_time":
            d["changes"] = change_labels(self.study)
        return d

    def to_xarray(self):
        """The result as its ``xarray.Dataset`` (the one layout of every study,
        :mod:`longjump_ocp.studies.dataset`): a grid has the dimensions (y key, x key), or
        (x key,), with the axis values as coordinates (with their units); a one-at-a-time study
        the dimension ``change`` with the labels (``baseline`` first); a grid along alpha0 its
        ridge along y (``alpha_opt``, ``distance_opt``, ...)."""
        flat = {k: np.ravel(v) for k, v in self.results.items()}
        flat["status"] = np.ravel(self.status)
        flat["method"] = None if self.method is None else np.ravel(self.method)
        flat["plausible"] = None if self.plausible is None else np.ravel(self.plausible)
        flat["reason"] = None if self.reasons is None else list(_flatten(self.reasons))
        return dataset(self.config, self.study, flat, self.meta, ridge=self.alpha_opt)

    @classmethod
    def from_xarray(cls, ds) -> StudyResult:
        """The result of a study's Dataset: a grid's or a one-at-a-time study's
        (:meth:`to_xarray`, :func:`~longjump_ocp.studies.run_design`,
        :func:`~longjump_ocp.studies.open_study`), with every number of the Dataset; or, for the
        grid plots of :mod:`longjump_ocp.plotting.study`, a factorial design's cut to one or two axes
        (``ds.sel({key: value})`` for the others): dimensions (y, x) or (x,). Every variable along
        the full dimensions of such a cut is a plottable quantity (the outputs, and ``alpha_opt`` /
        ``distance_opt`` of a design with alpha_opt)."""
        cfg, study = from_dataset(ds)
        dims = tuple(ds.status.dims)
        if study.kind not in ("grid", "one_at_a_time") or dims != coordinates(study)[0]:
            if not 1 <= len(dims) <= 2 or any(d not in PARAM_KEYS for d in dims):
                raise ValueError(f"a grid plot needs a Dataset with one or two dimensions named by model "
                                 f"keys (select the others: ds.sel({{key: value}})); this one has {dims}")
            axes = [Axis(d, tuple(float(v) for v in ds[d].values)) for d in dims]
            study = Study("grid", axes[-1], axes[0] if len(axes) == 2 else None)
        results = {k: np.asarray(v.values, dtype=float) for k, v in ds.data_vars.items()
                   if v.dims == dims and k not in ("status", "method", "plausible", "reason")}
        method = np.asarray(ds.method.values) if "method" in ds else None
        reasons = ds.reason.values.tolist() if "reason" in ds else None
        return cls(cfg, study, results, np.asarray(ds.status.values, dtype=int), ridge_of(ds),
                   meta=json.loads(ds.attrs.get("versions", "{}")),
                   method=None if method is None or np.any(method < 0) else method.astype(int),
                   reasons=reasons, plausible=np.asarray(ds.plausible.values) if "plausible" in ds else None)

    @classmethod
    def from_flat(cls, cfg: Config, study: Study, flat: dict, ridge: list | None = None) -> StudyResult:
        """The result of a grid's or a one-at-a-time study's gathered jumps (``flat``: per-jump
        arrays in jump order, :func:`~longjump_ocp.studies.run.gather`; ``ridge``: a grid's alpha_opt
        per y value), the same as :meth:`from_xarray` of their Dataset, without building it."""
        shape = study.shape
        names = [*OUTPUTS, *(ALPHA_OUTPUTS if study.alpha_opt is not None else ())]
        results = {k: np.asarray(flat[k], dtype=float).reshape(shape) for k in names}
        method = flat.get("method")
        method = None if method is None or np.any(np.asarray(method) < 0) else \
            np.asarray(method).astype(np.int8).astype(int).reshape(shape)
        reasons = None
        if flat.get("reason") is not None:
            cells = np.empty(int(np.prod(shape)), dtype=object)
            cells[:] = [str(r) for r in flat["reason"]]
            reasons = cells.reshape(shape).tolist()
        plausible = flat.get("plausible")
        plausible = None if plausible is None else np.asarray(plausible, dtype=np.int8).reshape(shape)
        return cls(cfg, study, results, np.asarray(flat["status"], dtype=np.int16).astype(int).reshape(shape),
                   ridge_entries(study, ridge or []), meta=versions(), method=method, reasons=reasons,
                   plausible=plausible)

    def shape(self) -> tuple[int, ...]:
        """Shape of every result array: (ny, nx), (nx,) or (n_changes + 1,)."""
        return self.study.shape

    def save(self, folder: str | Path, draw=None) -> Path:
        """Write ``study.json``, ``study.nc`` (the Dataset, :meth:`to_xarray`) and
        ``config.yaml`` atomically (whole or not at all,
        see :mod:`longjump_ocp.folders`), and ``draw(folder)``'s figures if given (e.g.
        :func:`longjump_ocp.plotting.study.save_study_figures` of this result: the plots read studies,
        studies do not import the plots); returns the folder."""
        return folders.save(self, folder, draw=draw)

    def write(self, folder: str | Path, draw=None) -> Path:
        """The files, then ``draw(folder)``'s figures if given, and their manifest into the existing
        ``folder`` (not atomic: for a folder that is itself staged, or inside a larger result)."""
        problem = study_derived_problem(self.results, self.status)
        if problem:
            raise ValueError(f"study not saved: {problem}")
        folder = Path(folder)
        doc = self.to_json_dict()
        doc.update({"config": self.config.to_dict(), "study": self.study.to_dict(), "versions": self.meta})
        (folder / "study.json").write_text(json.dumps(doc, indent=2))
        write_netcdf(self.to_xarray(), folder / "study.nc")
        cfg = self.config.to_dict()
        cfg["study"] = self.study.to_dict()
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        if draw is not None:
            draw(folder)
        folders.finish(folder, "study", shape=list(self.shape()))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> StudyResult:
        """Read a folder written by :meth:`save`, checked against its manifest, the axes against the
        array shapes and the JSON copy of the results against the arrays. Raises
        :class:`~longjump_ocp.folders.ResultFolderError`.

        The arrays are read from study.nc (its config and study those of study.json), or from the
        study.npz of a folder written before study.nc held them. The per-cell ``method`` (with its
        names in study.json) and ``reasons``
        (study.json) are checked for the study's shape, and the method codes against
        :data:`METHODS`. A folder saved before they were kept (neither present) loads with both
        None: method unknown, :meth:`method_counts` empty. One without the other is refused."""
        manifest, files = folders.read_folder(folder, ("study",), ("study.json", "config.yaml"))
        doc = folders.json_file(folder, files, "study.json", ("config", "study", "results", "status",
                                                              "alpha_opt"))
        try:
            res = cls(config=from_dict(doc["config"]), study=parse_study(doc["study"]), results={},
                      status=np.zeros(0), alpha_opt=_none_to_nan(doc["alpha_opt"]),
                      meta=doc.get("versions", {}))
        except ConfigError as exc:
            raise folders.ResultFolderError(folder, f"config or study not valid ({exc})",
                                            "study.json") from None
        if "study.nc" in files:
            arrays, file = _netcdf_arrays(folder, files, res), "study.nc"
        elif "study.npz" in files:  # written before study.nc held the arrays
            arrays, file = folders.npz_file(folder, files, "study.npz"), "study.npz"
        else:
            raise folders.ResultFolderError(folder, "no study.nc: the arrays of the study are missing",
                                            "study.nc")
        _check_arrays(folder, arrays, res.shape(), manifest, doc, file)
        problem = study_derived_problem(arrays, arrays["status"])
        if problem:
            raise folders.ResultFolderError(folder, problem, file)
        res.status = arrays.pop("status")
        res.plausible = pl = arrays.pop("plausible", None)
        if pl is not None and (pl.shape != res.shape() or not np.all(np.isin(pl, (0, 1)))
                               or np.any((pl == 1) & ~np.isin(res.status, TAKEOFF_CODES))):
            raise folders.ResultFolderError(folder, "plausible is not 0 or 1 per cell (1 only for a "
                                            "take-off)", file)
        method = arrays.pop("method", None)
        res.method, res.reasons = _checked_method(folder, method, res.shape(), doc, file)
        res.results = arrays
        return res


def _netcdf_arrays(folder, files: dict, res: StudyResult) -> dict:
    """The arrays of a verified study.nc as :meth:`StudyResult.load` checks them (``status``,
    ``method`` where known, ``plausible``, the outputs), after its config and study are found to be
    those of study.json (``res``)."""
    xr = xarray_module()
    try:
        with xr.open_dataset(io.BytesIO(files["study.nc"]), engine="scipy") as ds:
            ds.load()
    except Exception as exc:  # noqa: BLE001 - any reader error means a file that is not a Dataset
        raise folders.ResultFolderError(folder, f"not a readable netCDF file ({type(exc).__name__}: {exc})",
                                        "study.nc") from None
    try:
        cfg, study = from_dataset(ds)
    except (KeyError, ConfigError, yaml.YAMLError) as exc:
        raise folders.ResultFolderError(folder, f"no config and study in its attributes ({exc})",
                                        "study.nc") from None
    if cfg != res.config or study != res.study:
        raise folders.ResultFolderError(folder, "its config or study differs from study.json", "study.nc")
    arrays = {k: np.asarray(v.values) for k, v in ds.data_vars.items()
              if k in ("status", "plausible", *OUTPUTS)}
    if study.alpha_opt is not None:  # (a grid's per-cell alpha_opt, as its view holds them)
        arrays.update({k: np.asarray(ds[k].values, dtype=float) for k in ALPHA_OUTPUTS if k in ds})
    if "method" in ds and not np.any(ds.method.values < 0):  # -1: not known (an older result)
        arrays["method"] = np.asarray(ds.method.values).astype(np.int64)
    if "status" in arrays:
        arrays["status"] = arrays["status"].astype(np.int64)
    return arrays


def _check_arrays(folder, arrays: dict, shape: tuple, manifest: dict, doc: dict,
                  file: str = "study.nc") -> None:
    """Raise ResultFolderError unless the arrays (of ``file``) have the study's shape and match the
    JSON copy."""
    def bad(problem: str, where: str = file):
        raise folders.ResultFolderError(folder, problem, where)

    missing = [k for k in ("status", *OUTPUTS) if k not in arrays]
    if missing:
        bad(f"missing arrays {', '.join(missing)}")
    if manifest.get("shape") != list(shape):
        bad(f"the axes give shape {shape}, the manifest says {manifest.get('shape')}", "study.json")
    for k, a in arrays.items():
        if a.shape != shape or not np.issubdtype(a.dtype, np.number):
            bad(f"array {k!r} has shape {a.shape}, the study's axes give {shape}")
    for k in OUTPUTS:
        try:
            copy = np.asarray(_none_to_nan(doc["results"][k]), dtype=float)
        except (KeyError, TypeError, ValueError):
            bad(f"results.{k} missing or not numbers", "study.json")
        if copy.shape != shape or not np.array_equal(copy, arrays[k], equal_nan=True):
            bad(f"results.{k} differs from {file}", "study.json")
    if np.asarray(doc["status"]).shape != shape or not np.array_equal(doc["status"], arrays["status"]):
        bad(f"status differs from {file}", "study.json")
    rows = shape[0] if len(shape) == 2 else 1
    if not isinstance(doc["alpha_opt"], list) or len(doc["alpha_opt"]) not in (0, rows):
        bad(f"alpha_opt has {len(doc['alpha_opt'])} entries for shape {shape}", "study.json")


def study_derived_problem(results: dict, status) -> str | None:
    """Why a study's numbers disagree with its statuses or with each other, or None: one line naming
    the output, the cell, the stored and the recomputed value.

    A cell whose status is a take-off ending has every output (:data:`~longjump_ocp.batch.OUTPUTS`)
    finite, any other cell none (NaN); the distance is the hip's lead x_E plus the flight distance,
    as :func:`~longjump_ocp.model.takeoff_quantities` computes it, to
    :data:`~longjump_ocp.results.DERIVED_RTOL`."""
    codes = np.asarray(status)
    took = np.isin(codes, (*TAKEOFF_CODES, Status.TAKEOFF.code))
    for k in OUTPUTS:
        v = np.asarray(results[k], dtype=float)
        wrong = np.argwhere(np.isfinite(v) != took)
        if len(wrong):
            cell = tuple(int(i) for i in wrong[0])
            name = STATUS[int(codes[cell])] if 0 <= int(codes[cell]) < len(STATUS) else int(codes[cell])
            return (f"{k} = {float(v[cell])} at cell {cell} of status {name}: a take-off has every output, "
                    "any other cell none (NaN)")
    distance = np.asarray(results["distance"], dtype=float)
    again = np.asarray(results["x_E"], dtype=float) + np.asarray(results["flight_distance"], dtype=float)
    wrong = np.argwhere(took & ~np.isclose(distance, again, rtol=DERIVED_RTOL, atol=1e-12))
    if len(wrong):
        cell = tuple(int(i) for i in wrong[0])
        return (f"distance = {float(distance[cell])!r} at cell {cell}, x_E + flight_distance = "
                f"{float(again[cell])!r}")
    return None


def _checked_method(folder, method, shape: tuple, doc: dict, file: str = "study.nc") -> tuple:
    """(method codes, reasons) of a loaded study, after checking them (see StudyResult.load);
    ``file``: the one the codes were read from."""
    def bad(problem: str, file: str = "study.json"):
        raise folders.ResultFolderError(folder, problem, file)

    names, reasons = doc.get("method"), doc.get("reasons")
    if method is None and names is None and reasons is None:
        return None, None  # saved before per-cell methods were kept: unknown
    if method is None:
        bad(f"study.json has per-cell methods or reasons but {file} has no method array", file)
    if not np.issubdtype(method.dtype, np.integer) or method.size and (
            method.min() < 0 or method.max() >= len(METHODS)):
        bad(f"array 'method' must hold codes 0..{len(METHODS) - 1} of {', '.join(METHODS)}", file)
    try:
        same = np.array_equal(np.array(names, dtype=object),
                              np.array(METHODS, dtype=object)[method])
    except (TypeError, ValueError, IndexError):
        same = False
    if not same:
        bad(f"method differs from {file}")
    flat = list(_flatten(reasons)) if isinstance(reasons, list) else None
    if (flat is None or len(flat) != int(np.prod(shape)) or not all(isinstance(r, str) for r in flat)
            or np.array(reasons, dtype=object).shape != shape):
        bad(f"reasons must be one line of text per cell, in the study's shape {shape}")
    return method, reasons


def _flatten(obj):
    """The leaves of a nested list (a list of reasons per cell, in any shape), in order."""
    if isinstance(obj, list):
        for v in obj:
            yield from _flatten(v)
    else:
        yield obj


def _nan_to_none(obj):
    if isinstance(obj, float):
        return None if math.isnan(obj) or math.isinf(obj) else obj
    if isinstance(obj, list):
        return [_nan_to_none(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    return obj


def _none_to_nan(obj):
    if obj is None:
        return float("nan")
    if isinstance(obj, list):
        return [_none_to_nan(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _none_to_nan(v) for k, v in obj.items()}
    return obj



def save_dataset(ds, folder: str | Path, summary: dict) -> Path:
    """A factorial or sampled design's result folder (``sweep --out DIR``), whole or not at all:
    ``study.nc`` (the Dataset, netCDF), ``study.json`` (``summary``: counts, longest jump, the
    file's name), ``config.yaml`` (re-runs the study) and the manifest (kind ``design``)."""
    with folders.staging(folder) as tmp:
        write_netcdf(ds, Path(tmp) / "study.nc")
        (Path(tmp) / "config.yaml").write_text(ds.attrs["config"])
        (Path(tmp) / "study.json").write_text(json.dumps(_nan_to_none(summary), indent=2))
        folders.finish(tmp, "design", shape=list(ds.status.shape))
    return Path(folder)


def load_dataset(folder: str | Path):
    """The Dataset of a study's result folder (a grid's, a one-at-a-time study's or a design's:
    ``study.nc``), read whole after checking the folder against its manifest."""
    import xarray as xr

    _, files = folders.read_folder(folder, ("study", "design"), ("study.nc", "config.yaml"))
    with xr.open_dataset(io.BytesIO(files["study.nc"]), engine="scipy") as ds:
        return ds.load()


def write_netcdf(ds, path: Path) -> None:
    """``ds`` as a netCDF file (the classic 64-bit-offset format, through SciPy: every netCDF library
    reads it, and no netCDF library is needed to write it)."""
    ds.to_netcdf(path, engine="scipy")
