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

:func:`save` writes ``fig7.json``, ``fig7.png`` and, given the config and problem, a ``config.yaml``
(the model config with its ``fig7`` and ``optimize`` sections) that re-runs the figure; :func:`load`
reads the data back.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from .. import folders
from ..config import (
    Config,
    ConfigError,
    check_entries,
    key_value,
    label,
    load_with_section,
    read_list,
    register_section,
    short,
)
from ..ocp import continuation, parse_problem
from ..plots import new_figure
from ..studies import ALPHA, Axis, Study, run_study

LABELS = {"spring_mass": "spring-mass (+)", "muscle": "muscle model (o)",
          "force_length": "with force-length (x)"}
MARKERS = {"spring_mass": "+", "muscle": "o", "force_length": "x"}


MAX_VARIANTS = 10  #: each variant is a full continuation and a sweep
#: The config section this layer reads (declared with the schema machinery, its entries documented).
SECTION = register_section("fig7", "configs/fig7.yaml", entries={
    "variants": f"a mapping of variant name to model config overrides {{key: value}} (at most "
                f"{MAX_VARIANTS}), each optionally with alpha_range: [min, max] [deg], the "
                "touchdown.angle_of_attack range of its decision and sweep; the section also needs an "
                "optimize section whose continuation is over touchdown.speed",
})


def load_fig7(path, overrides=None):
    """The model config, the ``optimize`` problem (a continuation over touchdown.speed) and the
    validated ``fig7`` variants ``{name: {"changes": {key: value}, "alpha_range": (lo, hi) or None}}``."""
    cfg, section = load_with_section(path, SECTION, overrides)
    section = check_entries("fig7", section, ("variants",), required=("variants",),
                            what="with 'variants', a mapping of name to overrides")
    variants = section["variants"]
    if not isinstance(variants, dict) or not variants:
        raise ConfigError(f"fig7.variants = {short(variants)}: must be a mapping of name to overrides")
    if len(variants) > MAX_VARIANTS:
        raise ConfigError(f"fig7.variants: {len(variants)} variants; at most {MAX_VARIANTS} allowed")
    _, opt = load_with_section(path, "optimize", overrides, example="configs/fig7.yaml")
    problem = parse_problem(opt, cfg)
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
    return cfg, problem, out


def run_fig7(cfg: Config, problem, variants: dict, alpha_step: float = 0.5, progress=None) -> dict:
    """For each variant: alpha_opt(v0) by continuation of the collocation optimum, and by the
    golden-refined sweep on the batch engine."""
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


def figure(data: dict) -> Figure:
    """alpha_opt against v0 of every variant: optimisation (lines with the variant's marker) and
    sweep (large open squares drawn on top: the two agree within a few tenths of a degree, so a line
    for the sweep would hide under the optimisation's)."""
    fig = new_figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.subplots()
    for name, d in data.items():
        v = np.array(d["speeds"], dtype=float)
        opt = np.array([np.nan if a is None else a for a in d["optimisation"]], dtype=float)
        line, = ax.plot(v, opt, "-", marker=MARKERS.get(name, "s"), label=f"{LABELS.get(name, name)}",
                        gid=f"{name} optimisation")
        ax.plot(v, np.array(d["sweep"], dtype=float), linestyle="none", marker="s", ms=9, mfc="none",
                mew=1.0, color=line.get_color(), zorder=3, gid=f"{name} sweep")
    ax.set_xlabel("approach speed v0 [m/s]")
    ax.set_ylabel("optimal angle of attack α_opt [deg]")
    ax.set_title("Fig. 7: α_opt against v0 (lines: optimisation; open squares: sweep)")
    ax.plot([], [], linestyle="none", marker="s", ms=9, mfc="none", color="0.3", label="sweep (batch kernel)")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    return fig


def task_sections(data: dict, problem) -> dict:
    """The ``fig7`` and ``optimize`` sections that re-run :func:`run_fig7` for ``data``: the variants
    with the alpha0 range each was run with."""
    variants = {name: {**d["changes"], "alpha_range": list(d["alpha_range"])} for name, d in data.items()}
    return {SECTION: {"variants": variants}, "optimize": problem.to_dict()}


def save(data: dict, folder, cfg: Config | None = None, problem=None) -> Path:
    """Write ``fig7.json`` and ``fig7.png`` into ``folder`` atomically (whole or not at all, see
    :mod:`longjump_ocp.folders`); returns the folder. With the ``cfg`` and ``problem`` that made
    ``data`` it also writes a ``config.yaml`` that re-runs it (``longjump-ocp fig7 FOLDER/config.yaml``)."""
    if (cfg is None) != (problem is None):
        raise ValueError("save: give both cfg and problem (for config.yaml) or neither")
    with folders.staging(folder) as tmp:
        if cfg is not None:
            cfg.save(tmp / "config.yaml", task_sections(data, problem))
        write(data, tmp)
    return Path(folder)


def write(data: dict, folder) -> Path:
    """The files of :func:`save` and their manifest into the existing ``folder`` (not atomic)."""
    folder = Path(folder)
    (folder / "fig7.json").write_text(json.dumps(data, indent=2, default=float))
    figure(data).savefig(folder / "fig7.png", dpi=150)
    folders.finish(folder, "fig7")
    return folder


def load(folder) -> dict:
    """The data of a Fig. 7 folder (``fig7.json``, verified against its manifest)."""
    _, files = folders.read_folder(folder, ("fig7",), ("fig7.json",))
    return folders.json_file(folder, files, "fig7.json")
