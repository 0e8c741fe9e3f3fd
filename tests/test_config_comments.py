"""The comments of the shipped configs say what their keys say.

Every figure in a shipped config's comments must be a value the config runs with: a number written
in its YAML (axis ends and values, ranges, factors, guesses), a model value it resolves to (its own
or the default), or one derived from them the way the comments state it (a factor as a per cent
change, an axis step, a study's number of jumps, a length from a ratio). The figures a comment
quotes from the paper (after "paper:" or "Paper:"), figure numbers and years are the paper's, not
the config's. What is left over is listed per config below with why it is not a key; a figure that
is neither (a stale range, a changed sample size) fails the test."""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import pytest
import yaml

from longjump_ocp.config import load_config

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "configs").glob("*.yaml"))

#: figures in comments that are prose, not values of a key: per config, figure -> why
PROSE = {
    "athlete.yaml": {"2": "the noise level the synthetic data were made with (athlete_truth.yaml, synth)",
                     "70": "a commented-out example of fit.noise"},
    "design_across_speeds.yaml": {"8": "the tendon-strain limit in %: 0.08 is its key's value"},
    "fig7.yaml": {"30": "where the two-segment model's second maximum starts (a finding, not a key)",
                  "16": "k in kN/m: 16000 N/m is the key's value"},
    "optimal_design.yaml": {"8": "the tendon-strain limit in %: 0.08 is its key's value",
                            "1e17": "IPOPT's inertia correction on this problem (why L-BFGS)"},
    "population_alpha_opt.yaml": {"11": "the alpha_opt search's grid (studies.ALPHA_GRID)",
                                  "9": "the alpha_opt search's scan (studies.SCAN_POINTS)",
                                  "44": "about 1 + ALPHA_JUMPS jumps per design",
                                  "45": "the flat angles of the few weak designs (a finding)"},
    "optimal_technique.yaml": {"3": "the collocation degree, optimize.degree's default"},
    "optimal_excitation.yaml": {"60": "the preactivation in %: 0.6 is its key's value"},
    "optimal_speed_continuation.yaml": {"5.5": "the speed below which the ending changes (a finding)"},
}

_FIGURE = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w.]*[A-Za-z_(])")


def _comments(text: str) -> str:
    """The comment text of a YAML file (what follows ``#`` on each line), the paper's own figures cut."""
    parts = [line.split("#", 1)[1] for line in text.splitlines() if "#" in line]
    prose = " ".join(parts)
    prose = re.sub(r"\(paper:[^)]*\)", " ", prose, flags=re.I)  # the paper's figures, quoted
    prose = re.sub(r"Paper:.*", " ", prose)                      # ... and to the end, after "Paper:"
    prose = re.sub(r"Fig(?:ure)?s?\.?\s*\d+[A-C]?", " ", prose)  # figure numbers
    prose = re.sub(r"\b(?:19|20)\d\d\b", " ", prose)             # years of the references
    prose = re.sub(r"\^-?\d+", " ", prose)                       # powers of units (N m^-2)
    return prose


def _numbers(data) -> list[float]:
    """Every number in a parsed YAML document."""
    if isinstance(data, bool):
        return []
    if isinstance(data, (int, float)):
        return [float(data)]
    if isinstance(data, dict):
        return [x for v in data.values() for x in _numbers(v)]
    if isinstance(data, list):
        return [x for v in data for x in _numbers(v)]
    return []


def _factors(data) -> list[float]:
    """Every number under a ``factor`` key (a change or range relative to the default)."""
    if isinstance(data, dict):
        own = _numbers(data["factor"]) if "factor" in data else []
        return own + [f for k, v in data.items() if k != "factor" for f in _factors(v)]
    if isinstance(data, list):
        return [f for v in data for f in _factors(v)]
    return []


def _axes(data) -> list[dict]:
    """Every mapping in the document with start/stop/num (an axis) ."""
    if isinstance(data, dict):
        own = [data] if {"start", "stop", "num"} <= set(data) else []
        return own + [a for v in data.values() for a in _axes(v)]
    if isinstance(data, list):
        return [a for v in data for a in _axes(v)]
    return []


def _values(path: Path, data) -> set[float]:
    """The values the config runs with, and those derived from them as comments state them."""
    written = _numbers(data)
    cfg = load_config(path)
    resolved = [float(v) for v in cfg.vector()]
    derived = [round(abs(1 - f) * 100, 6) for f in _factors(data)]  # a factor as a per cent change
    derived += [round(f * 100, 6) for f in itertools.chain(written, resolved) if 0 < f < 1]  # per cent
    for ax in _axes(data):
        if ax["num"] > 1:
            derived.append((ax["stop"] - ax["start"]) / (ax["num"] - 1))  # the axis step
    derived.append(cfg.get("muscle.fibre_length_ratio") * cfg.get("muscle.length"))  # l_f
    study = data.get("study") if isinstance(data, dict) else None
    if isinstance(study, dict):
        derived += _study_sizes(study)
    return {float(v) for v in itertools.chain(written, resolved, derived)}


def _study_sizes(study: dict) -> list[float]:
    """The number of jumps a study runs (axes' product, samples, changes)."""
    sizes = []
    axes = study.get("axes") or [v for k, v in study.items() if k in ("x", "y") and isinstance(v, dict)]
    if axes:
        n = 1
        for ax in axes:
            n *= ax.get("num") or len(ax.get("values", []))
        sizes.append(float(n))
    if "samples" in study:
        sizes.append(float(study["samples"]))
    return sizes


def _close(x: float, values: set[float]) -> bool:
    return any(math.isclose(x, v, rel_tol=1e-9, abs_tol=1e-12) for v in values)


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_every_figure_in_a_configs_comments_is_a_value_it_runs_with(path):
    stale = _stale(path)
    assert not stale, f"{path.name}: the comments state {stale}, which no key of the config holds"


def _stale(path: Path) -> list[str]:
    """The figures of ``path``'s comments that are neither a value it runs with nor listed prose."""
    text = path.read_text(encoding="utf-8")
    values = _values(path, yaml.safe_load(text) or {})
    allowed = PROSE.get(path.name, {})
    return [f for f in _FIGURE.findall(_comments(text))
            if f.lstrip("+-") not in allowed and not _close(abs(float(f)), values)]


def test_a_comment_that_disagrees_with_its_keys_is_found(tmp_path):
    path = tmp_path / "gsa.yaml"
    path.write_text("# over +-20 % of the stress (sigma_max [N m^-2]) and alpha0 in 55-65 deg (Fig. 2)\n"
                    "gsa:\n  keys:\n    muscle.max_stress: {factor: [0.6, 1.4]}\n"
                    "    touchdown.angle_of_attack: {min: 50, max: 75}\n", encoding="utf-8")
    assert _stale(path) == ["-20", "55", "65"]
    path.write_text(path.read_text(encoding="utf-8").replace("+-20", "+-40").replace("55-65", "50-75"),
                    encoding="utf-8")
    assert _stale(path) == []


def test_every_listed_prose_figure_is_still_in_its_config():
    for name, figures in PROSE.items():
        found = {f.lstrip("+-") for f in _FIGURE.findall(_comments((REPO / "configs" / name).read_text(
            encoding="utf-8")))}
        assert set(figures) <= found, (name, set(figures) - found)
