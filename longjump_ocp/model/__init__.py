"""The take-off models behind one interface (:mod:`longjump_ocp.model.base`), the registry that
builds them by name, the take-off measures every model shares, and the one status vocabulary
(:mod:`longjump_ocp.model.status`).

``build_model(structure)`` is the only place that looks at ``structure.kind``: every other layer
asks the model it gets (its states, events, outputs, energies), never which model it is.
"""

from __future__ import annotations

from functools import lru_cache

from .base import BODY_UNITS, MEASURES, Event, Measure, Model, ModelStructure, StiffPart
from .spring_mass import SpringMassModel
from .status import CODE, NOT_LONG_JUMP, REASONS, STATUS, TAKEOFF_CODES, Status, from_code
from .takeoff import not_long_jump_reason, takeoff_quantities
from .two_segment import (
    ALGEBRAIC_NAMES,
    EVENT_NAMES,
    KNEE_EXTENSION_GAP,
    OUTPUT_NAMES,
    PEAK_KNEE_LIMIT,
    QUAD_NAMES,
    STATE_NAMES,
    TwoSegmentModel,
)
from .with_foot import WithFootModel

#: The models by their config ``model`` value.
MODELS: dict[str, type[Model]] = {cls.name: cls for cls in (TwoSegmentModel, SpringMassModel, WithFootModel)}


def _units() -> dict[str, str]:
    """Every model's series -> unit, each name with one unit across the models."""
    out: dict[str, str] = {}
    for cls in MODELS.values():
        for name, unit in cls.units.items():
            if out.setdefault(name, unit) != unit:
                raise TypeError(f"series {name!r}: unit {unit!r} in {cls.name}, {out[name]!r} in "
                                "another model")
    return out


#: The unit of every series of every model (time, states, algebraic unknowns, quadratures, outputs),
#: as the models declare them (:attr:`Model.units`): the CSV headers and the figures' labels.
UNITS: dict[str, str] = _units()


@lru_cache(maxsize=32)
def build_model(structure: ModelStructure) -> Model:
    """The model for ``structure`` (by ``structure.kind``, one of :data:`MODELS`), built once and
    shared (building and compiling cost time)."""
    try:
        cls = MODELS[structure.kind]
    except KeyError:
        raise ValueError(f"model = {structure.kind!r}: must be one of {', '.join(MODELS)}") from None
    return cls(structure)


__all__ = [
    "ALGEBRAIC_NAMES", "CODE", "EVENT_NAMES", "Event", "KNEE_EXTENSION_GAP", "MEASURES", "MODELS", "Measure",
    "Model", "PEAK_KNEE_LIMIT",
    "ModelStructure", "NOT_LONG_JUMP", "OUTPUT_NAMES", "QUAD_NAMES", "REASONS", "STATE_NAMES", "STATUS",
    "SpringMassModel", "StiffPart", "Status", "TAKEOFF_CODES", "TwoSegmentModel", "WithFootModel",
    "build_model",
    "from_code", "not_long_jump_reason", "takeoff_quantities", "UNITS", "BODY_UNITS",
]
