"""longjump-ocp: the long-jump take-off model of Seyfarth, Blickhan & Van Leeuwen (2000) as CasADi
DAEs: simulated with IDAS, swept on a compiled batch kernel, optimised by direct collocation, and
differentiated.

The public API (the notebooks use only this)::

    import longjump_ocp as lj

    cfg = lj.load_config("configs/fig2.yaml", ["touchdown.angle_of_attack=65"])
    res = lj.simulate(cfg)                         # one take-off, IDAS, take-off located to 1e-9 s
    res.summary["distance"], res.series["F_G"]     # [m], time series in SI units
    res.save("results/a65"); lj.SimulationResult.load("results/a65")
    lj.plots.figure_panel(res)                     # the paper's Figs. 2A, 2B, 3A, 3B, 4

    study = lj.Study("grid", lj.Axis("touchdown.angle_of_attack", (55, 60, 65, 70)),
                     lj.Axis("touchdown.speed", (6.0, 9.0)))
    sweep = lj.run_study(cfg, study)               # batch kernel; sweep.alpha_opt per speed
    lj.study_plots.contour(sweep)

    cfg, problem = lj.load_problem("configs/optimal_technique.yaml")
    opt = lj.optimize(cfg, problem)                # opt.summary["decision"], opt.trajectory
    lj.optimum_sensitivities(cfg, problem, opt)    # d D*/dp and d alpha_opt/dp by config key
    lj.jump_sensitivities(cfg)                     # d distance/dp at a fixed technique
"""

from . import plots, study_plots
from .config import Config, ConfigError, load_config
from .optimize import OptimizationResult, continuation, load_problem, optimize
from .results import SimulationResult
from .sensitivity import jump_sensitivities, optimum_sensitivities, ranking
from .simulate import simulate
from .studies import Axis, Change, Study, StudyResult, load_study, run_study

__all__ = [
    "Axis", "Change", "Config", "ConfigError", "OptimizationResult", "SimulationResult", "Study",
    "StudyResult", "continuation", "jump_sensitivities", "load_config", "load_problem", "load_study",
    "optimize", "optimum_sensitivities", "plots", "ranking", "run_study", "simulate", "study_plots",
]
