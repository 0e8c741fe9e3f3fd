"""The global sensitivity report: ``gsa.md``, ``gsa.json``, ``gsa.png`` and a ``config.yaml`` that
re-runs it (``longjump-ocp gsa CONFIG --out DIR``); see :mod:`longjump_ocp.gsa` for the analysis."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from . import arguments as check
from . import folders
from .arguments import checked
from .config import Config
from .gsa import DISAGREE, INTERACTION, SECTION, GsaSpec, global_index, run_gsa, spearman
from .plots import new_figure
from .sensitivity_report import QUANTITY_UNITS, readable, unit_of

FILES = ("gsa.json", "gsa.md", "gsa.png", "config.yaml")  #: what a report folder holds
#: A sum of first-order indices above 1 + SUM_SLACK says the estimates are not reliable yet.
SUM_SLACK = 0.05
UNITS = {**QUANTITY_UNITS, "flight_distance": ("m", 1.0), "x_E": ("m", 1.0), "alpha_opt": ("deg", 1.0)}


def _f(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}f}" if abs(x) >= 10 ** -digits or x == 0 else f"{x:.1e}"


def _g(x) -> str:
    return f"{x:.4g}"


@checked(doc=check.mapping("method", "keys", "outputs", "indices",
                           what="the document of a report: run_gsa(...) or load_gsa_report(folder)"))
def bar_chart(doc: dict) -> Figure:
    """One panel per output: S1 and ST per key with their confidence intervals (Sobol), or mu* with
    its interval and sigma (Morris); keys in the order of the global ranking of the first output."""
    outs = doc["outputs"]
    first = doc["indices"][outs[0]]
    gi = "ST" if doc["method"] == "sobol" else "mu_star"
    keys = sorted(doc["keys"], key=lambda k: -abs(first[gi][k]))
    fig = new_figure(figsize=(7.5, 0.45 * len(keys) * len(outs) + 1.6 * len(outs)), layout="constrained")
    axes = fig.subplots(len(outs), 1, squeeze=False)[:, 0]
    pos = list(range(len(keys)))[::-1]
    level = f"{100 * doc['confidence']:g} %"
    for ax, out in zip(axes, outs, strict=True):
        idx = doc["indices"][out]
        if doc["method"] == "sobol":
            for shift, name, colour in ((0.2, "S1", "tab:blue"), (-0.2, "ST", "tab:orange")):
                ax.barh([p + shift for p in pos], [idx[name][k] for k in keys], height=0.38,
                        xerr=[idx[f"{name}_conf"][k] for k in keys], color=colour, capsize=2,
                        label=f"{name} ({level} interval)")
            ax.set_xlabel(f"Sobol' index of {out} (share of its variance)")
        else:
            unit = UNITS.get(out, ("", 1))[0]
            ax.barh([p + 0.2 for p in pos], [idx["mu_star"][k] for k in keys], height=0.38,
                    xerr=[idx["mu_star_conf"][k] for k in keys], color="tab:blue", capsize=2,
                    label=f"mu* ({level} interval)")
            ax.barh([p - 0.2 for p in pos], [idx["sigma"][k] for k in keys], height=0.38,
                    color="tab:gray", label="sigma")
            ax.set_xlabel(f"elementary effect on {out} over the range [{unit or '-'}]")
        ax.set_yticks(pos, keys, fontsize="small")
        ax.axvline(0, color="0.5", lw=0.8)
        ax.legend(fontsize="small", loc="lower right")
    axes[0].set_title(f"Global sensitivity ({doc['method']}, {doc['analysed_jumps']} jumps)")
    return fig


def _ranges(doc: dict) -> list[str]:
    lines = ["| key | name | base value | min | max | unit |", "|---|---|---|---|---|---|"]
    for k, (lo, hi) in doc["keys"].items():
        lines.append(f"| {k} | {readable(k)} | {_g(doc['base'][k])} | {_g(lo)} | {_g(hi)} | "
                     f"{unit_of(k) or '-'} |")
    return lines


def _output_section(doc: dict, out: str) -> list[str]:
    idx, local = doc["indices"][out], doc["local"].get(out)
    unit = UNITS.get(out, ("", 1))[0] or "-"
    sobol = doc["method"] == "sobol"
    gi = "ST" if sobol else "mu_star"
    keys = sorted(doc["keys"], key=lambda k: -abs(idx[gi][k]))
    lines = [f"## {out} [{unit}]", ""]
    if local is not None and "error" not in local:
        shown = "" if unit == "-" else f" {unit}"
        lines += [f"At the base point {out} = {local['value']:.5g}{shown}.", ""]
    head = ("| key | S1 | ST | ST - S1 |" if sobol
            else f"| key | mu* [{unit}] | sigma [{unit}] | mu [{unit}] |")
    rule = "|---|---|---|---|"
    if local is not None and "error" not in local:
        lin = "linear index" if sobol else f"abs(g) w [{unit}]"
        head += f" elasticity | {lin} | rank: gradient | rank: global | the local view |"
        rule += "---|---|---|---|---|"
    lines += [head, rule]
    for k in keys:
        if sobol:
            row = (f"| {k} | {_f(idx['S1'][k])} ± {_f(idx['S1_conf'][k])} | {_f(idx['ST'][k])} ± "
                   f"{_f(idx['ST_conf'][k])} | {_f(idx['ST'][k] - idx['S1'][k])} |")
        else:
            row = (f"| {k} | {_g(idx['mu_star'][k])} ± {_g(idx['mu_star_conf'][k])} | "
                   f"{_g(idx['sigma'][k])} | {_g(idx['mu'][k])} |")
        if local is not None and "error" not in local:
            r = local["rows"][k]
            el = "–" if r["elasticity"] is None else f"{r['elasticity']:+.3f}"
            lin = _f(r["linear"]) if sobol else _g(r["linear"])
            row += f" {el} | {lin} | {r['local_rank']} | {r['global_rank']} | {r['verdict']} |"
        lines.append(row)
    lines.append("")
    if sobol:
        s1, st = sum(idx["S1"].values()), sum(idx["ST"].values())
        if s1 > 1 + SUM_SLACK:  # the first-order indices of an exact analysis sum to at most 1
            verdict = (f"above 1, which exact indices cannot be: at {doc['samples']} base samples the "
                       "estimates are not reliable yet; raise gsa.samples.")
        elif st - s1 < INTERACTION:
            verdict = "the keys act mostly one by one."
        else:
            verdict = ("part of the variance comes from interactions of the keys (a purely additive model "
                       "has both sums 1).")
        lines += [f"Sum of S1 {s1:.2f}, of ST {st:.2f}: {verdict}", ""]
        inert = [k for k in keys if abs(idx["ST"][k]) <= idx["ST_conf"][k] and abs(idx["S1"][k]) <=
                 max(idx["S1_conf"][k], 1e-12)]
        if inert:
            lines += ["No measurable effect (S1 and ST zero within their intervals): "
                      f"{', '.join(inert)}.", ""]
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
    else:
        a = {k: r["local_rank"] for k, r in local["rows"].items()}
        b = {k: r["global_rank"] for k, r in local["rows"].items()}
        rho = spearman(a, b)
        top_l, top_g = min(a, key=a.get), min(b, key=b.get)
        lines += [("The gradient and the global analysis name the same most important key, "
                   f"{top_g}." if top_l == top_g else
                   f"The gradient names {top_l} first, the global analysis {top_g}.") +
                  f" Rank correlation (Spearman) of the two rankings: {rho:.2f}.", ""]
        misled = [(k, r["verdict"]) for k, r in local["rows"].items() if r["verdict"] != "agrees"]
        if misled:
            lines += ["Where the local view misleads:", ""]
            lines += [f"- **{readable(k)}** ({k}): {v}." for k, v in misled] + [""]
        else:
            lines += ["The local view agrees with the global one for every key here.", ""]
    return lines


def markdown(doc: dict) -> str:
    """The report's text from its JSON document."""
    sobol = doc["method"] == "sobol"
    k = len(doc["keys"])
    how = (f"Sobol' indices (Saltelli's scheme, {doc['samples']} base samples, {doc['jumps']} jumps for "
           f"{k} keys)" if sobol else
           f"Morris screening ({doc['samples']} trajectories, {doc['jumps']} jumps for {k} keys)")
    t = doc["time"]
    lines = [f"# Global sensitivity of {', '.join(doc['outputs'])}", "",
             f"{how}, every key uniform over its range and every jump on the checked batch engine "
             f"({t['jumps']:.1f} s for the jumps, {t['local']:.1f} s for the gradients at the base point). "
             f"Intervals: {100 * doc['confidence']:g} % (bootstrap).", ""]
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
        f"A key is flagged where the global index departs from that prediction by more than {DISAGREE:g}"
        + (" (Sobol)" if sobol else " of the largest mu*") + " and by more than its interval"
        + (f", or where ST - S1 exceeds {INTERACTION:g} and both intervals (interactions)." if sobol
           else "."),
        ""]
    for out in doc["outputs"]:
        lines += _output_section(doc, out)
    lines += ["![indices](gsa.png)", ""]
    return "\n".join(lines)


