"""Parameter studies on the batch engine, every kind through one pipeline.

A study config is a model config (every model section, applied to every jump) plus a
``study`` section::

    study:
      kind: grid                    # or one_at_a_time, factorial, random, latin_hypercube, sobol,
                                    # monte_carlo
      x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 100}
      y: {key: touchdown.speed, values: [3, 4, 5]}       # optional second axis
      # one_at_a_time:  changes: [{key: muscle.mass, factor: 0.5},
      #                            {key: muscle.eccentric_enhancement, value: 1.4}]

The pipeline, one module per job:

- :mod:`~longjump_ocp.studies.design`: the ``study`` section and which jumps it runs (a grid is a
  two-axis factorial, one-at-a-time a list design, the sampled designs draw their points);
- :mod:`~longjump_ocp.studies.run`: the jumps in chunks, on a backend of
  :mod:`~longjump_ocp.studies.scheduler` (this process, or Dask workers), every kind;
- :mod:`~longjump_ocp.studies.dataset`: the one xarray layout of every kind's results (a dimension
  per varied key, named by it, with its values and units; ``change`` for one-at-a-time; ``sample``
  for sampled designs);
- :mod:`~longjump_ocp.studies.store`: the same chunks into a Zarr store that a killed run resumes;
- :mod:`~longjump_ocp.studies.alpha`: alpha_opt, the angle of attack of the longest jump (a grid's
  ridge along alpha0, and per jump of a design);
- :mod:`~longjump_ocp.studies.result`: :class:`StudyResult`, a grid's or one-at-a-time study's view
  of its Dataset, and its result folder;
- :mod:`~longjump_ocp.studies.gsa`: the global sensitivity analysis on the same engine;
- :mod:`~longjump_ocp.studies.text`: a study's result on the terminal.

Results hold, per cell, distance [m], flight_distance [m], x_E [m], takeoff_angle_deg,
energy_ratio [-] and contact_time [s]; cells without a take-off are NaN and their status says why.
Every number is under error control (:func:`longjump_ocp.batch.run_checked`): ``method`` tells per
cell whether it came from the batch kernel at its step, a refined step or IDAS, and a grid's and a
one-at-a-time study's ``reason`` gives one line per cell. Along alpha0 (a grid's x axis) the optimum
is refined between grid points on the batch engine (the maximum of a least-squares fit,
:data:`SCAN_POINTS`), not read off the grid; a cell that is not a long jump is never the optimum.
With ``alpha_opt: [lo, hi]`` every jump of a factorial or sampled design also gets the angle of
attack of its longest jump (:func:`best_alpha`: the same fitted maximum, searched from an
ALPHA_GRID-angle grid across [lo, hi]), which the global sensitivity analysis uses too.
"""

from ..budget import JUMP_BYTES, JUMP_SECONDS
from . import scheduler
from .alpha import (
    ALPHA,
    ALPHA_GRID,
    ALPHA_JUMPS,
    ALPHA_OUTPUTS,
    ALPHA_RANGE,
    EDGE_TOL,
    SCAN_POINTS,
    SCAN_WIDTH,
    VERTEX_DEGREE,
    VERTEX_HALF_WIDTH,
    VERTEX_POINTS,
    VERTEX_STEP_DIVISOR,
    VERTEX_TOL,
    best_alpha,
    fit_vertex,
    grid_ridge,
    read_alpha_range,
)
from .dataset import key_attrs, status_names, summary
from .design import (
    AXIS_ENTRIES,
    CHANGE_ENTRIES,
    DEFAULT_CHUNK,
    FACTOR_BOUNDS,
    KIND_ENTRIES,
    KINDS,
    MAX_CHANGES,
    MAX_CHUNK,
    MAX_JUMPS,
    MAX_LHS_SAMPLES,
    MAX_STORE_JUMPS,
    SAMPLED,
    SECTION,
    STUDY_ENTRIES,
    Axis,
    Change,
    Distribution,
    Range,
    Study,
    check_study_cost,
    design_bounds,
    design_points,
    design_vectors,
    load_study,
    parse_study,
)
from .result import StudyResult, load_dataset, save_dataset, study_derived_problem
from .run import chunks, run_chunk, run_design, run_study
from .scheduler import ClusterError, ClusterLost, open_backend, parse_scheduler
from .store import (
    StoreError,
    check_resumable,
    chunk_counts,
    missing_chunks,
    open_study,
    run_to_store,
    store_summary,
)
from .text import design_lines

__all__ = [
    "ALPHA", "ALPHA_GRID", "ALPHA_JUMPS", "ALPHA_OUTPUTS", "ALPHA_RANGE", "AXIS_ENTRIES", "CHANGE_ENTRIES",
    "DEFAULT_CHUNK", "EDGE_TOL", "FACTOR_BOUNDS", "JUMP_BYTES", "JUMP_SECONDS", "KINDS", "KIND_ENTRIES",
    "MAX_CHANGES", "MAX_CHUNK", "MAX_JUMPS", "MAX_LHS_SAMPLES", "MAX_STORE_JUMPS", "SAMPLED", "SCAN_POINTS",
    "SCAN_WIDTH", "SECTION", "STUDY_ENTRIES", "VERTEX_DEGREE", "VERTEX_HALF_WIDTH", "VERTEX_POINTS",
    "VERTEX_STEP_DIVISOR", "VERTEX_TOL", "Axis", "Change", "ClusterError", "ClusterLost", "Distribution",
    "Range", "StoreError", "Study", "StudyResult", "best_alpha", "check_resumable", "check_study_cost",
    "chunk_counts", "chunks", "design_bounds", "design_lines", "design_points", "design_vectors",
    "fit_vertex",
    "grid_ridge", "key_attrs", "load_dataset", "load_study", "missing_chunks", "open_backend", "open_study",
    "parse_scheduler", "parse_study", "read_alpha_range", "run_chunk", "run_design", "run_study",
    "run_to_store", "save_dataset", "scheduler", "status_names", "store_summary", "study_derived_problem",
    "summary",
]
