"""A fit's result as the terminal shows it."""

from __future__ import annotations

from .. import plausibility
from ..plotting.labels import unit
from .residuals import OFFSET_KEY


def summary_text(s: dict) -> str:
    """A fit on the terminal, from its summary ``s``: the estimate with its errors, the channels' residuals,
    the verdicts, the fitted athlete's optimum and the bootstrap; or why there is no estimate."""
    lines = [f"status: {s['status']}"]
    if s["status"] != "converged":
        lines.append(f"  {s['reason']}")
        if s["status"] == "misfit":
            lines += ["  no estimate: the model does not describe these data; per channel:",
                      *goodness_lines(s)]
        return "\n".join(lines)
    lines.append(f"  {s['data']['samples']} samples of {', '.join(s['data']['channels'])}"
                 + (" (synthetic data)" if s["data"]["synthetic"] else "")
                 + f"; reduced chi^2 {s['reduced_chi2']:.3f}, {s['evaluations']} evaluations, "
                 f"{s['seconds']:.2f} s")
    for k, v in s["estimate"].items():
        se, (lo, hi) = s["std_error"][k], s["ci95"][k]
        if v is None:
            lines.append(f"  {k:<32} not determined by these data: {s['not_determined'][k]}")
            continue
        u = "s" if k == OFFSET_KEY else unit(k)  # (the touch-down instant is no config key)
        band = f"± {se:.4g}  95 % [{lo:.6g}, {hi:.6g}] {u}" if se is not None else "not determined"
        flag = "" if s["identifiable"][k] else "  (not identifiable)"
        lines.append(f"  {k:<32} {v:.6g} {band}{flag}")
    lines += [f"  {t}" for t in s["identifiability"]["statements"]]
    for c, r in s["residual_rms"].items():
        n = s["noise"][c]
        lines.append(f"  {c}: residual rms {r:.4g}, noise {n['sigma']:.4g}"
                     + (" (estimated)" if n["estimated"] else " (given)"))
    if s.get("plausibility") is not None:
        lines += [f"  the fitted jump: {t}" for t in plausibility.text_lines(s["plausibility"])]
    opt = s.get("optimum")
    if opt:
        if opt.get("plausibility") is not None:
            lines += [f"  the optimum: {t}" for t in plausibility.text_lines(opt["plausibility"])]
        if opt["status"] != "converged":
            lines.append(f"  optimum: {opt['status']} ({opt.get('reason', '')})")
        else:
            lines.append("  the fitted athlete's optimum (± propagated standard error):")
            for k, v in opt["decision"].items():
                se = opt["std_error"][k]
                lines.append(f"    {k:<30} {v:.4f}"
                             + (f" ± {se:.3g}" if se is not None else " ± undetermined"))
            se = opt["std_error"]["distance"]
            lines.append(f"    {'distance [m]':<30} {opt['distance']:.4f}"
                         + (f" ± {se:.3g}" if se is not None else " ± undetermined"))
    boot = s.get("bootstrap")
    if boot and "std" in boot:
        lines.append(f"  bootstrap ({boot['replicates'] - boot['failed']} of {boot['replicates']} "
                     "replicates) standard deviations: "
                     + ", ".join(f"{k} {'not determined' if v is None else format(v, '.3g')}"
                                 for k, v in boot["std"].items()))
        lines += [f"  bootstrap: {t}" for t in boot.get("statements", [])]
    return "\n".join(lines)


def goodness_lines(s: dict) -> list[str]:
    """One line per channel: its residual rms and goodness-of-fit statistics."""
    def z(x):
        return "n/a" if x is None else f"{x:.3g}"

    out = []
    for c, g in s.get("goodness", {}).items():
        runs = "one sign" if g.get("one_sign") else f"z {z(g['runs_z'])}"
        p = "" if g["p_chi2"] is None else f" (p {g['p_chi2']:.2g})"
        chi2 = f"reduced chi^2 {g['reduced_chi2']:.3g}{p}"
        out.append(f"    {c}: residual rms {s['residual_rms'][c]:.4g}, {chi2}, runs {runs}, lag-1 "
                   f"autocorrelation {z(g['lag1_autocorrelation'])} (z {z(g['lag1_z'])})"
                   + ("" if g["passed"] else "  FAILS"))
    return out
