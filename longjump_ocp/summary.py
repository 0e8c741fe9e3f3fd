"""The summary of one take-off's trajectory: the numbers simulate reports for a jump.

:func:`summarize` turns a trajectory's series (sampled, see :data:`longjump_ocp.model.UNITS`) into
the summary entries of :data:`SUMMARY_UNITS`: the take-off measures (distance, take-off velocity
and angle, energies), the extrema of the forces and strains, the contact time, the work of each
element and the ends of the fibres' shortening and lengthening phases. The simulation
(:mod:`longjump_ocp.simulate`) locates the extrema between its samples and passes them in
(``refined``); a result folder's loader recomputes the summary from the stored series to check it
(:func:`longjump_ocp.results.derived_problem`).
"""

from __future__ import annotations

import math

import numpy as np

from .model import PEAK_KNEE_LIMIT, Status, takeoff_quantities

#: Summary entries and their units (documented in the README).
SUMMARY_UNITS = {
    "distance": "m", "flight_distance": "m", "x_E": "m", "y_E": "m", "takeoff_vx": "m/s",
    "takeoff_vy": "m/s", "takeoff_speed": "m/s", "takeoff_angle_deg": "deg", "energy_touchdown": "J",
    "energy_takeoff": "J", "energy_ratio": "-", "energy_lost": "J", "peak_grf": "N",
    "peak_grf_time": "s", "peak_mtc_force": "N", "peak_mtc_force_time": "s", "contact_time": "s",
    "work_CE": "J", "work_SE": "J", "work_PE": "J", "work_MTC": "J", "min_knee_angle": "deg",
    "max_tendon_strain": "-", "max_fibre_strain": "-", "fibre_shortening_until": "s",
    "fibre_lengthening_until": "s", "peak_ankle_force": "N", "min_ankle_angle": "deg",
    "max_achilles_strain": "-", "work_CE_A": "J", "exact_distance": "m", "smoothing_error": "m",
}

#: The series each model-specific summary entry is computed from: a model without that output
#: (the spring-mass model has no tendon, knee or fibres) has no such entry (None, not shown).
SUMMARY_SOURCES = {
    "peak_grf": "F_G", "peak_grf_time": "F_G", "peak_mtc_force": "F_MTC", "peak_mtc_force_time": "F_MTC",
    "min_knee_angle": "knee_angle", "max_tendon_strain": "eps_SE", "max_fibre_strain": "eps_CE",
    "fibre_shortening_until": "v_CE", "fibre_lengthening_until": "v_CE", "work_CE": "W_CE",
    "work_SE": "W_SE", "work_PE": "W_PE", "work_MTC": "W_SE", "peak_ankle_force": "F_SE_A",
    "min_ankle_angle": "ankle_angle", "max_achilles_strain": "eps_SE_A", "work_CE_A": "W_CE_A",
}


def summary_keys(series_names) -> tuple[str, ...]:
    """The summary entries (:data:`SUMMARY_UNITS`) that mean something for a model whose series
    (states, algebraic unknowns, outputs, quadratures) are ``series_names``."""
    names = set(series_names)
    return tuple(k for k in SUMMARY_UNITS if SUMMARY_SOURCES.get(k, "t") in names | {"t"})


#: Knee angle [deg] beyond which F_G samples are left out of ``peak_grf`` at knee-extension endings
#: (the two-segment model's own limit, also that of its ``grf`` plausibility measure).
KNEE_PEAK_LIMIT = PEAK_KNEE_LIMIT

#: The extrema of the summary: summary key -> (series, +1 for a maximum / -1 for a minimum, summary
#: key of its instant or None).
EXTREMA = {
    "peak_grf": ("F_G", 1, "peak_grf_time"), "peak_mtc_force": ("F_MTC", 1, "peak_mtc_force_time"),
    "min_knee_angle": ("knee_angle", -1, None), "max_tendon_strain": ("eps_SE", 1, None),
    "max_fibre_strain": ("eps_CE", 1, None),
    # the ankle extensor of the leg with a foot
    "peak_ankle_force": ("F_SE_A", 1, None), "min_ankle_angle": ("ankle_angle", -1, None),
    "max_achilles_strain": ("eps_SE_A", 1, None),
}


