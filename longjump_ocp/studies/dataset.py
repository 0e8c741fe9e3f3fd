"""One labelled layout of every study's results: an ``xarray.Dataset``.

**Dimensions and coordinates.** A grid and a factorial design have one dimension per varied key,
named by the key (``touchdown.angle_of_attack``, ``touchdown.speed``; a grid: y, then x), with the
key's values as its coordinate; a one-at-a-time study has the dimension ``change`` (its labels,
``baseline`` first); a sampled design has the dimension ``sample`` with each sampled key a
coordinate along it. Every key coordinate carries the key's ``units``, ``long_name`` and
``symbol`` from the config schema (:func:`key_attrs`).

**Variables.** The batch outputs (:data:`~longjump_ocp.batch.OUTPUTS`, each with its ``units``),
``status`` (the status code, with CF ``flag_values`` / ``flag_meanings`` naming each code),
``method`` (which integration the numbers come from, flags likewise; -1 where unknown),
``plausible`` (1: a take-off within the config's plausibility limits) and, for a grid and a
one-at-a-time study, ``reason`` (one line per jump: how it ended and how it was integrated; a
design of up to 10^8 jumps keeps the codes only). With ``study.alpha_opt: [lo, hi]`` (a factorial or
sampled design) every jump also has ``alpha_opt`` [deg], ``distance_opt`` [m] and
``alpha_opt_at_edge``; a grid along alpha0 has its ridge along y (a scalar without y): ``alpha_opt``
[deg], ``distance_opt`` [m], ``alpha_opt_se`` [deg], ``alpha_opt_grid`` [deg] (the best grid angle)
and ``alpha_opt_at_grid_edge``.

**Attributes.** ``kind``, ``config`` (the resolved config with its ``study`` section, YAML: it
re-runs the study) and ``versions`` (JSON).
"""

from __future__ import annotations

import functools
import json
import sys
from collections import Counter

import numpy as np
import yaml

from ..batch import METHODS, OUTPUTS
from ..config import Config, from_dict, key_reference
from ..model import STATUS
from ..results import versions
from ..summary import SUMMARY_UNITS
from .alpha import ALPHA_OUTPUTS
from .design import Study, change_labels, parse_study

#: YAML's safe loader, in C where PyYAML has libyaml (the same documents, the same values: only its
#: scanner and parser are C; a Dataset's config is read twice per result, a tenth of a second in Python)
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: The grid ridge's variables along y: name -> (the entry of a ridge row, units, meaning).
RIDGE = {"alpha_opt": ("alpha_opt", "deg", "angle of attack of the longest jump, between grid angles"),
         "distance_opt": ("distance", "m", "distance at alpha_opt"),
         "alpha_opt_se": ("alpha_opt_se", "deg", "standard error of alpha_opt (NaN: no fit, the best "
                          "sampled angle)"),
         "alpha_opt_grid": ("grid_alpha", "deg", "the best grid angle"),
         "alpha_opt_at_grid_edge": ("at_grid_edge", "1", "1: the best grid angle is an end of the axis")}


def config_text(cfg: Config, study: Study) -> str:
    """The resolved config with its ``study`` section, as YAML (what a store and a Dataset hold)."""
    d = cfg.to_dict()
    d["study"] = study.to_dict()
    return yaml.safe_dump(d, sort_keys=False)


@functools.cache
def key_attrs(key: str) -> dict[str, str]:
    """A config key's coordinate attributes from the schema's documentation ``"symbol: meaning
    [unit] ..."``: ``units``, ``long_name`` and ``symbol`` (each where the documentation has it)."""
    doc = next((r.doc for r in key_reference(key) if r.key == key), "")
    symbol, colon, text = doc.partition(":")
    text = text if colon else doc
    attrs = {"symbol": symbol.strip()} if colon else {}
    before, bracket, rest = text.partition("[")
    unit, closed, after = rest.partition("]")
    if bracket and closed:  # the first [...] is the unit; the words around it the meaning
        attrs["units"] = unit.strip()
        text = f"{before.rstrip()} {after.strip()}"
    attrs["long_name"] = text.strip() or key
    return attrs


def _flags(names) -> dict:
    codes = sorted(names)
    return {"flag_values": [int(c) for c in codes], "flag_meanings": " ".join(str(names[c]) for c in codes)}


def variables(study: Study) -> dict[str, tuple[str, object]]:
    """The per-jump variables of a study's results: name -> (dtype, fill value of a store)."""
    out = {k: ("f8", np.nan) for k in OUTPUTS}
    out.update(status=("i2", -1), method=("i1", -1), plausible=("i1", -1))
    if study.kind in ("grid", "one_at_a_time"):
        out["reason"] = ("str", "")
    if study.alpha_opt is not None:
        out.update(alpha_opt=("f8", np.nan), distance_opt=("f8", np.nan), alpha_opt_at_edge=("i1", -1))
    return out


