"""The result of an optimisation: the best verified optimum, every start's record, the problem and
its settings; written to a result folder and read back from it. A single problem and several
scenarios sharing decisions have the same result and the same folder, with a trajectory per scenario.

A folder (written atomically, verified on load against its manifest, see :mod:`..folders`)::

    optimum.json      status, summary, every start, the problem (its ``optimize`` section, and its
                      ``scenarios`` section for several), config
    collocation.npz   the NLP solution w and its multipliers (a single problem's collocation
                      trajectory too)
    config.yaml       the config with its ``optimize`` (and ``scenarios``) section:
                      ``longjump-ocp optimize DIR/config.yaml`` solves the same problem again
    summary.json ...  a single problem: the IDAS re-simulation of the optimum (the folder is also a
                      simulation result folder) and its figures
    scenario_1/ ...   several scenarios: each scenario's IDAS re-simulation, a simulation result
                      folder of its own

A failed result is *sealed*: it has a status and a reason, but asking it for a decision, a
distance or the NLP solution raises :class:`OptimizationFailed` instead of handing out a number
that is no answer. An *inexact* one (a verified optimum of the smoothed laws that the exact
piecewise laws do not confirm within ``smoothing.tolerance``) keeps its numbers and its reason, but
is not ``ok``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .. import arguments as check
from .. import folders, plausibility
from ..config import Config, ConfigError, from_dict, read_choice, short, task_sections
from ..folders import ResultFolderError
from ..results import EXACT_ENTRIES, SimulationResult, smoothing_warning, versions
from . import text
from .design import SECTION as SCENARIOS
from .design import ScenarioProblem, parse_scenarios, single
from .nlp import bounds_of, nlp_of
from .problem import SECTION, Problem, parse_problem

KIND = "optimization"  #: the manifest kind of an optimisation folder
#: Arrays of the best start kept in collocation.npz beside the trajectory (for sensitivities).
SOLUTION_ARRAYS = ("w", "lam_x", "lam_g")


#: Every status of an optimisation result: ``optimal`` (the answer), ``local_optimum`` (converged
#: and verified, but a plausible point of the global check's scan jumps further: numbers kept, the
#: better point named, not ok), ``inexact`` (converged and verified by IDAS on the smoothed laws,
#: but beyond ``smoothing.tolerance`` of the exact laws: numbers kept, not ok), ``failed`` (sealed:
#: no numbers).
STATUSES = ("optimal", "local_optimum", "inexact", "failed")
#: The statuses whose result keeps its optimum (decision, distance, NLP solution, trajectory).
WITH_OPTIMUM = ("optimal", "local_optimum", "inexact")


class OptimizationFailed(ValueError):
    """A failed optimisation was asked for its answer (one line: the status and why)."""


@dataclass
class Attempt:
    """One start of K >= 1 scenarios: what IPOPT did and, when it converged, the optimum (one
    entry per scenario in each list; a single problem has one)."""

    guess: dict  #: the start: {"shared": {key: value}, "own": [{key: value} per scenario]}
    endings: list  #: each scenario's ending
    success: bool
    status: str
    iterations: int
    constraint_violation: float
    solve_time: float
    decisions: list = field(default_factory=list)  #: each scenario's decisions by key [config units]
    distances: list = field(default_factory=list)  #: each scenario's collocation distance [m]
    contact_times: list = field(default_factory=list)  #: [s]
    objective: float | None = None  #: the weighted mean distance [m] (a single problem's distance)
    w: np.ndarray | None = None
    lam_x: np.ndarray | None = None  # multipliers at the solution (bounds, constraints)
    lam_g: np.ndarray | None = None
    g: np.ndarray | None = None  #: the constraints at the solution (in this process only, not saved)
    intervals: int | None = None
    scenario_controls: list = field(default_factory=list)  #: each scenario's control values per interval
    scenario_knots: list = field(default_factory=list)  #: each scenario's interval boundaries [s]

    @property
    def ending(self) -> str:
        """The (first) scenario's ending."""
        return self.endings[0] if self.endings else "-"

    @property
    def decision(self) -> dict:
        """The (first) scenario's decisions by key (empty when the start failed)."""
        return dict(self.decisions[0]) if self.decisions else {}

    @property
    def distance(self) -> float | None:
        """The objective: a single problem's distance [m] (None when the start failed)."""
        return self.objective

    @property
    def contact_time(self) -> float | None:
        return self.contact_times[0] if self.contact_times else None

    @property
    def controls(self) -> dict:
        """The (first) scenario's control values per interval, by key."""
        return dict(self.scenario_controls[0]) if self.scenario_controls else {}

    @property
    def knots(self) -> list:
        return list(self.scenario_knots[0]) if self.scenario_knots else []

    def summary(self) -> dict:
        """Everything but the NLP arrays, JSON-ready (:meth:`from_summary` reads it back)."""
        return {k: getattr(self, k) for k in RECORD}

    @classmethod
    def from_summary(cls, doc: dict, **arrays) -> Attempt:
        return cls(**{k: doc[k] for k in RECORD if k in doc}, **arrays)


