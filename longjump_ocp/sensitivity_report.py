"""The sensitivity report: which muscle property buys how many centimetres.

A config with a ``sensitivity`` section::

    sensitivity:
      at: fixed_technique        # or optimum (then the config also needs an ``optimize`` section)
      quantity: distance         # the headline quantity (all four are tabulated at fixed technique)

``build_report`` computes the AD derivatives, the elasticities d ln y / d ln p and, when given, finite
changes (:class:`FiniteChanges`, e.g. a paper's one-at-a-time changes) beside the local linear
prediction (gradient x change) and the actually re-computed change, and writes ``sensitivity.md``,
``sensitivity.json``, ``tornado.png`` (the elasticities, each bar with its value) and a
``config.yaml`` that re-runs it.
"""

from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from . import arguments as check
from . import folders, plausibility
from .arguments import checked
from .config import (
    Config,
    ConfigError,
    Entry,
    bounds,
    check_entries,
    key_reference,
    load_with_section,
    read_choice,
    read_config_file,
    register_section,
)
from .console import Stages
from .plotting.sensitivity import save_tornado
from .sensitivity import (
    QUANTITIES,
    NothingToDifferentiate,
    jump_sensitivities,
    optimum_sensitivities,
    ranking,
)
from .simulate import simulate
from .studies import Change

AT = ("fixed_technique", "optimum")  #: where the derivatives are taken
#: The config section this layer reads (declared with the schema machinery, its entries documented).
SECTION = register_section("sensitivity", "configs/sensitivity_fig2.yaml", entries={
    "at": Entry("choice", "fixed_technique: d quantity / d p of one jump at the config's technique; "
                "optimum: d D* / d p of the optimum of the config's optimize section", choices=AT),
    "quantity": Entry("choice", "what is differentiated (at: optimum allows distance only)",
                      choices=QUANTITIES),
}, defaults={"at": AT[0], "quantity": "distance"},
   check=lambda data, cfg, path: parse_sensitivity(data, cfg))



@dataclass(frozen=True)
class FiniteChanges:
    """Finite changes to set beside the gradient's linear prediction, each with what a source (a
    paper, an experiment) reports for it: ``changes`` are ``(Change, reported text)`` pairs. The
    report shows them under ``title``, the reported column headed ``source``, ``note`` after the lead."""

    changes: tuple[tuple[Change, str], ...]
    source: str = "reported"
    title: str = "Finite changes"
    note: str = ""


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


@checked(path=check.config_file, overrides=check.overrides)
def load_sensitivity(path, overrides=None) -> tuple[Config, dict]:
    """The model config and the validated ``sensitivity`` section (with ``problem`` for optima)."""
    cfg, _ = load_with_section(path, SECTION, overrides)
    return cfg, parse_sensitivity(read_config_file(path), cfg)


def parse_sensitivity(data: dict, cfg: Config) -> dict:
    """The validated ``sensitivity`` section of a config file's mapping ``data`` (with the problem of
    its ``optimize`` section for ``at: optimum``)."""
    section = data[SECTION]
    section = check_entries("sensitivity", {} if section is None else section, ("at", "quantity"),
                            what="with 'at' (and 'quantity')")
    at = read_choice("sensitivity.at", section.get("at", AT[0]), AT)
    allowed = QUANTITIES if at == "fixed_technique" else ("distance",)
    quantity = read_choice("sensitivity.quantity", section.get("quantity", "distance"), allowed)
    spec = {"at": at, "quantity": quantity}
    if at == "optimum":
        from .ocp.problem import SECTION as OPTIMIZE
        from .ocp.problem import parse_problem

        if OPTIMIZE not in data:
            raise ConfigError("sensitivity.at = optimum: needs the config's optimize section (the optimum "
                              "to differentiate; see configs/sensitivity_optimum.yaml)")
        spec["problem"] = parse_problem(data[OPTIMIZE], cfg)
    return spec


