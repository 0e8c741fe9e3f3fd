"""Corners of the allowed range of every numeric model key, as data for the batch-vs-IDAS tests.

``corners(key)`` gives two extreme but finite values of a key: the ends of its allowed interval if
the config field declares one (metadata ``bounds``: (low, high), either end may be None), else the
hand-written table below (the ends of bounded intervals, nudged inside open ends; 1e-3x and 1e3x
the default for keys that only need to be > 0).
"""

from __future__ import annotations

from dataclasses import fields

from longjump_ocp.config import SECTIONS, Config

_DEFAULT = Config()
_OPEN_INSIDE = 1e-3  # relative nudge inside an open interval end

#: Explicit corners where the rule (1e-3x, 1e3x the default) does not apply: bounded intervals.
TABLE = {
    "muscle.fibre_length_ratio": (1e-3, 0.999),
    "muscle.eccentric_enhancement": (1.001, 1800.0),
    "muscle.pe_area_fraction": (0.0, 0.999),
    "elastic.exponent": (1.001, 1750.0),
    "touchdown.vertical_speed": (-400.0, 400.0),
    "touchdown.angle_of_attack": (0.01, 89.99),
    "touchdown.knee_angle": (30.01, 179.99),  # above simulation.min_knee_angle (30, a combined rule)
    "activation.preactivation": (0.0, 1.0),
    "activation.excitation": (0.0, 1.0),
    "activation.min_activation": (0.0, 0.999),
}

#: Structure switches under which a key matters at all (else its corners test nothing).
NEEDS = {
    "spring_mass.stiffness": {"model": "spring_mass"},
    "muscle.optimal_length_ratio": {"muscle.force_length": True},
    "muscle.force_length_width": {"muscle.force_length": True},
    **{f"activation.{k}": {"activation.dynamics": True}
       for k in ("preactivation", "excitation", "activation_time", "deactivation_time", "min_activation")},
}


def _field(key: str):
    section, name = key.split(".")
    return next(f for f in fields(SECTIONS[section]) if f.name == name)


def corners(key: str) -> tuple[float, float]:
    """Two extreme allowed values of ``key`` (low, high)."""
    bounds = _field(key).metadata.get("bounds")
    default = float(_DEFAULT.get(key))
    if bounds is not None:
        lo, hi = bounds
        lo = default * 1e-3 if lo is None else lo
        hi = default * 1e3 if hi is None else hi
        return float(lo), float(hi)
    if key in TABLE:
        return TABLE[key]
    return default * 1e-3, default * 1e3