#: The entries of a start's record in a result's JSON.
RECORD = ("guess", "endings", "success", "status", "iterations", "constraint_violation", "solve_time",
          "decisions", "distances", "contact_times", "objective", "intervals", "scenario_controls",
          "scenario_knots")


def failed_summary(reason: str, iterations: int, t0: float, resimulated: float | None = None,
                   single: bool = True) -> dict:
    """The summary of a failed optimisation: its reason, and no answer (the entries of a single
    problem's summary, or with ``single`` False of several scenarios', set to None)."""
    empty = ({"distance": None, "decision": None, "contact_time": None, "resimulated_distance": resimulated}
             if single else {"objective": None, "shared": None, "scenarios": None})
    return {"status": "failed", **empty, "iterations": iterations, "solve_time": time.perf_counter() - t0,
            "reason": reason}


def exact_entries(resimulated: dict) -> dict:
    """The exact check's entries (:data:`~longjump_ocp.results.EXACT_ENTRIES`) of an optimum from
    the summary of its IDAS re-simulation (``smoothing_error`` = re-simulated - exact distance: IDAS
    on the smoothed and on the exact laws at the optimum's decisions)."""
    return {k: resimulated.get(k) for k in EXACT_ENTRIES}


def inexact_reason(resimulated: dict, config: Config) -> str | None:
    """Why an optimum whose IDAS re-simulation (on ``config``) has the summary ``resimulated`` is
    ``inexact`` (its exact check flagged: :data:`~longjump_ocp.results.FLAGGED_CHECKS`), or None."""
    warning = smoothing_warning(resimulated, config)
    return None if warning is None else f"the exact piecewise laws do not confirm it: {warning}"


def sealed_answer(result):
    """``result.best`` of a result with an optimum (:data:`WITH_OPTIMUM`); raises
    OptimizationFailed (with the result's status and reason) otherwise, so that a failed
    optimisation never hands out a number."""
    if result.status not in WITH_OPTIMUM or result.best is None:
        raise OptimizationFailed(f"optimisation {result.status}: no optimum "
                                 f"({result.summary.get('reason', 'no reason recorded')})")
    return result.best


def sections_of(problem: Problem | ScenarioProblem) -> dict:
    """The task sections that re-run ``problem``: ``optimize``, and ``scenarios`` for several."""
    return {SECTION: problem.to_dict()} if isinstance(problem, Problem) else problem.sections()