def compute(cfg: Config, spec: dict, progress=None) -> dict:
    """Derivatives for the spec, plus timings (and, at the optimum, the optimisation summary);
    ``progress(text)``, if given, is told what runs (the optimisation's own rounds included)."""
    tell = progress or (lambda text: None)
    t0 = time.perf_counter()
    tell("derivatives" if spec["at"] == "fixed_technique" else "the optimum")
    if spec["at"] == "fixed_technique":
        sens = jump_sensitivities(cfg)
        return {"sens": sens, "entry": sens[spec["quantity"]], "time": time.perf_counter() - t0,
                "config": cfg, "plausibility": sens["plausibility"]}
    from .ocp import optimize

    res = optimize(cfg, spec["problem"], progress=lambda done, total, text: tell(f"the optimum: {text}"))
    t_opt = time.perf_counter() - t0
    tell("derivatives at the optimum")
    if not res.ok:
        raise NothingToDifferentiate(f"no optimum ({res.status}): {res.summary['reason']}")
    t1 = time.perf_counter()
    sens = optimum_sensitivities(cfg, spec["problem"], res)
    return {"sens": sens, "entry": sens["distance"], "time": time.perf_counter() - t1,
            "optimum_time": t_opt, "optimum": res.summary, "config": res.config, "best": res.best,
            "plausibility": res.summary["plausibility"]}


def finite_changes(cfg: Config, entry: dict, changes: FiniteChanges, problem=None,
                   progress=None, warm=None) -> list[dict]:
    """Finite changes: linear prediction from the gradient beside the re-computed change (fixed
    technique: re-simulated by IDAS; at the optimum, with ``problem``: re-optimised, so the technique
    adapts to the change, each started on the trajectory of ``warm``, the base optimum's ``best``).
    ``progress(text)``, if given, is told before each change."""
    from .ocp import optimize

    base = entry["value"]
    rows = []
    for i, (change, reported) in enumerate(changes.changes):
        v0 = cfg.get(change.key)
        v1 = change.apply(v0)
        if progress is not None:
            progress(f"finite change {i + 1}/{len(changes.changes)}: {change.key} = {v1:g}")
        predicted = entry["gradient"][change.key] * (v1 - v0)
        if problem is None:
            actual = simulate(cfg.replace(**{change.key: v1})).summary["distance"]
        else:
            # warm: from the base optimum's trajectory, the technique re-optimised for the change
            res = optimize(cfg.replace(**{change.key: v1}), problem, warm=warm)
            actual = res.summary["distance"] if res.ok else None
        label = f"x{change.factor:g}" if change.factor is not None else f"= {change.value:g}"
        rows.append({"key": change.key, "change": label, "reported": reported,
                     "linear_prediction_pct": 100 * predicted / base,
                     "recomputed_pct": None if actual is None else 100 * (actual / base - 1)})
    return rows


def _fmt(x, digits=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}g}"


#: The unit of each quantity as reported, and the factor from SI.
QUANTITY_UNITS = {"distance": ("m", 1.0), "takeoff_angle_deg": ("deg", 1.0), "energy_ratio": ("", 1.0),
                  "contact_time": ("s", 1.0)}
#: The unit of a change of each quantity in the sentences, and the factor from SI.
CHANGE_UNITS = {"distance": ("cm", 100), "takeoff_angle_deg": ("deg", 1), "energy_ratio": ("%-points", 100),
                "contact_time": ("ms", 1e3)}


@functools.cache
def _key_docs() -> dict[str, str]:
    return {r.key: r.doc for r in key_reference()}


def key_doc(key: str) -> str:
    """The schema's documentation of config key ``key`` (symbol: meaning [unit])."""
    return _key_docs().get(key, "")


def readable(key: str) -> str:
    """A plain name of config key ``key``: :data:`NAMES`, else its meaning and symbol from the
    schema's documentation (``mean MTC density rho_MTC``)."""
    if key in NAMES:
        return NAMES[key]
    symbol, _, meaning = key_doc(key).partition(":")
    meaning = meaning.split("[")[0].strip().rstrip(",")
    return f"{meaning} {symbol.strip()}" if meaning else symbol.strip() or key


def unit_of(key: str) -> str:
    """The unit of config key ``key`` from its documentation (``kg``, ``m s^-1``; ``-``: none)."""
    doc = key_doc(key)
    return doc[doc.index("[") + 1:doc.index("]")] if "[" in doc and "]" in doc else ""


