"""The labels of every figure: a config key or an output by its name, symbol and unit.

:func:`label` turns a key into what an axis shows, ``"angle of attack α0 [deg]"`` for
``touchdown.angle_of_attack``, ``"fibre stress σ_max [Pa]"`` for ``muscle.max_stress``,
``"take-off angle β [deg]"`` for ``takeoff_angle_deg``: a figure never shows a raw config key.

- A config key's symbol and unit are those of the schema: each field's documentation in
  :mod:`longjump_ocp.config` reads ``symbol: meaning [unit]`` (``sigma_max: maximum isometric fibre
  stress [Pa]``); the symbol is written in Greek letters and subscripts as the paper writes it
  (:data:`GREEK`), the unit as text (``m s^-1`` as ``m/s``). Its name is a short one of
  :data:`NAMES` where the figures name it often, else the schema's meaning.
- An output of a jump or a study (``distance``, ``contact_time``, ``alpha_opt``, ...) is an entry
  of :data:`QUANTITIES`: its name, symbol, the unit it is plotted in and the factor from the unit
  it is stored in (``summary.SUMMARY_UNITS``; a test keeps the two in step).

Labels are plain text (no mathtext, whose parser costs a noticeable part of a second to build).
"""

from __future__ import annotations

import re
from typing import NamedTuple

from ..config import key_reference


class Quantity(NamedTuple):
    """An output as the figures show it: ``name``, ``symbol``, the plotted ``unit`` and the
    ``factor`` from the stored unit to it (stored value x factor = plotted value)."""

    name: str
    symbol: str
    unit: str
    factor: float = 1.0


#: The outputs the figures plot (summary entries of a jump, study results, optima).
QUANTITIES: dict[str, Quantity] = {
    "distance": Quantity("jumping distance", "x_JD", "m"),
    "flight_distance": Quantity("flight distance (A10)", "x_JD − x_E", "m"),
    "x_E": Quantity("hip's lead", "x_E", "m"),
    "energy_ratio": Quantity("take-off / touch-down mechanical energy", "E_E/E_0", "%", 100.0),
    "takeoff_angle_deg": Quantity("take-off angle", "β", "deg"),
    "contact_time": Quantity("contact time", "t_c", "ms", 1e3),
    "peak_grf": Quantity("peak ground reaction force", "F_G,max", "kN", 1e-3),
    "resimulated_distance": Quantity("jumping distance, IDAS re-simulated", "x_JD", "m"),
    "alpha_opt": Quantity("optimal angle of attack", "α_opt", "deg"),
    "distance_opt": Quantity("jumping distance at α_opt", "x_JD(α_opt)", "m"),
}

#: Short names of the config keys the figures show most; any other key is named by the meaning
#: its schema documentation gives.
NAMES = {
    "touchdown.angle_of_attack": "angle of attack", "touchdown.speed": "approach speed",
    "touchdown.vertical_speed": "vertical touch-down speed", "touchdown.knee_angle": "knee angle",
    "muscle.mass": "muscle mass", "muscle.max_stress": "fibre stress", "muscle.area_ratio": "area ratio",
    "muscle.fibre_length_ratio": "relative fibre length", "muscle.max_strain_rate": "fibre strain rate",
    "muscle.eccentric_enhancement": "eccentric enhancement", "muscle.tendon_compliance": "tendon compliance",
    "muscle.moment_arm": "moment arm", "muscle.length": "MTC length", "muscle.hill_constant": "Hill constant",
    "muscle.pe_slack_length": "PE slack length", "muscle.density": "MTC density",
    "body.mass": "body mass", "body.segment_length": "segment length",
    "elastic.tendon_critical_strain": "tendon critical strain",
    "elastic.pe_critical_strain": "PE critical strain", "activation.excitation": "excitation",
    "activation.preactivation": "activation at touch-down",
}

#: The symbols of the schema's documentation (ASCII) as the paper writes them.
GREEK = {"alpha": "α", "beta": "β", "sigma": "σ", "rho": "ρ", "lambda": "λ", "kappa": "κ", "phi": "φ",
         "tau": "τ", "eps_dot": "ε̇", "eps": "ε"}
#: Symbols written otherwise than a word-by-word replacement gives.
SYMBOLS = {"muscle.fibre_length_ratio": "R_ℓ"}
_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_GREEK_WORD = re.compile(r"(?<![A-Za-z])(" + "|".join(sorted(GREEK, key=len, reverse=True)) + r")(?![a-z])")