@dataclass
class OptimizationResult:
    """The best converged optimum over the starts, its verification, and every start's record: of a
    single problem, or of several scenarios sharing decisions (a trajectory per scenario)."""

    config: Config  # a single problem's with its optimal decisions applied; several scenarios': the base
    problem: Problem | ScenarioProblem  # with its solver settings (``problem.settings``)
    status: str  # one of STATUSES
    summary: dict
    attempts: list
    trajectories: list = field(default_factory=list)  # each scenario's IDAS re-simulation of the optimum
    best: Attempt | None = None
    collocation: dict = field(default_factory=dict)  # a single problem's collocation trajectory
    meta: dict = field(default_factory=versions)

    def __post_init__(self):
        check.attributes(self, config=check.instance(Config, "load_config(...)"),
                         problem=check.instance((Problem, ScenarioProblem),
                                                "the second item of load_problem(path)"),
                         status=lambda where, v: read_choice(where, v, STATUSES),
                         summary=check.mapping(), attempts=check.instance(list),
                         trajectories=check.instance(list))

    @property
    def single(self) -> bool:
        """Whether this is a single problem's result (its summary has ``decision`` and ``distance``;
        several scenarios' has ``shared``, ``scenarios`` and ``objective``)."""
        return isinstance(self.problem, Problem)

    @property
    def design(self) -> ScenarioProblem:
        """The problem as scenarios (a single problem is one, with nothing shared)."""
        return single(self.problem) if self.single else self.problem

    @property
    def trajectory(self) -> SimulationResult | None:
        """A single problem's IDAS re-simulation of its optimum (None when it failed, or for several
        scenarios: see :attr:`trajectories`)."""
        return self.trajectories[0] if self.single and self.trajectories else None

    @property
    def ok(self) -> bool:
        """True for an ``optimal`` result only (not ``local_optimum``, ``inexact`` or ``failed``)."""
        return self.status == "optimal"

    @property
    def answered(self) -> bool:
        """True when the result keeps its optimum (:data:`WITH_OPTIMUM`: optimal, local_optimum,
        inexact)."""
        return self.status in WITH_OPTIMUM

    def answer(self) -> Attempt:
        """The best start (decision, distance, NLP solution); raises OptimizationFailed if the
        optimisation failed (an ``inexact`` result answers)."""
        return sealed_answer(self)

    @property
    def decision(self) -> dict[str, float]:
        """The optimal decision values by key [config units] (the first scenario's; sealed when failed)."""
        return dict(self.answer().decision)

    @property
    def distance(self) -> float:
        """The optimal distance D* [m] of the collocation (several scenarios: their weighted mean;
        sealed when failed)."""
        return float(self.answer().objective)

    objective = distance

    @property
    def decisions(self) -> list[dict[str, float]]:
        """Each scenario's full decision (shared and own) [config units] (sealed when failed)."""
        return [dict(d) for d in self.answer().decisions]

    @property
    def distances(self) -> list[float]:
        """Each scenario's collocation distance [m] (sealed when failed)."""
        return list(self.answer().distances)

    @property
    def shared(self) -> dict[str, float]:
        """The shared decisions' optimal values [config units] (none for a single problem; sealed
        when failed)."""
        return {k: self.answer().decisions[0][k] for k in self.design.shared}

    def config_of(self, i: int) -> Config:
        """Scenario ``i``'s config with its optimal decisions (sealed when failed)."""
        return self.design.config_of(self.config, i).replace(**self.decisions[i])

    def headline(self) -> dict:
        """What a table of optima shows of this one (None where a failed result has no number): the
        decisions by name (a single problem's keys; several scenarios' :meth:`.ScenarioProblem.labels`),
        the distance (collocation; the weighted mean), the IDAS re-simulated one, the ending and the
        plausibility verdict (several scenarios: a limit broken in any of them)."""
        s = self.summary
        if self.single:
            return {k: s.get(k) for k in ("decision", "distance", "resimulated_distance", "ending",
                                          "plausibility")}
        rows = s.get("scenarios") or []
        return {"decision": self.design.labelled(self.decisions) if self.answered else None,
                "distance": s.get("objective"), "resimulated_distance": s.get("resimulated_objective"),
                "ending": " / ".join(r["ending"] for r in rows) or None,
                "plausibility": plausibility.merged([r["plausibility"] for r in rows]) if rows else None}

    @property
    def settings(self):
        return self.problem.settings

    def text(self) -> str:
        """The result on the terminal: the optimum (a single problem's decisions, or the shared and
        each scenario's), its distances by collocation, IDAS and the exact laws, the checks, the
        verdicts, and the reason of a result that is not ``optimal``."""
        if self.single:
            return "\n".join(text.single_lines(self.status, self.summary, self.answered))
        return "\n".join(text.scenario_lines(self.status, self.summary, self.answered, self.design.own))

    def nlp(self, cfg: Config | None = None):
        """(transcription, (lbw, ubw, lbg, ubg)) of the NLP a single problem's optimum was solved in
        (the one NLP of :func:`.nlp.nlp_of` for this result's problem, settings, ending and mesh);
        ``cfg`` (default: the result's) gives the model structure and the limits' config values."""
        best, cfg = self.answer(), cfg or self.config
        if not self.single:
            raise OptimizationFailed("the NLP of one problem: this result has several scenarios "
                                     "(its NLP is ocp.nlp.nlp_of over them)")
        p = self.problem
        tr = nlp_of(cfg, p.keys, 0, tuple((d.lower, d.upper) for d in p.decisions), (best.ending,),
                    p.settings, p.control_keys, best.intervals).scenarios[0]
        saved = {"w": np.size(best.w), "lam_g": np.size(best.lam_g)}
        if saved != {"w": tr.layout.nw, "lam_g": tr.layout.ng}:  # (e.g. saved by another version)
            raise OptimizationFailed(
                f"the stored solution ({saved['w']} unknowns, {saved['lam_g']} constraints) does not fit "
                f"the NLP this version builds for its problem ({tr.layout.nw}, {tr.layout.ng}): solve it "
                "again (longjump-ocp optimize FOLDER/config.yaml)")
        return tr, bounds_of(tr, cfg, p)

    def figure_note(self) -> str:
        """The line at the foot of the optimum's figures: its status, decisions on a bound, verdict."""
        s = self.summary
        parts = [f"optimize: {self.status}"]
        parts += [f"{b['key']} on its {b['bound']} bound ({b['value']:g})" for b in s.get("on_bound", [])]
        verdict = s.get("plausibility")
        if verdict is not None:
            broken = plausibility.violations(verdict)
            parts.append("plausible" if not broken else "NOT PLAUSIBLE: " + "; ".join(broken))
        return " · ".join(parts)

    def section(self) -> dict:
        """The ``optimize`` section that re-runs this problem."""
        return self.design.problem.to_dict()

    def save(self, folder: str | Path, draw=None) -> Path:
        """The folder of the module docstring, written atomically (whole or not at all). ``draw``:
        what draws its figures into a folder, ``draw(folder)``, after the data files (e.g.
        :func:`longjump_ocp.result_kinds.drawing` of this result; ``longjump_ocp.save_result`` saves
        with them); None: the data and config only (``longjump-ocp plot FOLDER`` draws them later)."""
        return folders.save(self, folder, draw=draw)

    def write(self, folder: str | Path, draw=None) -> Path:
        """The files of :meth:`save` and their manifest into the existing ``folder`` (not atomic):
        the data files and config.yaml first, then ``draw(folder)``'s figures, the manifest last."""
        folder = Path(folder)
        sections = sections_of(self.problem)
        doc = {"status": self.status, "summary": self.summary,
               "attempts": [a.summary() for a in self.attempts],
               # by identity: Attempts hold arrays, so == between two of them is no bool
               "best": next((i for i, a in enumerate(self.attempts) if a is self.best), None),
               "problem": self.section(), **({} if self.single else {SCENARIOS: sections[SCENARIOS]}),
               "config": self.config.to_dict(), "versions": self.meta}
        (folder / "optimum.json").write_text(json.dumps(doc, indent=2, default=float))
        arrays = dict(self.collocation)
        if self.best is not None:
            arrays.update({k: getattr(self.best, k) for k in SOLUTION_ARRAYS})
        if arrays:
            np.savez(folder / "collocation.npz", **{k: np.asarray(v) for k, v in arrays.items()})
        extra = {} if self.single else {"scenarios": list(self.design.names)}
        if self.trajectory is not None:
            # its config.yaml carries the optimize section, the manifest covers optimum.json too
            extra = self.trajectory.write_files(folder, sections)
        else:
            self.config.save(folder / "config.yaml", sections)
        if not self.single:
            for i, traj in enumerate(self.trajectories):
                (folder / scenario_folder(i)).mkdir()
                traj.write(folder / scenario_folder(i))
        if draw is not None:
            draw(folder)
        folders.finish(folder, KIND, **extra)
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> OptimizationResult:
        """Read a folder written by :meth:`save`, every file checked against its manifest, the
        config and problem against config.yaml. Raises :class:`ResultFolderError`."""
        _, files = folders.read_folder(folder, (KIND,), ("optimum.json", "config.yaml"))
        doc = folders.json_file(folder, files, "optimum.json",
                                ("status", "summary", "attempts", "best", "problem", "config"))
        try:
            config = from_dict(doc["config"])
            sections = {SECTION: doc["problem"], **({SCENARIOS: doc[SCENARIOS]} if SCENARIOS in doc else {})}
            problem = parse_sections(sections, config)
        except (ConfigError, AttributeError) as exc:
            raise ResultFolderError(folder, f"problem or config not valid ({exc})", "optimum.json") from None
        if _config_file(files["config.yaml"]) != (config, problem):
            raise ResultFolderError(folder, "differs from the problem and config in optimum.json",
                                    "config.yaml")
        arrays = folders.npz_file(folder, files, "collocation.npz") if "collocation.npz" in files else {}
        attempts = [Attempt.from_summary(a) for a in doc["attempts"]]
        best = None
        if doc["best"] is not None:
            best = attempts[doc["best"]]
            for k in SOLUTION_ARRAYS:
                setattr(best, k, arrays.pop(k, None))
        status = read_status(folder, doc, "optimum.json")
        kept = status in WITH_OPTIMUM
        if kept != (best is not None and best.w is not None):
            raise ResultFolderError(folder, f"status {status!r} does not match its solution", "optimum.json")
        trajectories = []
        if kept:
            trajectories = ([SimulationResult.load(folder)] if isinstance(problem, Problem) else
                            [SimulationResult.load(Path(folder) / scenario_folder(i))
                             for i in range(len(problem.scenarios))])
        return cls(config, problem, status, doc["summary"], attempts, trajectories, best=best,
                   collocation={k: (float(v) if v.ndim == 0 else v) for k, v in arrays.items()},
                   meta=doc.get("versions", {}))


