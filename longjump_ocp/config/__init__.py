"""Configuration: YAML <-> typed, validated parameters, and ``--set`` overrides.

A config is a YAML mapping of sections (``body``, ``muscle``, ``elastic``, ``spring_mass``,
``touchdown``, ``activation``, ``foot``, ``ankle_muscle``, ``smoothing``, ``simulation``, ``batch``,
``plausibility``) of ``key: value`` entries, plus ``model`` (``two_segment``, ``spring_mass`` or
``with_foot``); keys are written ``section.key``
(``longjump-ocp simulate --set muscle.area_ratio=50``). A config file holds only what differs from
the defaults, and every saved result carries the fully resolved config. Units are SI, angles in
degrees.

Every numeric key has a finite allowed range, wide enough for any plausible human or animal value
and the studies around them, but finite, so that nonsense (``body.mass: 1e300``) and settings that
could never finish (``simulation.event_tol: 1e-30``) are refused at once. The ranges are field
metadata (``metadata["bounds"] = Bounds(lo, hi, lo_open, hi_open)``), listed by :data:`KEY_BOUNDS`
and :func:`bounds`. Sections validate themselves when constructed (``Touchdown(speed=-5.0)``
raises), from YAML and from Python alike; numpy scalars count as numbers, booleans do not.

Every rejection is a :class:`ConfigError` whose message is one line naming the key, the value (in a
short form) and what is allowed, e.g.::

    muscle.area_ratio = -3: must be in [0.01, 1e+05] (R_A = A_f / A_t: fibre to tendon ...)

Config files are read by one guarded reader (:func:`read_config_file`): UTF-8 text of at most
:data:`MAX_FILE_BYTES`, no duplicate keys, no YAML aliases (``*name``), at most
:data:`MAX_NESTING` levels deep. Task sections (``study``, ``optimize``, ...) are listed in
:data:`TASK_SECTIONS`, each with the module that declares it (:func:`register_section`) beside the
code that reads it with the helpers of this package (:class:`Entry`, :func:`read_entries`,
:func:`check_entries`), so they give the same errors.

One job per module, each importing only those above it here:

    schema.py      the one-line error, short values, Bounds, the readers of numbers and entries
    registry.py    the list of task sections and their declarations, imported on demand
    fields.py      a section's fields (number, limit, flag) and their checks
    settings.py    the solver settings (smoothing, simulation, batch) and the checks (plausibility)
    parameters.py  the model sections, Config, the key tables, from_dict, control profiles
    files.py       the guarded YAML reader, --set overrides, load_config, load_with_section
"""

from __future__ import annotations

from .files import (
    MAX_FILE_BYTES,
    MAX_NESTING,
    check_config_file,
    check_overrides,
    check_overrides_or_mapping,
    check_path,
    load_config,
    load_with_section,
    parse_set,
    read_config_file,
    refusal,
    warn_inactive,
    warnings_held,
)
from .parameters import (
    ALL_KEYS,
    KEY_BOUNDS,
    MAX_CONTROL_KNOTS,
    MIN_KNOT_SPACING,
    MODEL_SECTIONS,
    MODELS,
    PARAM_KEYS,
    SECTIONS,
    Activation,
    AnkleMuscle,
    Batch,
    Body,
    Config,
    Elastic,
    Foot,
    KeyInfo,
    Muscle,
    MuscleGeometry,
    Plausibility,
    Simulation,
    Smoothing,
    SpringMass,
    Touchdown,
    _coerce,
    bounds,
    check_controls,
    control_key,
    from_dict,
    key_reference,
    key_value,
    model_key,
    muscle_geometry,
)
from .registry import TASK_SECTIONS, TaskSection, _declared, register_section, task_sections
from .schema import (
    MAX_SHOWN,
    Bounds,
    ConfigError,
    Entry,
    check_entries,
    label,
    read_bool,
    read_choice,
    read_entries,
    read_int,
    read_list,
    read_number,
    short,
)
from .settings import CHECK_SECTIONS, MAX_OUTPUT_POINTS, SETTINGS_SECTIONS, Settings

__all__ = [
    "ConfigError",
    "MAX_SHOWN",
    "short",
    "label",
    "Bounds",
    "read_number",
    "read_int",
    "read_bool",
    "read_choice",
    "read_list",
    "check_entries",
    "Entry",
    "read_entries",
    "TASK_SECTIONS",
    "TaskSection",
    "register_section",
    "_declared",
    "task_sections",
    "_coerce",
    "Body",
    "Muscle",
    "Elastic",
    "SpringMass",
    "Touchdown",
    "Smoothing",
    "MAX_OUTPUT_POINTS",
    "Simulation",
    "Activation",
    "Foot",
    "AnkleMuscle",
    "Batch",
    "Plausibility",
    "Settings",
    "SETTINGS_SECTIONS",
    "CHECK_SECTIONS",
    "MODELS",
    "SECTIONS",
    "MODEL_SECTIONS",
    "PARAM_KEYS",
    "ALL_KEYS",
    "KEY_BOUNDS",
    "KeyInfo",
    "key_reference",
    "bounds",
    "Config",
    "MuscleGeometry",
    "muscle_geometry",
    "from_dict",
    "model_key",
    "key_value",
    "MAX_CONTROL_KNOTS",
    "MIN_KNOT_SPACING",
    "control_key",
    "check_controls",
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "refusal",
    "check_path",
    "check_config_file",
    "check_overrides",
    "check_overrides_or_mapping",
    "read_config_file",
    "parse_set",
    "load_config",
    "warnings_held",
    "warn_inactive",
    "load_with_section",
]
