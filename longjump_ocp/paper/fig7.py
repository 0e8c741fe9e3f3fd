"""The paper's Fig. 7: the optimal angle of attack against the approach speed for the spring-mass
model, the muscle model and the muscle model with force-length, from optimisation (continuation
over v0) checked against the batch-engine sweeps, in one figure.

Config (``configs/fig7.yaml``): a model config, an ``optimize`` section whose ``continuation`` gives
the speeds, and a ``fig7`` section naming the variants as config overrides::

    fig7:
      variants:
        spring_mass: {model: spring_mass, alpha_range: [20, 89]}
        muscle: {alpha_range: [50, 89]}
        force_length: {muscle.force_length: true, alpha_range: [50, 89]}

``alpha_range`` (optional, default: the optimize section's bounds) bounds alpha0 for that variant,
in the optimisation and the sweep alike. The muscle models need the paper's range (>= 50 deg): at
flat angles (<= 30 deg) and high speeds the two-segment model has a second, higher maximum (at
12 m/s, 9.66 m at 20 deg against 8.56 m at 67 deg) reached by folding the knee to ~46 deg, outside
everything the paper studies.

:func:`save` writes ``fig7.json``, ``fig7.png`` and a ``config.yaml`` (the model config with its
``fig7`` and ``optimize`` sections) that re-runs the figure; :func:`load` reads the data back.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from .. import arguments as check
from .. import folders
from ..arguments import checked
from ..config import (
    Config,
    ConfigError,
    check_entries,
    key_value,
    label,
    load_with_section,
    read_config_file,
    read_list,
    register_section,
    short,
)
from ..ocp import Problem, continuation, parse_problem
from ..plotting import paper as paper_plots
from ..plotting import style
from ..studies import ALPHA, Axis, Study, run_study
from .cases import ALPHA_STEP_BOUNDS

MAX_VARIANTS = 10  #: each variant is a full continuation and a sweep
#: What the figure of a variant's results (from :func:`run_fig7`) is drawn from.
FIG7_ENTRIES = ("changes", "alpha_range", "speeds", "optimisation", "sweep")
#: The config section this layer reads (declared with the schema machinery, its entries documented).
SECTION = register_section("fig7", "configs/fig7.yaml", entries={
    "variants": f"a mapping of variant name to model config overrides {{key: value}} (at most "
                f"{MAX_VARIANTS}), each optionally with alpha_range: [min, max] [deg], the "
                "touchdown.angle_of_attack range of its decision and sweep; the section also needs an "
                "optimize section whose continuation is over touchdown.speed",
}, check=lambda data, cfg, path: parse_fig7(data, cfg))


@checked(path=check.config_file, overrides=check.overrides)
def load_fig7(path, overrides=None):
    """The model config, the ``optimize`` problem (a continuation over touchdown.speed) and the
    validated ``fig7`` variants ``{name: {"changes": {key: value}, "alpha_range": (lo, hi) or None}}``."""
    cfg, _ = load_with_section(path, SECTION, overrides)
    return (cfg, *parse_fig7(read_config_file(path), cfg))


def parse_fig7(data: dict, cfg: Config) -> tuple:
    """The ``optimize`` problem and the validated ``fig7`` variants of a config file's mapping ``data``."""
    section = check_entries("fig7", data[SECTION], ("variants",), required=("variants",),
                            what="with 'variants', a mapping of name to overrides")
    variants = section["variants"]
    if not isinstance(variants, dict) or not variants:
        raise ConfigError(f"fig7.variants = {short(variants)}: must be a mapping of name to overrides")
    if len(variants) > MAX_VARIANTS:
        raise ConfigError(f"fig7.variants: {len(variants)} variants; at most {MAX_VARIANTS} allowed")
    if "optimize" not in data:
        raise ConfigError("fig7: needs an optimize section whose continuation is over touchdown.speed "
                          "(see configs/fig7.yaml)")
    problem = parse_problem(data["optimize"], cfg)
    if problem.continuation_key != "touchdown.speed":
        raise ConfigError("optimize.continuation: fig7 needs {key: touchdown.speed, values: [...]}")
    out = {}
    for name, ch in variants.items():
        where = f"fig7.variants.{label(name)}"
        if ch is not None and not isinstance(ch, dict):
            raise ConfigError(f"{where} = {short(ch)}: must be a mapping of config keys to values")
        ch = dict(ch or {})
        rng = ch.pop("alpha_range", None)
        if rng is not None:
            rng = read_list(f"{where}.alpha_range", rng, 2, "numbers [min, max]")
            if len(rng) != 2:
                raise ConfigError(f"{where}.alpha_range = {short(rng)}: must be [min, max], min < max")
            lo, hi = (key_value(f"{where}.alpha_range[{i}]", ALPHA, v) for i, v in enumerate(rng))
            if not lo < hi:
                raise ConfigError(f"{where}.alpha_range = {short(rng)}: must be [min, max], min < max")
            rng = (lo, hi)
        try:
            cfg.replace(**ch)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        out[name] = {"changes": ch, "alpha_range": rng}
    return problem, out


@checked(cfg=check.config, problem=check.instance(Problem, "the second item of load_fig7(path)"),
         variants=lambda where, value: _variants(where, value),
         alpha_step=check.number(ALPHA_STEP_BOUNDS, "step of the alpha0 sweep [deg]"),
         progress=check.progress)
