"""The optimal-control layer: the take-off as an optimal-control problem solved by direct collocation.

One job per module, in the order data flows:

    problem.py        what is optimised (decisions, controls, path limits, ending, continuation):
                      user input only, read from and written back to the ``optimize`` section
    settings.py       how it is solved (mesh, IPOPT, trust region, starts, verification)
    transcription.py  the collocation NLP: Mesh, Transcription and the Layout of its vectors
    solver.py         the one NLP builder (problem_solvers), one start (solve_start), optimize
    solution.py       OptimizationResult: save, load, sealed when the solve failed
    continuation.py   optima along a parameter, each warm-started from a prediction
    continuation_result.py  ContinuationResult: a continuation's optima as one result folder
    scenarios.py      shared decisions over several scenarios (speeds, athletes) as one NLP
"""

from .continuation import continuation
from .continuation_result import ContinuationResult
from .problem import Decision, Problem, load_problem, parse_problem
from .scenarios import ScenarioProblem, ScenarioResult, load_scenarios, optimize_scenarios
from .settings import Settings
from .solution import Attempt, OptimizationFailed, OptimizationResult
from .solver import nlp_bounds, optimize, problem_solvers, solve_start, sweep_start
from .transcription import Layout, Mesh, Transcription

__all__ = [
    "Attempt", "Decision", "Layout", "Mesh", "OptimizationFailed", "OptimizationResult", "Problem",
    "Settings", "Transcription", "continuation", "load_problem", "nlp_bounds", "optimize",
    "parse_problem", "problem_solvers", "solve_start", "sweep_start",
    "ScenarioProblem", "ScenarioResult", "load_scenarios", "optimize_scenarios",
    "ContinuationResult",
]
