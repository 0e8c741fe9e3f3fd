"""The figure of the global sensitivity report (:mod:`longjump_ocp.gsa_report`): the indices of each
output per key with their confidence intervals."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .. import arguments as check
from ..arguments import checked
from .labels import factor, name, symbol, tick, unit
from .style import LEGEND_SIZE, REPORT_DPI, panel_figure, save_as, zero_line

if TYPE_CHECKING:
    from pathlib import Path

    from matplotlib.figure import Figure


def _output(out: str) -> str:
    """An output in words: ``jumping distance x_JD``."""
    return " ".join(p for p in (name(out), symbol(out)) if p)


@checked(doc=check.mapping("method", "keys", "outputs", "indices",
                           what="the document of a report: run_gsa(...) or load_gsa_report(folder)"))
def bar_chart(doc: dict) -> Figure:
    """One panel per output: S1 and ST per key with their confidence intervals (Sobol), or mu* and
    sigma with theirs (Morris, in the output's plotted unit); keys, named by name and symbol, in
    the order of the global ranking of the first output."""
    outs = doc["outputs"]
    first = doc["indices"][outs[0]]
    gi = "ST" if doc["method"] == "sobol" else "mu_star"
    keys = sorted(doc["keys"], key=lambda k: -abs(first[gi][k]))
    fig = panel_figure((7.5, 0.45 * len(keys) * len(outs) + 1.6 * len(outs)))
    axes = fig.subplots(len(outs), 1, squeeze=False)[:, 0]
    pos = list(range(len(keys)))[::-1]
    level = f"{100 * doc['confidence']:g} %"
    for ax, out in zip(axes, outs, strict=True):
        idx = doc["indices"][out]
        if doc["method"] == "sobol":
            for shift, index, colour in ((0.2, "S1", "tab:blue"), (-0.2, "ST", "tab:orange")):
                ax.barh([p + shift for p in pos], [idx[index][k] for k in keys], height=0.38,
                        xerr=[idx[f"{index}_conf"][k] for k in keys], color=colour, capsize=2,
                        label=f"{index} ({level} interval)", gid=f"{out} {index}")
            ax.set_xlabel(f"Sobol' index of the {_output(out)} [share of its variance]")
        else:
            f = factor(out)  # mu* and sigma are in the output's stored unit: plotted in its plotted one
            ax.barh([p + 0.2 for p in pos], [f * idx["mu_star"][k] for k in keys], height=0.38,
                    xerr=[f * idx["mu_star_conf"][k] for k in keys], color="tab:blue", capsize=2,
                    label=f"mu* ({level} interval)", gid=f"{out} mu_star")
            sigma_conf = idx.get("sigma_conf")  # absent in reports written before sigma had an interval
            ax.barh([p - 0.2 for p in pos], [f * idx["sigma"][k] for k in keys], height=0.38,
                    color="tab:gray",
                    xerr=None if sigma_conf is None else [f * sigma_conf[k] for k in keys], capsize=2,
                    label="sigma" if sigma_conf is None else f"sigma ({level} interval)", gid=f"{out} sigma")
            ax.set_xlabel(f"elementary effect on the {_output(out)} over the range [{unit(out) or '-'}]")
        ax.set_yticks(pos, [tick(k) for k in keys], fontsize="small")
        zero_line(ax, vertical=True)
        ax.legend(fontsize=LEGEND_SIZE, loc="lower right")
    axes[0].set_title(f"Global sensitivity ({doc['method']}, {doc['analysed_jumps']} jumps)")
    return fig


def save_bar_chart(doc: dict, folder: str | Path, fmt: str = "png") -> list[Path]:
    """The report's figure, ``gsa.<fmt>``, into ``folder``."""
    return [save_as(bar_chart(doc), folder, "gsa", fmt, REPORT_DPI)]


__all__ = ["bar_chart", "save_bar_chart"]
