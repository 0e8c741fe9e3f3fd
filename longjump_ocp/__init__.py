"""longjump-ocp: the long-jump take-off model of Seyfarth, Blickhan & Van Leeuwen (2000) as CasADi
DAEs, simulated with IDAS (and, in later layers, swept, optimised and differentiated).

The public API::

    from longjump_ocp import load_config, simulate, SimulationResult, plots

    cfg = load_config("configs/fig2.yaml", ["touchdown.angle_of_attack=65"])
    res = simulate(cfg)                # one take-off, IDAS, take-off located to 1e-9 s
    res.summary["distance"]            # [m]
    res.save("results/fig2")           # summary.json, config.yaml, timeseries.csv/.npz
    res = SimulationResult.load("results/fig2")
    plots.save_figures(res, "results/fig2")   # the paper's Figs. 2A, 2B, 3A, 3B, 4
"""

from . import plots
from .config import Config, ConfigError, load_config
from .results import SimulationResult
from .simulate import simulate

__all__ = ["Config", "ConfigError", "SimulationResult", "load_config", "plots", "simulate"]
