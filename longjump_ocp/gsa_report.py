"""The global sensitivity report: ``gsa.md``, ``gsa.json``, ``gsa.png`` and a ``config.yaml`` that
re-runs it (``longjump-ocp gsa CONFIG --out DIR``); see :mod:`longjump_ocp.studies.gsa` for the analysis."""

from __future__ import annotations

import json
import math
from pathlib import Path

from . import arguments as check
from . import folders
from .arguments import checked
from .config import Config
from .plotting.gsa import save_bar_chart
from .sensitivity_report import QUANTITY_UNITS, readable, unit_of
from .studies.gsa import DISAGREE, INTERACTION, NEGLIGIBLE, SECTION, GsaSpec, global_index, run_gsa, spearman

FILES = ("gsa.json", "gsa.md", "gsa.png", "config.yaml")  #: what a report folder holds
UNITS = {**QUANTITY_UNITS, "flight_distance": ("m", 1.0), "x_E": ("m", 1.0), "alpha_opt": ("deg", 1.0)}


def _f(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}f}" if abs(x) >= 10 ** -digits or x == 0 else f"{x:.1e}"


def _g(x) -> str:
    return f"{x:.4g}"


def _ranges(doc: dict) -> list[str]:
    lines = ["| key | name | base value | min | max | unit |", "|---|---|---|---|---|---|"]
    for k, (lo, hi) in doc["keys"].items():
        lines.append(f"| {k} | {readable(k)} | {_g(doc['base'][k])} | {_g(lo)} | {_g(hi)} | "
                     f"{unit_of(k) or '-'} |")
    return lines


def _pm(value: float, half: float, fmt=_f) -> str:
    return f"{fmt(value)} ± {fmt(half)}"


def _rank(lo_hi: list[int]) -> str:
    lo, hi = lo_hi
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def _findings(doc: dict, out: str) -> list[str]:
    """The findings of one output in words (:func:`~longjump_ocp.studies.gsa.findings`), or why there
    are none."""
    found, idx = doc["findings"][out], doc["indices"][out]
    sobol = doc["method"] == "sobol"
    n = found["samples"]
    if found["status"] != "resolved":
        return [f"**No findings: {found['status']}**: {found['why']}. The indices above are estimates "
                "with their intervals; no ranking, interaction or absence of an effect is concluded from "
                "them.", ""]
    lines = []
    if sobol:
        share, c = 1 - idx["S1_sum"], idx["S1_sum_conf"]
        verdict = {"interactions": "part of the variance comes from interactions of the keys",
                   "one by one": "the keys act one by one (a purely additive model has both sums 1)",
                   "not resolved": f"whether the keys interact is not resolved at {n} base samples"}
        lines += [f"Sum of S1 {_pm(idx['S1_sum'], c, lambda x: f'{x:.2f}')}, of ST "
                  f"{sum(idx['ST'].values()):.2f}: the share of interactions, 1 - sum of S1 = "
                  f"{_pm(share, c, lambda x: f'{x:.2f}')}: {verdict[found['interaction_share']]}.", ""]
        if found["interactions"]:
            lines += [f"Acts through interactions (the interval of ST - S1 above {INTERACTION:g}): "
                      f"{', '.join(found['interactions'])}.", ""]
        if found["unresolved_interactions"]:
            lines += [f"ST - S1 above {INTERACTION:g}, but its interval reaches below: not resolved at {n} "
                      f"base samples for {', '.join(found['unresolved_interactions'])}.", ""]
    gi = "ST" if sobol else "mu*"
    rank = found["rank"]
    ranked = sorted(rank, key=lambda k: rank[k])
    settled = [f"{k} ({_rank(rank[k])})" for k in ranked if rank[k][0] == rank[k][1]]
    open_ = [f"{k} ({_rank(rank[k])})" for k in ranked if rank[k][0] != rank[k][1]]
    text = f"Ranked by {gi} where the intervals do not overlap: "
    text += (", ".join(settled) if settled else "no key's place is resolved")
    if open_:
        what = "base samples" if sobol else "trajectories"
        text += f"; the order of {', '.join(open_)} is not resolved at {n} {what}"
    lines += [text + ".", ""]
    if found["no_effect"]:
        what = (f"S1 and ST below {NEGLIGIBLE:g} with their intervals" if sobol else
                f"mu* below {NEGLIGIBLE:g} of the largest with its interval")
        lines += [f"No effect over these ranges ({what}): {', '.join(found['no_effect'])}.", ""]
    return lines


