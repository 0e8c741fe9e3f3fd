"""The public API's argument checks: at the boundary, before anything is computed.

A public function names the check of each argument with :func:`checked`; a wrong type or value is
one :class:`~longjump_ocp.config.ConfigError` line naming the function, the argument, the value (in
a short form) and what is allowed, e.g.::

    run_study: study = 'grid': must be a Study (Study(...), or the second item of load_study(path))

A check is a function ``check(where, value) -> value`` that returns the value as the function uses
it (a tuple of strings as a list, a config file's name as its :class:`Config` where the function
takes one) or raises. The checks here are the shared ones; a layer with a richer object (a
``Problem``, a ``GsaSpec``) passes its class to :func:`instance`.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from .config import (
    Bounds,
    Config,
    ConfigError,
    check_config_file,
    check_overrides,
    check_overrides_or_mapping,
    check_path,
    load_config,
    read_bool,
    read_choice,
    read_int,
    read_number,
    refusal,
)

Check = Callable[[str, Any], Any]

# The checks the config loader needs itself are written there (the loader is below this module):
path = check_path
config_file = check_config_file
overrides = check_overrides
overrides_or_mapping = check_overrides_or_mapping
_refuse = refusal


def checked(**checks: Check):
    """Decorator: run ``checks[name](where, value)`` on each named argument the caller gave (the
    defaults are valid by construction) before the function body, and pass on what it returns.
    ``where`` is ``"function: argument"``. A call that does not bind (a missing or an unknown
    argument) gets Python's own TypeError."""
    def wrap(fn):
        sig = inspect.signature(fn)
        unknown = set(checks) - set(sig.parameters)
        if unknown:
            raise TypeError(f"checked({', '.join(sorted(unknown))}): not arguments of {fn.__qualname__}")
        name = fn.__qualname__

        @functools.wraps(fn)
        def run(*args, **kwargs):
            try:
                bound = sig.bind(*args, **kwargs)
            except TypeError:
                return fn(*args, **kwargs)  # Python's own message for a call that does not bind
            for arg, check in checks.items():
                if arg in bound.arguments:
                    bound.arguments[arg] = check(f"{name}: {arg}", bound.arguments[arg])
            return fn(*bound.args, **bound.kwargs)

        run.checks = checks  # (what the tests enumerate)
        return run
    return wrap


def attributes(obj: Any, **checks: Check) -> None:
    """Run ``checks[name]`` on each named attribute of ``obj`` (a dataclass's ``__post_init__``:
    the checks of :func:`checked` for a class's constructor)."""
    for name, check in checks.items():
        check(f"{type(obj).__name__}: {name}", getattr(obj, name))


# --------------------------------------------------------------------------- checks

def config(where: str, value: Any) -> Config:
    """A :class:`Config`, re-checked (:meth:`Config.check`), or the path or shipped name of a config
    file, read with :func:`~longjump_ocp.config.load_config` (its task sections checked too)."""
    if isinstance(value, Config):
        return value.check()
    if isinstance(value, str | os.PathLike):
        return load_config(path(where, value))
    raise _refuse(where, value, "must be a Config (load_config(...)) or the path or shipped name of a "
                  "config file")


def instance(cls: type | str | tuple, how: str = "", config_first: bool = True) -> Check:
    """A check that the value is a ``cls``, or one of a tuple of them (``how``: how to get one, for
    the message); ``cls`` may be
    named ``"module:Class"`` (imported at the first check: for a class whose module imports the
    caller's). ``config_first``: a Config given here is told that it goes first (the functions that
    take a Config first and this argument after it)."""
    about = f" ({how})" if how else ""

    def check(where: str, value: Any):
        kind = _resolve(cls)
        if not isinstance(value, kind):
            hint = "; a Config is the first argument" if config_first and isinstance(value, Config) else ""
            names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
            raise _refuse(where, value, f"must be a {names}{about}{hint}")
        return value
    return check


def _resolve(cls: type | str | tuple) -> type | tuple:
    if isinstance(cls, tuple):  # any of several classes
        return tuple(_resolve(c) for c in cls)
    if isinstance(cls, type):
        return cls
    module, _, name = cls.partition(":")
    return getattr(importlib.import_module(module), name)


def optional(check: Check) -> Check:
    """``check``, or None."""
    def either(where: str, value: Any):
        return None if value is None else check(where, value)
    return either


def progress(where: str, value: Any):
    """None, or a callable ``progress(done, total, text)``."""
    if value is not None and not callable(value):
        raise _refuse(where, value, "must be None or a function progress(done, total, text)")
    return value








def mapping(*required: str, what: str = "") -> Check:
    """A check that the value is a dict holding the ``required`` keys (``what``: what it is)."""
    about = f" ({what})" if what else ""

    def check(where: str, value: Any) -> dict:
        if not isinstance(value, dict):
            raise _refuse(where, value, f"must be a mapping{about}")
        missing = [k for k in required if k not in value]
        if missing:
            raise _refuse(where, value, f"must be a mapping{about} with {', '.join(map(repr, required))}; "
                          f"{missing[0]!r} is missing")
        return value
    return check


def number(bounds: Bounds, doc: str = "") -> Check:
    """A check that the value is a finite number within ``bounds``."""
    return lambda where, value: read_number(where, value, bounds, doc)


def choice(*choices: str) -> Check:
    """One of ``choices`` (text), read as a config entry is (:func:`~longjump_ocp.config.read_choice`)."""
    return lambda where, value: read_choice(where, value, choices)


def integer(lo: int, hi: int, doc: str = "") -> Check:
    """A check that the value is an integer in [lo, hi]."""
    return lambda where, value: read_int(where, value, lo, hi, doc)


def flag(where: str, value: Any) -> bool:
    """True or False."""
    return read_bool(where, value)


def numbers(where: str, value: Any, max_len: int) -> list:
    """A non-empty list, tuple or 1-D array of at most ``max_len`` items (their values are checked by
    the caller, against the key they are values of)."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if not isinstance(value, list | tuple) or not value:
        raise _refuse(where, value, "must be a non-empty list of numbers")
    if len(value) > max_len:
        raise ConfigError(f"{where}: a list of {len(value)} numbers; at most {max_len} allowed")
    return list(value)