def ten_percent(key: str, v: float) -> tuple[float, str]:
    """The relative change "10 % more" of ``key`` from ``v`` may make, clipped to the key's allowed
    range, and how to say it: ``(0.1, "10 % more")`` or ``(0.0588, "5.9 % more (170 -> 180 deg, the
    most it allows)")``."""
    b = bounds(key)
    if b.contains(1.1 * v):
        return 0.1, "10 % more"
    top = b.closed()[1]
    frac = (top - v) / v if v else 0.0
    unit = unit_of(key)
    unit = "" if unit in ("", "-") else f" {unit}"
    return frac, f"{100 * frac:.2g} % more ({v:g} -> {top:.4g}{unit}, the most it allows)"


def sentences(entry: dict, cfg: Config, quantity: str, n: int = 6, muscle: bool | None = None) -> list[str]:
    """Plain-language ranking: what a 10 % change of each of the top parameters buys (only the
    muscle and tendon properties with ``muscle=True``, only the others with ``False``); a change is
    clipped to the key's allowed range and says so; keys the quantity does not depend on (gradient
    exactly 0: the model has no such property) are left out."""
    unit, scale = CHANGE_UNITS[quantity]
    lines = []
    keep = [(k, e) for k, e in ranking(entry)
            if (muscle is None or k.startswith(("muscle.", "elastic.")) == muscle)
            and entry["gradient"][k] != 0][:n]
    for key, e in keep:
        v = cfg.get(key)
        frac, how = ten_percent(key, v)
        if frac <= 0:
            continue  # at the top of its range: no "more" to speak of
        buy = entry["gradient"][key] * frac * v * scale
        more = "more" if buy > 0 else "less"
        lines.append(f"- {how} **{readable(key)}** ({key}) gives {abs(buy):.3g} {unit} {more} "
                     f"{quantity.replace('_', ' ')} (elasticity {e:+.3f}).")
    return lines or ["- none: the quantity does not depend on them here."]