def _output_section(doc: dict, out: str) -> list[str]:
    idx, local = doc["indices"][out], doc["local"].get(out)
    found = doc["findings"][out]
    unit = UNITS.get(out, ("", 1))[0] or "-"
    sobol = doc["method"] == "sobol"
    gi = "ST" if sobol else "mu_star"
    keys = sorted(doc["keys"], key=lambda k: -abs(idx[gi][k]))
    lines = [f"## {out} [{unit}]", ""]
    if local is not None and "error" not in local:
        shown = "" if unit == "-" else f" {unit}"
        lines += [f"At the base point {out} = {local['value']:.5g}{shown}.", ""]
    head = ("| key | S1 | ST | ST - S1 | rank: global |" if sobol
            else f"| key | mu* [{unit}] | sigma [{unit}] | mu [{unit}] | rank: global |")
    rule = "|---|---|---|---|---|"
    if local is not None and "error" not in local:
        lin = "linear index" if sobol else f"abs(g) w [{unit}]"
        head += f" elasticity | {lin} | rank: gradient | the local view |"
        rule += "---|---|---|---|"
    lines += [head, rule]
    for k in keys:
        if sobol:
            cells = [_pm(idx[n][k], idx[f"{n}_conf"][k]) for n in ("S1", "ST", "ST_S1")]
            row = f"| {k} | {' | '.join(cells)} |"
        else:
            row = (f"| {k} | {_pm(idx['mu_star'][k], idx['mu_star_conf'][k], _g)} | "
                   f"{_pm(idx['sigma'][k], idx['sigma_conf'][k], _g)} | {_g(idx['mu'][k])} |")
        row += f" {_rank(found['rank'][k])} |"
        if local is not None and "error" not in local:
            r = local["rows"][k]
            el = "–" if r["elasticity"] is None else f"{r['elasticity']:+.3f}"
            lin = _f(r["linear"]) if sobol else _g(r["linear"])
            row += f" {el} | {lin} | {r['local_rank']} | {r['verdict']} |"
        lines.append(row)
    lines.append("")
    if idx.get("S2"):
        lines += ["| pair | S2 |", "|---|---|"]
        lines += [f"| {pair} | {_pm(v, idx['S2_conf'][pair])} |" for pair, v in idx["S2"].items()] + [""]
    lines += _findings(doc, out)
    if out == "alpha_opt" and doc.get("alpha_opt_at_edge"):
        lo, hi = doc.get("alpha_range", [None, None])
        lines += [f"alpha_opt of {doc['alpha_opt_at_edge']} of the {doc['analysed_jumps']} analysed jumps "
                  f"lies at an end of alpha_range [{_g(lo)}, {_g(hi)}] deg: there the optimum may lie beyond "
                  "the range, and these indices are those of a censored output (widen gsa.alpha_range).", ""]
    if doc.get("base_outside"):
        lines += [f"The base point lies outside the range of {', '.join(doc['base_outside'])}: the gradients "
                  "below are taken outside the analysed region.", ""]
    if local is None:
        lines += ["No AD gradient of this output: no comparison with the local view.", ""]
    elif "error" in local:
        lines += [f"No comparison with the local view: {local['error']}.", ""]
    elif found["status"] != "resolved":
        lines += ["No comparison with the local view: the indices support no findings.", ""]
    else:
        lines += _top(local, found)
        misled = [(k, r["verdict"]) for k, r in local["rows"].items() if r["verdict"] != "agrees"]
        if misled:
            lines += ["Where the local view misleads:", ""]
            lines += [f"- **{readable(k)}** ({k}): {v}." for k, v in misled] + [""]
        else:
            lines += ["The local view agrees with the global one for every key here.", ""]
    return lines


def _top(local: dict, found: dict) -> list[str]:
    """Which key the gradient and the global analysis put first, where the intervals settle it."""
    a = {k: r["local_rank"] for k, r in local["rows"].items()}
    b = {k: r["global_rank"] for k, r in local["rows"].items()}
    top_l = min(a, key=a.get)
    first = [k for k, (lo, _) in found["rank"].items() if lo == 1]
    if len(first) > 1:
        text = (f"The gradient names {top_l} first; the global analysis does not resolve which key comes "
                f"first at {found['samples']} samples ({', '.join(first)} may each be).")
    elif first == [top_l]:
        text = f"The gradient and the global analysis name the same most important key, {top_l}."
    else:
        text = f"The gradient names {top_l} first, the global analysis {first[0]}."
    return [text + f" Rank correlation (Spearman) of the two rankings by the point estimates: "
                   f"{spearman(a, b):.2f}.", ""]


