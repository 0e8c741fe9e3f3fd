"""The optimal-control layer: the take-off as an optimal-control problem solved by direct collocation.

One job per module, in the order data flows:

    problem.py        what is optimised (decisions, controls, path limits, ending, continuation):
                      user input only, read from and written back to the ``optimize`` section
    settings.py       how it is solved (mesh, IPOPT, trust region, starts, verification)
    transcription.py  the collocation NLP: Mesh, Transcription and the Layout of its vectors
    design.py         what one optimisation solves: K >= 1 scenarios sharing some decisions (a single
                      problem is one scenario), and the ``scenarios`` section that describes them
    nlp.py            the one NLP object: the scenarios' transcriptions stacked, built once, its solvers
    solver.py         the one solve path: one start (solve_start), optimize, for K >= 1 scenarios
    solution.py       OptimizationResult (a trajectory per scenario): save, load, sealed when failed
    continuation.py   optima along a parameter, each warm-started from a prediction
    continuation_result.py  ContinuationResult: a continuation's optima as one result folder
    scenarios.py      designs across scenarios: each scenario's own optimum, the docs' answer table
"""

from .continuation import continuation
from .continuation_result import ContinuationResult
from .problem import Decision, Problem, load_problem, parse_problem
from .scenarios import ScenarioProblem, load_scenarios, optimize_scenarios
from .settings import Settings
from .solution import Attempt, OptimizationFailed, OptimizationResult
from .solver import nlp_bounds, optimize, problem_solvers, solve_start, sweep_start
from .transcription import Layout, Mesh, Transcription

__all__ = [
    "Attempt", "Decision", "Layout", "Mesh", "OptimizationFailed", "OptimizationResult", "Problem",
    "Settings", "Transcription", "continuation", "load_problem", "nlp_bounds", "optimize",
    "parse_problem", "problem_solvers", "solve_start", "sweep_start",
    "ScenarioProblem", "load_scenarios", "optimize_scenarios",
    "ContinuationResult",
]