def extremum_score(series: dict, key: str, ending: str | None) -> np.ndarray:
    """Per sample, the value whose largest entry gives summary extremum ``key`` (see :data:`EXTREMA`):
    the series times its sense, ``-inf`` where a sample does not count.

    At knee-extension endings F_G = r F_SE / d with d -> 0 as the knee straightens: an integrable
    spike in the last instants (the impulse stays finite). ``peak_grf`` then leaves out the samples
    with the knee beyond :data:`KNEE_PEAK_LIMIT` (d < l cos 89 deg ~ 1 cm, where r/d > 4 and the
    spike begins); stripping only the final monotone rise failed where F_G rises throughout."""
    name, sense, _ = EXTREMA[key]
    score = sense * np.asarray(series[name], dtype=float)
    if key == "peak_grf" and ending == "knee_extension":
        keep = np.asarray(series["knee_angle"]) <= KNEE_PEAK_LIMIT
        if np.any(keep):
            score = np.where(keep, score, -np.inf)
        elif len(score) > 1:
            score = score.copy()
            score[-1] = -np.inf  # never the final instant, where d = 0
    return score


def phase_end_indices(v: np.ndarray) -> tuple[int | None, int | None]:
    """Sample indices i, j where the first fibre shortening phase (v_CE <= 0) and the following
    lengthening phase (v_CE > 0) end: v[i] > 0 is the first lengthening sample, v[j] <= 0 the first
    shortening sample after it (None where a phase does not end)."""
    short = np.nonzero(v > 0)[0]
    if len(short) == 0:
        return None, None
    i = int(short[0])
    back = np.nonzero(v[i:] <= 0)[0]
    return i, (i + int(back[0]) if len(back) else None)


def _phase_ends(t: np.ndarray, v: np.ndarray) -> tuple[float | None, float | None]:
    """End of the first shortening phase and of the following lengthening phase of the fibres [s],
    by linear interpolation between the samples around the sign change of v_CE."""
    i, j = phase_end_indices(v)
    if i is None:
        return None, None
    t_short = float(np.interp(0.0, [v[i - 1], v[i]], [t[i - 1], t[i]])) if i > 0 else float(t[0])
    if j is None:
        return t_short, None
    return t_short, float(np.interp(0.0, [v[j], v[j - 1]], [t[j], t[j - 1]]))


def summarize(series: dict, p, status: str, ending: str | None, reason: str,
              refined: dict | None = None) -> dict:
    """The summary of a trajectory; take-off measures only when the jump left the ground.

    Extrema (:data:`EXTREMA`) and fibre phase ends come from the samples of ``series``; ``refined``
    (optional, summary key -> value) replaces them with values located between the samples (the
    simulation does so, which makes them independent of the sampling). A take-off that is not a
    long jump (status :data:`~longjump_ocp.model.status.Status.NOT_LONG_JUMP`) keeps its take-off measures
    but has no distance. Entries whose series the model does not have (the spring-mass model has no
    tendon, knee or fibres) stay None."""
    t = series["t"]
    out: dict = {"status": status, "ending": ending, "reason": reason}
    out.update({k: None for k in SUMMARY_UNITS})
    e0 = float(series["energy"][0])
    out["energy_touchdown"] = e0
    for key, (name, _, time_key) in EXTREMA.items():
        if name not in series:
            continue
        i = int(np.argmax(extremum_score(series, key, ending)))
        out[key] = float(series[name][i])
        if time_key:
            out[time_key] = float(t[i])
    if "v_CE" in series:
        out["fibre_shortening_until"], out["fibre_lengthening_until"] = _phase_ends(t, series["v_CE"])
    out.update(refined or {})
    if status not in (Status.TAKEOFF, Status.NOT_LONG_JUMP):
        return out
    xe = [series[k][-1] for k in ("x", "y", "vx", "vy")]
    tq = {k: float(v) for k, v in takeoff_quantities(xe, list(p)).items()}
    w = {k: float(series[k][-1]) for k in ("W_CE", "W_SE", "W_PE") if k in series}
    if "W_CE_A" in series:
        out["work_CE_A"] = float(series["W_CE_A"][-1])
    out.update({
        "distance": tq["distance"], "flight_distance": tq["flight_distance"], "x_E": tq["x_E"],
        "y_E": float(xe[1]), "takeoff_vx": float(xe[2]), "takeoff_vy": float(xe[3]),
        "takeoff_speed": math.hypot(xe[2], xe[3]), "takeoff_angle_deg": tq["takeoff_angle_deg"],
        "energy_takeoff": tq["energy"], "energy_ratio": tq["energy"] / e0, "energy_lost": e0 - tq["energy"],
        "contact_time": float(t[-1]), "work_CE": w.get("W_CE"), "work_SE": w.get("W_SE"),
        "work_PE": w.get("W_PE"), "work_MTC": sum(w.values()) if w else None,
    })
    if status == Status.NOT_LONG_JUMP:
        out["distance"] = out["flight_distance"] = None  # not a long jump: no jump distance
    return out


__all__ = ["EXTREMA", "KNEE_PEAK_LIMIT", "SUMMARY_SOURCES", "SUMMARY_UNITS", "extremum_score",
           "phase_end_indices", "summarize", "summary_keys"]
