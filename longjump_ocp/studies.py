"""The paper's parameter studies, run on the batch engine: grids over alpha0 and a second key, the
optimal angle of attack along alpha0, and one-at-a-time changes.

A study config is a model config (every section of MODEL.md, applied to every jump) plus a
``study`` section::

    study:
      kind: grid                    # or one_at_a_time
      x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 100}
      y: {key: touchdown.speed, values: [3, 4, 5]}       # optional second axis
      # one_at_a_time:  changes: [{key: muscle.mass, factor: 0.5},
      #                            {key: muscle.eccentric_enhancement, value: 1.4}]

An axis is ``{key, start, stop, num}`` (evenly spaced, ends included) or ``{key, values: [...]}``;
its key is any numeric model key. Results hold, per cell, distance [m], flight_distance [m], x_E [m],
takeoff_angle_deg, energy_ratio [-] and contact_time [s]; cells without a take-off are NaN and
their status says why. Every number is under error control (:func:`longjump_ocp.batch.run_checked`):
``method`` tells per cell whether it came from the batch kernel at its step, a refined step or IDAS,
and ``reasons`` gives one line per cell. Along alpha0 (the x axis) the optimum is refined between
grid points by a golden-section search on the batch engine, not read off the grid; a cell that is
not a long jump is never the optimum.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .batch import METHODS, OUTPUTS, STATUS, TAKEOFF_CODES, run_checked
from .config import PARAM_KEYS, Config, ConfigError, from_dict, load_with_section, parse_number
from .results import versions

ALPHA = "touchdown.angle_of_attack"
GOLDEN_ITERATIONS = 18  # golden-section steps: the bracket shrinks to 0.618^18 ~ 2e-4 of two cells


# --------------------------------------------------------------------------- study description

@dataclass(frozen=True)
class Axis:
    """One swept config key and its values (config units)."""

    key: str
    values: tuple[float, ...]

    def __post_init__(self):
        object.__setattr__(self, "values", tuple(float(v) for v in self.values))  # plain floats: YAML

    def to_dict(self) -> dict:
        return {"key": self.key, "values": list(self.values)}


@dataclass(frozen=True)
class Change:
    """One one-at-a-time change: ``key`` multiplied by ``factor`` or set to ``value``."""

    key: str
    factor: float | None = None
    value: float | None = None

    def apply(self, base: float) -> float:
        return base * self.factor if self.factor is not None else float(self.value)

    def label(self) -> str:
        return f"{self.key} x{self.factor:g}" if self.factor is not None else f"{self.key} = {self.value:g}"

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"key": self.key}
        d.update({"factor": self.factor} if self.factor is not None else {"value": self.value})
        return d


@dataclass(frozen=True)
class Study:
    kind: str = "grid"
    x: Axis | None = None
    y: Axis | None = None
    changes: tuple[Change, ...] = ()

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"kind": self.kind}
        if self.x:
            d["x"] = self.x.to_dict()
        if self.y:
            d["y"] = self.y.to_dict()
        if self.changes:
            d["changes"] = [c.to_dict() for c in self.changes]
        return d


def _key(where: str, key) -> str:
    if key not in PARAM_KEYS:
        raise ConfigError(f"{where} = {key!r}: must be a numeric model key, one of {', '.join(PARAM_KEYS)}")
    return key


def _axis(name: str, spec) -> Axis:
    where = f"study.{name}"
    if not isinstance(spec, dict):
        raise ConfigError(f"{where} = {spec!r}: must be {{key, start, stop, num}} or {{key, values}}")
    unknown = set(spec) - {"key", "start", "stop", "num", "values"}
    if unknown:
        raise ConfigError(f"{where}.{sorted(unknown)[0]}: unknown axis entry; "
                          "allowed: key, start, stop, num, values")
    key = _key(f"{where}.key", spec.get("key"))
    if "values" in spec:
        vals = spec["values"]
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"{where}.values = {vals!r}: must be a non-empty list of numbers")
        values = tuple(parse_number(f"{where}.values", v) for v in vals)
    else:
        missing = [k for k in ("start", "stop", "num") if k not in spec]
        if missing:
            raise ConfigError(f"{where}: missing {missing[0]!r}; give start, stop and num, or values")
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ConfigError(f"{where}.num = {num!r}: must be an integer >= 1")
        start = parse_number(f"{where}.start", spec["start"])
        stop = parse_number(f"{where}.stop", spec["stop"])
        values = tuple(float(v) for v in np.linspace(start, stop, num))
    return Axis(key, values)


def _change(i: int, spec) -> Change:
    where = f"study.changes[{i}]"
    if not isinstance(spec, dict) or "key" not in spec or ("factor" in spec) == ("value" in spec):
        raise ConfigError(f"{where} = {spec!r}: must be {{key, factor}} or {{key, value}}")
    key = _key(f"{where}.key", spec["key"])
    if "factor" in spec:
        return Change(key, factor=parse_number(f"{where}.factor", spec["factor"]))
    return Change(key, value=parse_number(f"{where}.value", spec["value"]))


def parse_study(data) -> Study:
    """Validate the ``study`` section (one-line :class:`ConfigError` on bad input)."""
    if not isinstance(data, dict):
        raise ConfigError(f"study = {data!r}: must be a mapping with kind, x (and y) or changes")
    unknown = set(data) - {"kind", "x", "y", "changes"}
    if unknown:
        raise ConfigError(f"study.{sorted(unknown)[0]}: unknown study entry; allowed: kind, x, y, changes")
    kind = data.get("kind", "grid")
    if kind == "grid":
        if "x" not in data:
            raise ConfigError("study.x: missing; a grid study needs an x axis (and optionally y)")
        return Study("grid", _axis("x", data["x"]), _axis("y", data["y"]) if "y" in data else None)
    if kind == "one_at_a_time":
        changes = data.get("changes")
        if not isinstance(changes, list) or not changes:
            raise ConfigError(f"study.changes = {changes!r}: must be a non-empty list of "
                              "{key, factor} or {key, value}")
        return Study("one_at_a_time", changes=tuple(_change(i, c) for i, c in enumerate(changes)))
    raise ConfigError(f"study.kind = {kind!r}: must be grid or one_at_a_time")


def load_study(path: str | Path, overrides: list[str] | None = None) -> tuple[Config, Study]:
    """Read a study config: the model config (with ``--set`` overrides) and its ``study`` section."""
    cfg, section = load_with_section(path, "study", "configs/fig5.yaml", overrides)
    return cfg, parse_study(section)


# --------------------------------------------------------------------------- running

def _vectors(cfg: Config, changes: list[dict]) -> np.ndarray:
    """Parameter vectors (columns) of ``cfg`` with each change applied.

    Each distinct (key, value) is validated once against ``cfg`` (one-line ConfigError naming it);
    the vectors are then assembled directly: validating 10^4 full configs would cost more than
    running their jumps.
    """
    seen = set()
    for ch in changes:
        for item in ch.items():
            if item not in seen:
                cfg.replace(**dict([item]))
                seen.add(item)
    P = np.tile(np.asarray(cfg.vector(), dtype=float)[:, None], (1, len(changes)))
    for j, ch in enumerate(changes):
        for key, value in ch.items():
            P[PARAM_KEYS.index(key), j] = value
    return P


def _run(cfg: Config, P: np.ndarray, progress=None) -> dict:
    """The jumps of ``P`` with every number under error control (:func:`~longjump_ocp.batch.run_checked`)."""
    return run_checked(cfg, P, progress)


def _golden_alpha(cfg: Config, base_cols: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """Golden-section maximisation of the distance over alpha0 in [lo, hi], one search per column
    of ``base_cols``, all searches advanced together on the batch engine."""
    ia = PARAM_KEYS.index(ALPHA)
    invphi = (math.sqrt(5) - 1) / 2
    a, b = lo.astype(float).copy(), hi.astype(float).copy()

    def dist(alpha):
        P = base_cols.copy()
        P[ia] = alpha
        d = _run(cfg, P)["distance"]
        return np.where(np.isnan(d), -np.inf, d)

    c, d = b - invphi * (b - a), a + invphi * (b - a)
    fc, fd = dist(c), dist(d)
    for _ in range(GOLDEN_ITERATIONS):
        left = fc >= fd  # the maximum lies in [a, d]: drop (d, b]; else drop [a, c)
        a, b = np.where(left, a, c), np.where(left, d, b)
        # the surviving interior point is reused, one new evaluation per search and iteration
        c_new = np.where(left, b - invphi * (b - a), d)
        d_new = np.where(left, c, a + invphi * (b - a))
        f_new = dist(np.where(left, c_new, d_new))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = c_new, d_new
    alpha = 0.5 * (a + b)
    return alpha, dist(alpha)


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

    def to_json_dict(self) -> dict:
        def clean(a):
            return _nan_to_none(np.asarray(a, dtype=float).tolist())

        d = {"kind": self.study.kind,
             "axes": {n: ax.to_dict() for n, ax in (("x", self.study.x), ("y", self.study.y)) if ax},
             "results": {k: clean(v) for k, v in self.results.items()},
             "status": np.asarray(self.status).tolist(),
             "status_names": STATUS, "no_takeoff_reasons": self.reason_counts(),
             "method_counts": self.method_counts(),
             "alpha_opt": _nan_to_none(self.alpha_opt)}
        if self.study.kind == "one_at_a_time":
            d["changes"] = ["baseline"] + [c.label() for c in self.study.changes]
        return d

    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        doc = self.to_json_dict()
        doc.update({"config": self.config.to_dict(), "study": self.study.to_dict(), "versions": self.meta})
        (folder / "study.json").write_text(json.dumps(doc, indent=2))
        np.savez(folder / "study.npz", status=self.status, **self.results)
        cfg = self.config.to_dict()
        cfg["study"] = self.study.to_dict()
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> StudyResult:
        folder = Path(folder)
        doc = json.loads((folder / "study.json").read_text())
        with np.load(folder / "study.npz") as z:
            arrays = {k: z[k] for k in z.files}
        status = arrays.pop("status")
        return cls(config=from_dict(doc["config"]), study=parse_study(doc["study"]), results=arrays,
                   status=status, alpha_opt=_none_to_nan(doc["alpha_opt"]), meta=doc.get("versions", {}))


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


def run_study(cfg: Config, study: Study, progress=None) -> StudyResult:
    """Run a study on the batch engine (see the module docstring)."""
    if study.kind == "one_at_a_time":
        changes = [{}] + [{c.key: c.apply(cfg.get(c.key))} for c in study.changes]
        out = _run(cfg, _vectors(cfg, changes), progress)
        return StudyResult(cfg, study, {k: out[k] for k in OUTPUTS}, out["status"],
                           method=out["method"], reasons=out["reason"])

    xs = study.x.values
    ys = study.y.values if study.y else (None,)
    changes = []
    for yv in ys:
        for xv in xs:
            ch = {study.x.key: xv}
            if study.y:
                ch[study.y.key] = yv
            changes.append(ch)
    P = _vectors(cfg, changes)
    out = _run(cfg, P, progress)
    shape = (len(ys), len(xs)) if study.y else (len(xs),)
    results = {k: out[k].reshape(shape) for k in OUTPUTS}
    status = out["status"].reshape(shape)
    alpha_opt = _alpha_opt(cfg, study, P, results["distance"]) if study.x.key == ALPHA else []
    reasons = np.array(out["reason"], dtype=object).reshape(shape).tolist()
    return StudyResult(cfg, study, results, status, alpha_opt, method=out["method"].reshape(shape),
                       reasons=reasons)


def _alpha_opt(cfg: Config, study: Study, P: np.ndarray, dist: np.ndarray) -> list:
    """Best alpha0 per y value: the best grid cell, refined by golden section between its neighbours."""
    xs = np.asarray(study.x.values)
    D = np.atleast_2d(dist)
    ny, nx = D.shape
    rows, lo, hi, cols = [], [], [], []
    for j in range(ny):
        if np.all(np.isnan(D[j])):
            rows.append(None)
            continue
        i = int(np.nanargmax(D[j]))
        rows.append(i)
        lo.append(xs[max(i - 1, 0)])
        hi.append(xs[min(i + 1, nx - 1)])
        cols.append(P[:, j * nx + i])
    out = []
    if cols:
        alpha, best = _golden_alpha(cfg, np.array(cols).T, np.array(lo), np.array(hi))
    k = 0
    yvals = study.y.values if study.y else (None,)
    for j, i in enumerate(rows):
        entry = {"y": yvals[j]}
        if i is None:
            entry.update(alpha_opt=float("nan"), distance=float("nan"), grid_alpha=float("nan"))
        else:
            refined = float(best[k]) >= float(D[j, i])
            entry.update(alpha_opt=float(alpha[k]) if refined else float(xs[i]),
                         distance=float(best[k]) if refined else float(D[j, i]),
                         grid_alpha=float(xs[i]), at_grid_edge=i in (0, nx - 1))
            k += 1
        out.append(entry)
    return out
