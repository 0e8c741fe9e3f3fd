"""The figures of a fit's report (:mod:`longjump_ocp.fit.report`), drawn from the summary and the
channels only (so that a fresh fit and one loaded from its folder give the same figures):

- :func:`channels_figure`: each channel that entered the fit, measured (dots) and fitted (line)
  over the time from touch-down [ms], the residuals (fitted - measured) below; the data's contact
  end and the model's take-off marked;
- :func:`correlation_figure`: the parameter correlation matrix, the value written in each cell
  ("n/a" where a parameter is not determined), the parameters by their symbols;
- :func:`optimum_figure`: the fitted athlete's optimal decisions and distance, each with its
  propagated standard error (and, beside it, the bootstrap's mean and standard deviation when
  there is one).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .jump import KN_PER_N, MS_PER_S
from .labels import label, short
from .style import LEGEND_SIZE, panel_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

TIME = "time from touch-down t [ms]"  #: the time axis of the channels


def _ends(summary: dict | None) -> list[tuple[float | None, str, str]]:
    """The contact's ends to mark: ``(time [s], label, line style)`` of the data's contact end and
    the model's take-off, from the summary."""
    if summary and summary.get("contact_time"):
        ct, t0 = summary["contact_time"], summary.get("time_offset", {}).get("value", 0.0)
        return [(ct.get("data") + t0, "data: contact end", ":"),
                (ct.get("model") + t0, "model: take-off", "--")]
    if summary and summary.get("data", {}).get("contact_end") is not None:
        return [(summary["data"]["contact_end"], "data: contact end", ":")]
    return []


def channels_figure(t, measured: dict, fitted: dict | None, names, units: dict[str, str],
                    summary: dict | None = None) -> Figure:
    """Measured vs fitted per channel over time, residuals below (no residual row without a fit).

    ``units``: each channel's unit (``N`` or ``m``); forces are plotted in kN."""
    names = list(names)
    rows = 2 if fitted is not None else 1
    fig = panel_figure((4.2 * max(len(names), 1), 3.0 * rows + 0.6))
    axes = np.asarray(fig.subplots(rows, max(len(names), 1), sharex=True, squeeze=False))
    ms = np.asarray(t) * MS_PER_S
    ends = _ends(summary)
    for j, c in enumerate(names):
        scale, shown = (KN_PER_N, "kN") if units[c] == "N" else (1.0, units[c])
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
        ax.set_ylabel(f"{c} [{shown}]")
        ax.legend(fontsize=LEGEND_SIZE, loc="best")
        if fitted is not None:
            r = np.asarray(fitted[c]) - np.asarray(measured[c])
            rax = axes[1, j]
            rax.plot(ms, r, ".", ms=2.5, color="tab:blue", gid=f"{c} residual")
            rax.axhline(0.0, color="k", lw=0.6)
            rax.set_ylabel(f"residual of {c} [{units[c]}]")
            rax.set_xlabel(TIME)
        else:
            ax.set_xlabel(TIME)
    if summary and summary.get("data", {}).get("synthetic"):
        fig.suptitle("SYNTHETIC data (simulated, not measured)", color="tab:red")
    return fig


def correlation_figure(summary: dict) -> Figure:
    """The correlation matrix as a picture: values in the cells, "n/a" where not determined."""
    keys = list(summary["parameters"])
    k = len(keys)
    corr = np.array([[np.nan if summary["correlation"][a][b] is None else summary["correlation"][a][b]
                      for b in keys] for a in keys], dtype=float).reshape(k, k)
    size = 1.6 + 1.1 * k
    fig = panel_figure((size + 1.2, size))
    ax = fig.add_subplot()
    im = ax.imshow(np.ma.masked_invalid(corr), vmin=-1.0, vmax=1.0, cmap="RdBu_r", gid="correlation")
    ax.set_facecolor("0.85")  # n/a cells
    for i in range(k):
        for j in range(k):
            v = corr[i, j]
            text = "n/a" if not np.isfinite(v) else f"{v:+.2f}"
            ax.text(j, i, text, ha="center", va="center", fontsize=9,
                    color="white" if np.isfinite(v) and abs(v) > 0.6 else "black", gid=f"cell {i} {j}")
    labels = [short(key) for key in keys]
    ax.set_xticks(range(k), labels, rotation=30 if k > 3 else 0)
    ax.set_yticks(range(k), labels)
    ax.set_title("parameter correlation")
    fig.colorbar(im, ax=ax, shrink=0.8, label="correlation r [-]")
    return fig


def optimum_figure(summary: dict) -> Figure:
    """The optimum's decisions and distance, propagated standard errors (bootstrap beside); each
    panel's axis labelled by the name, symbol and unit of what it shows; a decision on its bound
    marked so (a dashed line at the bound: the optimum may lie beyond it)."""
    opt = summary["optimum"]
    boot = summary.get("bootstrap") or {}
    items = [*opt["decision"], "distance"]
    fig = panel_figure((2.6 * len(items) + 0.4, 3.4))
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
        if (opt.get("at_bound") or {}).get(key):  # an optimum on its bound: it may lie beyond
            bound = next((b for b in opt.get("on_bound") or [] if b.get("key") == key), {})
            ax.axhline(value, color="0.4", ls="--", lw=1, gid=f"{key} bound")
            ax.annotate(f"on its {bound.get('bound', '')} bound".replace("  ", " "), (0, value),
                        textcoords="offset points", xytext=(6, -12), fontsize="small", color="0.3")
        ax.set_xticks(range(len(ticks)), ticks)
        ax.set_xlim(-0.6, len(ticks) - 0.4)
        ax.set_ylabel(label(key))
        ax.ticklabel_format(axis="y", useOffset=False)
    fig.suptitle("the fitted athlete's optimum (± 1 standard error)")
    return fig


__all__ = ["channels_figure", "correlation_figure", "optimum_figure"]
