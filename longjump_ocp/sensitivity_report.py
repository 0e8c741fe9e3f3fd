"""The sensitivity report: which muscle property buys how many centimetres.

A config with a ``sensitivity`` section::

    sensitivity:
      at: fixed_technique        # or optimum (then the config also needs an ``optimize`` section)
      quantity: distance         # the headline quantity (all four are tabulated at fixed technique)

``build_report`` computes the AD derivatives, the elasticities d ln y / d ln p, the paper's finite
one-at-a-time changes beside the local linear prediction (gradient x change) and the actually
re-computed change, and writes ``sensitivity.md``, ``sensitivity.json`` and ``tornado.png``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from matplotlib.figure import Figure

from . import folders
from .config import Config, check_entries, load_with_section, read_choice, register_section
from .sensitivity import QUANTITIES, jump_sensitivities, optimum_sensitivities, ranking
from .simulate import simulate

#: The config section this layer reads (declared with the schema machinery).
SECTION = register_section("sensitivity", "configs/sensitivity_fig2.yaml")

#: The paper's one-at-a-time changes (MODEL.md's table), at the Fig. 2 case.
PAPER_CHANGES = [
    ("muscle.mass", "factor", 0.5, "-24 %"), ("muscle.mass", "factor", 2.0, "+25 %"),
    ("muscle.max_stress", "factor", 0.5, "-22 %"), ("muscle.max_stress", "factor", 2.0, "+35 %"),
    ("muscle.eccentric_enhancement", "value", 1.4, "-8 %"),
    ("muscle.eccentric_enhancement", "value", 2.2, "+8 %"),
    ("muscle.max_strain_rate", "factor", 0.5, "< 1 %"),
    ("muscle.max_strain_rate", "factor", 2.0, "< 1 %"),
    ("muscle.tendon_compliance", "factor", 0.5, "< 3 %"),
    ("muscle.tendon_compliance", "factor", 2.0, "< 3 %"),
]

#: Plain names for the ranking sentences.
NAMES = {
    "muscle.mass": "muscle mass m_MTC", "muscle.max_stress": "fibre stress sigma_max",
    "muscle.area_ratio": "area ratio R_A", "muscle.fibre_length_ratio": "relative fibre length R_l",
    "muscle.eccentric_enhancement": "eccentric enhancement N_ECC",
    "muscle.max_strain_rate": "fibre speed (strain rate, v_max)",
    "muscle.tendon_compliance": "tendon compliance",
    "muscle.moment_arm": "moment arm r", "muscle.length": "MTC length l_MTC", "body.mass": "body mass m",
    "body.segment_length": "segment length l", "touchdown.speed": "approach speed v0",
    "touchdown.angle_of_attack": "angle of attack alpha0", "touchdown.knee_angle": "knee angle phi0",
    "touchdown.vertical_speed": "vertical touch-down speed", "muscle.hill_constant": "Hill constant G",
}


def load_sensitivity(path, overrides=None) -> tuple[Config, dict]:
    """The model config and the validated ``sensitivity`` section (with ``problem`` for optima)."""
    cfg, section = load_with_section(path, SECTION, overrides)
    section = check_entries("sensitivity", {} if section is None else section, ("at", "quantity"),
                            what="with 'at' (and 'quantity')")
    at = read_choice("sensitivity.at", section.get("at", "fixed_technique"), ("fixed_technique", "optimum"))
    allowed = QUANTITIES if at == "fixed_technique" else ("distance",)
    quantity = read_choice("sensitivity.quantity", section.get("quantity", "distance"), allowed)
    spec = {"at": at, "quantity": quantity}
    if at == "optimum":
        from .ocp import load_problem

        _, spec["problem"] = load_problem(path, overrides)
    return cfg, spec


def compute(cfg: Config, spec: dict) -> dict:
    """Derivatives for the spec, plus timings (and, at the optimum, the optimisation summary)."""
    t0 = time.perf_counter()
    if spec["at"] == "fixed_technique":
        sens = jump_sensitivities(cfg)
        return {"sens": sens, "entry": sens[spec["quantity"]], "time": time.perf_counter() - t0,
                "config": cfg}
    from .ocp import optimize

    res = optimize(cfg, spec["problem"])
    t_opt = time.perf_counter() - t0
    if not res.ok:
        raise ValueError(f"no optimum: {res.summary['reason']}")
    t1 = time.perf_counter()
    sens = optimum_sensitivities(cfg, spec["problem"], res)
    return {"sens": sens, "entry": sens["distance"], "time": time.perf_counter() - t1,
            "optimum_time": t_opt, "optimum": res.summary, "config": res.config}


def one_at_a_time(cfg: Config, entry: dict, problem=None) -> list[dict]:
    """The paper's finite changes: linear prediction from the gradient beside the re-computed change
    (fixed technique: re-simulated by IDAS; at the optimum, with ``problem``: re-optimised, so the
    technique adapts to the change)."""
    from .ocp import optimize

    base = entry["value"]
    rows = []
    for key, kind, amount, paper in PAPER_CHANGES:
        v0 = cfg.get(key)
        v1 = v0 * amount if kind == "factor" else amount
        predicted = entry["gradient"][key] * (v1 - v0)
        if problem is None:
            actual = simulate(cfg.replace(**{key: v1})).summary["distance"]
        else:
            res = optimize(cfg.replace(**{key: v1}), problem)
            actual = res.summary["distance"] if res.ok else None
        rows.append({"key": key, "change": f"x{amount:g}" if kind == "factor" else f"= {amount:g}",
                     "paper": paper, "linear_prediction_pct": 100 * predicted / base,
                     "recomputed_pct": None if actual is None else 100 * (actual / base - 1)})
    return rows


def tornado(entry: dict, title: str, top: int = 14) -> Figure:
    """Elasticities, largest |d ln y / d ln p| at the top."""
    items = ranking(entry, top)[::-1]
    fig = Figure(figsize=(7.5, 0.4 * len(items) + 1.5), layout="constrained")
    ax = fig.subplots()
    vals = [v for _, v in items]
    ax.barh(range(len(items)), vals, color=["tab:blue" if v >= 0 else "tab:red" for v in vals])
    ax.set_yticks(range(len(items)), [k for k, _ in items], fontsize="small")
    ax.axvline(0, color="0.5", lw=0.8)
    ax.set_xlabel("elasticity d ln y / d ln p  (% change of y per % change of p)")
    ax.set_title(title)
    return fig


def _fmt(x, digits=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}g}"


def sentences(entry: dict, cfg: Config, quantity: str, n: int = 6, muscle: bool | None = None) -> list[str]:
    """Plain-language ranking: what a 10 % change of each of the top parameters buys (only the
    muscle and tendon properties with ``muscle=True``, only the others with ``False``)."""
    unit = {"distance": ("cm", 100), "takeoff_angle_deg": ("deg", 1), "energy_ratio": ("%-points", 100),
            "contact_time": ("ms", 1e3)}[quantity]
    lines = []
    keep = [(k, e) for k, e in ranking(entry)
            if muscle is None or k.startswith(("muscle.", "elastic.")) == muscle][:n]
    for key, e in keep:
        v = cfg.get(key)
        buy = entry["gradient"][key] * 0.1 * v * unit[1]
        more = "more" if e > 0 else "less"
        lines.append(f"- 10 % more **{NAMES.get(key, key)}** ({key}) gives {abs(buy):.3g} {unit[0]} {more} "
                     f"{quantity.replace('_', ' ')} (elasticity {e:+.3f}).")
    return lines


def build_report(cfg: Config, spec: dict, out: str | Path | None = None) -> dict:
    """Compute the report; write it to ``out`` when given. Returns the JSON document."""
    r = compute(cfg, spec)
    entry, at_cfg = r["entry"], r["config"]
    q = spec["quantity"] if spec["at"] == "fixed_technique" else "distance"
    doc = {"quantity": q, "at": spec["at"], "value": entry["value"], "gradient": entry["gradient"],
           "elasticity": entry["elasticity"], "time": r["time"]}
    lines = [f"# Sensitivity of the {q.replace('_', ' ')} ({spec['at'].replace('_', ' ')})", ""]
    if spec["at"] == "optimum":
        doc["optimum"] = r["optimum"]
        doc["optimum_time"] = r["optimum_time"]
        doc["decision_sensitivity"] = r["sens"]["decision"]
        dec = ", ".join(f"{k} = {v:.4g}" for k, v in r["optimum"]["decision"].items())
        lines += [f"At the optimum ({dec}): D* = {entry['value']:.4f} m. The technique adapts: "
                  "derivatives of the optimal distance (envelope theorem) and of the optimal decisions "
                  "(KKT differentiation of the collocation NLP).",
                  f"Cost: the optimum {r['optimum_time']:.2f} s, all sensitivities {r['time']:.2f} s "
                  f"({r['time'] / r['optimum_time']:.2f} optimum solves).", ""]
    else:
        lines += [f"At the fixed technique of the config: {q} = {entry['value']:.5g}. Derivatives by AD "
                  "through IDAS and the take-off event (implicit-function derivative of the contact "
                  f"time); all {len(entry['gradient'])} parameters in {r['time']:.2f} s.", ""]
    lines += ["## What matters", "", "Muscle and tendon properties, by elasticity:", ""]
    lines += sentences(entry, at_cfg, q, muscle=True)
    lines += ["", "Technique, body and environment:", ""]
    lines += sentences(entry, at_cfg, q, 4, muscle=False) + [""]
    lines += ["## Derivatives and elasticities", "", "| key | value | d y / d p | d ln y / d ln p |",
              "|---|---|---|---|"]
    for key, e in ranking(entry):
        lines.append(f"| {key} | {_fmt(at_cfg.get(key))} | {_fmt(entry['gradient'][key])} | {e:+.4f} |")
    zero = [k for k, v in entry["elasticity"].items() if v is None]
    if zero:
        lines += ["", f"No elasticity (parameter value 0): {', '.join(zero)}."]
    if spec["at"] == "optimum":
        lines += ["", "## How the optimal decisions move", "", "| decision | value | largest elasticities |",
                  "|---|---|---|"]
        for k, e in r["sens"]["decision"].items():
            top = ", ".join(f"{kk} {vv:+.3f}" for kk, vv in ranking(e, 4))
            lines.append(f"| {k} | {e['value']:.4f} | {top} |")
    if q == "distance":
        at_opt = spec["at"] == "optimum"
        if at_opt:  # re-optimise from the base config (its decisions start from the problem's guesses)
            problem = spec["problem"].with_settings(refine_check=False)
            rows = one_at_a_time(cfg, entry, problem)
        else:
            rows = one_at_a_time(at_cfg, entry)
        doc["one_at_a_time"] = rows
        how = "re-optimised (the technique adapts)" if at_opt else "re-computed (IDAS, same technique)"
        lines += ["", "## The paper's one-at-a-time changes", "",
                  f"Linear prediction (gradient x change) beside the change {how}, and the paper's "
                  "(which it reports at the fixed Fig. 2 technique).",
                  "", "| change | paper | linear prediction | re-computed |", "|---|---|---|---|"]
        for row in rows:
            rc = "no take-off" if row["recomputed_pct"] is None else f"{row['recomputed_pct']:+.1f} %"
            lines.append(f"| {row['key']} {row['change']} | {row['paper']} | "
                         f"{row['linear_prediction_pct']:+.1f} % | {rc} |")
        lines += ["", "Where prediction and re-computation part, the response is non-linear over the "
                  "change (a factor 2 is not small)."]
    lines += ["", "![tornado](tornado.png)", ""]
    doc["markdown"] = "\n".join(lines)
    if out is not None:
        with folders.staging(out) as tmp:  # whole or not at all: markdown and JSON always agree
            tornado(entry, f"{q} — {spec['at'].replace('_', ' ')}").savefig(tmp / "tornado.png", dpi=130)
            (tmp / "sensitivity.md").write_text(doc["markdown"])
            (tmp / "sensitivity.json").write_text(json.dumps(doc, indent=2, default=float))
            folders.finish(tmp, "sensitivity")
    return doc

