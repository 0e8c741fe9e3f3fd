"""Corners of the allowed range of every numeric model key, as data for the batch-vs-IDAS tests.

``corners(key)`` gives two extreme but finite values of a key: the ends of its allowed interval as
the config field declares it (metadata ``bounds``, :class:`longjump_ocp.config.Bounds`; open ends
one float inwards), except where :data:`TABLE` overrides them (a rule that combines keys, e.g. the
knee angle above simulation.min_knee_angle). Without declared bounds: the table, else 1e-3x and
1e3x the default.
"""

from __future__ import annotations

from dataclasses import fields

from longjump_ocp.config import SECTIONS, Config

_DEFAULT = Config()

#: Explicit corners: where a combined rule narrows the declared bounds.
TABLE = {
    "touchdown.knee_angle": (30.01, 179.99),  # above simulation.min_knee_angle (30, a combined rule)
}
#: Corners for a config without declared bounds (the intervals' ends, nudged inside open ones).
FALLBACK = {
    "muscle.fibre_length_ratio": (1e-3, 0.999),
    "muscle.eccentric_enhancement": (1.001, 1800.0),
    "muscle.pe_area_fraction": (0.0, 0.999),
    "elastic.exponent": (1.001, 1750.0),
    "touchdown.vertical_speed": (-400.0, 400.0),
    "touchdown.angle_of_attack": (0.01, 89.99),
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
    if key in TABLE:
        return TABLE[key]
    bounds = _field(key).metadata.get("bounds")
    if bounds is not None:
        lo, hi = bounds.closed()
        return float(lo), float(hi)
    if key in FALLBACK:
        return FALLBACK[key]
    default = float(_DEFAULT.get(key))
    return default * 1e-3, default * 1e3