def _docs() -> dict[str, str]:
    """Each config key's schema documentation (the rows of ``longjump-ocp keys``)."""
    return {r.key: r.doc for r in key_reference()}


def _parts(doc: str) -> tuple[str, str, str]:
    """``(symbol, meaning, unit)`` of a schema documentation ``symbol: meaning [unit] ...``; the
    symbol is "" where the documentation gives none (``longest contact simulated [s]``)."""
    unit = doc[doc.index("[") + 1:doc.index("]")] if "[" in doc and "]" in doc.split("[", 1)[1] else ""
    head, sep, rest = doc.partition(": ")
    if not sep or len(head) > 24:  # no symbol: the whole text is the meaning
        head, rest = "", doc
    symbol = head.split(" = ", 1)[0].strip()
    meaning = re.split(r"\s*[\[;]", rest, maxsplit=1)[0]
    meaning = re.sub(r"\s*\([^()]*\)\s*$", "", meaning).split(", ")[0].strip()  # no closing remark
    return symbol, greek(meaning), unit


def greek(symbol: str) -> str:
    """An ASCII symbol of the schema as the paper writes it: ``sigma_max`` -> ``σ_max``,
    ``alpha0`` -> ``α0``, ``eps_dot_max`` -> ``ε̇_max``."""
    return _GREEK_WORD.sub(lambda m: GREEK[m.group(1)], symbol)


def unit_text(unit: str) -> str:
    """A unit of the schema as text: ``m s^-1`` -> ``m/s``, ``kg m^-3`` -> ``kg/m³``, ``s^-1`` ->
    ``1/s``; ``-`` (none) stays ``-``."""
    if unit in ("", "-") or "^" not in unit:
        return unit
    top, bottom = [], []
    for part in unit.split():
        base, _, power = part.partition("^")
        exponent = int(power) if power else 1
        where = top if exponent > 0 else bottom
        where.append(base + (str(abs(exponent)).translate(_SUPERSCRIPT) if abs(exponent) != 1 else ""))
    return f"{' '.join(top) or '1'}/{' '.join(bottom)}" if bottom else " ".join(top)


def symbol(key: str) -> str:
    """The symbol of ``key`` (a config key or an output of :data:`QUANTITIES`); "" when it has none."""
    if key in QUANTITIES:
        return QUANTITIES[key].symbol
    if key in SYMBOLS:
        return SYMBOLS[key]
    return greek(_parts(_docs().get(key, ""))[0])


def name(key: str) -> str:
    """The name of ``key``: :data:`NAMES` or :data:`QUANTITIES`, else the schema's meaning; the key
    itself when the schema does not have it."""
    if key in QUANTITIES:
        return QUANTITIES[key].name
    if key in NAMES:
        return NAMES[key]
    doc = _docs().get(key)
    return _parts(doc)[1] or key if doc else key


def unit(key: str) -> str:
    """The unit ``key`` is plotted in (text, ``-`` for a ratio); "" when unknown."""
    if key in QUANTITIES:
        return QUANTITIES[key].unit
    return unit_text(_parts(_docs().get(key, ""))[2])


def factor(key: str) -> float:
    """The factor from the stored unit of ``key`` to the one it is plotted in (1 for config keys)."""
    return QUANTITIES[key].factor if key in QUANTITIES else 1.0


def short(key: str) -> str:
    """``key`` in few characters, for the ticks and legends of many keys: its symbol, else its name."""
    return symbol(key) or name(key)


def label(key: str, unit_override: str | None = None) -> str:
    """The axis label of ``key``: ``"name symbol [unit]"`` (``"angle of attack α0 [deg]"``), the
    unit ``[-]`` for a ratio; ``unit_override`` replaces the unit (a quantity plotted otherwise).
    A key the schema and :data:`QUANTITIES` do not know is shown as it is."""
    shown = unit_override if unit_override is not None else unit(key)
    text = " ".join(p for p in (name(key), symbol(key)) if p)
    return f"{text} [{shown}]" if shown else text


def tick(key: str) -> str:
    """The tick label of ``key`` in a chart of many keys: ``"fibre stress σ_max"``, no unit (the
    bars are dimensionless indices)."""
    return " ".join(p for p in (name(key), symbol(key)) if p)


__all__ = ["NAMES", "QUANTITIES", "Quantity", "factor", "greek", "label", "name", "short", "symbol", "tick",
           "unit", "unit_text"]