@checked(cfg=check.config, spec=check.instance(GsaSpec, "the second item of load_gsa(path)"),
         out=check.optional(check.path), progress=check.progress)
def build_gsa_report(cfg: Config, spec: GsaSpec, out: str | Path | None = None, progress=None) -> dict:
    """Run the analysis (:func:`~longjump_ocp.gsa.run_gsa`) and write the report folder to ``out``
    when given (atomically: :data:`FILES`). Returns the JSON document, its ``markdown`` included."""
    doc = run_gsa(cfg, spec, progress)
    doc["index"] = global_index(spec)
    doc["markdown"] = markdown(doc)
    if out is not None:
        with folders.staging(out) as tmp:
            bar_chart(doc).savefig(tmp / "gsa.png", dpi=120)
            (tmp / "gsa.md").write_text(doc["markdown"])
            (tmp / "gsa.json").write_text(json.dumps(doc, indent=1, default=float))
            cfg.save(tmp / "config.yaml", {SECTION: spec.to_dict()})
            folders.finish(tmp, "gsa")
    return doc


@checked(folder=check.path)
def load_gsa_report(folder) -> dict:
    """The JSON document of a report folder (verified against its manifest)."""
    _, files = folders.read_folder(folder, ("gsa",), ("gsa.json", "config.yaml"))
    return folders.json_file(folder, files, "gsa.json", ("method", "keys", "indices", "local"))
