"""The replication report's text (replication.md): summary, one table per group of targets, detail
tables of the studies, and the notes on known reasons for differences. Paper numbers are quoted
only through :mod:`~longjump_ocp.paper.targets`."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import laws
from ..results import versions
from ..studies import VERTEX_DEGREE, VERTEX_HALF_WIDTH, VERTEX_POINTS, VERTEX_STEP_DIVISOR, StudyResult
from . import targets as T
from .cases import (
    ALPHA_START,
    ALPHA_STOP,
    LITERAL_PE_SLACK,
    READING_TITLES,
    READINGS,
    Data,
    alpha_text,
    on_edge,
)
from .compare import count_verdicts, fmt, verdict_kind

#: Result of an independent implementation of the exact laws for the default config (distance [m],
#: take-off angle [deg]): the Fig. 2 case's difference from the paper comes from the readings.
REFERENCE_FIG2 = (6.194, 12.83)
#: The Fig. 2 jump of the literal PE reading as the model's reading states it (distance [m], angle [deg]).
LITERAL_FIG2 = (7.5, 21.0)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _entries(data: dict[str, Data], reading: str, stage: str) -> list[dict] | None:
    res = data[reading].values.get(stage)
    return res.alpha_opt if isinstance(res, StudyResult) else None


def detail_tables(data: dict[str, Data]) -> list[str]:
    """alpha_opt, distance (and E_E/E_0) against v0, and alpha_opt and distance for each Fig. 6 design."""
    cols = [("default", "fig5"), ("literal_pe", "fig5"), ("default", "fig7_fl"), ("literal_pe", "fig7_fl")]
    heads = ["α_opt, d, E_E/E_0 (λ = 1.4)", "α_opt, d, E_E/E_0 (λ = 1)",
             "α_opt, d with force–length (λ = 1.4)", "α_opt, d with force–length (λ = 1)"]
    lines = ["### α_opt against v0 (Figs. 5 and 7, v0,y = 0)", "",
             "| v0 [m/s] | " + " | ".join(heads) + " |", "|---" * (len(heads) + 1) + "|"]
    energy = {r: data[r].values.get("fig5_energy") for r in READINGS}
    for j, v in enumerate(T.SPEEDS):
        cells = []
        for reading, stage in cols:
            e = _entries(data, reading, stage)
            if e is None:
                cells.append("not computed")
                continue
            text = f"{alpha_text(e[j])}, {fmt(e[j]['distance'], 2)} m"
            en = energy[reading]
            if stage == "fig5" and isinstance(en, np.ndarray):
                text += f", {fmt(float(en[j]), 3)}"
            cells.append(text)
        lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
    lines.append("")
    fig6 = (("fig6a", "Fig. 6A: m_MTC [kg]"), ("fig6b", "Fig. 6B: R_A"), ("fig6c", "Fig. 6C: R_ℓ"))
    for stage, title in fig6:
        ed, el = _entries(data, "default", stage), _entries(data, "literal_pe", stage)
        lines += [f"### {title} (v0 = {data['default'].cfg.touchdown.speed:g} m/s, v0,y = 0)", "",
                  "| value | α_opt (λ = 1.4) | distance (λ = 1.4) | α_opt (λ = 1) | distance (λ = 1) |",
                  "|---|---|---|---|---|"]
        for j in range(len(ed or el or [])):
            y = (ed or el)[j]["y"]
            cells = []
            for e in (ed, el):
                if e is None:
                    cells += ["not computed"] * 2
                else:
                    cells += [alpha_text(e[j]), f"{fmt(e[j]['distance'], 3)} m"]
            lines.append(f"| {y:g} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


_STUDY_LABELS = {"fig5": ("v0", " m/s"), "fig6a": ("m_MTC", " kg"), "fig6b": ("R_A", ""),
                 "fig6c": ("R_ℓ", "")}


def _where(data: dict[str, Data], test: Callable[[dict, dict], bool]) -> str:
    """The study cells (as 'v0 = 9 m/s') where ``test(default entry, literal entry)`` holds."""
    found = []
    for stage, (label, unit) in _STUDY_LABELS.items():
        rd, rl = data["default"].values.get(stage), data["literal_pe"].values.get(stage)
        if not (isinstance(rd, StudyResult) and isinstance(rl, StudyResult)):
            continue
        ys = [f"{ed['y']:g}" for ed, el in zip(rd.alpha_opt, rl.alpha_opt, strict=True) if test(ed, el)]
        if ys:
            found.append(f"{label} = {', '.join(ys)}{unit}")
    return "; ".join(found) if found else "none"


def _summary(data: Data) -> dict | None:
    res = data.values.get("fig2")
    return res.summary if hasattr(res, "summary") and res.ok else None


def notes(data: dict[str, Data]) -> list[str]:
    """The notes: the readings behind the numbers, and what each difference from the paper comes from."""
    s, sl = _summary(data["default"]), _summary(data["literal_pe"])
    cfg = data["default"].cfg
    m = cfg.muscle
    # force-length factor where the fibres start, at their rest length l_f (l_CE / l_f = 1)
    f_l = float(laws.force_length(1.0, m.optimal_length_ratio, m.force_length_width))
    ke0 = 0.5 * cfg.body.mass * (cfg.touchdown.speed ** 2 + cfg.touchdown.vertical_speed ** 2)
    at_edge = _where(data, lambda ed, el: on_edge(el) and el["alpha_opt"] < ALPHA_START + 0.01)
    same = _where(data, lambda ed, el: math.isfinite(ed["alpha_opt"])
                  and abs(ed["alpha_opt"] - el["alpha_opt"]) < 1e-6
                  and abs(ed["distance"] - el["distance"]) < 1e-9)
    fl = data["default"].values.get("fig7_fl")
    fl_text = ""
    if isinstance(fl, StudyResult):
        e9 = [e for e in fl.alpha_opt if math.isclose(e["y"], 9.0)]
        if e9:
            fl_text = (f" Here α_opt with force–length is {alpha_text(e9[0])} at 9 m/s "
                       f"({e9[0]['distance']:.2f} m).")
    dist = T.TARGETS["fig2.distance"]
    fig2_text = ""
    if s:
        fig2_text = (f" Here: flight {s['flight_distance']:.3f} m + x_E {s['x_E']:.3f} m = "
                     f"{s['distance']:.3f} m; the flight part alone would be "
                     f"{100 * (s['flight_distance'] / dist.value - 1):+.0f} % off {dist.number}.")
    share, phi_energy = T.TARGETS["fig2.energy_lost_share"], T.PHI0[2]
    printed = [dist, T.TARGETS["fig6c.rl015_distance"]]
    bands = [T.PHI0[0], T.PHI0[1], T.PHI0[2], T.ONE_AT_A_TIME[0].target]
    flat, low = T.TARGETS["fig5.alpha_opt_above_6"], T.TARGETS["fig5.alpha_opt_low"]
    ref_d, ref_a = REFERENCE_FIG2
    off = abs(100 * (ref_d / dist.value - 1))
    step_ms = 1e3 * cfg.batch.step
    return [
        "## Notes: known reasons for differences",
        "",
        f"- **Moment arm r = {m.moment_arm:g} m is assumed** (the model's reading; the paper gives no "
        "value). F_G = r F_MTC / d and the MTC length change both scale with r, so every Fig. 2 number "
        "depends on it.",
        f"- **PE slack length λ** (here {m.pe_slack_length:g}; literal reading {LITERAL_PE_SLACK:g}). The "
        f"paper does not state it. With λ = {LITERAL_PE_SLACK:g} the parallel element (area A_PE = A_t, same "
        "elastic law, but l_f instead of l_t long: about five times stiffer than the tendon) is taut from "
        "the fibres' rest length and takes the load whenever the fibres are stretched. "
        + (f"The literal Fig. 2 jump: {sl['distance']:.3f} m at {sl['takeoff_angle_deg']:.1f}° "
           f"(the model's reading expects {LITERAL_FIG2[0]:g} m, {LITERAL_FIG2[1]:g}°). " if sl else "")
        + f"Literal α_opt on the lower grid edge ({ALPHA_START:g}°): {at_edge}. Where the fibres never "
        f"lengthen past l_f the PE stays slack in both readings and they coincide: {same}.",
        "- **The distance includes x_E**, the hip ahead of the foot at take-off (the model's reading of "
        "A10, which as printed is the flight part only)." + fig2_text,
        f"- **{dist.number} vs {ref_d:g} m.** For the default config an independent implementation of the "
        f"exact laws also gives {ref_d:g} m ({ref_a:g}°), so the −{off:.1f} % "
        "(and the flatter take-off angle) come from the readings (r, λ, the A1/A2 constants N and N − 1), "
        "not from the numerics.",
        "- **Energy.** E_E/E_0 uses the total mechanical energy ½ m |v|² + m g y"
        + (f" (E_0 = {s['energy_touchdown']:.0f} J)" if s else "")
        + f"; the paper's '{share.value:g}{share.unit}' is of the initial kinetic energy ½ m |v0|² = "
        f"{ke0:.0f} J, v0 = (v0,x, v0,y).",
        f"- **φ0 rows**: the energy-ratio change '{phi_energy.number}' is read as percentage points of "
        "E_E/E_0. The φ0 variants keep α0 and the MTC at its reference length at touch-down (no force at "
        "touch-down), so a smaller φ0 also lowers the hip.",
        "- **Studies** (Figs. 5–7) use v0,y = 0, as the paper states for all its studies; Fig. 6 is at "
        f"v0 = {cfg.touchdown.speed:g} m/s. They run on the batch engine (fixed {step_ms:g} ms IMEX "
        "step, distance within ~1e-4 of IDAS); α_opt is refined between grid points: the maximum of a "
        f"least-squares polynomial of degree {VERTEX_DEGREE} through {VERTEX_POINTS} jumps within "
        f"±{VERTEX_HALF_WIDTH:g}° of the best grid angle at 1/{VERTEX_STEP_DIVISOR} of the step (within "
        "~0.01° of the exact model's optimum at 5–12 m/s). "
        f"An α_opt on the grid edge ({ALPHA_START:g}° or {ALPHA_STOP:g}°) is only a bound. The "
        "one-at-a-time changes run on the batch engine at the Fig. 2 case; the Fig. 2 and φ0 rows "
        "with IDAS.",
        "- **Tolerances.** Values the paper prints as exact are compared at their printed precision "
        f"({', '.join(t.number for t in printed)}: ±{printed[0].tolerance:g}{printed[0].unit}) or within "
        f"a stated band ({', '.join(t.band_text for t in bands)}); '≈' values within the band in the "
        f"table; ranges ('{flat.low:g}–{flat.high:g}{flat.unit}') agree inside the range "
        f"±{flat.tolerance:g}{flat.unit}; bounds ('{low.number}') with a {low.tolerance:g}{low.unit} margin "
        "for angles and none otherwise.",
        "- **Take-off by knee extension**: where the knee straightens before the tendon unloads, the "
        "jump ends there (the model's reading); one-at-a-time rows say so when it happens.",
        f"- **Force–length (Fig. 7, ×).** The f_L formula (w = {m.force_length_width:g}) is the model's "
        f"reading, not the paper's. With l_opt = {m.optimal_length_ratio:g} l_f the fibres start at "
        f"l_f, where f_L = {f_l:.2f}: the muscle begins the contact at about a third of F_max "
        f"({cfg.geometry.F_max / 1e3:.2f} kN) and gains force only as it is stretched." + fl_text,
        f"- **Spring–mass (Fig. 7, +)**: leg stiffness k = {cfg.spring_mass.stiffness / 1e3:g} kN/m; its "
        f"α_opt lies below the muscle models' {ALPHA_START:g}°, so its α0 grid starts lower.",
    ]


def report(rows: dict, data: dict[str, Data], runtime: float, figures: list[Path], out: Path,
           alpha_step: float, beyond: list[str] = ()) -> str:
    """The whole of replication.md; ``beyond``: the lines of its section "Beyond the paper"."""
    counts = {r: count_verdicts(rows, r) for r in READINGS}
    n = len(rows)

    def summary_of(r: str) -> str:
        c = counts[r]
        return (f"the **{READING_TITLES[r]}** agrees with the paper in **{c['agrees']}** of {n} rows and "
                f"differs in **{c['differs']}** ({c['not computed']} not computed)")

    differing = [row["item"] + f" ({row['group']})" for row in rows.values()
                 if verdict_kind(row["verdict_default"]) == "differs"]
    by_group = []
    for group in T.GROUPS:
        g_rows = [row for row in rows.values() if row["group"] == group]
        agree = [sum(verdict_kind(row[f"verdict_{r}"]) == "agrees" for row in g_rows) for r in READINGS]
        by_group.append(f"{group} {agree[0]}/{agree[1]} of {len(g_rows)}")
    lines = [
        "# Replication of Seyfarth, Blickhan & Van Leeuwen (2000)",
        "",
        "Every number the paper reports that the replication checks (longjump_ocp.paper.targets), "
        "computed for the base config and for the literal PE reading "
        f"(muscle.pe_slack_length = {LITERAL_PE_SLACK:g}). "
        f"Of {n} rows, {summary_of('default')}; {summary_of('literal_pe')}. "
        f"Rows agreeing by item (default/literal): {'; '.join(by_group)}. "
        "Where the default reading differs: " + ("; ".join(differing) if differing else "nowhere") + ".",
        "",
        f"Runtime {runtime:.1f} s; α0 grid {ALPHA_START:g}–{ALPHA_STOP:g}° in steps of {alpha_step:g}°.",
        "",
    ]
    head = ("| item | paper | tolerance | λ = 1.4 (default) | verdict | λ = 1 (literal PE) | verdict |",
            "|---|---|---|---|---|---|---|")
    for group in T.GROUPS:
        lines += [f"## {group}", "", *head]
        for row in rows.values():
            if row["group"] != group:
                continue
            lines.append("| " + " | ".join(_cell(row[k]) for k in (
                "item", "paper", "tolerance", "project_default", "verdict_default", "project_literal_pe",
                "verdict_literal_pe")) + " |")
        lines.append("")
    lines += ["## Details", "", *detail_tables(data)]
    lines += notes(data)
    lines += ["", *beyond]
    lines += ["", "## Files", ""]
    lines += [f"- `{p.relative_to(out)}`" for p in figures if p.suffix == ".png" and p.parent == out]
    contours = any(p.name == "distance.png" for p in figures)
    lines += ["- `fig2/`, `fig2_literal_pe/`: Figs. 2A, 2B, 3A, 3B, 4 of the Fig. 2 jump",
              "- `studies/<reading>/<study>/`: the study results (study.json, study.nc, config.yaml)"
              + (", with distance.png (plotting.study.contour)" if contours else ""),
              "- `replication.json`: the rows above", ""]
    v = versions()
    lines.append("Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".")
    return "\n".join(lines) + "\n"