def build_report(cfg: Config, spec: dict, out: str | Path | None = None,
                 changes: FiniteChanges | None = None, progress=None, figures: bool = True) -> dict:
    """Compute the report; write it to ``out`` when given (its figure too, unless ``figures`` is
    False). Returns the JSON document.

    ``progress(done, total, text)``, if given, is told at every stage (the optimum, the
    derivatives, each finite change).

    ``changes``: finite changes to set beside the linear prediction (of the distance only). The
    folder's config.yaml holds ``cfg`` and the ``sensitivity`` section (and ``optimize`` at an
    optimum): it re-runs the report.
    """
    n_changes = len(changes.changes) if changes is not None and spec["quantity"] == "distance" else 0
    tell = Stages(progress, 1 + n_changes).tell

    r = compute(cfg, spec, tell)
    tell("derivatives done", 1)
    entry, at_cfg = r["entry"], r["config"]
    q = spec["quantity"] if spec["at"] == "fixed_technique" else "distance"
    doc = {"quantity": q, "at": spec["at"], "value": entry["value"], "gradient": entry["gradient"],
           "elasticity": entry["elasticity"], "time": r["time"], "plausibility": r["plausibility"]}
    lines = [f"# Sensitivity of the {q.replace('_', ' ')} ({spec['at'].replace('_', ' ')})", ""]
    lines += [f"The jump: {line}" for line in plausibility.text_lines(r["plausibility"])] + [""]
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
        q_unit = QUANTITY_UNITS[q][0]
        lines += [f"At the fixed technique of the config: {q} = {entry['value']:.5g} {q_unit}. Derivatives "
                  "by AD through IDAS and the take-off event (implicit-function derivative of the contact "
                  f"time); all {len(entry['gradient'])} parameters in {r['time']:.2f} s.", ""]
    lines += ["## What matters", "", "Muscle and tendon properties, by elasticity:", ""]
    lines += sentences(entry, at_cfg, q, muscle=True)
    lines += ["", "Technique, body and environment:", ""]
    lines += sentences(entry, at_cfg, q, 4, muscle=False) + [""]
    y_unit = QUANTITY_UNITS[q][0] or "1"
    lines += ["## Derivatives and elasticities", "",
              f"| key | name | value | unit | d y / d p [{y_unit} per unit of p] | d ln y / d ln p |",
              "|---|---|---|---|---|---|"]
    for key, e in ranking(entry):
        lines.append(f"| {key} | {readable(key)} | {_fmt(at_cfg.get(key))} | {unit_of(key) or '-'} | "
                     f"{_fmt(entry['gradient'][key])} | {e:+.4f} |")
    zero = [k for k, v in entry["elasticity"].items() if v is None]
    if zero:
        lines += ["", f"No elasticity (parameter value 0): {', '.join(zero)}."]
    if spec["at"] == "optimum":
        lines += ["", "## How the optimal decisions move", "", "| decision | value | largest elasticities |",
                  "|---|---|---|"]
        for k, e in r["sens"]["decision"].items():
            top = ", ".join(f"{kk} {vv:+.3f}" for kk, vv in ranking(e, 4))
            lines.append(f"| {k} | {e['value']:.4f} | {top} |")
    if q == "distance" and changes is not None and changes.changes:
        at_opt = spec["at"] == "optimum"
        if at_opt:  # re-optimise from the base config (its decisions start from the problem's guesses)
            problem = spec["problem"].with_settings(refine_check=False)
            rows = finite_changes(cfg, entry, changes, problem, lambda t: tell(t, 1), warm=r["best"])
        else:
            rows = finite_changes(at_cfg, entry, changes, progress=lambda t: tell(t, 1))
        doc["finite_changes"] = rows
        how = "re-optimised (the technique adapts)" if at_opt else "re-computed (IDAS, same technique)"
        lines += ["", f"## {changes.title}", "",
                  f"Linear prediction (gradient x change) beside the change {how}, and the {changes.source} "
                  f"value.{' ' + changes.note if changes.note else ''}",
                  "", f"| change | {changes.source} | linear prediction | re-computed |", "|---|---|---|---|"]
        for row in rows:
            rc = "no take-off" if row["recomputed_pct"] is None else f"{row['recomputed_pct']:+.1f} %"
            lines.append(f"| {row['key']} {row['change']} | {row['reported']} | "
                         f"{row['linear_prediction_pct']:+.1f} % | {rc} |")
        lines += ["", "Where prediction and re-computation part, the response is non-linear over the "
                  "change (a factor 2 is not small)."]
    lines += ["", "![tornado](tornado.png)", ""]
    doc["markdown"] = "\n".join(lines)
    if out is not None:
        with folders.staging(out) as tmp:  # whole or not at all: markdown and JSON always agree
            (tmp / "sensitivity.md").write_text(doc["markdown"])
            (tmp / "sensitivity.json").write_text(json.dumps(doc, indent=2, default=float))
            cfg.save(tmp / "config.yaml", task_sections(spec))
            if figures:
                draw_figures(doc, tmp)
            folders.finish(tmp, "sensitivity")
    return doc


def draw_figures(doc: dict, folder: str | Path, fmt: str = "png") -> list[Path]:
    """The report's figure, ``tornado.<fmt>``, into ``folder``: from its document (as
    :func:`build_report` returns it or :func:`load_report` reads it), drawn by
    :func:`longjump_ocp.plotting.sensitivity.tornado`."""
    return save_tornado(doc, folder, fmt)


def task_sections(spec: dict) -> dict:
    """The config sections that re-run the report of ``spec`` (see :func:`load_sensitivity`)."""
    sections = {SECTION: {"at": spec["at"], "quantity": spec["quantity"]}}
    if spec["at"] == "optimum":
        sections["optimize"] = spec["problem"].to_dict()
    return sections


def load_report(folder) -> dict:
    """The JSON document of a sensitivity report folder (verified against its manifest)."""
    _, files = folders.read_folder(folder, ("sensitivity",), ("sensitivity.json", "config.yaml"))
    return folders.json_file(folder, files, "sensitivity.json", ("quantity", "at", "value", "gradient"))

