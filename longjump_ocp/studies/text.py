"""A study's result on the terminal, as ``longjump-ocp sweep`` prints it: a grid's or a
one-at-a-time study's (:func:`study_lines`, of a :class:`~longjump_ocp.studies.StudyResult`'s JSON
document) and a factorial or sampled design's (:func:`design_lines`, of its summary), each line
rounded for reading; the numbers themselves are in the result folder and in ``--json``."""

from __future__ import annotations


def _num(value, fmt: str, unit: str = "") -> str:
    """``value`` formatted, or ``-`` where there is none (no take-off)."""
    return "-" if value is None else f"{value:{fmt}}{unit}"


def method_lines(counts: dict, step: float) -> list[str]:
    """How many cells each integration settled, when any cell needed more than the batch step
    ``step`` [s] (none otherwise)."""
    if not set(counts) - {"batch"}:
        return []
    text = ", ".join(f"{name} {n}" for name, n in counts.items())
    return [f"  cells by integration: {text} (a finer step or IDAS where the {1e3 * step:g} ms "
            f"step lost control of its error)"]


def table_lines(study, doc: dict) -> list[str]:
    """The α_opt per y value, the 1-D grid, or the one-at-a-time changes (``doc``: the result's
    ``StudyResult.to_json_dict()``)."""
    out = []
    if doc["alpha_opt"]:
        y_key = study.y.key if study.y else "-"
        out.append(f"  {y_key:<28} alpha_opt [deg]  distance [m]")
        for e in doc["alpha_opt"]:
            y = "-" if e["y"] is None else f"{e['y']:.4g}"
            out.append(f"  {y:<28} {_num(e['alpha_opt'], '.2f'):>14}  {_num(e['distance'], '.3f'):>12}")
    if study.kind == "grid" and study.y is None:
        r = doc["results"]
        out.append(f"  {study.x.key:<28} distance [m]  take-off angle [deg]  energy ratio")
        for i, xv in enumerate(study.x.values):
            cells = [_num(r[k][i], ".4f") for k in ("distance", "takeoff_angle_deg", "energy_ratio")]
            out.append(f"  {xv:<28.4g} {cells[0]:>12}  {cells[1]:>20}  {cells[2]:>12}")
    if study.kind == "one_at_a_time":
        d = doc["results"]["distance"]
        for label, v in zip(doc["changes"], d, strict=True):
            change = "-" if v is None or d[0] is None else f"{100 * (v / d[0] - 1):+.1f} %"
            out.append(f"  {label:<40} {_num(v, '.3f', ' m'):>10}  {change}")
    return out


def study_lines(res, doc: dict | None = None, table: bool = True) -> list[str]:
    """A grid's or a one-at-a-time study's result ``res`` (a StudyResult; ``doc``: its
    ``to_json_dict()`` if already made): what was varied, the table when ``table``, the cells
    without take-off by reason, those outside the plausibility limits, and the integrations."""
    study = res.study
    doc = res.to_json_dict() if doc is None else doc
    axes = ", ".join(f"{n} = {a['key']} ({len(a['values'])} values)" for n, a in doc["axes"].items())
    out = [f"{study.kind} study: {axes or len(doc['changes'])} "]
    if table:
        out += table_lines(study, doc)
    if doc["no_takeoff_reasons"]:
        counts = ", ".join(f"{status} {n}" for status, n in doc["no_takeoff_reasons"].items())
        out.append(f"  cells without take-off: {counts}")
    implausible, took = res.implausible_count()
    if implausible:
        out.append(f"  cells outside the plausibility limits: {implausible} of {took} take-offs "
                   "(shaded in the figures; the alpha_opt ridge runs through the plausible cells)")
    return out + method_lines(doc["method_counts"], res.config.batch.step)


def design_lines(study, doc: dict, step: float) -> list[str]:
    """A factorial or sampled design's summary ``doc`` (:func:`~longjump_ocp.studies.summary` or
    :func:`~longjump_ocp.studies.store_summary`): its size, take-offs, plausible ones, statuses,
    α_opt where it was searched, and the integrations (``step``: the batch step [s])."""
    size = (f"{' x '.join(map(str, study.shape))} = {study.jumps} jumps" if study.kind == "factorial"
            else f"{study.jumps} samples")
    out = [f"{study.kind} study: {size} over {', '.join(study.keys)}"]
    best = doc["distance_max"]
    out.append(f"  take-offs: {doc['takeoffs']} of {doc['jumps']}"
               + ("" if best is None else f", longest distance {best:.3f} m"))
    best_ok = doc["distance_max_plausible"]
    out.append(f"  plausible (within the plausibility limits): {doc['plausible']} of {doc['takeoffs']} "
               "take-offs" + ("" if best_ok is None else f", longest {best_ok:.3f} m"))
    out.append("  statuses: " + ", ".join(f"{k} {n}" for k, n in doc["status_counts"].items()))
    if "alpha_opt" in doc:
        a = doc["alpha_opt"]
        lo, hi = study.alpha_opt
        out.append(f"  alpha_opt in [{lo:g}, {hi:g}] deg found for {a['found']} of {doc['jumps']}"
                   + ("" if "mean" not in a else f": mean {a['mean']:.2f} deg, sd {a['sd']:.2f}, 5-95 % "
                      f"{a['p05']:.2f}-{a['p95']:.2f}, longest {a['distance_opt_max']:.3f} m")
                   + (f"; {a['at_edge']} at an end of the bracket (widen it)" if a["at_edge"] else ""))
    return out + method_lines(doc["method_counts"], step)


__all__ = ["design_lines", "method_lines", "study_lines", "table_lines"]