def coordinates(study: Study, points=None) -> tuple[tuple[str, ...], dict]:
    """The dimensions and coordinates of a study's Dataset (see the module docstring); ``points``:
    a sampled design's values (jumps, keys)."""
    if study.grid_axes:
        dims = study.keys
        coords = {a.key: (a.key, np.asarray(a.values, dtype=float), key_attrs(a.key))
                  for a in study.grid_axes}
    elif study.kind == "one_at_a_time":
        dims = ("change",)
        coords = {"change": ("change", change_labels(study), {"long_name": "the change of the base config"})}
    else:
        dims = ("sample",)
        pts = np.asarray(points)
        coords = {"sample": np.arange(study.samples, dtype=np.int32)}  # netCDF classic: 32-bit
        coords.update({k: ("sample", pts[:, j], key_attrs(k)) for j, k in enumerate(study.keys)})
    return dims, coords


class _DaskArrayTypes:
    """What xarray asks of its entry for dask (``xarray.namedarray.pycompat``), without importing
    ``dask.array`` (a second of imports, SciPy's FFT among them) before anything in the process has:
    no dask array can exist until then, so the type tuple is empty; once imported, it is dask's
    ``Array``. Any other question (the version, the module) imports dask as xarray itself would."""

    def __init__(self, duck_array_module):
        self._make, self._real = duck_array_module, None

    @property
    def type(self) -> tuple:
        array = sys.modules.get("dask.array")
        return (array.Array,) if array is not None else ()

    def __getattr__(self, name):
        if self._real is None:
            self._real = self._make("dask")
        return getattr(self._real, name)


def _dask_collection_test(is_dask_collection):
    """xarray's test for a dask collection, False without importing dask while nothing has: no
    dask collection can exist before ``dask`` is imported."""

    @functools.wraps(is_dask_collection)
    def test(x) -> bool:
        return "dask" in sys.modules and is_dask_collection(x)

    test.lazy_dask = True
    return test


def xarray_module():
    """``xarray``, told to look for dask arrays only once dask is imported (see
    ``_DaskArrayTypes``): otherwise every Variable xarray builds asks for dask's array type and
    imports dask and ``dask.array``, most of a small study's time. The answers are the same (nothing
    can be a dask array before dask is imported). An xarray without these private hooks is used as
    it is."""
    import xarray as xr
    from xarray.namedarray import pycompat
    from xarray.namedarray import utils as named_utils

    cache = getattr(pycompat, "_cached_duck_array_modules", None)
    if isinstance(cache, dict) and "dask" not in cache and hasattr(pycompat, "DuckArrayModule"):
        cache["dask"] = _DaskArrayTypes(pycompat.DuckArrayModule)
    test = getattr(named_utils, "is_dask_collection", None)
    if callable(test) and not getattr(test, "lazy_dask", False):
        named_utils.is_dask_collection = _dask_collection_test(test)
    return xr


def dataset(cfg: Config, study: Study, flat: dict, meta: dict | None = None, ridge: list | None = None):
    """The labelled Dataset of a study from its flat per-jump arrays (jump order: the C order of
    its shape); ``flat`` holds the :func:`variables` (``method`` may be absent: unknown) and, for a
    sampled design, ``points``; ``ridge``: a grid's alpha_opt per y value
    (:func:`~longjump_ocp.studies.alpha.grid_ridge`)."""
    xr = xarray_module()

    dims, coords = coordinates(study, flat.get("points"))
    shape = study.shape
    data = {k: (dims, np.asarray(flat[k], dtype=float).reshape(shape), {"units": SUMMARY_UNITS[k]})
            for k in OUTPUTS}
    data["status"] = (dims, np.asarray(flat["status"], dtype=np.int16).reshape(shape),
                      {"long_name": "how the jump ended", **_flags({c: s.value for c, s in STATUS.items()})})
    method = flat.get("method")
    method = np.full(shape, -1) if method is None else np.asarray(method)
    data["method"] = (dims, method.astype(np.int8).reshape(shape),
                      {"long_name": "which integration the numbers come from (-1: unknown)",
                       **_flags(dict(enumerate(METHODS)))})
    if flat.get("plausible") is not None:
        data["plausible"] = (dims, np.asarray(flat["plausible"], dtype=np.int8).reshape(shape),
                             {"long_name": "1: a take-off that keeps every limit of the config's "
                                           "plausibility section", **_flags({0: "no", 1: "yes"})})
    if flat.get("reason") is not None:
        reason = np.empty(int(np.prod(shape)), dtype=object)
        reason[:] = [str(r) for r in flat["reason"]]
        data["reason"] = (dims, reason.reshape(shape),
                          {"long_name": "how the jump ended and how it was integrated"})
    if study.alpha_opt is not None:
        lo, hi = study.alpha_opt
        what = {"alpha_opt": f"angle of attack of the longest jump in [{lo:g}, {hi:g}] deg",
                "distance_opt": "distance at alpha_opt",
                "alpha_opt_at_edge": "1: alpha_opt is an end of the bracket (the optimum may lie beyond)"}
        for k, text in what.items():
            dtype = np.int8 if k == "alpha_opt_at_edge" else float
            data[k] = (dims, np.asarray(flat[k], dtype=dtype).reshape(shape),
                       {"units": ALPHA_OUTPUTS[k], "long_name": text})
    if ridge:
        along = dims[:1] if study.y else ()
        for name, (entry, unit, text) in RIDGE.items():
            vals = np.array([e.get(entry, np.nan) for e in ridge], dtype=float)  # a folder saved before
            if name == "alpha_opt_at_grid_edge":  # the standard error was kept has none: NaN
                vals = np.nan_to_num(vals, nan=0).astype(np.int8)
            data[name] = (along, vals if study.y else vals[0], {"units": unit, "long_name": text})
    attrs = {"kind": study.kind, "config": config_text(cfg, study),
             "versions": json.dumps(meta if meta is not None else versions())}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def ridge_of(ds) -> list:
    """A grid Dataset's alpha_opt per y value as :attr:`StudyResult.alpha_opt` holds it (empty
    without a ridge)."""
    if "alpha_opt_grid" not in ds:
        return []
    cfg, study = from_dataset(ds)
    cols = {name: np.atleast_1d(ds[name].values) for name in RIDGE}
    return _entries(study, cols)


