"""The fields of a config section: a number with its allowed range, a limit that may be off, a
flag, and the section base class that checks every field on construction (the same one-line
errors as the YAML reader). The model's parameters (:mod:`.parameters`) and the solver settings
(:mod:`.settings`) are built from them."""

from __future__ import annotations

import dataclasses
from dataclasses import field, fields
from typing import Any, ClassVar

from .schema import Bounds, ConfigError, _g, _read_real, _real, read_bool, short


def _num(default, lo, hi, doc, lo_open=False, hi_open=False, unit=""):
    """A numeric field allowed in ``Bounds(lo, hi, lo_open, hi_open)``; ``doc`` gives symbol and unit."""
    b = Bounds(float(lo), float(hi), lo_open, hi_open)
    assert b.contains(default), (doc, default)
    return field(default=default, metadata={"kind": "number", "bounds": b, "check": b.contains,
                                            "allowed": b.text(unit), "doc": doc})


def _limit(default, lo, hi, doc, lo_open=False, hi_open=False, unit=""):
    """A limit: a number allowed in ``Bounds(lo, hi, lo_open, hi_open)``, or None (null: off)."""
    b = Bounds(float(lo), float(hi), lo_open, hi_open)
    assert b.contains(default), (doc, default)
    return field(default=default, metadata={"kind": "limit", "bounds": b, "check": b.contains,
                                            "allowed": b.text(unit) + " or null (off)", "doc": doc})


def _flag(default, doc):
    return field(default=default, metadata={"kind": "bool", "doc": doc})


def _coerce(key: str, f: dataclasses.Field, value: Any) -> Any:
    """The checked value of field ``f`` (float for numbers); one-line ConfigError otherwise."""
    if f.metadata["kind"] == "bool":
        return read_bool(key, value)
    if f.metadata["kind"] == "limit":
        if value is None:
            return None
        if _real(value) is None:
            raise ConfigError(f"{key} = {short(value)}: must be a number {f.metadata['allowed']} "
                              f"({f.metadata['doc']})")
    x = _read_real(key, value, f.metadata["doc"])
    if not f.metadata["bounds"].contains(x):
        raise ConfigError(f"{key} = {_g(x)}: {f.metadata['allowed']} ({f.metadata['doc']})")
    return x


class _Section:
    """Validates every field on construction (the same one-line errors as the YAML path)."""

    NAME: ClassVar[str] = ""

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, _coerce(f"{self.NAME}.{f.name}", f, getattr(self, f.name)))


__all__ = ["_Section", "_coerce", "_flag", "_limit", "_num"]
