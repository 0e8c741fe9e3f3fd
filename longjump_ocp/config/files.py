"""Config files: the one guarded YAML reader, ``--set`` overrides, :func:`load_config` and
:func:`load_with_section`, and the argument checks the loader needs."""

from __future__ import annotations

import contextlib
import os
import warnings
from dataclasses import fields
from pathlib import Path
from typing import Any

import yaml

from .. import shipped  # (configs that ship with the package: a bare name works anywhere)
from .parameters import SECTIONS, Activation, Config, _merge, _nest, _split_key, from_dict
from .registry import TASK_SECTIONS, _declared, _model_part
from .schema import MAX_SHOWN, ConfigError, _g, short

# --------------------------------------------------------------------------- reading YAML safely

MAX_FILE_BYTES = 1_000_000  #: a config is a few hundred bytes; anything this large is not one
MAX_NESTING = 20  #: deepest nesting of mappings and lists in a config (the deepest real one: 4)


class _ConfigLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases, duplicate keys and deep nesting, with the line."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise _Refused(f"YAML aliases (*name) are not allowed in configs, line {mark.line + 1}; "
                           "write the value out")
        self._depth += 1
        try:
            if self._depth > MAX_NESTING:
                mark = self.peek_event().start_mark
                raise _Refused(f"nested deeper than {MAX_NESTING} levels at line {mark.line + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: let SafeLoader say so
                break
            if duplicate:
                raise _Refused(f"duplicate key {short(key)} at line {key_node.start_mark.line + 1}")
            seen.add(key)
        return super().construct_mapping(node, deep)


class _Refused(Exception):
    """A YAML construct the config reader does not accept (message without the file name)."""


def _parse_yaml(text: str, where: str) -> Any:
    """YAML text -> Python data via :class:`_ConfigLoader`; one-line ConfigError naming ``where``."""
    try:
        loader = _ConfigLoader(text)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except _Refused as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        problem = " ".join(str(problem).split())[:MAX_SHOWN]
        raise ConfigError(f"{where}: not valid YAML{at} ({problem})") from None
    except RecursionError:
        raise ConfigError(f"{where}: nested too deeply to read") from None
    except ConfigError:
        raise
    except ValueError as exc:  # e.g. an integer of more than 4300 digits (Python's conversion limit)
        detail = " ".join(str(exc).split(":")[0].split())[:MAX_SHOWN]
        raise ConfigError(f"{where}: a value cannot be read ({detail})") from None


def _path_text(path: str | Path) -> str:
    """A file name for messages: whole, unless absurdly long."""
    text = repr(str(path))
    return text if len(text) <= 300 else text[:150] + "..." + text[-147:]


# --------------------------------------------------------------------------- the loader's argument checks
# (the shared argument checks of the public API, longjump_ocp.arguments, re-exports them)

def refusal(where: str, value: Any, allowed: str) -> ConfigError:
    """The one-line error for an argument: ``where = value (shortened): allowed``."""
    return ConfigError(f"{where} = {short(value)}: {allowed}")


def check_path(where: str, value: Any) -> str | os.PathLike:
    """A file or folder path: text (``str``) or a ``pathlib.Path``, not empty, without NUL bytes."""
    text = os.fspath(value) if isinstance(value, os.PathLike) else value
    if isinstance(text, bytes):
        raise refusal(where, value, "must be a path as text (str or pathlib.Path), not bytes")
    if not isinstance(text, str):
        raise refusal(where, value, "must be a path (str or pathlib.Path)")
    if not text.strip() or "\0" in text:
        raise refusal(where, value, "must be a path (str or pathlib.Path): not empty, no NUL characters")
    return value


def check_config_file(where: str, value: Any) -> str | os.PathLike:
    """The path of a config file or the name of a shipped one (a :class:`Config` is not a file)."""
    if isinstance(value, Config):
        raise refusal(where, value, "must be the path or shipped name of a config file; this is a "
                      "Config, which the functions that run take directly")
    return check_path(where, value)


def check_overrides(where: str, value: Any) -> list[str] | None:
    """None, or a list (or tuple) of ``"section.key=value"`` strings, as ``--set`` takes them."""
    return _overrides(where, value, "")


def check_overrides_or_mapping(where: str, value: Any) -> list[str] | dict | None:
    """:func:`check_overrides`, or a flat mapping ``{"section.key": value}``."""
    if isinstance(value, dict):
        bad = next((k for k in value if not isinstance(k, str)), None)
        if bad is not None:
            raise refusal(where, value, f"a mapping's keys must be 'section.key' strings, not {short(bad)}")
        return value
    return _overrides(where, value, " or a mapping {'section.key': value}")


def _overrides(where: str, value: Any, other: str) -> list[str] | None:
    if value is None:
        return None
    if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        return list(value)
    hint = "; one string goes in a list: ['section.key=value']" if isinstance(value, str) else ""
    raise refusal(where, value, f"must be a list of 'section.key=value' strings (as --set takes them)"
                  f"{other}{hint}")


def read_config_file(path: str | Path) -> dict:
    """The mapping in a YAML config file (empty file: ``{}``; a bare name such as ``fig2`` that is
    not a file: the shipped config of that name), read by the one guarded reader:
    a one-line ConfigError naming the file if it is missing, a folder, unreadable, larger than
    :data:`MAX_FILE_BYTES`, not UTF-8, not valid YAML, uses aliases or duplicate keys, is nested
    deeper than :data:`MAX_NESTING`, or is not a mapping."""
    given, path = path, shipped.resolve(check_config_file("config file", path))
    where = f"config file {_path_text(path)}"
    try:
        if path.is_dir():
            raise ConfigError(f"{where}: is a folder, not a file")
        if not path.exists():
            hint = (f"; the shipped configs are {', '.join(shipped.names())} (longjump-ocp configs)"
                    if shipped.is_bare_name(str(given)) else "")
            raise ConfigError(f"{where}: does not exist{hint}")
        if not path.is_file():
            raise ConfigError(f"{where}: is not a regular file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(f"{where}: {size} bytes; a config is at most {MAX_FILE_BYTES} bytes")
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{where}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{where}: is not UTF-8 text (byte 0x{raw[exc.start]:02x} at position "
                          f"{exc.start})") from None
    data = _parse_yaml(text, where)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: must be a mapping of sections, got {type(data).__name__}")
    return data


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """Parse ``--set section.key=value`` items; values are read as YAML scalars (``1e5``, ``true``)."""
    changes: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set {short(item)}: must be KEY=VALUE, e.g. muscle.area_ratio=50")
        if key != "model":
            _split_key(key)
        try:
            changes[key] = _parse_yaml(text, f"{key} = {short(text)}")
        except ConfigError:
            raise ConfigError(f"{key} = {short(text)}: not a readable value") from None
    return changes


def load_config(path: str | Path | Config | None = None, overrides: list[str] | dict | None = None) -> Config:
    """Load a YAML config (partial: defaults fill the rest) and apply overrides.

    ``path``: a config file, the name of a shipped config (``"fig2"``), None for the defaults, or a
    :class:`Config` (the overrides are laid over it). Every task section in the file (``study``,
    ``optimize``, ...) is checked too, although only the model sections are returned: a config
    whose ``study`` section is wrong is refused whatever it is loaded for. ``overrides`` is a list
    of ``"section.key=value"`` strings (as from ``--set``) or a flat dict. A wrong argument is one
    :class:`ConfigError` line.

    >>> cfg = load_config(None, ["touchdown.angle_of_attack=65"])
    >>> cfg.touchdown.angle_of_attack
    65.0
    """
    overrides = check_overrides_or_mapping("load_config: overrides", overrides)
    if path is not None and not isinstance(path, Config):
        return _load(check_config_file("load_config: path", path), overrides)[0]
    cfg = _with_overrides(Config() if path is None else path.check(), overrides)
    warn_inactive(cfg)
    return cfg


def _load(path: str | Path, overrides: list[str] | dict | None, section: str | None = None,
          example: str | None = None) -> tuple[Config, dict]:
    """The model config of the file ``path`` with ``overrides`` laid over it, and the file's mapping,
    after checking every task section in it (``section``, which the caller reads, must be present;
    ``example`` names a config that has one)."""
    data = read_config_file(path)
    if section is not None and section not in data:
        raise ConfigError(f"config file {_path_text(path)}: has no {section!r} section "
                          f"(see {example or _declared(section).example})")
    cfg = _with_overrides(from_dict(_model_part(data)), overrides)
    warn_inactive(cfg)
    for name in TASK_SECTIONS:
        check = _declared(name).check if name in data and name != section else None
        if check is not None:
            check(data, cfg, shipped.resolve(path))
    return cfg, data


@contextlib.contextmanager
def warnings_held():
    """Hold back the warnings issued inside the block (a config's one-line notes, e.g.
    :func:`warn_inactive`) until it ends without an error, so that a refusal found after the config
    was read is the one line printed, as for any other bad input."""
    with warnings.catch_warnings(record=True) as held:
        warnings.simplefilter("always")
        yield
    for w in held:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def warn_inactive(cfg: Config) -> None:
    """One warning line if ``cfg`` sets an ``activation`` value other than its default while
    ``activation.dynamics`` is off: the model is then fully active throughout, so the value has no
    effect (it would silently change nothing); and one if it sets a ``foot`` or ``ankle_muscle``
    value for a model without a foot."""
    if cfg.model != "with_foot":
        foot = [f"{s}.{f.name} = {_g(getattr(getattr(cfg, s), f.name))}" for s in ("foot", "ankle_muscle")
                for f in fields(SECTIONS[s]) if getattr(getattr(cfg, s), f.name) != f.default]
        if foot:
            import warnings

            warnings.warn(f"{', '.join(foot)}: no effect with model = {cfg.model} (the leg has no foot); "
                          "set model: with_foot for it to act", stacklevel=3)
    if cfg.activation.dynamics:
        return
    changed = [f"activation.{f.name} = {_g(getattr(cfg.activation, f.name))}" for f in fields(Activation)
               if f.name != "dynamics" and getattr(cfg.activation, f.name) != f.default]
    if changed:
        import warnings

        warnings.warn(f"{', '.join(changed)}: no effect with activation.dynamics = false (the muscle is "
                      "fully active throughout); set activation.dynamics: true for it to act",
                      stacklevel=3)


def _with_overrides(base: Config, overrides: list[str] | dict | None) -> Config:
    """``base`` (valid on its own) with ``--set`` strings or a flat dict laid over it."""
    changes = parse_set(overrides) if isinstance(overrides, list) else dict(overrides or {})
    if not changes:
        return base
    return from_dict(_merge(base.to_dict(), _nest(changes)))


def load_with_section(path: str | Path, section: str, overrides: list[str] | None = None,
                      example: str | None = None) -> tuple[Config, Any]:
    """A model config that carries the task section ``section`` (declared with
    :func:`register_section`): the validated model config with ``--set`` overrides applied, and the
    raw section for its layer's parser; ``example`` overrides the config named when it is missing.
    The file's other task sections are checked (see :func:`register_section`)."""
    path = check_config_file("config", path)
    cfg, data = _load(path, check_overrides("overrides", overrides), section, example)
    return cfg, data[section]