def ridge_entries(study: Study, ridge: list) -> list:
    """A grid's ridge as :func:`~longjump_ocp.studies.alpha.grid_ridge` gives it, as
    :attr:`StudyResult.alpha_opt` holds it: what :func:`ridge_of` reads back from its Dataset."""
    if not ridge:
        return []
    cols = {}
    for name, (entry, _, _) in RIDGE.items():
        vals = np.array([e.get(entry, np.nan) for e in ridge], dtype=float)
        cols[name] = np.nan_to_num(vals, nan=0).astype(np.int8) if name == "alpha_opt_at_grid_edge" else vals
    return _entries(study, cols)


def _entries(study: Study, cols: dict) -> list:
    ys = study.y.values if study.y else (None,)
    out = []
    for j, y in enumerate(ys):
        entry = {"y": y, **{RIDGE[name][0]: float(cols[name][j]) for name in RIDGE}}
        if np.isnan(entry["grid_alpha"]):  # no take-off along this row: no best grid cell
            del entry["at_grid_edge"]
        else:
            entry["at_grid_edge"] = bool(entry["at_grid_edge"])
        out.append(entry)
    return out


def status_names(ds) -> np.ndarray:
    """The status of every jump of a Dataset as names (an object array in the Dataset's shape)."""
    names = dict(zip(ds.status.attrs["flag_values"], ds.status.attrs["flag_meanings"].split(), strict=True))
    lookup = np.vectorize(lambda c: names[int(c)], otypes=[object])
    return lookup(ds.status.values)


def from_dataset(ds) -> tuple[Config, Study]:
    """The config and study a Dataset (or a store) was made by, from its ``config`` attribute."""
    d = yaml.load(ds.attrs["config"], Loader=_SAFE_LOADER)
    study = parse_study(d.pop("study"))
    return from_dict(d), study


def counts(status, method, dist, plausible) -> dict:
    """The :func:`summary` counts of a study's status, method, distance and plausible arrays."""
    names = Counter(STATUS[int(c)].value if int(c) in STATUS else "not computed" for c in np.ravel(status))
    methods = Counter(METHODS[int(m)] if 0 <= int(m) < len(METHODS) else "not computed"
                      for m in np.ravel(method))
    finite = np.isfinite(dist)
    return {"jumps": int(np.size(dist)), "takeoffs": int(finite.sum()), "status_counts": dict(names),
            "method_counts": dict(methods),
            "distance_max": float(np.nanmax(dist)) if finite.any() else None,
            "plausible": int(np.sum(np.ravel(plausible) == 1)),
            "distance_max_plausible": (float(np.max(np.ravel(dist)[np.ravel(plausible) == 1]))
                                       if np.any(np.ravel(plausible) == 1) else None)}


def alpha_summary(alpha, dist, edge) -> dict:
    """alpha_opt over a design's jumps: how many have one (a take-off in the bracket), its mean, sd,
    5th and 95th percentiles [deg], how many lie at an end of the bracket, the longest distance_opt."""
    alpha, dist = np.ravel(alpha), np.ravel(dist)
    ok = np.isfinite(alpha)
    doc: dict = {"found": int(ok.sum()), "at_edge": int((np.ravel(edge) == 1).sum())}
    if ok.any():
        a = alpha[ok]
        doc.update(mean=float(a.mean()), sd=float(a.std(ddof=1)) if a.size > 1 else 0.0,
                   p05=float(np.percentile(a, 5)), p95=float(np.percentile(a, 95)),
                   distance_opt_max=float(np.nanmax(dist)))
    return doc


def summary(ds) -> dict:
    """Counts of a Dataset's jumps: by status name and by integration method, the take-offs, the
    plausible ones (within the config's plausibility limits), the longest distance [m] and the
    longest plausible one (None without one); with alpha_opt per jump, its summary (found, mean,
    sd, p05, p95, at_edge, distance_opt_max)."""
    doc = counts(ds.status.values, ds.method.values, ds.distance.values, ds.plausible.values)
    if "alpha_opt_at_edge" in ds:
        doc["alpha_opt"] = alpha_summary(*(ds[k].values for k in ALPHA_OUTPUTS))
    return doc
