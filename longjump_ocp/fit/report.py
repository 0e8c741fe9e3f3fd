"""A fit's report: ``report.md`` and its figures, drawn from the summary and the channels only (so that
a fresh fit and one loaded from its folder give the same report).

- ``channels.png``: each channel that entered the fit, measured (dots) and fitted (line) over the time
  from touch-down [ms], the residuals (fitted - measured) below; the data's contact end and the model's
  take-off marked;
- ``correlation.png``: the parameter correlation matrix, the value written in each cell ("n/a" where a
  parameter is not determined);
- ``optimum.png``: the fitted athlete's optimal decisions and distance, each with its propagated
  standard error (and, beside it, the bootstrap's mean and standard deviation when there is one).

A failed fit has a report (its status, the reason and every start) and ``channels.png`` of the
measured data alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..config import key_reference
from ..plots import KN_PER_N, MS_PER_S, new_figure, save
from .section import UNITS

#: the figures a report may have (``correlation`` and ``optimum`` need a converged fit, and an optimum)
FIGURES = ("channels.png", "correlation.png", "optimum.png")
DPI = 120


def _short(symbol: str) -> str:
    """``R_A`` of ``R_A = A_f / A_t``."""
    return symbol.split(" = ", 1)[0].strip()


def _symbol(summary: dict, key: str) -> str:
    return _short(summary.get("symbols", {}).get(key) or _doc_symbol(key))


def _doc_symbol(key: str) -> str:
    doc = next((r.doc for r in key_reference(key) if r.key == key), "")
    head = doc.split(":", 1)[0].strip()
    return head if head and len(head) < 20 and ":" in doc else key


def _unit(key: str) -> str:
    info = next((r for r in key_reference(key) if r.key == key), None)
    doc = info.doc if info else ""
    if "[" in doc and "]" in doc.split("[", 1)[1]:
        return doc.split("[", 1)[1].split("]", 1)[0]
    return ""


def _g(x, digits: int = 6) -> str:
    return "—" if x is None else f"{x:.{digits}g}"


# --------------------------------------------------------------------------- figures

def channels_figure(t, measured: dict, fitted: dict | None, names, summary: dict | None = None):
    """Measured vs fitted per channel over time, residuals below (no residual row without a fit)."""
    names = list(names)
    rows = 2 if fitted is not None else 1
    fig = new_figure(figsize=(4.2 * max(len(names), 1), 3.0 * rows + 0.6), layout="constrained")
    axes = np.asarray(fig.subplots(rows, max(len(names), 1), sharex=True, squeeze=False))
    ms = np.asarray(t) * MS_PER_S
    ends = []
    if summary and summary.get("contact_time"):
        ct, t0 = summary["contact_time"], summary.get("time_offset", {}).get("value", 0.0)
        ends = [(ct.get("data") + t0, "data: contact end", ":"),
                (ct.get("model") + t0, "model: take-off", "--")]
    elif summary and summary.get("data", {}).get("contact_end") is not None:
        ends = [(summary["data"]["contact_end"], "data: contact end", ":")]
    for j, c in enumerate(names):
        scale, unit = (KN_PER_N, "kN") if UNITS[c] == "N" else (1.0, "m")
        ax = axes[0, j]
        ax.plot(ms, np.asarray(measured[c]) * scale, ".", ms=2.5, color="0.45", label="measured",
                gid=f"{c} measured")
        if fitted is not None:
            ax.plot(ms, np.asarray(fitted[c]) * scale, "-", lw=1.4, color="tab:red", label="fitted",
                    gid=f"{c} fitted")
        for x, lab, style in ends:
            if x is not None:
                for a in axes[:, j]:
                    a.axvline(x * MS_PER_S, color="k", ls=style, lw=0.8, label=lab if a is ax else None)
        ax.set_title(c)
        ax.set_ylabel(f"{c} [{unit}]")
        ax.legend(fontsize="small", loc="best")
        if fitted is not None:
            r = np.asarray(fitted[c]) - np.asarray(measured[c])
            rax = axes[1, j]
            rax.plot(ms, r, ".", ms=2.5, color="tab:blue", gid=f"{c} residual")
            rax.axhline(0.0, color="k", lw=0.6)
            rax.set_ylabel(f"residual [{UNITS[c]}]")
            rax.set_xlabel("time from touch-down [ms]")
        else:
            ax.set_xlabel("time from touch-down [ms]")
    if summary and summary.get("data", {}).get("synthetic"):
        fig.suptitle("SYNTHETIC data (simulated, not measured)", color="tab:red")
    return fig


def correlation_figure(summary: dict):
    """The correlation matrix as a picture: values in the cells, "n/a" where not determined."""
    keys = list(summary["parameters"])
    k = len(keys)
    corr = np.array([[np.nan if summary["correlation"][a][b] is None else summary["correlation"][a][b]
                      for b in keys] for a in keys], dtype=float).reshape(k, k)
    size = 1.6 + 1.1 * k
    fig = new_figure(figsize=(size + 1.2, size), layout="constrained")
    ax = fig.add_subplot()
    im = ax.imshow(np.ma.masked_invalid(corr), vmin=-1.0, vmax=1.0, cmap="RdBu_r", gid="correlation")
    ax.set_facecolor("0.85")  # n/a cells
    for i in range(k):
        for j in range(k):
            v = corr[i, j]
            text = "n/a" if not np.isfinite(v) else f"{v:+.2f}"
            ax.text(j, i, text, ha="center", va="center", fontsize=9,
                    color="white" if np.isfinite(v) and abs(v) > 0.6 else "black", gid=f"cell {i} {j}")
    labels = [_symbol(summary, key) for key in keys]
    ax.set_xticks(range(k), labels, rotation=30 if k > 3 else 0)
    ax.set_yticks(range(k), labels)
    ax.set_title("parameter correlation")
    fig.colorbar(im, ax=ax, shrink=0.8, label="r")
    return fig


def optimum_figure(summary: dict):
    """The optimum's decisions and distance, propagated standard errors (bootstrap beside)."""
    opt = summary["optimum"]
    boot = summary.get("bootstrap") or {}
    items = [*opt["decision"], "distance"]
    fig = new_figure(figsize=(2.6 * len(items) + 0.4, 3.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(items)))
    for ax, key in zip(axes, items, strict=True):
        value = opt["distance"] if key == "distance" else opt["decision"][key]
        se = opt["std_error"].get(key)
        ax.errorbar([0], [value], yerr=None if se is None else [se], fmt="o", capsize=5, color="tab:red",
                    gid=f"{key} propagated")
        ticks = ["propagated"]
        if "std" in boot and key in boot["std"]:
            ax.errorbar([1], [boot["mean"][key]], yerr=[boot["std"][key]], fmt="s", capsize=5,
                        color="tab:blue", gid=f"{key} bootstrap")
            ticks.append("bootstrap")
        if se is None:
            ax.annotate("error undetermined", (0, value), textcoords="offset points", xytext=(6, 6),
                        fontsize="small")
        ax.set_xticks(range(len(ticks)), ticks)
        ax.set_xlim(-0.6, len(ticks) - 0.4)
        unit = "m" if key == "distance" else _unit(key)
        name = "distance D" if key == "distance" else _doc_symbol(key)
        ax.set_title(f"{_short(name)} [{unit}]" if unit else _short(name))
        ax.ticklabel_format(axis="y", useOffset=False)
    fig.suptitle("the fitted athlete's optimum (± 1 standard error)")
    return fig


