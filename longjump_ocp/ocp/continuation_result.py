"""The result of a continuation (optima along a parameter) as one result folder.

A folder (``longjump-ocp optimize CONFIG --out DIR`` for a config whose ``optimize`` section has a
``continuation``; written atomically, verified on load against its manifest, see :mod:`..folders`)::

    config.yaml        the config with its ``optimize`` section, continuation included (and its
                       ``scenarios`` section for several scenarios sharing decisions):
                       ``longjump-ocp optimize DIR/config.yaml`` runs the same continuation again
    continuation.json  the key, its values, and per value: status, decisions, distance (collocation;
                       several scenarios: their weighted mean), re-simulated distance (IDAS), ending,
                       plausibility verdict, reason
    run_1/ ...         each value's optimum as an optimisation result folder of its own, without
                       figures (optimum.json, collocation.npz, the re-simulation; a failed one keeps
                       its status and reason only), in the order of the values
    continuation.png   the decisions and the distance against the continued key, failed values marked
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .. import arguments as check
from .. import folders, plausibility
from ..config import Config
from ..folders import ResultFolderError
from .design import ScenarioProblem
from .problem import Problem
from .solution import OptimizationResult, _config_file, sections_of

KIND = "continuation"  #: the manifest kind of a continuation's folder
FILE = "continuation.json"


def _run_folder(i: int) -> str:
    return f"run_{i + 1}"


@dataclass
class ContinuationResult:
    """The optima of a continuation: ``runs[i]`` solved at ``problem.continuation_values[i]``."""

    config: Config  # the config the continuation started from
    problem: Problem | ScenarioProblem  # with its continuation (key and values)
    runs: list  # one OptimizationResult per value, in order

    def __post_init__(self):
        check.attributes(self, config=check.instance(Config, "load_config(...)"),
                         problem=check.instance((Problem, ScenarioProblem),
                                                "the second item of load_problem(path)"),
                         runs=check.instance(list))
        if self.problem.continuation_key is None \
                or len(self.runs) != len(self.problem.continuation_values):
            raise ValueError(f"ContinuationResult: {len(self.runs)} runs for a problem with "
                             f"{len(self.problem.continuation_values)} continuation values")

    @property
    def key(self) -> str:
        return self.problem.continuation_key

    @property
    def values(self) -> tuple[float, ...]:
        return tuple(self.problem.continuation_values)

    @property
    def decisions(self) -> list[str]:
        """The names of the decisions in :meth:`rows` (several scenarios: :meth:`.ScenarioProblem.labels`)."""
        return list(self.problem.keys if isinstance(self.problem, Problem) else self.problem.labels())

    @property
    def ok(self) -> bool:
        """True when every value's optimum is ``optimal``."""
        return all(r.ok for r in self.runs)

    def rows(self) -> list[dict]:
        """One row per value (continuation.json's ``results``): the value, status, decisions,
        distance, re-simulated distance, ending, plausibility verdict, reason and its folder; None
        where a failed value has no number."""
        out = []
        for i, (run, value) in enumerate(zip(self.runs, self.values, strict=True)):
            out.append({self.key: float(value), "status": run.status, **run.headline(),
                        "reason": run.summary.get("reason"), "folder": _run_folder(i)})
        return out

    def text(self) -> str:
        """The continuation on the terminal: one line per value (:func:`text_rows`)."""
        return "\n".join(text_rows(self.key, self.rows(), self.decisions))

    def save(self, folder: str | Path, draw=None) -> Path:
        """The folder of the module docstring, written atomically (whole or not at all). ``draw``:
        what draws its figure into a folder, ``draw(folder)`` (e.g.
        :func:`longjump_ocp.result_kinds.drawing` of this result); None: without continuation.png
        (``longjump-ocp plot DIR`` draws it later)."""
        return folders.save(self, folder, draw=draw)

    def write(self, folder: str | Path, draw=None) -> Path:
        """The files of :meth:`save` into the existing ``folder`` (not atomic): data and config.yaml
        first, then ``draw(folder)``'s figure, the manifest last."""
        folder = Path(folder)
        self.config.save(folder / "config.yaml", sections_of(self.problem))
        doc = {"key": self.key, "values": list(self.values), "results": self.rows()}
        (folder / FILE).write_text(json.dumps(doc, indent=2, default=float))
        for i, run in enumerate(self.runs):
            sub = folder / _run_folder(i)
            sub.mkdir()
            run.write(sub)
        if draw is not None:
            draw(folder)
        folders.finish(folder, KIND, key=self.key, values=len(self.values))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> ContinuationResult:
        """Read a folder written by :meth:`save`: every file checked against its manifest, each run
        loaded as the optimisation folder it is, and continuation.json against config.yaml and the
        runs. Raises :class:`ResultFolderError`."""
        _, files = folders.read_folder(folder, (KIND,), (FILE, "config.yaml"))
        doc = folders.json_file(folder, files, FILE, ("key", "values", "results"))
        parsed = _config_file(files["config.yaml"])
        if parsed is None or parsed[1].continuation_key is None:
            raise ResultFolderError(folder, "not a config with an optimize section that has a continuation",
                                    "config.yaml")
        config, problem = parsed
        if doc["key"] != problem.continuation_key or doc["values"] != list(problem.continuation_values) \
                or not isinstance(doc["results"], list) or len(doc["results"]) != len(doc["values"]):
            raise ResultFolderError(folder, "its key, values or results differ from the continuation in "
                                    "config.yaml", FILE)
        runs = [OptimizationResult.load(Path(folder) / _run_folder(i)) for i in range(len(doc["values"]))]
        res = cls(config, problem, runs)
        if _canonical(res.rows()) != _canonical(doc["results"]):
            raise ResultFolderError(folder, "its results differ from the optima in run_1/ ...", FILE)
        return res


def _canonical(rows: list) -> str:
    """The rows as JSON text: NaN equals NaN there, as in the file."""
    return json.dumps(rows, default=float, sort_keys=True)


def text_rows(key: str, rows: list[dict], decisions: list[str]) -> list[str]:
    """The continuation as a table on the terminal, one line per value."""
    lines = [f"  {key:<22} " + "  ".join(f"{n:>26}" for n in decisions)
             + "  distance [m]  ending  status  plausible"]
    for row in rows:
        dec = row["decision"] or {}
        vals = "  ".join(f"{dec.get(n, float('nan')):>26.3f}" for n in decisions)
        dist = "-" if row["distance"] is None else f"{row['distance']:.4f}"
        verdict = row.get("plausibility")
        plaus = "-" if verdict is None else ("yes" if verdict["plausible"] else
                                             "NO: " + "; ".join(plausibility.violations(verdict)))
        lines.append(f"  {row[key]:<22g} {vals}  {dist:>12}  {row.get('ending') or '-':<14} {row['status']}  "
                     f"{plaus}")
    return lines


__all__ = ["FILE", "KIND", "ContinuationResult", "text_rows"]
