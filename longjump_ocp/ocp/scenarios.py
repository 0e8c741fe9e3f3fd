"""Design decisions shared by several scenarios: one NLP for a muscle that must serve several
touch-down speeds (or several athletes) at once.

A *scenario* is one take-off: the base config with some model keys set (``touchdown.speed``,
``body.mass``, ``body.segment_length``, ...), a weight, and its own technique. The decisions of the
``optimize`` section are split in two: the *shared* ones (named in ``scenarios.shared``, e.g. the
muscle design R_A and R_ℓ) have one value for every scenario; every other decision (e.g. the angle
of attack α0, the knee angle φ0) is a *scenario decision*, chosen anew for each scenario. Each
scenario has its own contact phase (its own free contact time T_i and trajectory, its own ending
and path limits). The objective is the weighted mean of the distances,

    J = sum_i w_i D_i / sum_i w_i,

maximised over the shared decisions and every scenario's decisions at once::

    optimize:                                   # decisions, path limits, solver settings as usual
      decision:
        touchdown.angle_of_attack: {min: 40, max: 89, guess: 65}
        muscle.area_ratio: {min: 20, max: 1000, guess: 100}
      max_tendon_strain: 0.08
    scenarios:
      shared: [muscle.area_ratio]               # one value for all; the other decisions per scenario
      cases:
        - {name: "6 m/s", set: {touchdown.speed: 6}}
        - {name: "10 m/s", set: {touchdown.speed: 10}, weight: 2, guess: {touchdown.angle_of_attack: 55}}

The NLP stacks the scenarios' collocation transcriptions (:mod:`.nlp`): the shared decisions
appear once at the top of the decision vector, then each scenario's own part, and the constraints
are the scenarios' constraint vectors one after the other. The scenarios are coupled only through
the shared decisions, so the KKT matrix is block-arrowhead.

It is solved by the one solve path of every optimisation (:func:`.solver.optimize`, on the one NLP
of :mod:`.nlp`; a single problem is the case of one scenario): the square problem (every decision
fixed) first, then the free problem in trust-region rounds on every decision, optionally from the
best point of a batch-kernel grid (``optimize.sweep_guess``: the grid of the shared decisions times,
per scenario, the grid of its own decisions), with controls, the fast start and the retries of
the single problem. Every scenario's optimum is
re-simulated with IDAS and must reproduce its collocation distance within
``optimize.verify_tolerance``, and is evaluated on the exact piecewise laws: where a scenario's exact
distance differs by more than ``smoothing.tolerance``, the result is "inexact" (its numbers kept, not
optimal); ``refine_check`` re-solves on twice the intervals. The result is the one
:class:`.OptimizationResult` of every optimisation, with a trajectory per scenario; a failed solve
is never an answer: it is then sealed.
"""

from __future__ import annotations

from ..config import Config
from .design import (
    MAX_SCENARIOS,
    SECTION,
    Scenario,
    ScenarioProblem,
    has_scenarios,
    load_scenarios,
    parse_scenarios,
)
from .solution import OptimizationResult
from .solver import optimize

__all__ = ["MAX_SCENARIOS", "SECTION", "Scenario", "ScenarioProblem", "answer_table",
           "has_scenarios", "load_scenarios", "optimize_scenarios", "parse_scenarios", "per_scenario_optima"]


def optimize_scenarios(cfg: Config, design: ScenarioProblem, progress=None) -> OptimizationResult:
    """:func:`.solver.optimize` of a multi-scenario ``design`` (the one solve path)."""
    return optimize(cfg, design, progress)


def per_scenario_optima(cfg: Config, design: ScenarioProblem, progress=None) -> list:
    """Each scenario's own best design: every decision free for that scenario alone
    (:meth:`ScenarioProblem.alone`, an :class:`.OptimizationResult` each). No scenario of the shared
    design can beat these."""
    out = []
    for i, sc in enumerate(design.scenarios):
        out.append(optimize(cfg, design.alone(i)))
        if progress is not None:
            progress(i + 1, len(design.scenarios), sc.name)
    return out


def answer_table(data: dict) -> str:
    """The markdown table of the docs page on designs across speeds, from the numbers that
    ``benchmarks/design_across_speeds.py`` computes (``docs/design_across_speeds.json``): each speed's
    own best design beside the all-round design, IDAS distances, and what each speed gives up."""
    ar = data["all_round"]
    lines = ["| v0 [m/s] | own best R_A | own best R_ℓ | own best α0 [°] | own best D [m] | all-round α0 [°] "
             "| all-round D [m] | given up [cm] | tendon strain, all-round [%] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for i, v in enumerate(data["speeds"]):
        own = data["per_speed"][i]
        dec = own["decision"]
        lost = 100 * (ar["resimulated"][i] - own["resimulated"])
        lines.append(f"| {v:g} | {dec['muscle.area_ratio']:.1f} | {dec['muscle.fibre_length_ratio']:.3f} | "
                     f"{dec['touchdown.angle_of_attack']:.2f} | {own['resimulated']:.3f} | "
                     f"{ar['alpha'][i]:.2f} | {ar['resimulated'][i]:.3f} | {lost:+.1f} | "
                     f"{100 * ar['max_tendon_strain'][i]:.2f} |")
    own_mean = sum(w * p["resimulated"] for w, p in zip(data["weights"], data["per_speed"], strict=True))
    lines += ["", f"All-round design: R_A = {ar['shared']['muscle.area_ratio']:.1f}, "
              f"R_ℓ = {ar['shared']['muscle.fibre_length_ratio']:.3f}; mean distance "
              f"{ar['resimulated_objective']:.3f} m (IDAS; collocation {ar['objective']:.3f} m), against "
              f"{own_mean:.3f} m if every speed had its own muscle. Solved in {ar['iterations']} IPOPT "
              "iterations."]
    return "\n".join(lines)
