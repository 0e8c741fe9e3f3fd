"""Beyond the paper: the paper's own next step, a leg with a foot (``model: with_foot``), against
its two-segment leg at the Fig. 2 conditions, and the paper's predictions for it answered from
the two simulations (IDAS, each checked on the exact laws). A section of the replication report."""

from __future__ import annotations

from ..config import Config
from ..simulate import simulate

#: The foot's touch-down: the knee ahead of the ball-hip line (the paper's 170 deg puts it on the
#: line with the default foot), the ankle at about neutral (docs/foot.md).
FOOT_TOUCHDOWN = {"touchdown.knee_angle": 155.0, "foot.ankle_angle": 120.0}
#: The measured jump of the paper's Fig. 2 (Seyfarth et al. 1999) [m].
MEASURED_DISTANCE = 6.9
ENTRIES = ("distance", "contact_time", "peak_mtc_force", "peak_ankle_force", "peak_grf", "y_E")


def compare(cfg: Config) -> dict:
    """The two-segment jump of ``cfg`` and the leg with a foot at the same run-up, body and knee
    extensor (touch-down :data:`FOOT_TOUCHDOWN`): their summaries' :data:`ENTRIES` and the
    answers (each a bool, or None where a jump did not take off)."""
    two = simulate(cfg).summary
    foot = simulate(cfg.replace(model="with_foot", **FOOT_TOUCHDOWN)).summary
    out = {"two_segment": {k: two.get(k) for k in ENTRIES}, "with_foot": {k: foot.get(k) for k in ENTRIES},
           "status": {"two_segment": str(two["status"]), "with_foot": str(foot["status"])}}
    ok = two.get("distance") is not None and foot.get("distance") is not None
    out["answers"] = None if not ok else {
        "lower_muscle_force": foot["peak_mtc_force"] < two["peak_mtc_force"],
        "longer_contact": foot["contact_time"] > two["contact_time"],
        "higher_takeoff": foot["y_E"] > two["y_E"],
        "toward_measured": (abs(foot["distance"] - MEASURED_DISTANCE)
                            < abs(two["distance"] - MEASURED_DISTANCE)),
    }
    return out


def lines(result: dict) -> list[str]:
    """The report's section "Beyond the paper" from :func:`compare`'s result."""
    t, f = result["two_segment"], result["with_foot"]
    out = ["## Beyond the paper: a leg with a foot", "",
           "The paper's own next step (model: with_foot): thigh, shank and a foot on its ball, the knee "
           "extensor as above and an ankle extensor (triceps surae, Achilles tendon) from the same laws; "
           f"touch-down knee {FOOT_TOUCHDOWN['touchdown.knee_angle']:g}°, ankle "
           f"{FOOT_TOUCHDOWN['foot.ankle_angle']:g}° (the paper's 170° knee lies on the ball-hip line), the "
           "rest as the Fig. 2 jump.", ""]
    if result["answers"] is None:
        return out + [f"Not compared: two-segment {result['status']['two_segment']}, with a foot "
                      f"{result['status']['with_foot']}.", ""]

    def row(name, key, scale, unit, digits):
        def cell(v):
            return "–" if v is None else f"{v * scale:.{digits}f} {unit}"
        return f"| {name} | {cell(t[key])} | {cell(f[key])} |"

    a = result["answers"]
    yes = {True: "yes", False: "no"}
    out += ["| | two segments | with a foot |", "|---|---|---|",
            row("distance", "distance", 1, "m", 2), row("contact time", "contact_time", 1e3, "ms", 0),
            row("peak F_MTC (knee)", "peak_mtc_force", 1e-3, "kN", 1),
            row("peak F_SE,A (ankle)", "peak_ankle_force", 1e-3, "kN", 1),
            row("peak F_G", "peak_grf", 1e-3, "kN", 2), row("take-off height y_E", "y_E", 1, "m", 3), "",
            f"- Lower muscle forces: {yes[a['lower_muscle_force']]} (knee extensor).",
            f"- Longer contact: {yes[a['longer_contact']]}.",
            f"- Higher take-off: {yes[a['higher_takeoff']]}.",
            f"- Distance toward the measured {MEASURED_DISTANCE:g} m: {yes[a['toward_measured']]}.", ""]
    return out
