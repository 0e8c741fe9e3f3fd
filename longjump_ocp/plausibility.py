"""The physiological domain: whether a jump is one a human leg could make.

A verified number can still be wrong as science: the model is a point mass on a massless leg
with one knee extensor and no force-length relation, so some of its optima are jumps no athlete
could make (a leg folded to 48 deg, a tendon stretched by 10 %, a muscle force 2.6 times what the
fibres can hold). The ``plausibility`` config section names the limits of the domain where the
model is a fair description of a human take-off; every result carries a verdict per limit.

The limits (defaults and their sources in ``docs/model.md``) bound the extremes of a jump:

- the path measures of the model (``Model.measure_expr``, :data:`~longjump_ocp.model.MEASURES`):
  the smallest knee angle, the largest fibre and tendon strains, the largest muscle-tendon force
  over the fibres' maximal eccentric force N_ECC F_max, the largest ground reaction force in body
  weights; one expression each, evaluated on the IDAS series (:func:`series_extremes`), tracked
  by the batch kernel at its step ends, and bounded at the collocation points of an optimum;
- the contact time;
- and, as a flag that does not make a jump implausible, a distance beyond the human record.

A limit set to null is off; a limit whose quantity the model does not have (the spring-mass
model has no knee) is not checked. The verdict, in JSON::

    {"plausible": true, "limits": {"knee_angle": {"value": 125.4, "limit": 90.0, "ok": true}, ...},
     "flags": {"record_distance": {"value": 6.19, "limit": 8.95, "ok": true}}}
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Config
from .model import MEASURES, ModelStructure, build_model


@dataclass(frozen=True)
class Limit:
    """One limit of the ``plausibility`` section: the quantity it bounds and how."""

    sense: int  #: +1: the value must not exceed the limit; -1: it must not fall below it
    unit: str
    what: str  #: the quantity, for the text


#: Every limit: the path measures (:data:`~longjump_ocp.model.MEASURES`, same names) and the contact time.
LIMITS: dict[str, Limit] = {
    "knee_angle": Limit(-1, "deg", "smallest knee angle"),
    "fibre_strain": Limit(1, "", "largest fibre strain"),
    "tendon_strain": Limit(1, "", "largest tendon strain"),
    "mtc_force": Limit(1, "N_ECC F_max", "largest muscle-tendon force"),
    "grf": Limit(1, "m g", "largest ground reaction force"),
    "ankle_angle": Limit(-1, "deg", "smallest ankle angle"),
    "achilles_strain": Limit(1, "", "largest Achilles tendon strain"),
    "contact_time": Limit(1, "s", "contact time"),
}
#: Flags: reported beside the limits, but a jump beyond one is not implausible.
FLAGS: dict[str, Limit] = {"record_distance": Limit(1, "m", "distance, against the human record")}
#: The jump quantity each limit or flag compares (a measure's name, or a summary entry).
QUANTITY = {**{k: k for k in MEASURES}, "contact_time": "contact_time", "record_distance": "distance"}
assert set(MEASURES) | {"contact_time"} == set(LIMITS)


#: A value within this fraction of its limit keeps it: an optimum that the limit constrains sits
#: on it at the collocation points, and its IDAS re-simulation between them by ~1e-4 beyond.
VERDICT_RTOL = 1e-3


def keeps(value, limit: float, sense: int):
    """Whether ``value`` (a number or an array; NaN keeps it) keeps ``limit`` to :data:`VERDICT_RTOL`:
    at most it for ``sense`` +1, at least it for -1."""
    v, slack = np.asarray(value, dtype=float), VERDICT_RTOL * abs(limit)
    with np.errstate(invalid="ignore"):
        return ~((v > limit + slack) if sense > 0 else (v < limit - slack))


def _entry(value, limit: float, sense: int) -> dict:
    return {"value": float(value), "limit": float(limit), "ok": bool(keeps(value, limit, sense))}


def verdict(cfg: Config, values: dict) -> dict:
    """The verdict on one jump whose extremes are ``values`` (quantity name -> number or None:
    the measures' extremes, ``contact_time`` [s], ``distance`` [m]), against ``cfg``'s limits.

    A limit that is off (null) or whose quantity is None or NaN (the model has no such quantity,
    or the jump did not take off) is left out; ``plausible`` is True when every limit left in is
    kept."""
    section = cfg.plausibility
    out: dict = {"plausible": True, "limits": {}, "flags": {}}
    for group, table in (("limits", LIMITS), ("flags", FLAGS)):
        for name, lim in table.items():
            limit, value = getattr(section, name), values.get(QUANTITY[name])
            if limit is None or value is None or not np.isfinite(value):
                continue
            out[group][name] = _entry(value, limit, lim.sense)
    out["plausible"] = all(e["ok"] for e in out["limits"].values())
    return out


def series_extremes(model, series: dict, p) -> dict:
    """The extremes of ``model``'s measures along a simulated contact ``series`` (its states and
    algebraic unknowns by name, every sample), at parameter vector ``p``."""
    names = model.measure_names
    if not names:
        return {}
    X = np.array([series[k] for k in model.state_names], dtype=float)
    Z = (np.array([series[k] for k in model.algebraic_names], dtype=float) if model.nz
         else np.zeros((0, X.shape[1])))
    values = np.asarray(model.measures.map(X.shape[1])(X, Z, np.repeat(np.asarray(p, float)[:, None],
                                                                        X.shape[1], axis=1)))
    return {k: MEASURES[k].sense * float(np.max(values[i])) for i, k in enumerate(names)}


def simulation_values(res) -> dict:
    """The quantities of :func:`verdict` of a simulated jump ``res`` (a
    :class:`~longjump_ocp.results.SimulationResult`): its measures' extremes along the series, its
    contact time and distance (None without a take-off)."""
    model = build_model(ModelStructure.from_config(res.config))
    values = series_extremes(model, res.series, res.config.vector())
    s = res.summary
    return {**values, "contact_time": s.get("contact_time"), "distance": s.get("distance")}


def batch_values(out: dict) -> dict:
    """The quantities of :func:`verdict` for every jump of a batch-kernel result ``out``
    (:meth:`~longjump_ocp.batch.BatchEngine.run`): arrays by quantity name."""
    vals = {k[len("extreme_"):]: out[k] for k in out if k.startswith("extreme_")}
    return {**vals, "contact_time": out["contact_time"], "distance": out["distance"]}


def mask(cfg: Config, values: dict, n: int) -> tuple[np.ndarray, dict]:
    """For ``n`` jumps whose quantities are ``values`` (arrays by name, as :func:`batch_values`):
    (plausible: bool array, {limit name: bool array of the jumps that keep it}). A jump without a
    value for a limit (NaN: no take-off) keeps it; it has no distance to judge."""
    section, ok = cfg.plausibility, {}
    for name, lim in LIMITS.items():
        limit, value = getattr(section, name), values.get(QUANTITY[name])
        if limit is None or value is None:
            continue
        ok[name] = keeps(value, limit, lim.sense)
    plausible = np.ones(n, dtype=bool)
    for keep in ok.values():
        plausible &= keep
    return plausible, ok


def jump_mask(cfg: Config, out: dict) -> np.ndarray:
    """Per jump of a batch-kernel result ``out``: 1 for a take-off that keeps every limit of
    ``cfg``, 0 otherwise (a jump without a take-off is no plausible jump), as int8."""
    took = np.isfinite(out["distance"])
    return (took & mask(cfg, batch_values(out), took.size)[0]).astype(np.int8)


def violations(v: dict) -> list[str]:
    """One phrase per broken limit of verdict ``v``: "knee angle 48.3 deg < 90 deg"."""
    out = []
    for name, e in v["limits"].items():
        if not e["ok"]:
            lim = LIMITS[name]
            op = ">" if lim.sense > 0 else "<"
            out.append(f"{lim.what} {e['value']:.4g} {op} {e['limit']:g} {lim.unit}".rstrip())
    return out


def merged(verdicts: list[dict]) -> dict:
    """One verdict over several (each scenario's of one design): plausible when every one is; each
    limit's and flag's entry from the first verdict that breaks it, else from the first that has it."""
    out: dict = {"plausible": all(v["plausible"] for v in verdicts), "limits": {}, "flags": {}}
    for group in ("limits", "flags"):
        for name in dict.fromkeys(n for v in verdicts for n in v.get(group, {})):
            entries = [v[group][name] for v in verdicts if name in v.get(group, {})]
            out[group][name] = next((x for x in entries if not x["ok"]), entries[0])
    return out


def text_lines(v: dict) -> list[str]:
    """The verdict as lines of the text output."""
    broken = violations(v)
    line = ("plausible: every physiological limit kept (plausibility section)" if not broken else
            "NOT PLAUSIBLE: " + "; ".join(broken) + " (plausibility section; sources in docs/model.md)")
    lines = [line]
    for name, e in v["flags"].items():
        if not e["ok"]:
            lines.append(f"flag: {FLAGS[name].what}: {e['value']:.3f} m > {e['limit']:g} m")
    return lines

