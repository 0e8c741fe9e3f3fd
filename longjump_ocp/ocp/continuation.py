"""Optimal solutions along a parameter: each solve warm-started from a prediction of its optimum."""

from __future__ import annotations

from .. import arguments as check
from ..arguments import checked
from ..config import Config
from .problem import Problem, continuation_key, continuation_values
from .solution import OptimizationResult
from .solver import optimize


@checked(cfg=check.config, problem=check.instance(Problem, "the second item of load_problem(path)"),
         progress=check.progress)
def continuation(cfg: Config, problem: Problem, key: str, values, progress=None) -> list[OptimizationResult]:
    """Optimise at each value of ``key`` in turn (no multistart, no refine check). Each solve starts
    from a prediction: the previous optimum, or the secant through the previous two (first-order
    continuation), on the previous optimum's trajectory (warm, no IDAS simulation of the guess).
    ``progress(done, total, text)``, if given, is told after each value.

    ``cfg``: a Config, or the path or shipped name of a config file. ``key`` must be a numeric model
    key that is not a decision or control of ``problem`` (the optimiser sets those); ``values`` a
    non-empty list of its values, each valid with ``cfg``: all checked before the first solve."""
    key = continuation_key("continuation: key", key, (*problem.keys, *problem.control_keys))
    values = continuation_values("continuation: values", key, values, cfg)
    out = []
    prob = problem.with_settings(refine_check=False, multistart=())
    done: list[tuple[float, dict]] = []  # (value, optimal decision) of converged solves
    neighbour = None  # the last converged optimum: the next solve starts on its trajectory
    for i, v in enumerate(values):
        if done:
            guess = dict(done[-1][1])
            if len(done) >= 2 and done[-1][0] != done[-2][0]:
                (v1, d1), (v2, d2) = done[-2], done[-1]
                guess = {k: d2[k] + (d2[k] - d1[k]) * (float(v) - v2) / (v2 - v1) for k in d2}
            prob = prob.with_guess(guess)
        res = optimize(cfg.replace(**{key: float(v)}), prob, warm=neighbour)
        out.append(res)
        if res.ok:
            done.append((float(v), res.decision))
            neighbour = res.best
        if progress is not None:
            progress(i + 1, len(values), f"{key} = {v:g}")
    return out
