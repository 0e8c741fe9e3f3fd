"""A measured take-off as a CSV file: reading it with one-line errors, and writing it back.

The file (the same layout for measured and synthetic data)::

    # optional comment lines before the header: where the data come from
    t,Fx,Fy,x,y
    0.0,-812.5,1204.1,-0.521,0.902
    0.001,...

- ``t`` [s]: time from touch-down; strictly increasing, ``t[0] >= 0``; samples need not be evenly
  spaced.
- ``Fx``, ``Fy`` [N] (required): the ground reaction force on the jumper in the model's frame: origin
  at the foot's contact point, x forward, y up. ``Fx`` is negative while the jumper brakes.
- ``x``, ``y`` [m] (optional): the centre of mass (the model's hip point mass) relative to the contact
  point.

The last samples may be after take-off (force ~ 0); the data must not end before it. Where the
measured contact ends is :meth:`Measured.contact_end`: the first sample after the force peak where
the resultant force sqrt(Fx^2 + Fy^2) falls below :attr:`Measured.threshold`, which is
:data:`END_FRACTION` of the peak, raised above the noise (:data:`NOISE_MULTIPLE` times the noise
estimated from the data) so that noise after take-off is not read as contact.

Every problem with a file is one :class:`DataError` line naming the file, the line (1-based, as an
editor counts it) or the column, and what is expected.
"""

from __future__ import annotations

import csv
import difflib
import math
import os
import re
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import arguments as check
from ..arguments import checked
from ..config import Bounds, ConfigError

#: The data channels a file may have besides ``t``, and their units.
CHANNELS = ("Fx", "Fy", "x", "y")
UNITS = {"Fx": "N", "Fy": "N", "x": "m", "y": "m"}
_UNIT = {"t": "s", **UNITS}  # every column's unit
REQUIRED = ("t", "Fx", "Fy")
#: Largest file read [bytes] and most samples: bounds on memory, far above any take-off
#: (a 0.3 s contact at 10 kHz is 3,000 samples).
MAX_BYTES = 100 * 1024 * 1024
MAX_SAMPLES = 1_000_000
#: Fewest samples between touch-down and the end of the contact (1 kHz gives ~100-200).
MIN_CONTACT_SAMPLES = 20
#: The contact ends where the resultant force falls below this fraction of its peak ...
END_FRACTION = 0.02
#: ... or below this many noise standard deviations, if that is more (:meth:`Measured.noise_level`).
NOISE_MULTIPLE = 4.0
#: Peak resultant force over body weight that a long-jump take-off can have (it peaks at ~2-10).
PLAUSIBLE_PEAK = (0.2, 50.0)
_SHOWN = 60  # longest piece of a file's text shown in an error


class DataError(ConfigError):
    """A measured-data file (or array) is not usable. The message is one line: the file, the line or
    column, and what is expected. A :class:`~longjump_ocp.config.ConfigError` (bad input), so the
    command line reports it as one line with exit code 2."""


