"""OpenSim's tab-separated storage files, ``.sto`` and ``.mot``: writing a take-off's series so that a
lab opens them beside its own data, and parsing them (a lab's ground-reaction ``.mot``, whose bytes
the fit's reader has read safely).

The layout is the one OpenSim's ``Storage`` writes and every OpenSim version reads::

    longjump-ocp take-off          <- the name
    version=1
    nRows=1081
    nColumns=10
    inDegrees=yes
    Units are S.I. units (second, meters, Newtons, ...)
    endheader
    time    x    y    ...           <- the labels, tab-separated
    0       ...                     <- one row per sample

OpenSim's ground frame has y up, x forward and z to the side; a ground reaction is a force set of
columns ``<name>_vx``, ``<name>_vy``, ``<name>_vz`` (the force [N] on the body), ``<name>_px``,
``_py``, ``_pz`` (its point of application [m]) and a torque ``<torque>_x``, ``_y``, ``_z`` [N m].
Numbers are written as the shortest text that reads back as exactly the same float.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The comment line OpenSim's own files carry about units.
UNITS_LINE = "Units are S.I. units (second, meters, Newtons, ...)"


class StorageError(ValueError):
    """A storage file that cannot be read; the message is one line naming the file and the line."""


@dataclass(frozen=True)
class Storage:
    """A storage file's contents: its name (first line), header entries (``key=value`` lines),
    the column labels (``time`` first) and the data, one column per label."""

    name: str
    header: dict
    labels: tuple[str, ...]
    data: np.ndarray  #: (rows, columns)

    def column(self, label: str) -> np.ndarray:
        return self.data[:, self.labels.index(label)]


def _text(x: float) -> str:
    x = float(x)
    return repr(x) if math.isfinite(x) else "NaN"


def storage_text(name: str, columns: dict[str, np.ndarray], in_degrees: bool) -> str:
    """The text of a storage file: ``columns`` (``time`` first, equal lengths) under OpenSim's
    header."""
    labels = list(columns)
    if not labels or labels[0] != "time":
        raise ValueError(f"storage {name!r}: the first column must be time, not {labels[:1]}")
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in labels])
    lines = [name, "version=1", f"nRows={data.shape[0]}", f"nColumns={data.shape[1]}",
             f"inDegrees={'yes' if in_degrees else 'no'}", UNITS_LINE, "endheader", "\t".join(labels)]
    lines.extend("\t".join(_text(v) for v in row) for row in data)
    return "\n".join(lines) + "\n"


def write_storage(path: str | Path, name: str, columns: dict[str, np.ndarray],
                  in_degrees: bool = False) -> Path:
    """Write ``columns`` as an OpenSim storage file at ``path`` (``.sto`` or ``.mot``), beside its
    target and renamed into place: whole or not at all."""
    target = Path(path)
    text = storage_text(name, columns, in_degrees)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def parse_storage(raw: bytes, where: str) -> Storage:
    """The contents of a storage file's bytes ``raw`` (the header up to ``endheader``, then the
    labels and the rows, tab- or space-separated); ``where`` names the file in errors."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise StorageError(f"{where}: not UTF-8 text; expected an OpenSim .sto or .mot file") from None
    lines = text.splitlines()
    end = next((i for i, line in enumerate(lines) if line.strip().lower() == "endheader"), None)
    if end is None:
        raise StorageError(f"{where}: no 'endheader' line; expected an OpenSim .sto or .mot file")
    header = {}
    for line in lines[1:end]:
        key, sep, value = line.partition("=")
        if sep:
            header[key.strip()] = value.strip()
    rest = [(i + 1, line) for i, line in enumerate(lines) if i > end and line.strip()]
    if not rest:
        raise StorageError(f"{where}: no column labels after 'endheader'")
    split = (lambda s: s.split("\t")) if "\t" in rest[0][1] else (lambda s: s.split())
    labels = tuple(label.strip() for label in split(rest[0][1]))
    if labels[0].lower() != "time":
        raise StorageError(f"{where}: line {rest[0][0]}: the first column is {labels[0]!r}, not time")
    rows = []
    for number, line in rest[1:]:
        fields = split(line)
        if len(fields) != len(labels):
            raise StorageError(f"{where}: line {number}: {len(fields)} values, {len(labels)} labels")
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            raise StorageError(f"{where}: line {number}: not all numbers") from None
    if not rows:
        raise StorageError(f"{where}: no rows of data")
    return Storage(lines[0].strip() if lines else "", header, labels, np.array(rows, dtype=float))


def force_sets(labels) -> list[str]:
    """The ground-reaction force sets among storage ``labels``: each prefix ``p`` with the columns
    ``p_vx``, ``p_vy``, ``p_vz`` and ``p_px``, ``p_py``, ``p_pz`` (``ground_force``, ``1_ground_force``,
    ``r_ground_force``, ...), in column order."""
    names = set(labels)
    out = []
    for label in labels:
        if label.endswith("_vx"):
            p = label[:-3]
            if all(f"{p}_{c}" in names for c in ("vx", "vy", "vz", "px", "py", "pz")):
                out.append(p)
    return out


__all__ = ["Storage", "StorageError", "UNITS_LINE", "force_sets", "parse_storage", "storage_text",
           "write_storage"]