def scenario_folder(i: int) -> str:
    """The sub-folder of scenario ``i``'s re-simulation in a result folder of several scenarios."""
    return f"scenario_{i + 1}"


def parse_sections(sections: dict, cfg: Config) -> Problem | ScenarioProblem:
    """The problem of the task sections ``sections`` (``optimize``, and ``scenarios`` for several),
    checked against ``cfg`` (one-line ConfigError)."""
    if SCENARIOS in sections:
        return parse_scenarios(sections[SCENARIOS], sections[SECTION], cfg)
    return parse_problem(sections[SECTION], cfg)


def read_status(folder, doc: dict, file: str) -> str:
    """The status of a result document ``doc`` (one of :data:`STATUSES`, the same as its summary's);
    ResultFolderError naming ``file`` otherwise."""
    status = doc["status"]
    if status not in STATUSES or not isinstance(doc["summary"], dict) \
            or doc["summary"].get("status") != status:
        raise ResultFolderError(folder, f"status {short(status)} is not one of {', '.join(STATUSES)} "
                                "or not its summary's", file)
    return status


def _config_file(data: bytes) -> tuple[Config, Problem | ScenarioProblem] | None:
    """The config and problem (:func:`parse_sections`) of a config.yaml's bytes; None when they do
    not parse."""
    try:
        doc = yaml.safe_load(data.decode())
        config = from_dict({k: v for k, v in doc.items() if k not in task_sections()})
        return config, parse_sections(doc, config)
    except (ConfigError, ValueError, KeyError, AttributeError, TypeError, yaml.YAMLError):
        return None
