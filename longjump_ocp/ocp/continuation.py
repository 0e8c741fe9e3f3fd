"""Optimal solutions along a parameter: each solve warm-started from a prediction of its optimum."""

from __future__ import annotations

from .. import arguments as check
from ..arguments import checked
from ..config import Config, ConfigError
from .design import ScenarioProblem
from .problem import Problem, continuation_key, continuation_values
from .solution import OptimizationResult
from .solver import optimize


def _predicted(done: list[tuple[float, list[dict]]], value: float) -> list[dict]:
    """Each scenario's decisions predicted at ``value`` from the converged solves ``done`` ((value,
    each scenario's decisions), in order): the last one, or the secant through the last two."""
    if len(done) < 2 or done[-1][0] == done[-2][0]:
        return [dict(d) for d in done[-1][1]]
    (v1, d1), (v2, d2) = done[-2], done[-1]
    return [{k: b[k] + (b[k] - a[k]) * (value - v2) / (v2 - v1) for k in b}
            for a, b in zip(d1, d2, strict=True)]


@checked(cfg=check.config,
         problem=check.instance((Problem, ScenarioProblem), "the second item of load_problem(path)"),
         progress=check.progress)
def continuation(cfg: Config, problem: Problem | ScenarioProblem, key: str, values,
                 progress=None) -> list[OptimizationResult]:
    """Optimise ``problem`` (a single problem, or several scenarios sharing decisions) at each
    value of ``key`` in turn (no multistart, no refine check). Each solve starts from a prediction:
    the previous optimum, or the secant through the previous two (first-order continuation), on the
    previous optimum's trajectory (warm, no IDAS simulation of the guess). ``progress(done, total,
    text)``, if given, is told after each value.

    ``cfg``: a Config, or the path or shipped name of a config file. ``key`` must be a numeric model
    key that is not a decision or control of ``problem`` (the optimiser sets those) nor a key a
    scenario sets; ``values`` a non-empty list of its values, each valid with ``cfg``: all checked
    before the first solve."""
    key = continuation_key("continuation: key", key, (*problem.keys, *problem.control_keys))
    if isinstance(problem, ScenarioProblem):
        for i, sc in enumerate(problem.scenarios):
            if key in dict(sc.values):
                raise ConfigError(f"continuation: key = {key}: set by scenario {i + 1} ({sc.name!r}); "
                                  "continue over a key no scenario sets")
    values = continuation_values("continuation: values", key, values, cfg)
    out = []
    prob = problem.with_settings(refine_check=False, multistart=())
    done: list[tuple[float, list[dict]]] = []  # (value, each scenario's decisions) of converged solves
    neighbour = None  # the last converged optimum: the next solve starts on its trajectory
    for i, v in enumerate(values):
        if done:
            guess = _predicted(done, float(v))
            prob = prob.with_guess(guess[0]) if isinstance(prob, Problem) else prob.with_guesses(guess)
        res = optimize(cfg.replace(**{key: float(v)}), prob, warm=neighbour)
        out.append(res)
        if res.ok:
            done.append((float(v), res.decisions))
            neighbour = res.best
        if progress is not None:
            progress(i + 1, len(values), f"{key} = {v:g}")
    return out