def markdown(doc: dict) -> str:
    """The report's text from its JSON document."""
    sobol = doc["method"] == "sobol"
    k = len(doc["keys"])
    blocks = "base samples" if sobol else "trajectories"
    how = (f"Sobol' indices (Saltelli's scheme, {doc['samples']} base samples, {doc['jumps']} jumps for "
           f"{k} keys)" if sobol else
           f"Morris screening ({doc['samples']} trajectories, {doc['jumps']} jumps for {k} keys)")
    t = doc["time"]
    lines = [f"# Global sensitivity of {', '.join(doc['outputs'])}", "",
             f"{how}, every key uniform over its range and every jump on the checked batch engine "
             f"({t['jumps']:.1f} s for the jumps, {t['local']:.1f} s for the gradients at the base point). "
             f"Intervals: {100 * doc['confidence']:g} % (bootstrap, {doc['resamples']} resamples of the "
             f"{blocks}"
             + ("; ST - S1 bootstrapped as one difference" if sobol else "") + "). A finding (a ranking, an "
             "interaction, no effect) is stated only where the intervals support it, and only from "
             f"{doc['findings'][doc['outputs'][0]]['needed']} {blocks} on for {k} keys.", ""]
    if doc["failed_jumps"]:
        counts = ", ".join(f"{s} {n}" for s, n in sorted(doc["failed_statuses"].items()))
        what = "base samples" if sobol else "trajectories"
        lines += [f"**{doc['failed_jumps']} of {doc['jumps']} jumps do not take off** ({counts}): "
                  f"{doc['dropped_blocks']} of {doc['samples']} {what} were dropped, and the indices are "
                  "those of the take-offs only.", ""]
    else:
        lines += ["Every jump takes off.", ""]
    lines += ["## The ranges", ""] + _ranges(doc) + [""]
    lines += [
        "The local view: the gradient g = dy/dp at the base point (AD through IDAS) times the width w of "
        "the range is the change of the output the gradient predicts across the range. " + (
            "Were the model linear in the keys, S1 = ST = (g w)^2 / sum (g w)^2, the *linear index*." if sobol
            else "Were the model linear in the keys, mu* = abs(g) w."),
        f"A key is flagged where the whole interval of the global index lies more than {DISAGREE:g}"
        + ("" if sobol else " of the largest mu*") + " beyond that prediction"
        + (f", or where the interval of ST - S1 lies above {INTERACTION:g} (interactions)." if sobol
           else "."),
        ""]
    for out in doc["outputs"]:
        lines += _output_section(doc, out)
    lines += ["![indices](gsa.png)", ""]
    return "\n".join(lines)


@checked(cfg=check.config, spec=check.instance(GsaSpec, "the second item of load_gsa(path)"),
         out=check.optional(check.path), progress=check.progress, figures=check.flag)
def build_gsa_report(cfg: Config, spec: GsaSpec, out: str | Path | None = None, progress=None,
                     figures: bool = True) -> dict:
    """Run the analysis (:func:`~longjump_ocp.studies.gsa.run_gsa`) and write the report folder to ``out``
    when given (atomically: :data:`FILES`; without its figure when ``figures`` is False). Returns
    the JSON document, its ``markdown`` included."""
    doc = run_gsa(cfg, spec, progress)
    doc["index"] = global_index(spec)
    doc["markdown"] = markdown(doc)
    if out is not None:
        with folders.staging(out) as tmp:
            (tmp / "gsa.md").write_text(doc["markdown"])
            (tmp / "gsa.json").write_text(json.dumps(doc, indent=1, default=float))
            cfg.save(tmp / "config.yaml", {SECTION: spec.to_dict()})
            if figures:
                draw_figures(doc, tmp)
            folders.finish(tmp, "gsa")
    return doc


def draw_figures(doc: dict, folder: str | Path, fmt: str = "png") -> list[Path]:
    """The report's figure, ``gsa.<fmt>``, into ``folder``, from its document
    (:func:`longjump_ocp.plotting.gsa.bar_chart`)."""
    return save_bar_chart(doc, folder, fmt)


@checked(folder=check.path)
def load_gsa_report(folder) -> dict:
    """The JSON document of a report folder (verified against its manifest)."""
    _, files = folders.read_folder(folder, ("gsa",), ("gsa.json", "config.yaml"))
    return folders.json_file(folder, files, "gsa.json", ("method", "keys", "indices", "local"))
