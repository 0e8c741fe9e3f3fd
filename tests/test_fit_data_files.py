"""The take-off reader against anything a data path can hold: whatever the bytes (random, or text built
from CSV-like pieces) and whatever kind of file it is, reading gives a :class:`Measured` or one
:class:`DataError` line naming the file, never another exception, a numpy warning or a hang."""

from __future__ import annotations

import os
import sys
import threading
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from longjump_ocp.fit.data import DataError, Measured, read_measured, write_measured

MG = 75 * 9.81
SECONDS = 20  # far more than any read takes; a read that hangs (a named pipe) is caught by it


def outcome(path, **kw):
    """``read_measured(path, **kw)`` in a thread with numpy warnings as errors: the Measured, or the
    DataError (checked to be one line that starts with the file's name). Anything else, or a read
    still running after SECONDS, fails the test."""
    box = {}

    def run():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                box["value"] = read_measured(path, **kw)
        except BaseException as exc:  # noqa: BLE001 - judged below
            box["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(SECONDS)
    assert not thread.is_alive(), f"reading {path} still runs after {SECONDS} s"
    if "error" in box:
        exc = box["error"]
        assert isinstance(exc, DataError), f"{type(exc).__name__}: {exc}"
        text = str(exc)
        assert "\n" not in text and len(text) < 500 and text.startswith(str(path)), text
        return exc
    assert isinstance(box["value"], Measured)
    return box["value"]


def _good_rows(rate=1000.0):
    t = np.arange(151) / rate
    fy = np.where(t < 0.12, 4 * MG * np.sin(np.pi * np.minimum(t, 0.12) / 0.12), 0.0)
    return t, {"Fx": -0.3 * fy, "Fy": fy}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(raw=st.binary(max_size=2000), check=st.booleans())
def test_any_bytes_give_a_take_off_or_one_data_error(tmp_path, raw, check):
    path = tmp_path / "any.csv"
    path.write_bytes(raw)
    outcome(path, check=check, body_weight=MG if check else None)


# pieces a CSV-like file is made of, good and bad: names, separators, line ends, numbers in the
# forms a data file has and in forms float() takes but a data file must not (1_0, non-ASCII digits)
_PIECES = st.sampled_from([
    "t", "Fx", "Fy", "x", "y", "fx", "Fz", ",", ",", ",", "\n", "\n", "\n", "\r\n", "\r", "#", "# note",
    " ", "\t", '"', "0", "0.001", "1", "-812.5", "1204.1", "1e3", "1E-05", ".5", "+2.", "nan", "inf",
    "-inf", "1_0", "\u0661", "\uff11", "\u2007", "0x10", "1e999", "1.7e308", "-0.0", "\x00", "\ufeff",
    "\u00e9", "\x0b", "\x1c", "9" * 40,
])
_NUMBERS = st.floats(allow_nan=False, allow_infinity=False).map(repr)


@st.composite
def _csv_like(draw):
    if draw(st.booleans()):  # pieces at random
        return "".join(draw(st.lists(st.one_of(_PIECES, _NUMBERS), max_size=60)))
    # a header and rows, then a few pieces inserted: mostly near-valid files
    names = draw(st.sampled_from([["t", "Fx", "Fy"], ["t", "Fx", "Fy", "x", "y"], ["Fy", "t", "Fx"]]))
    rows = draw(st.lists(st.lists(st.one_of(_NUMBERS, _PIECES), min_size=len(names), max_size=len(names)),
                         max_size=12))
    lines = [",".join(names), *(",".join(r) for r in rows)]
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.integers(0, len(lines) - 1))
        lines[k] += draw(_PIECES)
    return "\n".join(lines) + draw(st.sampled_from(["", "\n", "\r\n"]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=_csv_like(), check=st.booleans())
def test_any_csv_like_text_gives_a_take_off_or_one_data_error(tmp_path, text, check):
    path = tmp_path / "like.csv"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    outcome(path, check=check, body_weight=MG if check else None)


def _regular(folder):
    path = folder / "good.csv"
    write_measured(path, _good_rows(), comments=["a good take-off"])
    return path


def _empty(folder):
    (folder / "empty.csv").write_bytes(b"")
    return folder / "empty.csv"


def _directory(folder):
    (folder / "folder.csv").mkdir()
    return folder / "folder.csv"


def _fifo(folder):
    os.mkfifo(folder / "pipe.csv")  # nothing ever writes to it: an open for reading would block
    return folder / "pipe.csv"


def _dev_zero(folder):
    (folder / "zero.csv").symlink_to("/dev/zero")  # endless bytes
    return folder / "zero.csv"


def _loop(folder):
    (folder / "a.csv").symlink_to(folder / "b.csv")
    (folder / "b.csv").symlink_to(folder / "a.csv")
    return folder / "a.csv"


def _dangling(folder):
    (folder / "gone.csv").symlink_to(folder / "nothing-here.csv")
    return folder / "gone.csv"


def _unreadable(folder):
    """A regular file that cannot be read: without read permission, or (as root, who may read
    anything) /proc/self/mem, a regular file whose first bytes give an I/O error."""
    if os.geteuid() != 0:
        path = _regular(folder)
        path.chmod(0)
        return path
    if not os.path.exists("/proc/self/mem"):
        pytest.skip("running as root without /proc: no unreadable regular file to make")
    (folder / "mem.csv").symlink_to("/proc/self/mem")
    return folder / "mem.csv"


KINDS = {"regular": (_regular, None), "empty": (_empty, "empty"), "directory": (_directory, "a folder"),
         "fifo": (_fifo, "a named pipe (FIFO), not a regular file"),
         "symlink to /dev/zero": (_dev_zero, "a character device, not a regular file"),
         "symlink loop": (_loop, "cannot be read"), "dangling symlink": (_dangling, "no such file"),
         "unreadable": (_unreadable, "cannot be read")}


@pytest.mark.skipif(sys.platform == "win32", reason="named pipes and symbolic links as on POSIX")
@settings(max_examples=24, deadline=None)
@given(kind=st.sampled_from(sorted(KINDS)), check=st.booleans())
def test_any_kind_of_file_gives_a_take_off_or_one_data_error_in_bounded_time(tmp_path_factory, kind, check):
    make, expected = KINDS[kind]
    path = make(tmp_path_factory.mktemp("kind"))
    got = outcome(path, check=check, body_weight=MG if check else None)
    if expected is None:
        assert isinstance(got, Measured) and len(got.t) == 151
    else:
        assert isinstance(got, DataError) and expected in str(got), (kind, str(got))


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_each_kind_of_file(tmp_path, kind):
    """Every kind once, whatever hypothesis drew above."""
    make, expected = KINDS[kind]
    got = outcome(make(tmp_path), check=False)
    assert isinstance(got, Measured) if expected is None else expected in str(got), (kind, got)
