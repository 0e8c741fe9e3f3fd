"""The task sections: their one list, :data:`TASK_SECTIONS` (name -> the module that declares it),
and their declarations, made by those modules with :func:`register_section` and imported on
demand (:func:`_declared`), so that reading a config imports no task layer."""

from __future__ import annotations

import importlib
from typing import Any, NamedTuple

from .schema import Entry

#: The task sections, the sections of a config that are not model parameters: name -> the module
#: that declares it with :func:`register_section`, beside the code that reads it (its example
#: config, its documented entries, their defaults, its check). The names are all a config needs to
#: tell a task section from a model section; a declaring module is imported only when its section
#: is checked or documented (:func:`_declared`), so that reading a config imports no task layer.
TASK_SECTIONS: dict[str, str] = {
    "study": "longjump_ocp.studies.design",
    "optimize": "longjump_ocp.ocp.problem",
    "scenarios": "longjump_ocp.ocp.design",
    "fig7": "longjump_ocp.paper.fig7",
    "sensitivity": "longjump_ocp.sensitivity_report",
    "fit": "longjump_ocp.fit.section",
    "gsa": "longjump_ocp.studies.gsa",
    "replicate": "longjump_ocp.paper.replicate",
}


class TaskSection(NamedTuple):
    """A task section as its module declares it (see :func:`register_section`)."""

    example: str  #: a config file that has one (for the error when it is missing)
    entries: dict  #: name -> Entry, or a short doc of a structured entry
    defaults: dict  #: the value an absent entry takes, where it has one
    check: Any  #: ``check(data, cfg, path)`` or None


_DECLARED: dict[str, TaskSection] = {}


def register_section(name: str, example: str, entries: dict[str, Entry | str] | None = None,
                     defaults: dict[str, Any] | None = None, check=None) -> str:
    """Declare the task section ``name`` (``study``, ``optimize``, ...), read by the calling layer,
    the module :data:`TASK_SECTIONS` names for it.

    A model config may carry any task section: :func:`load_config` leaves it aside, so a study's
    or an optimisation's config also simulates its base jump, and :func:`load_with_section` hands it
    to its layer raw. ``example`` names a config file that has one (for the error when it is missing).
    ``entries`` documents the section's entries for :func:`key_reference`: an :class:`Entry` for a
    typed one, a short text for a structured one (a mapping or a list, such as ``optimize.decision``);
    ``defaults`` gives the value an absent entry takes, where it has one. ``check(data, cfg, path)``
    validates the section (one-line ConfigError) wherever a config file that has it is loaded
    (:func:`load_config`, :func:`load_with_section`), so that every section of a config is checked
    whatever the config is loaded for; ``data`` is the file's whole mapping. Returns ``name``.
    """
    if name not in TASK_SECTIONS:  # (a model section is not in it: tests/test_config.py)
        raise ValueError(f"{name!r} is not a task section of config.TASK_SECTIONS (name it there, with "
                         "the module that declares it)")
    _DECLARED[name] = TaskSection(example, dict(entries or {}), dict(defaults or {}), check)
    return name


def _declared(name: str) -> TaskSection:
    """The declaration of the task section ``name``, its module imported the first time."""
    if name not in _DECLARED:
        importlib.import_module(TASK_SECTIONS[name])
        if name not in _DECLARED:
            raise RuntimeError(f"{TASK_SECTIONS[name]} declares no {name!r} section (config.TASK_SECTIONS)")
    return _DECLARED[name]


def task_sections() -> tuple[str, ...]:
    """The task sections' names (:data:`TASK_SECTIONS`)."""
    return tuple(TASK_SECTIONS)


def _model_part(data: dict) -> dict:
    """``data`` without its task sections."""
    return {k: v for k, v in data.items() if k not in TASK_SECTIONS}