def _clip(text: str, width: int = _SHOWN) -> str:
    """``text`` on one line, at most ``width`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= width else text[:width - 3] + "..."


def _where(path: str) -> str:
    return _clip(path, 120) if path else "measured data"


def second_difference_noise(*signals: np.ndarray) -> float:
    """White-noise standard deviation of smooth ``signals`` sampled densely, from their pooled second
    differences: Var(y[i+1] - 2 y[i] + y[i-1]) = 6 sigma^2 for white noise, and a smooth force at
    ~1 kHz changes its slope far less than that between samples; the median absolute value (x 1.4826,
    a standard deviation for Gaussian noise) is robust to the kinks at touch-down and take-off. 0 for
    fewer than 5 samples."""
    if min(len(y) for y in signals) < 5:
        return 0.0
    with np.errstate(over="ignore", invalid="ignore"):  # values near the float limit: inf, no warning
        d2 = np.concatenate([np.diff(np.asarray(y, dtype=float), 2) for y in signals])
        return float(1.4826 * np.median(np.abs(d2)) / math.sqrt(6.0))


@dataclass(frozen=True, eq=False)
class Measured:
    """One take-off's samples: time ``t`` [s] and the ``channels`` (``Fx``, ``Fy`` [N] always;
    ``x``, ``y`` [m] if present), each as long as ``t``; ``comments``: the ``#`` lines of the file
    without the ``#`` (and one space after it); ``path``: the file ("" if built in memory).

    Building one checks the structure (names, lengths, finite values, strictly increasing time from
    t >= 0); :meth:`check` checks that it is a whole take-off in newtons."""

    path: str
    t: np.ndarray
    channels: dict
    comments: tuple = field(default=())
    #: the touch-down state a lab file's centre-of-mass flight gives (``touchdown.speed``,
    #: ``touchdown.vertical_speed``, ``touchdown.angle_of_attack``), or None
    touchdown: dict | None = field(default=None)

    def __post_init__(self):
        where = _where(self.path)
        t = np.array(self.t, dtype=float).ravel()
        channels = {}
        for name, values in dict(self.channels).items():
            if name not in CHANNELS:
                raise DataError(f"{where}: channel {_clip(repr(name))}: not a data channel; "
                                f"allowed: {', '.join(CHANNELS)}")
            channels[name] = np.array(values, dtype=float).ravel()
        for name in REQUIRED[1:]:
            if name not in channels:
                raise DataError(f"{where}: no {name} channel: {', '.join(REQUIRED)} are required")
        if len(t) == 0:
            raise DataError(f"{where}: no samples")
        if len(t) > MAX_SAMPLES:
            raise DataError(f"{where}: {len(t)} samples; at most {MAX_SAMPLES} are read")
        for name, values in channels.items():
            if len(values) != len(t):
                raise DataError(f"{where}: channel {name} has {len(values)} samples, t has {len(t)}")
        for name, values in (("t", t), *channels.items()):
            bad = np.flatnonzero(~np.isfinite(values))
            if len(bad):
                raise DataError(f"{where}: sample {bad[0] + 1}, {name} = {float(values[bad[0]])}: every "
                                f"sample must be a finite number")
        if t[0] < 0:
            raise DataError(f"{where}: the first time t = {t[0]:g} s is before touch-down; t is the time "
                            f"from touch-down (t >= 0)")
        steps = np.flatnonzero(np.diff(t) <= 0)
        if len(steps):
            k = steps[0]
            raise DataError(f"{where}: sample {k + 2}, t = {float(t[k + 1])!r} s is not after the sample "
                            f"before it ({float(t[k])!r} s); time must increase strictly")
        comments = tuple(str(c) for c in self.comments)
        for c in comments:
            if "\n" in c or "\r" in c:
                raise DataError(f"{where}: comment {_clip(repr(c))}: a comment is one line")
        ordered = {n: channels[n] for n in CHANNELS if n in channels}
        for values in (t, *ordered.values()):
            values.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "channels", ordered)
        object.__setattr__(self, "comments", comments)

    @property
    def synthetic(self) -> bool:
        """Whether a comment says the data are synthetic (made by a simulation, not measured)."""
        return any("synthetic" in c.lower() for c in self.comments)

    @property
    def resultant(self) -> np.ndarray:
        """sqrt(Fx^2 + Fy^2) [N] at every sample (inf beyond the float range)."""
        with np.errstate(over="ignore"):
            return np.hypot(self.channels["Fx"], self.channels["Fy"])

    def noise_level(self) -> float:
        """An estimate [N] of the noise standard deviation of the force channels: the median
        absolute second difference of Fx and Fy (pooled), scaled to a standard deviation for
        Gaussian noise (MAD x 1.4826 / sqrt(6)). A smooth force changes little between samples, so
        the estimate is the noise; with fewer than 5 samples it is 0."""
        return second_difference_noise(self.channels["Fx"], self.channels["Fy"])

    @property
    def threshold(self) -> float:
        """[N] the resultant force below which the foot counts as off the ground:
        max(END_FRACTION x peak, NOISE_MULTIPLE x :meth:`noise_level`)."""
        return max(END_FRACTION * float(np.max(self.resultant)), NOISE_MULTIPLE * self.noise_level())

    def contact_end_index(self) -> int:
        """Index of the sample where the measured contact ends (see :meth:`contact_end`); a
        :class:`DataError` if the data end before it (the last sample is not below the threshold)."""
        r = self.resultant
        peak = int(np.argmax(r))
        if not math.isfinite(self.threshold):
            largest = max(float(np.max(np.abs(self.channels[c]))) for c in ("Fx", "Fy"))
            raise DataError(f"{_where(self.path)}: columns Fx, Fy: forces too large to compute with (peak "
                            f"{largest:.3g} N in a component); expected forces in N")
        below = np.flatnonzero(r[peak:] < self.threshold)
        if r[peak] <= 0:
            raise DataError(f"{_where(self.path)}: columns Fx, Fy: the force is zero at every sample; "
                            f"expected a take-off (a contact that loads and unloads the leg)")
        if len(below) == 0 or r[-1] >= self.threshold:
            raise DataError(f"{_where(self.path)}: the data end before take-off: the last sample (t = "
                            f"{self.t[-1]:g} s) still has a resultant force of {r[-1]:.4g} N, above the "
                            f"{self.threshold:.4g} N where the contact counts as ended; expected samples "
                            f"until the force returns to ~0")
        return peak + int(below[0])

    def contact_end(self) -> float:
        """[s] the time of the first sample after the force peak where the resultant force falls
        below :attr:`threshold`: where the measured contact ends."""
        return float(self.t[self.contact_end_index()])

    def check(self, body_weight: float | None = None) -> Measured:
        """Check that the data are one whole take-off: the contact ends within the data (the last
        sample unloaded), with at least :data:`MIN_CONTACT_SAMPLES` samples before its end, and (with
        ``body_weight`` = m g [N]) a peak force that is plausible in newtons. Returns ``self``;
        :class:`DataError` otherwise."""
        where = _where(self.path)
        if body_weight is not None:
            if not (isinstance(body_weight, int | float) and math.isfinite(body_weight) and body_weight > 0):
                raise ValueError(f"body_weight = {body_weight!r}: must be m g > 0 [N]")
            ratio = float(np.max(self.resultant)) / float(body_weight)
            lo, hi = PLAUSIBLE_PEAK
            if not math.isfinite(ratio) or ratio <= 0 or not lo <= ratio <= hi:
                cause = ("the forces look like kN, not N" if ratio < lo else
                         "the forces look like mN (or the body mass is wrong)")
                raise DataError(f"{where}: columns Fx, Fy: the peak resultant force is {ratio:.3g} body "
                                f"weights (m g = {body_weight:.4g} N); a long-jump take-off peaks at ~2-10, "
                                f"and {lo:g}-{hi:g} is accepted: {cause}; expected forces in N")
        end = self.contact_end_index()
        if end < MIN_CONTACT_SAMPLES:
            raise DataError(f"{where}: only {end} samples before the contact ends (t = {self.t[end]:g} s); "
                            f"at least {MIN_CONTACT_SAMPLES} are needed (1 kHz sampling gives ~100)")
        return self


# --------------------------------------------------------------------------- reading


def _kind(mode: int) -> str:
    """What a file that is not a regular file is, in words."""
    for test, what in ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a regular file"


def _not_regular(where: str, mode: int) -> DataError:
    if stat.S_ISDIR(mode):
        return DataError(f"{where}: a folder; expected a CSV file of take-off samples")
    return DataError(f"{where}: {_kind(mode)}, not a regular file; expected a CSV file of take-off samples")


def _too_big(where: str, size: str) -> DataError:
    return DataError(f"{where}: {size} bytes; at most {MAX_BYTES} ({MAX_BYTES / 2**20:g} MB) are read "
                     f"(a take-off at 10 kHz is well under 1 MB)")


def read_bytes(path: str | Path) -> bytes:
    """The bytes of the data file ``path``, read safely: only a regular file is opened (a folder, a
    named pipe, a device such as /dev/zero, a socket are refused before reading, and the file is
    opened non-blocking so that a pipe swapped in meanwhile cannot hang the read), and no more than
    :data:`MAX_BYTES` are read. Every problem is one :class:`DataError` line naming the file."""
    where = _where(str(path))
    try:
        info = os.stat(path)  # follows symbolic links: a link is judged by what it points to
        if not stat.S_ISREG(info.st_mode):
            raise _not_regular(where, info.st_mode)
        if info.st_size > MAX_BYTES:
            raise _too_big(where, str(info.st_size))
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise DataError(f"{where}: no such file (or a symbolic link to nothing); expected a CSV file of "
                        f"take-off samples") from None
    except OSError as exc:
        raise DataError(f"{where}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    try:
        with os.fdopen(fd, "rb") as f:
            opened = os.fstat(f.fileno()).st_mode
            if not stat.S_ISREG(opened):  # replaced between the check and the opening
                raise _not_regular(where, opened)
            raw = f.read(MAX_BYTES + 1)  # a file that grew since: still bounded
    except OSError as exc:
        raise DataError(f"{where}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    if len(raw) > MAX_BYTES:
        raise _too_big(where, f"more than {MAX_BYTES}")
    return raw


def _read_text(path: Path, where: str) -> str:
    raw = read_bytes(path)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise DataError(f"{where}: line {line}: not UTF-8 text (byte {exc.start}); expected a CSV "
                        f"text file") from None


def _header(fields: list[str], where: str, line: int) -> list[str]:
    names = [f.strip() for f in fields]
    if all(_is_number(n) for n in names if n):
        raise DataError(f"{where}: line {line}: no header row; the first line that is not a '#' comment "
                        f"must name the columns, e.g. t,Fx,Fy or t,Fx,Fy,x,y")
    allowed = ("t", *CHANNELS)
    seen = set()
    for i, name in enumerate(names, 1):
        if name not in allowed:
            # (a long name is no misspelling: difflib's cost grows with its length)
            near = [a for a in allowed if a.lower() == name.lower()] or \
                (difflib.get_close_matches(name, allowed, n=1, cutoff=0.5) if len(name) <= 40 else [])
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise DataError(f"{where}: line {line}, column {i} {_clip(repr(name), 40)}: not a known column"
                            f"{hint}; allowed: {', '.join(allowed)} (t [s], Fx, Fy [N], x, y [m])")
        if name in seen:
            raise DataError(f"{where}: line {line}, column {i} {name!r}: a duplicate column")
        seen.add(name)
    for name in REQUIRED:
        if name not in seen:
            raise DataError(f"{where}: line {line}: no column {name!r}; required: {', '.join(REQUIRED)} "
                            f"[{', '.join(_UNIT[n] for n in REQUIRED)}], optional: x, y [m]")
    return names


#: A number as a data file writes it: decimal digits with an optional sign, point and exponent
#: (``-812.5``, ``.5``, ``1.2e3``, ``1E-05``). Python's float() also takes ``1_0``, non-ASCII digits and
#: surrounding Unicode spaces, which a data file must not have.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NOT_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)  # read, then refused as a gap
NUMBER_FORM = "a decimal number such as 0.001, -812.5 or 1.2e3"
#: Longest header or sample line [characters] (a row of five numbers is ~100): a longer one is not a
#: row of this file (binary data, a file without line ends), refused before it is split.
MAX_LINE = 100_000
#: Control characters cannot be in a header or a sample row (a tab can: it is space around a field).
_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")


def _number(text: str) -> float | None:
    """``text`` (spaces and tabs around it allowed) as a float when it is a number of the strict form
    ``_NUMBER`` (or nan/inf, refused later with their own message); None otherwise."""
    text = text.strip(" \t")
    if _NUMBER.fullmatch(text) or _NOT_FINITE.fullmatch(text):
        return float(text)
    return None


def _is_number(text: str) -> bool:
    return _number(text) is not None


def _fields(line: str, where: str, number: int) -> list[str]:
    """The comma-separated fields of header or sample line ``number`` (1-based); [] for a blank line."""
    if len(line) > MAX_LINE:
        raise DataError(f"{where}: line {number}: {len(line)} characters; a header or sample row is at "
                        f"most {MAX_LINE} (is this a CSV file of take-off samples?)")
    bad = _CONTROL.search(line)
    if bad:
        raise DataError(f"{where}: line {number}, character {bad.start() + 1}: the control character "
                        f"U+{ord(bad.group()):04X}; expected comma-separated text (is this a CSV file?)")
    try:
        rows = list(csv.reader([line], strict=True))
    except csv.Error as exc:
        raise DataError(f"{where}: line {number}: not a comma-separated row ({_clip(str(exc), 80)}); "
                        f"expected e.g. 0.001,-812.5,1204.1") from None
    fields = rows[0] if rows else []
    return [] if len(fields) == 1 and not fields[0].strip() else fields


def _preamble(lines: list[str], where: str) -> tuple[list[str], int]:
    """The ``#`` comments before the header (without the ``#`` and one space) and the header's index."""
    comments, k = [], 0
    while k < len(lines) and (lines[k].startswith("#") or not lines[k].strip()):
        if lines[k].startswith("#"):
            if "\r" in lines[k]:
                raise DataError(f"{where}: line {k + 1}: a carriage return (\\r) inside a comment line; "
                                f"lines end at a line feed (\\n or \\r\\n)")
            c = lines[k][1:]
            comments.append(c[1:] if c.startswith(" ") else c)
        k += 1
    if k == len(lines):
        raise DataError(f"{where}: no header row after the comments; expected a line naming the columns, "
                        f"e.g. t,Fx,Fy")
    return comments, k