def run_fig7(cfg: Config, problem, variants: dict, alpha_step: float = 0.5, progress=None) -> dict:
    """For each variant: alpha_opt(v0) by continuation of the collocation optimum, and by the
    refined sweep on the batch engine. ``cfg``: a Config, or the path or shipped name of a
    config file; ``problem`` and ``variants`` as :func:`load_fig7` gives them."""
    if problem.continuation_key != "touchdown.speed":
        raise ConfigError("run_fig7: problem: its continuation must be over touchdown.speed "
                          "(optimize.continuation: {key: touchdown.speed, values: [...]})")
    speeds = problem.continuation_values
    out = {}
    for i, (name, spec) in enumerate(variants.items()):
        changes = spec["changes"]
        lo, hi = spec["alpha_range"] or (problem.decisions[0].lower, problem.decisions[0].upper)
        d0 = problem.decisions[0]
        prob = dataclasses.replace(problem, decisions=(dataclasses.replace(
            d0, lower=lo, upper=hi, guess=min(max(d0.guess, lo), hi)),) + problem.decisions[1:])
        c = cfg.replace(**changes)
        runs = continuation(c, prob, "touchdown.speed", speeds)
        sweep = run_study(c, Study("grid", Axis(ALPHA, tuple(np.arange(lo, hi + 1e-9, alpha_step))),
                                   Axis("touchdown.speed", tuple(speeds))))
        out[name] = {
            "changes": changes, "alpha_range": [lo, hi], "speeds": list(speeds),
            "optimisation": [r.summary["decision"][ALPHA] if r.ok else None for r in runs],
            "optimisation_distance": [r.summary["distance"] if r.ok else None for r in runs],
            "status": [r.summary["status"] for r in runs],
            "ending": [r.summary.get("ending") for r in runs],
            "sweep": [e["alpha_opt"] for e in sweep.alpha_opt],
            "sweep_distance": [e["distance"] for e in sweep.alpha_opt],
        }
        if progress is not None:
            progress(i + 1, len(variants), name)
    return out


def _variants(where: str, value) -> dict:
    """``variants`` as :func:`load_fig7` gives them: ``{name: {"changes": {key: value}, "alpha_range":
    (lo, hi) or None}}``, at most :data:`MAX_VARIANTS`."""
    if not isinstance(value, dict) or not value or len(value) > MAX_VARIANTS:
        raise ConfigError(f"{where} = {short(value)}: must be a mapping of 1 to {MAX_VARIANTS} variant names "
                          "to {changes, alpha_range} (the third item of load_fig7(path))")
    for name, spec in value.items():
        at = f"{where}[{short(name)}]"
        spec = check.mapping("changes", "alpha_range", what="{changes: {key: value}, alpha_range}")(at, spec)
        check.mapping()(f"{at}.changes", spec["changes"])
        rng = spec["alpha_range"]
        if rng is not None:
            given = check.numbers(f"{at}.alpha_range", rng, 2)
            ends = [key_value(f"{at}.alpha_range", ALPHA, v) for v in given]
            if len(ends) != 2 or not ends[0] < ends[1]:
                raise ConfigError(f"{at}.alpha_range = {short(rng)}: must be [min, max], min < max [deg]")
    return value


def _data(where: str, value) -> dict:
    """``data`` as :func:`run_fig7` gives it (or :func:`load` reads it)."""
    if not isinstance(value, dict) or not value:
        raise ConfigError(f"{where} = {short(value)}: must be what run_fig7(...) returns: a mapping of "
                          "variant names to their results")
    for name, entry in value.items():
        one = check.mapping(*FIG7_ENTRIES, what="one variant's results from run_fig7(...)")
        one(f"{where}[{short(name)}]", entry)
    return value


def task_sections(data: dict, problem) -> dict:
    """The ``fig7`` and ``optimize`` sections that re-run :func:`run_fig7` for ``data``: the variants
    with the alpha0 range each was run with."""
    variants = {name: {**d["changes"], "alpha_range": list(d["alpha_range"])} for name, d in data.items()}
    return {SECTION: {"variants": variants}, "optimize": problem.to_dict()}


@checked(data=_data, folder=check.path, cfg=check.config,
         problem=check.instance(Problem, "the second item of load_fig7(path)"), figures=check.flag)
def save(data: dict, folder, cfg: Config, problem, figures: bool = True) -> Path:
    """Write ``fig7.json``, the ``config.yaml`` that re-runs it (``longjump-ocp fig7
    FOLDER/config.yaml``: ``cfg`` and ``problem`` as :func:`run_fig7` took them, the variants from
    ``data``) and ``fig7.png`` (unless ``figures`` is False) into ``folder`` atomically (whole or not
    at all, see :mod:`longjump_ocp.folders`); returns the folder."""
    with folders.staging(folder) as tmp:
        cfg.save(tmp / "config.yaml", task_sections(data, problem))
        write(data, tmp, figures)
    return Path(folder)


def write(data: dict, folder, figures: bool = True) -> Path:
    """The files of :func:`save` and their manifest into the existing ``folder`` (not atomic)."""
    folder = Path(folder)
    (folder / "fig7.json").write_text(json.dumps(data, indent=2, default=float))
    if figures:
        draw_figures(data, folder)
    folders.finish(folder, "fig7")
    return folder


def draw_figures(data: dict, folder, fmt: str = "png") -> list[Path]:
    """The folder's figure, ``fig7.<fmt>``, into ``folder``, from its data
    (:func:`longjump_ocp.plotting.paper.fig7_figure`)."""
    return [style.save_as(paper_plots.fig7_figure(data), folder, "fig7", fmt, style.STUDY_DPI)]


def load(folder) -> dict:
    """The data of a Fig. 7 folder (``fig7.json``, verified against its manifest)."""
    _, files = folders.read_folder(folder, ("fig7",), ("fig7.json", "config.yaml"))
    return folders.json_file(folder, files, "fig7.json")
