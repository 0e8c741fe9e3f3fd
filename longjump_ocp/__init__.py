"""longjump-ocp: the long-jump take-off model of Seyfarth, Blickhan & Van Leeuwen (2000) as CasADi
DAEs: simulated with IDAS, swept on a compiled batch kernel, optimised by direct collocation, and
differentiated.

The public API (the notebooks use only this)::

    import longjump_ocp as lj

    cfg = lj.load_config("configs/fig2.yaml", ["touchdown.angle_of_attack=65"])
    res = lj.simulate(cfg)                         # one take-off, IDAS, take-off located to 1e-9 s
    res.summary["distance"], res.series["F_G"]     # [m], time series in SI units
    res.save("results/a65"); lj.SimulationResult.load("results/a65")   # atomic; verified on load
    lj.read_folder("results/a65")                  # any result folder, checked against its manifest
    lj.load_result("results/a65")                  # any result folder, read back as its result
    lj.plotting.jump.figure_panel(res)             # the paper's Figs. 2A, 2B, 3A, 3B, 4

    study = lj.Study("grid", lj.Axis("touchdown.angle_of_attack", (55, 60, 65, 70)),
                     lj.Axis("touchdown.speed", (6.0, 9.0)))
    sweep = lj.run_study(cfg, study)               # batch kernel; sweep.alpha_opt per speed
    lj.plotting.study.contour(sweep)               # every figure is drawn by lj.plotting

    cfg, problem = lj.load_problem("configs/optimal_technique.yaml")
    opt = lj.optimize(cfg, problem)                # opt.decision, opt.distance, opt.trajectory
    opt.save("results/opt"); lj.OptimizationResult.load("results/opt")   # re-runs from its config.yaml
    lj.optimum_sensitivities(cfg, problem, opt)    # d D*/dp and d alpha_opt/dp by config key
    lj.jump_sensitivities(cfg)                     # d distance/dp at a fixed technique

    cfg, spec = lj.load_sensitivity("configs/sensitivity_fig2.yaml")
    lj.build_report(cfg, spec, "results/sens")     # the gradient report, the paper's changes beside it
    cfg, spec = lj.load_gsa("configs/global_sensitivity.yaml")   # keys, ranges, method
    doc = lj.build_gsa_report(cfg, spec, "results/gsa")   # Sobol' S1, ST beside the gradient ranking
    lj.replicate(lj.load_config(None), "results/replication")   # every number the paper reports
    cfg, problem, variants = lj.load_fig7("configs/fig7.yaml")
    lj.save_fig7(lj.run_fig7(cfg, problem, variants), "results/fig7", cfg, problem)
    cfg, spec, problem = lj.load_fit("configs/athlete.yaml")   # a measured take-off, what to fit
    fit = lj.fit_athlete(cfg, spec, problem)       # fit.estimate, fit.summary["std_error"], ["optimum"]
    lj.paper.targets.TARGETS["fig2.distance"]      # a paper number: value, unit, where in the paper

The command line (``longjump-ocp``) is built on these names only.
"""

import importlib

from . import shipped
from .config import Config, ConfigError, load_config
from .simulate import simulate  # (here: the name is also its module's, which an import of it binds here)
from .versions import package_version

# ``__version__``: from the installed package's metadata ("0+unknown" in a bare source tree), read
# at its first use (importlib.metadata costs ~17 ms of every command's start-up)

#: The rest of the public API, imported at its first use (PEP 562), so that importing one layer
#: (``longjump_ocp.config``: a script that only reads configs) does not import every other one:
#: name -> (module, its attribute; None for the module itself).
_LAZY = {
    "paper": (".paper", None), "plotting": (".plotting", None),
    "FitResult": (".fit", "FitResult"), "fit_athlete": (".fit", "fit_athlete"),
    "load_fit": (".fit", "load_fit"), "read_measured": (".fit", "read_measured"),
    "read_take_off": (".fit", "read_take_off"),
    "run_fit": (".fit", "run_fit"), "synthesize": (".fit", "synthesize"),
    "ResultFolderError": (".folders", "ResultFolderError"), "read_folder": (".folders", "read_folder"),
    "build_gsa_report": (".gsa_report", "build_gsa_report"),
    "load_gsa_report": (".gsa_report", "load_gsa_report"),
    "OptimizationResult": (".ocp", "OptimizationResult"), "continuation": (".ocp", "continuation"),
    "load_problem": (".ocp", "load_problem"), "optimize": (".ocp", "optimize"),
    "build_report": (".paper", "build_report"), "load_fig7": (".paper", "load_fig7"),
    "run_fig7": (".paper", "run_fig7"), "save_fig7": (".paper", "save_fig7"),
    "replicate": (".paper.replicate", "replicate"),
    "gsa_chart": (".plotting.gsa", "bar_chart"), "load_result": (".result_kinds", "load"),
    "save_result": (".result_kinds", "save"),
    "SimulationResult": (".results", "SimulationResult"),
    "jump_sensitivities": (".sensitivity", "jump_sensitivities"),
    "optimum_sensitivities": (".sensitivity", "optimum_sensitivities"),
    "ranking": (".sensitivity", "ranking"),
    "load_sensitivity": (".sensitivity_report", "load_sensitivity"),
    "Axis": (".studies", "Axis"), "Change": (".studies", "Change"), "Study": (".studies", "Study"),
    "StudyResult": (".studies", "StudyResult"), "load_study": (".studies", "load_study"),
    "run_study": (".studies", "run_study"),
    "GsaFailed": (".studies.gsa", "GsaFailed"), "GsaSpec": (".studies.gsa", "GsaSpec"),
    "load_gsa": (".studies.gsa", "load_gsa"), "run_gsa": (".studies.gsa", "run_gsa"),
}


def __getattr__(name: str):
    if name == "__version__":
        value = globals()[name] = package_version()
        return value
    try:
        module, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = importlib.import_module(module, __name__)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value  # (looked up once)
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "Axis", "Change", "Config", "ConfigError", "FitResult", "OptimizationResult", "SimulationResult", "Study",
    "StudyResult", "build_report", "continuation", "jump_sensitivities", "load_config", "load_fig7",
    "load_problem", "load_sensitivity", "load_study", "optimize", "optimum_sensitivities", "paper",
    "plotting",
    "GsaFailed", "GsaSpec", "build_gsa_report", "gsa_chart", "load_gsa", "load_gsa_report", "run_gsa",
    "fit_athlete", "load_fit", "read_measured", "read_take_off", "run_fit", "synthesize",
    "load_result", "ranking", "read_folder", "replicate", "save_result", "ResultFolderError", "run_fig7",
    "run_study", "save_fig7",
    "shipped", "simulate", "__version__",
]