def _sample(fields: list[str], names: list[str], where: str, line: int) -> list[float]:
    """The numbers of one sample row, in the header's order."""
    if len(fields) != len(names):
        raise DataError(f"{where}: line {line}: {len(fields)} fields; expected {len(names)} "
                        f"({','.join(names)})")
    values = []
    for name, text_value in zip(names, fields, strict=True):
        v = _number(text_value)
        if v is None:
            raise DataError(f"{where}: line {line}, column {name}: {_clip(repr(text_value.strip()), 40)} "
                            f"is not a number; expected {name} in {_UNIT[name]}, {NUMBER_FORM}")
        if not math.isfinite(v):
            raise DataError(f"{where}: line {line}, column {name}: {text_value.strip()}; every sample "
                            f"must be a finite number (a gap in the recording: remove the row)")
        values.append(v)
    return values


@checked(path=check.path, body_weight=check.optional(check.number(Bounds(0.0, 1e7, lo_open=True), "[N]")),
         check=check.flag)
def read_measured(path: str | Path, body_weight: float | None = None, *, check: bool = True) -> Measured:
    """Read a take-off CSV file (layout: this module's docstring).

    ``body_weight``: the jumper's weight m g [N]; with it the peak force is checked to be plausible in
    newtons (0.2-50 body weights: forces in kN or mN are refused). ``check=False`` reads any
    well-formed file without the take-off checks of :meth:`Measured.check`. Only a regular file of at
    most :data:`MAX_BYTES` is read (:func:`read_bytes`); numbers are decimal (``_NUMBER``). Every
    problem, whatever the file holds, is one :class:`DataError` line naming the file, the line or
    column, and what is expected.
    """
    where = _where(str(path))
    text = _read_text(Path(path), where)
    # lines end at "\n" (and "\r\n") only: any other character is the line's text
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in text.split("\n")]
    if not any(ln.strip() for ln in lines):
        raise DataError(f"{where}: empty; expected a header row (t,Fx,Fy[,x,y]) and one row per sample")
    comments, k = _preamble(lines, where)
    header_line = k + 1
    names = _header(_fields(lines[k], where, header_line), where, header_line)
    columns: list[list[float]] = [[] for _ in names]
    t_col = names.index("t")
    previous = None
    for line in range(header_line + 1, len(lines) + 1):
        fields = _fields(lines[line - 1], where, line)
        if not fields:
            continue  # a blank line
        if len(columns[0]) >= MAX_SAMPLES:
            raise DataError(f"{where}: more than {MAX_SAMPLES} samples; at most {MAX_SAMPLES} are read")
        for column, v in zip(columns, _sample(fields, names, where, line), strict=True):
            column.append(v)
        t = columns[t_col][-1]
        if previous is None and t < 0:
            raise DataError(f"{where}: line {line}: t = {t!r} s is before touch-down; t is the time from "
                            f"touch-down, so the first sample must have t >= 0")
        if previous is not None and not t > previous[0]:
            raise DataError(f"{where}: line {line}: t = {t!r} s is not after the row before it (line "
                            f"{previous[1]}, t = {previous[0]!r} s); time must increase strictly")
        previous = (t, line)
    if previous is None:
        raise DataError(f"{where}: no samples after the header row (line {header_line})")
    data = dict(zip(names, columns, strict=True))
    measured = Measured(path=str(path), t=data.pop("t"), channels=data, comments=tuple(comments))
    return measured.check(body_weight) if check else measured


# --------------------------------------------------------------------------- writing


def _text(x: float) -> str:
    """The shortest text that reads back as exactly ``x``."""
    return repr(float(x))


def write_measured(path: str | Path, data, comments=None) -> None:
    """Write ``data`` (a :class:`Measured`, or a pair ``(t, {channel: values})``) as a take-off CSV
    file that :func:`read_measured` reads back exactly (every number as the shortest text that
    round-trips). ``comments``: the ``#`` lines (default: the Measured's own). The file is written
    beside its target and renamed into place: whole or not at all."""
    if not isinstance(data, Measured):
        t, channels = data
        data = Measured(path="", t=t, channels=channels, comments=tuple(comments or ()))
    elif comments is not None:
        data = Measured(path=data.path, t=data.t, channels=data.channels, comments=tuple(comments))
    names = ["t", *data.channels]
    out = [f"# {c}" if c else "#" for c in data.comments]
    out.append(",".join(names))
    cols = [data.t, *data.channels.values()]
    out.extend(",".join(_text(c[k]) for c in cols) for k in range(len(data.t)))
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write("\n".join(out) + "\n")
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
