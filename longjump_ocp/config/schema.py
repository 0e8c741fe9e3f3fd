"""The schema machinery of a config: the one-line error, short values, bounds, and the readers
of numbers, choices and documented entries that every section (model or task) is read with."""

from __future__ import annotations

import difflib
import math
import reprlib
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np


class ConfigError(ValueError):
    """A config value or key is not allowed. The message is one line: key, value, what is allowed."""


# --------------------------------------------------------------------------- short values, numbers

_REPR = reprlib.Repr()
_REPR.maxstring, _REPR.maxother, _REPR.maxlist, _REPR.maxtuple = 40, 40, 6, 6
_REPR.maxdict, _REPR.maxset, _REPR.maxlevel, _REPR.maxlong = 4, 6, 3, 24
MAX_SHOWN = 80  #: longest value text shown in an error


def short(value: Any) -> str:
    """A short one-line ``repr`` of ``value`` for error messages (at most :data:`MAX_SHOWN` chars)."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a broken __repr__ must not hide the real error
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= MAX_SHOWN else text[:MAX_SHOWN - 3] + "..."


def label(name: Any) -> str:
    """A mapping key as shown inside a dotted name: plain if it is short printable text, else short."""
    if isinstance(name, str) and name.isprintable() and len(name) <= 60:
        return name
    return short(name)


def _real(value: Any) -> float | None:
    """``value`` as a Python float if it is a real number (int, float, numpy scalar or 0-d array;
    not bool), else None. May raise OverflowError for huge ints."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    return None


def _read_real(where: str, value: Any, doc: str = "") -> float:
    """A finite float from a number (or text Python reads as one: YAML 1.1 reads 3.0e5 as text)."""
    about = f" ({doc})" if doc else ""
    v = value
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            pass
    try:
        x = _real(v)
    except OverflowError:
        raise ConfigError(f"{where} = {short(value)}: must be a finite number{about}") from None
    if x is None:
        raise ConfigError(f"{where} = {short(value)}: must be a number{about}")
    if not math.isfinite(x):
        raise ConfigError(f"{where} = {x:g}: must be a finite number{about}")
    return x


def _g(x: float) -> str:
    """``x`` short (``%g``) where that is exact, else in full: 1.0000000020363702 must not read 1."""
    return f"{x:g}" if float(f"{x:g}") == x else repr(x)


class Bounds(NamedTuple):
    """The allowed range of a numeric key: ``lo <= v <= hi``, ends excluded where ``*_open``."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, v: float) -> bool:
        return (self.lo < v if self.lo_open else self.lo <= v) and \
            (v < self.hi if self.hi_open else v <= self.hi)

    def closed(self) -> tuple[float, float]:
        """The smallest and largest allowed float (open ends moved one float inwards)."""
        lo = math.nextafter(self.lo, math.inf) if self.lo_open else self.lo
        hi = math.nextafter(self.hi, -math.inf) if self.hi_open else self.hi
        return lo, hi

    def text(self, unit: str = "") -> str:
        """``must be in (0, 90) degrees`` / ``must be > 1 and <= 10``."""
        u = f" {unit}" if unit else ""
        if self.lo_open and not self.hi_open:
            return f"must be > {self.lo:g} and <= {self.hi:g}{u}"
        return f"must be in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}" \
               f"{')' if self.hi_open else ']'}{u}"


def read_number(where: str, value: Any, bounds: Bounds, doc: str = "", unit: str = "") -> float:
    """A finite float within ``bounds``; one-line ConfigError naming ``where`` otherwise."""
    x = _read_real(where, value, doc)
    if not bounds.contains(x):
        about = f" ({doc})" if doc else ""
        raise ConfigError(f"{where} = {_g(x)}: {bounds.text(unit)}{about}")
    return x


def read_int(where: str, value: Any, lo: int, hi: int, doc: str = "", why: Any = "") -> int:
    """An integer in [lo, hi] (an integral float such as 1e3 counts); ``why`` explains ``hi``
    (text, or a function of the value, e.g. an estimate of what it would cost)."""
    about = f" ({doc})" if doc else ""
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        n = int(value)
    else:
        x = _read_real(where, value, doc)
        if not x.is_integer():
            raise ConfigError(f"{where} = {short(value)}: must be an integer{about}")
        n = int(x)
    if n < lo:
        raise ConfigError(f"{where} = {n}: must be an integer >= {lo}{about}")
    if n > hi:
        why = why(n) if callable(why) else why
        raise ConfigError(f"{where} = {short(n)}: {why + '; ' if why else ''}at most {hi} allowed{about}")
    return n


def read_bool(where: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{where} = {short(value)}: must be true or false")
    return bool(value)


def read_choice(where: str, value: Any, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{where} = {short(value)}: must be one of {', '.join(choices)}")
    return value


def read_list(where: str, value: Any, max_len: int, what: str = "numbers", why: str = "") -> list:
    """A non-empty list (or tuple) of at most ``max_len`` items."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f"{where} = {short(value)}: must be a non-empty list of {what}")
    if len(value) > max_len:
        raise ConfigError(f"{where}: a list of {len(value)} {what}; {why + '; ' if why else ''}"
                          f"at most {max_len} allowed")
    return list(value)


def check_entries(where: str, data: Any, allowed: Iterable[str], required: Iterable[str] = (),
                  what: str = "") -> dict:
    """``data`` as a mapping whose keys are all in ``allowed`` (did-you-mean otherwise) and that has
    every ``required`` key; ``what`` describes the expected mapping for the not-a-mapping error."""
    allowed = tuple(allowed)
    if not isinstance(data, dict):
        raise ConfigError(f"{where} = {short(data)}: must be a mapping{' ' + what if what else ''} "
                          f"(entries: {', '.join(allowed)})")
    for name in data:
        if name not in allowed:
            near = difflib.get_close_matches(str(name), allowed, n=1, cutoff=0.6)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise ConfigError(f"{where}.{label(name)}: "
                              f"unknown entry{hint}; allowed: {', '.join(allowed)}")
    for name in required:
        if name not in data:
            raise ConfigError(f"{where}: missing {name!r}; entries: {', '.join(allowed)}")
    return data


@dataclass(frozen=True)
class Entry:
    """One typed entry of an extra section: ``kind`` is number, int, bool or choice.

    ``bounds`` (number), ``lo``/``hi`` (int; ``why``, text or a function of the value, explains the
    upper limit) or ``choices`` (choice) say what is allowed; ``doc`` says what it is, with units.
    """

    kind: str
    doc: str = ""
    bounds: Bounds | None = None
    lo: int = 0
    hi: int = 0
    why: Any = ""
    choices: tuple[str, ...] = ()
    optional: bool = False  # None allowed (means "the default")

    def read(self, where: str, value: Any) -> Any:
        if value is None and self.optional:
            return None
        if self.kind == "number":
            return read_number(where, value, self.bounds, self.doc)
        if self.kind == "int":
            return read_int(where, value, self.lo, self.hi, self.doc, self.why)
        if self.kind == "bool":
            return read_bool(where, value)
        if self.kind == "choice":
            return read_choice(where, value, self.choices)
        raise TypeError(f"Entry kind {self.kind!r}")


def read_entries(where: str, data: dict, entries: dict[str, Entry]) -> dict:
    """The values of the typed ``entries`` present in ``data`` (others are left to the caller)."""
    return {name: spec.read(f"{where}.{name}", data[name]) for name, spec in entries.items()
            if name in data}


