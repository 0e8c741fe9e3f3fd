"""A fit's report: ``report.md`` and its figures, drawn from the summary and the channels only (so that
a fresh fit and one loaded from its folder give the same report). The figures are drawn by
:mod:`longjump_ocp.plotting.fit`:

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

from ..config import key_reference
from ..plotting import fit as plots
from ..plotting import style
from .section import UNITS

#: the figures a report may have (``correlation`` and ``optimum`` need a converged fit, and an optimum)
FIGURES = ("channels.png", "correlation.png", "optimum.png")


def _short(symbol: str) -> str:
    """``R_A`` of ``R_A = A_f / A_t``."""
    return symbol.split(" = ", 1)[0].strip()


def _symbol(summary: dict, key: str) -> str:
    return _short(summary.get("symbols", {}).get(key) or _doc_symbol(key))


def _doc_symbol(key: str) -> str:
    doc = next((r.doc for r in key_reference(key) if r.key == key), "")
    head = doc.split(":", 1)[0].strip()
    return head if head and len(head) < 20 and ":" in doc else key


def _g(x, digits: int = 6) -> str:
    return "—" if x is None else f"{x:.{digits}g}"


# --------------------------------------------------------------------------- figures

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
    draw = {"channels.png": lambda: plots.channels_figure(rec.t, rec.measured.channels, rec.fitted_channels,
                                                          rec.names, UNITS, s),
            "correlation.png": lambda: plots.correlation_figure(s),
            "optimum.png": lambda: plots.optimum_figure(s)}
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
    return [style.save_as(fig, folder, Path(name).stem, fmt, style.REPORT_DPI)
            for name, fig in figures(rec).items()]


__all__ = ["FIGURES", "figure_names", "figures", "markdown", "draw_figures", "write"]