def figure_names(rec) -> tuple[str, ...]:
    """The figures ``rec`` (a LoadedFit record) has: channels.png always; correlation.png for a
    converged fit; optimum.png when its optimum converged too."""
    names = ["channels.png"]
    if rec.ok:
        names.append("correlation.png")
        if (rec.summary.get("optimum") or {}).get("status") == "converged":
            names.append("optimum.png")
    return tuple(names)


def figures(rec) -> dict:
    """The figures of ``rec`` (a LoadedFit record): {file name: Figure}."""
    s = rec.summary
    draw = {"channels.png": lambda: channels_figure(rec.t, rec.measured.channels,
                                                    rec.fitted_channels, rec.names, s),
            "correlation.png": lambda: correlation_figure(s), "optimum.png": lambda: optimum_figure(s)}
    return {name: draw[name]() for name in figure_names(rec)}


# --------------------------------------------------------------------------- markdown

def markdown(summary: dict, figure_names=()) -> str:
    """report.md of a fit's summary."""
    s = summary
    d = s["data"]
    out = ["# Fit of the model to one take-off", ""]
    if d.get("synthetic"):
        out += ["> **SYNTHETIC DATA.** The data file says it was made by a simulation with added noise, "
                "not measured on an athlete: this report checks the method, it says nothing about a "
                "real jumper.", ""]
    else:
        out += ["The data file does not say it is synthetic: it is taken to be measured.", ""]
    out += [f"- data: `{d['file']}`, {d['samples']} samples of {', '.join(d['channels'])}"
            + (" (synthetic)" if d.get("synthetic") else ""),
            f"- status: **{s['status']}** ({s['reason']})",
            f"- fitted: {', '.join(f'`{k}`' for k in s['parameters'])}"
            + (f"; held fixed: {', '.join(f'`{k}` = {v:g}' for k, v in s['fixed'].items())}"
               if s.get("fixed") else ""),
            f"- {len(s.get('starts', []))} start(s), {s.get('evaluations', 0)} model evaluations, "
            f"{_g(s.get('seconds'), 3)} s", ""]
    if s["status"] == "misfit":
        out += ["The search converged, but the residuals show that the model does not describe these data, "
                "so the fit has no estimate. The model's channels where the search ended are drawn to show "
                "how they miss the data.", ""]
    if s.get("goodness"):
        out += goodness_table(s)
    if s["status"] != "converged":
        out += ["The fit has no estimate. The starts:" if s["status"] == "misfit" else
                "The fit failed, so it has no estimate. The starts:", "",
                "| start | guess | status | chi² |", "| --- | --- | --- | --- |"]
        for i, st in enumerate(s.get("starts", []), 1):
            guess = ", ".join(f"{k} = {v:.6g}" for k, v in st["guess"].items())
            out.append(f"| {i} | {guess} | {st['status']} | {_g(st.get('cost'))} |")
        out.append("")
        if "channels.png" in figure_names:
            out += ["![the measured channels](channels.png)", ""]
        return "\n".join(out)
    out += ["## Estimate", "",
            "Standard errors from the covariance (J'WJ)^-1 at the estimate; 95 % intervals from "
            f"Student's t with {s['dof']} degrees of freedom.", "",
            "| key | symbol | estimate | standard error | 95 % interval | identifiable |",
            "| --- | --- | --- | --- | --- | --- |"]
    for k in s["parameters"]:
        lo, hi = s["ci95"][k]
        ci = "—" if lo is None or hi is None else f"[{lo:.6g}, {hi:.6g}]"
        flag = "yes" if s["identifiable"][k] else "**no**"
        if s.get("at_bound", {}).get(k):
            flag += " (at a bound)"
        value = s["estimate"][k]
        shown = "not determined" if value is None else f"{value:.6g}"
        out.append(f"| `{k}` | {_symbol(s, k)} | {shown} | {_g(s['std_error'][k], 3)} | {ci} | {flag} |")
    out += ["", "## Identifiability", ""]
    out += [f"- {t}" for t in s["identifiability"]["statements"]]
    sv = s["identifiability"]["singular_values"]
    out += ["", "Singular values of the Jacobian with respect to ln θ (each is 1 / the relative standard "
            "error of one combination of the parameters): " + ", ".join(f"{x:.4g}" for x in sv) + ".", ""]
    if "correlation.png" in figure_names:
        out += ["![the correlation matrix](correlation.png)", ""]
    out += ["## Residuals and noise", "",
            "| channel | noise σ | noise | residual rms |", "| --- | --- | --- | --- |"]
    for c in d["channels"]:
        n = s["noise"][c]
        out.append(f"| {c} | {n['sigma']:.4g} {UNITS[c]} | {'estimated' if n['estimated'] else 'given'} | "
                   f"{s['residual_rms'][c]:.4g} {UNITS[c]} |")
    estimated = all(n["estimated"] for n in s["noise"].values())
    why = ("1 by construction: every channel's noise was estimated from these residuals" if estimated
           else "near 1 when the model explains the data down to the given noise")
    out += ["", f"χ² = {s['chi2']:.4g} with {s['dof']} degrees of freedom (reduced χ² = "
            f"{s['reduced_chi2']:.4g}; {why}).", ""]
    ct = s["contact_time"]
    se = "" if ct["std_error"] is None else f" ± {ct['std_error'] * 1e3:.3g}"
    offset = s.get("time_offset", {"value": 0.0, "fitted": False})
    touch = (f"The touch-down is at t0 = {offset['value'] * 1e3:.4g} ms of the data's time ("
             + ("fitted" if offset["fitted"] else "fit.time_offset") + "); times below are from it. "
             if offset["fitted"] or offset["value"] else "")
    out += ["## Contact time", "",
            f"{touch}The model's contact ends at {ct['model'] * 1e3:.4g}{se} ms ({s['ending']}); the data's "
            f"contact ends at {ct['data'] * 1e3:.4g} ms (the first sample after the force peak below the "
            "threshold). The contact time is not imposed: it is what the fitted model gives.", ""]
    if "channels.png" in figure_names:
        out += ["![measured and fitted channels](channels.png)", ""]
    opt = s.get("optimum")
    if opt is not None:
        out += ["## The fitted athlete's optimum", ""]
        if opt.get("status") != "converged":
            out += [f"Not found: {opt.get('status')} ({opt.get('reason', '')}).", ""]
        else:
            out += ["Decisions and distance with their standard errors propagated from the parameter "
                    "covariance by the optimum's sensitivities (valid while the changes are small).", "",
                    "| quantity | optimum | standard error |", "| --- | --- | --- |"]
            for k, v in opt["decision"].items():
                bound = " (on a bound of its range: stays there)" if opt.get("at_bound", {}).get(k) else ""
                out.append(f"| `{k}` | {v:.5g}{bound} | {_g(opt['std_error'][k], 3)} |")
            out.append(f"| distance [m] | {opt['distance']:.5g} | {_g(opt['std_error']['distance'], 3)} |")
            out += ["", f"Re-simulated by IDAS: {opt['resimulated_distance']:.5g} m ({opt['ending']}).", ""]
            if "optimum.png" in figure_names:
                out += ["![the optimum with error bars](optimum.png)", ""]
    boot = s.get("bootstrap")
    if boot is not None:
        out += ["## Bootstrap check", "",
                f"{boot['replicates']} refits on the fitted channels plus new noise "
                f"({boot['failed']} failed)."]
        if "std" in boot:
            out += ["", "| quantity | propagated standard error | bootstrap standard deviation |",
                    "| --- | --- | --- |"]
            for k, v in boot["std"].items():
                prop = (s["std_error"][k] if k in s["std_error"]
                        else (opt or {}).get("std_error", {}).get(k))
                spread = "not determined" if v is None else f"{v:.3g}"
                out.append(f"| `{k}` | {_g(prop, 3)} | {spread} |")
            out += ["", *(f"- {t}" for t in boot.get("statements", []))]
        else:
            out += ["", "Too few replicates succeeded for a standard deviation."]
        out.append("")
    return "\n".join(out)


