"""Running a study, every kind the same way: its jumps cut into chunks of ``study.chunk``, each chunk
a pure function of the study (:func:`run_chunk`), computed by a backend of
:mod:`longjump_ocp.studies.scheduler` (this process, or Dask workers) in any order, with the same
numbers; the results gathered into the study's Dataset (:func:`run_design`) or written chunk by
chunk into a store (:mod:`longjump_ocp.studies.store`).

A grid along alpha0 then gets its ridge, alpha_opt per y value, from the whole grid
(:func:`~longjump_ocp.studies.alpha.grid_ridge`, in this process: it needs every cell of a row).
"""

from __future__ import annotations

import numpy as np

from .. import arguments as check
from .. import plausibility
from ..arguments import checked
from ..batch import refuse_smoothing, run_checked
from ..config import Config, ConfigError, short
from .alpha import ALPHA, best_alpha, grid_ridge
from .dataset import dataset, variables
from .design import Study, check_study_cost, check_values, design_points, design_vectors
from .result import StudyResult
from .scheduler import InProcess

STUDY = check.instance(Study, "Study(...), or the second item of load_study(path)")


def chunks(study: Study) -> list[tuple[int, int]]:
    """The (start, stop) jump ranges of the study's chunks."""
    n, c = study.jumps, study.chunk
    return [(s, min(s + c, n)) for s in range(0, n, c)]


def run_chunk(cfg: Config, study: Study, start: int, stop: int) -> dict:
    """Jumps ``start .. stop - 1`` of the study: its :func:`~longjump_ocp.studies.dataset.variables`
    (outputs, ``status``, ``method``, ``plausible``, a grid's or one-at-a-time study's ``reason``,
    the alpha_opt ones if the study asks for them) and, for a sampled design, ``points`` (the
    design's values, (stop - start, keys))."""
    P = design_vectors(cfg, study, start, stop)
    out = run_checked(cfg, P)
    out["plausible"] = plausibility.jump_mask(cfg, out)
    if study.alpha_opt is not None:
        out["alpha_opt"], out["distance_opt"], out["alpha_opt_at_edge"] = best_alpha(cfg, P, *study.alpha_opt)
    res = {k: np.asarray(out[k], dtype=object if dtype == "str" else dtype)
           for k, (dtype, _) in variables(study).items()}
    if study.sampled:
        res["points"] = design_points(study, start, stop)
    return res


def has_ridge(study: Study) -> bool:
    """Whether a study's results include a grid's ridge (a grid whose x axis is alpha0)."""
    return study.kind == "grid" and study.x.key == ALPHA


def ridge(cfg: Config, study: Study, distance, plausible) -> list:
    """The ridge of a grid along alpha0 (:func:`has_ridge`) from its distances and plausible flags
    (flat, jump order): with ``plausibility.constrain`` (the default) through the plausible cells
    only (a longer jump outside the limits is shaded, not optimal)."""
    D = np.asarray(distance, dtype=float).reshape(study.shape)
    if cfg.plausibility.constrain:
        D = np.where(np.asarray(plausible).reshape(study.shape) == 1, D, np.nan)
    ys = study.y.values if study.y else (None,)
    return grid_ridge(cfg, design_vectors(cfg, study, 0, study.jumps), study.x.values, ys, D)


def gathered(parts: dict[int, dict], n: int) -> dict:
    """The per-jump arrays of chunks ``0 .. n - 1`` (``parts``: index -> :func:`run_chunk`'s result)
    in the design's order, whatever order they came in."""
    ordered = [parts[i] for i in range(n)]
    return {k: np.concatenate([p[k] for p in ordered]) for k in ordered[0]}


def check_runnable(cfg: Config, study: Study, in_memory: bool) -> None:
    """Everything refused before a study's first jump runs (one-line ConfigError): a config on
    smoothed laws, a study too large at ``cfg``'s step, a value ``cfg`` does not take."""
    refuse_smoothing(cfg, "a study")
    check_study_cost(cfg, study, in_memory=in_memory)
    check_values(cfg, study)


def gather(cfg: Config, study: Study, progress=None, backend=None) -> tuple[dict, list | None]:
    """Every jump of a study in memory, on ``backend``: its flat per-jump arrays (jump order: the
    C order of its shape, as :func:`gathered` gives them) and a grid's ridge along alpha0 (None
    without one). What :func:`run_design` labels as a Dataset and :func:`run_study` as a
    :class:`StudyResult`."""
    check_runnable(cfg, study, in_memory=True)
    backend = InProcess() if backend is None else backend
    spans = chunks(study)
    parts: dict[int, dict] = {}
    count = 0
    for i, res in backend.map(run_chunk, cfg, study, enumerate(spans)):
        parts[i] = res
        count += spans[i][1] - spans[i][0]
        if progress is not None:
            progress(count, study.jumps)
    flat = gathered(parts, len(spans))
    line = ridge(cfg, study, flat["distance"], flat["plausible"]) if has_ridge(study) else None
    return flat, line


@checked(cfg=check.config, study=STUDY, progress=check.progress)
def run_design(cfg: Config, study: Study, progress=None, backend=None):
    """Any study in memory (at most :data:`~longjump_ocp.studies.MAX_JUMPS` jumps; a larger design
    goes to a store, :func:`~longjump_ocp.studies.run_to_store`): its Dataset
    (:mod:`longjump_ocp.studies.dataset`). ``backend`` (from
    :func:`longjump_ocp.studies.scheduler.open_backend`; default: this process) computes the
    chunks; the Dataset is the same whichever does."""
    flat, line = gather(cfg, study, progress, backend)
    return dataset(cfg, study, flat, ridge=line)


@checked(cfg=check.config, study=STUDY, progress=check.progress)
def run_study(cfg: Config, study: Study, progress=None, backend=None) -> StudyResult:
    """A grid or one-at-a-time study (see :mod:`longjump_ocp.studies.design`) as a
    :class:`StudyResult`: the view of its Dataset, number for number what
    ``StudyResult.from_xarray(run_design(...))`` gives, made from the same gathered jumps without
    building the Dataset (xarray is imported when :meth:`StudyResult.to_xarray` or a result folder
    needs it). ``cfg``: a Config, or the path or shipped name of a config file (its model sections;
    the study is ``study``). A factorial or sampled design, which has no grid's result, is refused
    in one line, as is a study too large at ``cfg``'s ``batch.step``, before any jump runs."""
    if study.designed:
        raise ConfigError(f"run_study: study = {short(study)}: a {study.kind} design's result is its "
                          "Dataset: longjump_ocp.studies.run_design (in memory) or run_to_store (a Zarr "
                          "store); run_study runs grid and one_at_a_time studies")
    return StudyResult.from_flat(cfg, study, *gather(cfg, study, progress, backend))
