"""Every figure of the package, in one style, labelled by the schema's symbols and units.

| module | figures |
| --- | --- |
| :mod:`.style` | the one style: figures on Agg (no pyplot), sizes, margins, resolution, save, notes |
| :mod:`.labels` | :func:`~.labels.label`: a key as name, symbol and unit (``angle of attack α0 [deg]``) |
| :mod:`.jump` | one take-off: the paper's Figs. 2A, 2B, 3A, 3B and 4, their panel, the controls u(t) |
| :mod:`.study` | grid and one-at-a-time studies: contours (Figs. 5, 6), alpha_opt (Fig. 7), lines, bars |
| :mod:`.sensitivity` | the sensitivity report's tornado chart, each bar with its value |
| :mod:`.gsa` | the global sensitivity report's indices with their intervals |
| :mod:`.fit` | a fit's channels and residuals, parameter correlations, the fitted athlete's optimum |
| :mod:`.continuation` | a continuation's decisions and distance against the continued key |
| :mod:`.paper` | the replication's figures and Fig. 7 |

The modules that compute results draw nothing themselves: their ``draw_figures`` call these. A
figure is a :class:`matplotlib.figure.Figure`; matplotlib is imported when the first one is drawn,
so importing the package (or this one) does not import it. The modules are loaded on first use
(``longjump_ocp.plotting.study``), so that a result that draws its figures loads only what it draws.
"""

from __future__ import annotations

import importlib

#: The modules of the package, each loaded on first use.
MODULES = ("style", "labels", "jump", "study", "sensitivity", "gsa", "fit", "paper", "continuation")


def __getattr__(name: str):
    if name in MODULES:
        return importlib.import_module(f".{name}", __name__)
    if name == "label":
        return importlib.import_module(".labels", __name__).label
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *MODULES, "label"})


__all__ = [*MODULES, "label"]
