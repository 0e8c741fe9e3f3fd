"""The replication of the paper: run its cases for two readings, judge every row against
:mod:`~longjump_ocp.paper.targets`, write the report folder.

:func:`replicate` runs the paper's cases for a base config (default: the default config, the Fig. 2
case, PE slack length lambda = 1.4) and for the literal PE reading (the same config with lambda = 1)
and writes into ``out_dir``::

    replication.md      summary, one table per group of targets, detail tables, notes
    replication.json    the returned rows (see below)
    config.yaml         the base config and its ``replicate`` section: re-runs the report
    fig2/, fig2_literal_pe/          the Fig. 2 jump (plotting.jump.save_figures): Figs. 2A, 2B, 3A, 3B, 4
    alpha_opt_vs_v0.png              alpha_opt against v0 (Figs. 5 and 7), both readings
    fig6_distance_<reading>.png      distance against alpha0 for the Fig. 6 designs
    studies/<reading>/<study>/       the study results (StudyResult.save) and their contour plots

Where it is computed: single jumps (the Fig. 2 case and the phi0 variants, at v0,y = -0.4) with IDAS
(:func:`~longjump_ocp.simulate.simulate`); sweeps with the batch engine
(:func:`~longjump_ocp.studies.run_study`), Figs. 5-7 at v0,y = 0 as in the paper, the one-at-a-time
changes at the Fig. 2 case. alpha_opt is the refined optimum of a grid over alpha0 (50-85 deg, step
``alpha_step``).

Each row of the result: ``{group, item, paper, tolerance, project_default, project_literal_pe,
verdict_default, verdict_literal_pe}``; a verdict is ``"agrees"``, ``"differs: <project> vs <paper>
(<difference>)"`` or ``"not computed: <reason>"`` (:mod:`~longjump_ocp.paper.compare`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import arguments as check
from .. import folders
from ..arguments import checked
from ..batch import run_checked
from ..config import (
    Config,
    ConfigError,
    Entry,
    check_entries,
    from_dict,
    load_config,
    load_with_section,
    read_config_file,
    read_number,
    register_section,
)
from ..model import ModelStructure, build_model
from ..simulate import simulate
from ..studies import ALPHA, Axis, Study, StudyResult, run_study
from . import beyond, figures, markdown
from . import targets as T
from .cases import ALPHA_START, ALPHA_STEP, ALPHA_STEP_BOUNDS, ALPHA_STOP, LITERAL_PE_SLACK, Data
from .verdicts import build_rows

#: [deg] a finer grid costs more time, not more precision (alpha_opt is refined between grid points)
#: The config section of a replication folder's config.yaml (declared with the schema machinery).
SECTION = register_section("replicate", "a replication folder's config.yaml", entries={
    "alpha_step": Entry("number", "step of the alpha0 grids [deg] (alpha_opt is refined between grid "
                        "points)", ALPHA_STEP_BOUNDS),
}, defaults={"alpha_step": ALPHA_STEP}, check=lambda data, cfg, path: parse_section(data["replicate"]))
SPRING_MASS_ALPHA_START = 20.0  #: [deg] the spring-mass optimum falls below the muscle models' grid


# --------------------------------------------------------------------------- the cases

def _alpha_axis(step: float, start: float = ALPHA_START) -> Axis:
    n = int(round((ALPHA_STOP - start) / step)) + 1
    return Axis(ALPHA, tuple(float(v) for v in np.linspace(start, ALPHA_STOP, n)))


def _grid(cfg: Config, key: str, values, step: float, start: float = ALPHA_START) -> StudyResult:
    return run_study(cfg, Study("grid", _alpha_axis(step, start), Axis(key, tuple(float(v) for v in values))))


def batch_points(cfg: Config, changes: list[dict]) -> dict:
    """Single jumps, one per change dict, on the checked batch path (:func:`run_checked`: every
    reported number under error control, refined or re-run by IDAS where the kernel's is not)."""
    P = np.array([cfg.replace(**ch).vector() for ch in changes], dtype=float).T
    return run_checked(cfg, P)


def _energy_at_opt(cfg0: Config, res: StudyResult) -> np.ndarray:
    """E_E/E_0 at the refined alpha_opt of each y value (NaN where there is none)."""
    out = np.full(len(res.alpha_opt), np.nan)
    idx = [i for i, e in enumerate(res.alpha_opt) if math.isfinite(e["alpha_opt"])]
    if idx:
        key = res.study.y.key
        pts = batch_points(cfg0, [{ALPHA: res.alpha_opt[i]["alpha_opt"], key: res.alpha_opt[i]["y"]}
                                  for i in idx])
        out[idx] = pts["energy_ratio"]
    return out


STAGES = ("fig2", "phi0", "fig5", "fig5_energy", "fig6a", "fig6b", "fig6c", "one_at_a_time", "fig7_fl",
          "fig7_sm")  #: the computed stages of one reading, in order


def compute(cfg: Config, alpha_step: float, tick: Callable[[str], None]) -> Data:
    """Run every case of one reading; a failing stage is stored as its exception."""
    vals: dict[str, Any] = {}
    cfg0 = cfg.replace(**{"touchdown.vertical_speed": 0.0})  # the paper's studies
    spring = cfg0.replace(model="spring_mass")  # its leg stiffness: the config's (default: Fig. 7's)
    runs: dict[str, Callable[[], Any]] = {
        "fig2": lambda: simulate(cfg),
        "phi0": lambda: {phi: simulate(cfg.replace(**{"touchdown.knee_angle": phi})).summary
                         for phi in T.KNEE_ANGLES},
        "fig5": lambda: _grid(cfg0, "touchdown.speed", T.SPEEDS, alpha_step),
        "fig5_energy": lambda: _energy_at_opt(cfg0, Data(cfg, vals)["fig5"]),
        "fig6a": lambda: _grid(cfg0, "muscle.mass", T.MASSES, alpha_step),
        "fig6b": lambda: _grid(cfg0, "muscle.area_ratio", T.AREA_RATIOS, alpha_step),
        "fig6c": lambda: _grid(cfg0, "muscle.fibre_length_ratio", T.FIBRE_RATIOS, alpha_step),
        "one_at_a_time": lambda: run_study(cfg, Study("one_at_a_time",
                                                      changes=tuple(o.change for o in T.ONE_AT_A_TIME))),
        "fig7_fl": lambda: _grid(cfg0.replace(**{"muscle.force_length": True}), "touchdown.speed", T.SPEEDS,
                                 alpha_step),
        "fig7_sm": lambda: _grid(spring, "touchdown.speed", T.SPEEDS, alpha_step,
                                 start=SPRING_MASS_ALPHA_START),
    }
    for name in STAGES:
        try:
            vals[name] = runs[name]()
        except Exception as exc:  # noqa: BLE001 - reported in the rows that need it
            vals[name] = exc
        tick(name)
    return Data(cfg, vals)


# --------------------------------------------------------------------------- the config section

def parse_section(section: Any) -> dict:
    """The validated ``replicate`` section: ``{"alpha_step": deg}`` (one-line ConfigError)."""
    section = check_entries("replicate", {} if section is None else section, ("alpha_step",),
                            what="with 'alpha_step'")
    step = read_number("replicate.alpha_step", section.get("alpha_step", ALPHA_STEP), ALPHA_STEP_BOUNDS,
                       "step of the alpha0 grids", "deg")
    return {"alpha_step": step}


def load_replicate(path, overrides=None) -> tuple[Config, dict]:
    """A config for :func:`replicate` and its settings: a plain model config (default settings), or a
    replication folder's config.yaml with its ``replicate`` section."""
    if path is not None and SECTION in read_config_file(path):
        cfg, section = load_with_section(path, SECTION, overrides)
        return cfg, parse_section(section)
    return load_config(path, overrides), parse_section(None)


# --------------------------------------------------------------------------- entry point

#: What the replication's targets read besides the point mass: the muscle-tendon outputs.
MUSCLE_OUTPUTS = ("F_MTC", "F_CE", "eps_SE", "knee_angle", "P_CE")


@checked(cfg=check.optional(check.config), out_dir=check.path, progress=check.progress)
def replicate(cfg: Config | None = None, out_dir: str | Path = "replication", progress=None,
              alpha_step: float = ALPHA_STEP) -> dict:
    """Compute every replication target for ``cfg`` and its literal PE variant; write the report.

    Args:
        cfg: base config (default: the default config, the Fig. 2 case), or the path or shipped
            name of a config file.
        out_dir: folder for replication.md, replication.json, figures and study results, written
            atomically (whole or not at all, see :mod:`longjump_ocp.folders`); checked first.
        progress: optional ``progress(done, total, what)``, called after each computed stage.
        alpha_step: step of the alpha0 grids [deg] (alpha_opt is refined between grid points).

    Returns:
        The rows, by id (e.g. ``"fig2.distance"``): ``{group, item, paper, tolerance,
        project_default, project_literal_pe, verdict_default, verdict_literal_pe}``.
    """
    t0 = time.perf_counter()
    cfg = from_dict(None) if cfg is None else cfg
    model = build_model(ModelStructure.from_config(cfg))
    lacking = [name for name in MUSCLE_OUTPUTS if name not in model.output_names]
    if lacking:  # the paper's targets are those of its muscle model
        raise ConfigError(f"model = {cfg.model}: the replication checks the paper's two-segment "
                          f"muscle model, whose outputs ({', '.join(lacking)}) this model lacks (the "
                          "spring-mass results are part of it: Fig. 7); use model: two_segment")
    settings = parse_section({"alpha_step": alpha_step})
    out = folders.check_target(out_dir)  # before hours of computation, not after
    # the paper's model as published: no physiological limit narrows its optima or its alpha_opt
    # ridges (the paper has none); every study and optimum still carries its verdict
    paper = cfg.replace(**{"plausibility.constrain": False})
    configs = {"default": paper, "literal_pe": paper.replace(**{"muscle.pe_slack_length": LITERAL_PE_SLACK})}
    done = [0]

    def tick(reading: str):
        def inner(name: str) -> None:
            done[0] += 1
            if progress is not None:
                progress(done[0], len(configs) * len(STAGES), f"{reading}: {name}")
        return inner

    data = {r: compute(c, settings["alpha_step"], tick(r)) for r, c in configs.items()}
    rows = build_rows(data)
    foot = beyond.compare(paper)
    with folders.staging(out) as tmp:  # whole or not at all: markdown, JSON and figures agree
        written = figures.write_figures(tmp, data)
        cfg.save(tmp / "config.yaml", {SECTION: settings})
        (tmp / "replication.json").write_text(json.dumps(rows, indent=2, ensure_ascii=False))
        runtime = time.perf_counter() - t0
        (tmp / "replication.md").write_text(markdown.report(rows, data, runtime, written, tmp,
                                                            settings["alpha_step"], beyond.lines(foot)))
        folders.finish(tmp, "replication")
    return rows


def load(folder) -> dict:
    """The rows of a replication folder (verified against its manifest)."""
    _, files = folders.read_folder(folder, ("replication",), ("replication.json", "replication.md"))
    return folders.json_file(folder, files, "replication.json")
