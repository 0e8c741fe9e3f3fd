"""How an optimal-control problem is solved: the mesh, IPOPT, the trust region, the starts and the
verification of the optimum. Solver settings only; what is optimised is :mod:`.problem`.

Every field is an entry of the config's ``optimize`` section (the section holds the problem's
entries and these side by side), with its meaning, unit and allowed range in :data:`ENTRIES`;
:meth:`Settings.to_dict` writes them back so that they read again to the same settings.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..budget import JUMP_BYTES, JUMP_SECONDS
from ..config import Bounds, ConfigError, Entry, read_entries

#: Size limits of a problem. The NLP grows with intervals x degree (collocation points). Measured on
#: configs/optimal_technique.yaml (one start, no refine check): 40 x 3 points 0.4 s, 160 x 3 points
#: 2.4 s and +43 MB, i.e. at least ~5 ms and ~0.12 MB per point and solve (more for larger NLPs; the
#: refine check solves twice the intervals again, each start and continuation value solves anew).
#: The cost grows faster than linearly beyond that: configs/optimal_design.yaml at 400 x 3 points ran
#: 93 s (and did not converge), at 1000 x 3 points it was still factorising after 13 min at 2.3 GB,
#: so the limit stops where a solve stays within minutes.
MAX_INTERVALS = 400
MAX_DEGREE = 9  # ca.collocation_points supports Radau degrees 1..9
MAX_POINTS = 3 * MAX_INTERVALS  # intervals x degree (the refine check solves twice as many)
MAX_STARTS = 20  # multistart guesses
MAX_SWEEP_JUMPS = 200_000  # sweep_guess ** (number of decisions): batch-engine jumps (as studies.MAX_JUMPS)
POINT_SECONDS, POINT_BYTES = 5e-3, 1.2e5
HESSIANS = ("exact", "limited-memory")  #: IPOPT's hessian_approximation
REFINE_FROM = ("coarse", "simulation")  #: where the refinement check's re-solve starts


def nlp_cost(points: int) -> str:
    """The time and memory estimate of one solve on ``points`` collocation points (for errors)."""
    # linear in the points up to ~500 (measured), then at least quadratic (1200 points: 93 s)
    scale = max(1.0, points / 500)
    seconds = points * POINT_SECONDS * scale * scale  # (a product overflows to inf; ** would raise)
    return f"would need at least {points * POINT_BYTES / 1e9:.3g} GB / {seconds / 60:.3g} min per solve"


def sweep_cost(jumps: int) -> str:
    """The time and memory estimate of a batch-engine start grid of ``jumps`` jumps (for errors)."""
    return f"would need about {jumps * JUMP_BYTES / 1e9:.3g} GB / {jumps * JUMP_SECONDS / 60:.3g} min"


#: The scalar settings: kind, allowed range, meaning (units). Each is a field of :class:`Settings`.
ENTRIES: dict[str, Entry] = {
    "intervals": Entry("int", "collocation intervals N", lo=1, hi=MAX_INTERVALS,
                       why=lambda n: nlp_cost(3 * n)),
    "degree": Entry("int", "Radau collocation degree", lo=1, hi=MAX_DEGREE,
                    why="CasADi's Radau points go to degree 9"),
    "grading": Entry("number", "first interval this many times shorter than the last [-]",
                     Bounds(1.0, 1e3)),
    "end_grading": Entry("number", "last interval this many times shorter than the middle [-]",
                         Bounds(1.0, 1e3)),
    "max_iter": Entry("int", "IPOPT iterations per stage", lo=1, hi=100_000),
    "tol": Entry("number", "IPOPT tolerance [-]", Bounds(1e-14, 1e-2)),
    "trust_region": Entry("number", "trust region of each decision, fraction of its range [-]",
                          Bounds(0.0, 1.0, True)),
    "trust_region_shrink": Entry("number", "a failed trust-region round divides the radius by this [-]",
                                 Bounds(1.0, 100.0, True)),
    "trust_region_min": Entry("number", "the start fails when the radius falls below this, fraction of "
                              "the range [-]", Bounds(0.0, 1.0, True)),
    "trust_region_rounds": Entry("int", "trust-region rounds per start before it fails", lo=1, hi=10_000),
    "trust_region_edge": Entry("number", "a decision this close to the region's edge (scaled to [0, 1]) "
                               "is on it, and the region is moved [-]", Bounds(0.0, 1e-2, True)),
    "sweep_guess": Entry("int", "values per decision of the batch-engine start grid (0: off)", lo=0,
                         hi=MAX_SWEEP_JUMPS, why=lambda n: sweep_cost(n)),
    "verify_tolerance": Entry("number", "largest |IDAS re-simulation / collocation - 1| [-]",
                              Bounds(0.0, 1.0, True)),
    "refine_check": Entry("bool", "re-solve on twice the intervals and report the difference"),
    "refine_from": Entry("choice", "where the 2N re-solve starts: the coarse optimum interpolated onto the "
                         "finer mesh, or an IDAS simulation of its decision", choices=REFINE_FROM),
    "expand": Entry("bool", "evaluate each collocation interval as SX (CasADi's expand) inside the "
                    "MX graph: the same values, faster evaluation"),
    "fast_start": Entry("bool", "try one free IPOPT solve from the guess first (barrier from 1e-3), "
                        "taken only if it converged, does not jump shorter than the guess and moved no "
                        "decision onto a bound the distance falls towards; else the square problem and "
                        "the trust region"),
    "global_points": Entry("int", "points of the global check's batch-kernel scan of the decisions' box: "
                           "a full grid up to three decisions and controls, a Sobol' sample beyond (0: off)",
                           lo=0, hi=MAX_SWEEP_JUMPS, why=lambda n: sweep_cost(n)),
    "global_starts": Entry("int", "most starts from scanned basins that jump further than the answer",
                           lo=0, hi=MAX_STARTS),
    "global_tolerance": Entry("number", "a plausible scanned point beats the answer when it jumps further "
                              "by more than this, relative to the answer's IDAS distance [-]",
                              Bounds(0.0, 1.0, True)),
    "hessian": Entry("choice", "IPOPT's Hessian of the Lagrangian: exact (second derivatives) or "
                     "limited-memory (quasi-Newton, L-BFGS)", choices=HESSIANS),
}


@dataclass(frozen=True)
class Settings:
    """Solver settings of an optimisation (see :data:`ENTRIES` for each field's range)."""

    intervals: int = 40  #: N, collocation intervals of the contact phase
    degree: int = 3  #: d, Radau collocation degree
    grading: float = 4.0  #: first interval this many times shorter than the last (see Mesh)
    end_grading: float = 1.0  #: last interval this many times shorter than the middle ones
    max_iter: int = 150  #: IPOPT iterations per stage (square problem, each trust-region round)
    tol: float = 1e-8  #: IPOPT tolerance
    #: each decision is confined to this fraction of its range around its current value, re-centred
    #: until the optimum falls strictly inside (IPOPT from a distant guess wanders otherwise)
    trust_region: float = 0.05
    trust_region_shrink: float = 4.0  #: a failed round retries with the radius divided by this
    trust_region_min: float = 1e-3  #: below this radius the start has failed
    trust_region_rounds: int = 60  #: rounds per start before it has failed
    trust_region_edge: float = 1e-7  #: closer than this to an inner edge: on the edge (scaled units)
    #: further starts, each a tuple of (decision key, guess) pairs over the problem's guess
    multistart: tuple[tuple[tuple[str, float], ...], ...] = ()
    sweep_guess: int = 0  #: > 0: start from the best of a batch-engine grid, this many values per decision
    verify_tolerance: float = 0.005  #: |IDAS re-simulation / collocation - 1| above this: not optimal
    refine_check: bool = True  #: re-solve on twice the intervals and report the change
    refine_from: str = "coarse"  #: the 2N re-solve starts from the coarse optimum (or a simulation)
    expand: bool = True  #: each interval's equations as SX (CasADi's expand) inside the MX graph
    hessian: str = "exact"  #: IPOPT's hessian_approximation (exact or limited-memory)
    #: the global check: batch-kernel jumps over the decisions' box (0: off); the optimiser starts
    #: from at most ``global_starts`` scanned basins that beat its answer; beaten beyond
    #: ``global_tolerance`` (relative; the kernel's distances are within ~3e-4 of IDAS on the
    #: paper's ranges) the answer is a local optimum
    global_points: int = 256
    global_starts: int = 3
    global_tolerance: float = 1e-3
    #: one free solve from the guess first; the square problem and the trust region only if its
    #: answer fails the checks of solver.solve_start
    fast_start: bool = False

    def __post_init__(self):
        """The same checks as the ``optimize`` section (one-line ConfigError), for Python callers."""
        for name, spec in ENTRIES.items():
            object.__setattr__(self, name, spec.read(f"optimize.{name}", getattr(self, name)))
        points = self.intervals * self.degree
        if points > MAX_POINTS:
            raise ConfigError(f"optimize.intervals x degree = {self.intervals} x {self.degree} = {points} "
                              f"collocation points; {nlp_cost(points)}; at most {MAX_POINTS} allowed")
        if len(self.multistart) > MAX_STARTS:
            raise ConfigError(f"optimize.multistart: {len(self.multistart)} starts; at most {MAX_STARTS} "
                              "allowed")

    def to_dict(self) -> dict:
        """The settings as ``optimize`` entries (read back by :func:`read_settings`)."""
        d: dict[str, Any] = {name: getattr(self, name) for name in ENTRIES}
        d["multistart"] = [dict(s) for s in self.multistart]
        return d

    def replace(self, **changes) -> Settings:
        """These settings with ``changes`` (checked again)."""
        return dataclasses.replace(self, **changes)


def read_settings(data: dict, multistart: tuple = ()) -> Settings:
    """The settings entries of an ``optimize`` section (already checked for unknown entries), with
    the ``multistart`` starts read by the problem's parser (they name its decisions)."""
    return Settings(multistart=multistart, **read_entries("optimize", data, ENTRIES))


def solves_cost(n: int, data: dict) -> str:
    """The time estimate of ``n`` full solves of a problem with the ``optimize`` entries ``data``."""
    kw = read_entries("optimize", data, {k: ENTRIES[k] for k in ("intervals", "degree", "refine_check")})
    points = kw.get("intervals", Settings.intervals) * kw.get("degree", Settings.degree)
    points *= 3 if kw.get("refine_check", True) else 1  # the refine check solves 2N intervals again
    return f"{n} solves would need about {n * points * POINT_SECONDS / 60:.3g} min"