def goodness_table(s: dict) -> list[str]:
    """The goodness-of-fit tests of each channel, as report lines."""
    out = ["## Goodness of fit", "",
           "| channel | reduced χ² | p (χ², given noise) | runs (expected) | runs z | lag-1 "
           "autocorrelation | lag-1 z | passed |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    def num(x):
        return "—" if x is None else f"{x:.3g}"

    for c, g in s["goodness"].items():
        p = "— (noise estimated)" if g["p_chi2"] is None else f"{g['p_chi2']:.3g}"
        expected = ("one sign" if g.get("one_sign") else "—") if g["runs_expected"] is None else \
            f"{g['runs_expected']:.4g}"
        out.append(f"| {c} | {g['reduced_chi2']:.4g} | {p} | {g['runs']} ({expected}) | "
                   f"{num(g['runs_z'])} | {num(g['lag1_autocorrelation'])} | {num(g['lag1_z'])} | "
                   f"{'yes' if g['passed'] else '**no**'} |")
    return [*out, ""]


def write(rec, folder: str | Path, figures: bool = True) -> list[Path]:
    """report.md, then the figures of ``rec`` (a LoadedFit record) unless ``figures`` is False, into
    ``folder``."""
    folder = Path(folder)
    (folder / "report.md").write_text(markdown(rec.summary, figure_names(rec)))
    return [folder / "report.md", *(draw_figures(rec, folder) if figures else [])]


def draw_figures(rec, folder: str | Path, fmt: str = "png") -> list[Path]:
    """The figures of ``rec`` (a LoadedFit record) into ``folder``, as ``<name>.<fmt>``."""
    return [save(fig, Path(folder) / f"{Path(name).stem}.{fmt}", fmt, DPI)
            for name, fig in figures(rec).items()]


__all__ = ["FIGURES", "channels_figure", "correlation_figure", "figure_names", "figures", "markdown",
           "draw_figures", "optimum_figure", "write"]
