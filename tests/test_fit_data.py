"""The measured take-off CSV: every bad file is one line naming the file, the line or column and what
is expected; writing and reading back is exact; where the contact ends, on signals whose end is
known in closed form."""

from __future__ import annotations

import math
import os
import threading
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp.config import ConfigError
from longjump_ocp.fit import data
from longjump_ocp.fit.data import DataError, Measured, read_measured, write_measured

MG = 75 * 9.81  # body weight [N] of the test jumper
TC = 0.12  # contact time [s] of the half-sine take-off


def half_sine(rate=1000.0, end=0.15, peak=4 * MG):
    """A take-off whose force is a half sine of contact time TC along a fixed direction (Fx = -0.3
    Fy), then zero: the resultant falls below 2 % of its peak (at TC / 2, a sample) at
    t* = TC (1 - asin(0.02) / pi), so the first sample after it is the contact's end."""
    t = np.arange(int(round(end * rate)) + 1) / rate
    fy = np.where(t < TC, peak * np.sin(np.pi * np.minimum(t, TC) / TC), 0.0) / math.hypot(1, 0.3)
    return t, {"Fx": -0.3 * fy, "Fy": fy}


def csv_text(t, channels, comments=("a test take-off",)):
    rows = [f"# {c}" for c in comments] + [",".join(["t", *channels])]
    rows += [",".join(repr(float(v)) for v in (t[k], *(c[k] for c in channels.values())))
             for k in range(len(t))]
    return "\n".join(rows) + "\n"


@pytest.fixture
def good(tmp_path):
    path = tmp_path / "jump.csv"
    path.write_text(csv_text(*half_sine()))
    return path


def one_line(path, match, **kw):
    """The DataError of reading ``path``: one line that names the file and contains ``match``."""
    with pytest.raises(DataError) as info:
        read_measured(path, **kw)
    text = str(info.value)
    assert "\n" not in text and len(text) < 400, text
    assert text.startswith(str(path)), text
    assert match in text, text
    return text


def test_a_good_file_reads_with_its_comments_and_its_contact_end(good):
    m = read_measured(good, body_weight=MG)
    assert list(m.channels) == ["Fx", "Fy"] and len(m.t) == 151
    assert m.comments == ("a test take-off",) and not m.synthetic
    t_star = TC * (1 - math.asin(0.02) / math.pi)
    expected = min(t for t in m.t if t > t_star)
    assert m.contact_end() == pytest.approx(expected) == pytest.approx(0.120)
    assert isinstance(DataError("x"), ValueError) and isinstance(DataError("x"), ConfigError)


def test_uneven_sampling_and_a_noisy_tail_are_accepted(tmp_path):
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 0.15, 300))
    t[0] = 0.0
    fy = np.where(t < TC, 4 * MG * np.sin(np.pi * np.minimum(t, TC) / TC), 0.0)
    sigma = 0.03 * 4 * MG  # noise of 3 % of the peak on both channels, after take-off too
    fx, fy = -0.3 * fy + sigma * rng.standard_normal(len(t)), fy + sigma * rng.standard_normal(len(t))
    path = tmp_path / "uneven.csv"
    write_measured(path, (t, {"Fx": fx, "Fy": fy}), comments=["uneven"])
    m = read_measured(path, body_weight=MG)
    # the noise (estimated within 25 %) lifts the threshold above it: the tail is not contact
    assert m.noise_level() == pytest.approx(sigma, rel=0.25)
    assert m.threshold == pytest.approx(4 * m.noise_level())
    # the force falls below 4 sigma = 12 % of the peak (plus noise) in the last ~5 ms of contact
    assert TC - 0.012 < m.contact_end() <= TC + 0.005


def test_optional_positions_and_column_order(tmp_path):
    t, ch = half_sine()
    ch = {"y": 1.0 + 0 * t, "Fy": ch["Fy"], "x": -0.5 + t, "Fx": ch["Fx"]}
    path = tmp_path / "any_order.csv"
    path.write_text(csv_text(t, ch))
    m = read_measured(path, body_weight=MG)
    assert list(m.channels) == ["Fx", "Fy", "x", "y"]  # the canonical order
    np.testing.assert_array_equal(m.channels["x"], -0.5 + t)


# --------------------------------------------------------------------------- bad files

def _rows(text):
    return text.splitlines()


def _edit(good, tmp_path, edit, name="bad.csv"):
    lines = _rows(good.read_text())
    out = tmp_path / name
    out.write_text("\n".join(edit(lines)) + "\n")
    return out


# line 1 is the comment, line 2 the header, line 3 the sample at t = 0, line k + 3 the sample k
BAD = {
    "lowercase column": (lambda ln: [ln[0], "t,fx,Fy", *ln[2:]],
                         "line 2, column 2 'fx': not a known column (did you mean 'Fx'?); "
                         "allowed: t, Fx, Fy"),
    "unknown column": (lambda ln: [ln[0], "t,Fz,Fy", *ln[2:]], "column 2 'Fz': not a known column"),
    "missing column": (lambda ln: [ln[0], "t,Fx", *[r.rsplit(",", 1)[0] for r in ln[2:]]],
                       "line 2: no column 'Fy'; required: t, Fx, Fy"),
    "duplicate column": (lambda ln: [ln[0], "t,Fx,Fx", *ln[2:]], "column 3 'Fx': a duplicate column"),
    "no header": (lambda ln: [ln[0], *ln[2:]], "line 2: no header row"),
    "wrong field count": (lambda ln: [*ln[:6], ln[6] + ",1.0", *ln[7:]], "line 7: 4 fields; expected 3"),
    "not a number": (lambda ln: [*ln[:6], "0.004,abc,1.0", *ln[7:]],
                     "line 7, column Fx: 'abc' is not a number; expected Fx in N"),
    "NaN": (lambda ln: [*ln[:6], "0.004,1.0,nan", *ln[7:]],
            "line 7, column Fy: nan; every sample must be a finite number"),
    "inf": (lambda ln: [*ln[:6], "0.004,-inf,1.0", *ln[7:]], "line 7, column Fx: -inf"),
    "time repeats": (lambda ln: [*ln[:6], "0.003,1.0,1.0", *ln[7:]],
                     "line 7: t = 0.003 s is not after the row before it (line 6, t = 0.003 s)"),
    "time goes back": (lambda ln: [*ln[:6], "0.001,1.0,1.0", *ln[7:]], "line 7: t = 0.001 s is not after"),
    "negative first time": (lambda ln: [*ln[:2], "-0.001,0.0,0.0", *ln[2:]],
                            "line 3: t = -0.001 s is before touch-down"),
    "ends before take-off": (lambda ln: ln[:100], "the data end before take-off"),
    "comments only": (lambda ln: [ln[0], "# another comment"], "no header row after the comments"),
    "no samples": (lambda ln: ln[:2], "no samples after the header row (line 2)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_each_bad_file_is_one_line_naming_where_and_what(case, good, tmp_path):
    edit, match = BAD[case]
    one_line(_edit(good, tmp_path, edit), match)


def test_a_missing_file_a_folder_binary_and_empty(tmp_path):
    one_line(tmp_path / "none.csv", "no such file")
    (tmp_path / "folder.csv").mkdir()
    one_line(tmp_path / "folder.csv", "a folder")
    (tmp_path / "latin1.csv").write_bytes(b"# ok\nt,Fx,Fy\n0.0,1.0,\xe9\n")
    one_line(tmp_path / "latin1.csv", "line 3: not UTF-8")
    (tmp_path / "empty.csv").write_text("")
    one_line(tmp_path / "empty.csv", "empty")
    (tmp_path / "blank.csv").write_text("\n  \n")
    one_line(tmp_path / "blank.csv", "empty")


def test_too_few_samples_in_contact(tmp_path):
    path = tmp_path / "slow.csv"
    path.write_text(csv_text(*half_sine(rate=100.0)))
    one_line(path, "only 12 samples before the contact ends (t = 0.12 s); at least 20 are needed "
                   "(1 kHz sampling gives ~100)")


@pytest.mark.parametrize("scale, cause", [(1e-3, "the forces look like kN, not N"),
                                          (1e3, "the forces look like mN")])
def test_forces_in_the_wrong_unit_are_refused_against_body_weight(scale, cause, tmp_path):
    t, ch = half_sine()
    path = tmp_path / "units.csv"
    path.write_text(csv_text(t, {k: scale * v for k, v in ch.items()}))
    text = one_line(path, cause, body_weight=MG)
    assert f"{4 * scale:.3g} body weights" in text and "2-10" in text
    read_measured(path)  # without the body weight the unit cannot be judged


def test_a_last_sample_still_loaded_is_refused_even_after_a_dip(tmp_path):
    """The force returns to zero, then rises again until the data end (a second contact cut off)."""
    t, ch = half_sine(end=0.2)
    late = t > 0.18
    path = tmp_path / "second.csv"
    path.write_text(csv_text(t, {k: np.where(late, 0.5 * v.max(), v) for k, v in ch.items()}))
    one_line(path, "the data end before take-off: the last sample (t = 0.2 s) still has a resultant force")


def test_all_zero_force_is_no_take_off(tmp_path):
    path = tmp_path / "zero.csv"
    path.write_text("t,Fx,Fy\n" + "".join(f"{k / 1000!r},0.0,0.0\n" for k in range(50)))
    one_line(path, "the force is zero at every sample")


def test_size_and_sample_limits(good, monkeypatch):
    monkeypatch.setattr(data, "MAX_SAMPLES", 50)
    one_line(good, "more than 50 samples")
    monkeypatch.setattr(data, "MAX_BYTES", 1000)
    one_line(good, "bytes; at most 1000")


def test_huge_text_is_not_echoed(good, tmp_path):
    text = one_line(_edit(good, tmp_path, lambda ln: [*ln[:6], "0.004," + "9" * 100 + "x,1.0", *ln[7:]]),
                    "line 7, column Fx")
    assert len(text) < 250
    text = one_line(_edit(good, tmp_path, lambda ln: [ln[0], "t,Fx,Fy," + "q" * 10**4, *ln[2:]]),
                    "not a known column")
    assert len(text) < 300


def test_crlf_and_a_byte_order_mark_are_read(good, tmp_path):
    path = tmp_path / "windows.csv"
    path.write_bytes(b"\xef\xbb\xbf" + good.read_text().replace("\n", "\r\n").encode())
    a, b = read_measured(path), read_measured(good)
    np.testing.assert_array_equal(a.t, b.t)
    assert a.comments == b.comments


def test_in_memory_data_are_checked_too():
    t, ch = half_sine()
    with pytest.raises(DataError, match="no Fy channel"):
        Measured("", t, {"Fx": ch["Fx"]})
    with pytest.raises(DataError, match="channel 'Fz': not a data channel"):
        Measured("", t, {**ch, "Fz": ch["Fx"]})
    with pytest.raises(DataError, match="sample 3, t = 0.001 s is not after"):
        Measured("", [0.0, 0.001, 0.001], {"Fx": [0, 0, 0], "Fy": [0, 0, 0]})
    with pytest.raises(DataError, match="has 2 samples, t has 3"):
        Measured("", [0.0, 0.001, 0.002], {"Fx": [0, 0, 0], "Fy": [0, 0]})
    Measured("", t, ch).check(MG)


# --------------------------------------------------------------------------- round trip

def test_write_then_read_is_exact(tmp_path):
    t, ch = half_sine()
    ch = {**ch, "x": np.linspace(-0.6, 0.3, len(t)) / 3, "y": 1 + np.sin(t) / 7}
    m = Measured("", t, ch, comments=("synthetic: made up", "", "  indented", "#hash"))
    write_measured(tmp_path / "m.csv", m)
    r = read_measured(tmp_path / "m.csv", body_weight=MG)
    np.testing.assert_array_equal(r.t, m.t)
    for k in m.channels:
        np.testing.assert_array_equal(r.channels[k], m.channels[k])
    assert r.comments == m.comments and r.synthetic and r.path == str(tmp_path / "m.csv")
    assert not list(tmp_path.glob(".*tmp"))  # the temporary file was renamed into place


_finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def _samples(draw):
    times = draw(st.lists(st.floats(0, 1e6, allow_nan=False), min_size=1, max_size=40, unique=True))
    t = np.sort(np.array(times, dtype=float))
    names = draw(st.sampled_from([("Fx", "Fy"), ("Fx", "Fy", "x"), ("Fx", "Fy", "x", "y")]))
    channels = {n: np.array(draw(st.lists(_finite, min_size=len(t), max_size=len(t))), dtype=float)
                for n in names}
    comments = draw(st.lists(st.text(st.characters(exclude_characters="\r\n", exclude_categories=["Cs"]),
                                     max_size=30), max_size=3))
    return t, channels, tuple(comments)


@settings(max_examples=60, deadline=None)
@given(_samples())
def test_any_increasing_times_and_finite_values_round_trip_exactly(tmp_path_factory, sample):
    t, channels, comments = sample
    path = tmp_path_factory.mktemp("rt") / "any.csv"
    write_measured(path, (t, channels), comments=comments)
    r = read_measured(path, check=False)
    assert r.t.tobytes() == t.tobytes() or np.array_equal(r.t, t)
    for k, v in channels.items():
        assert np.array_equal(r.channels[k], v)
    assert r.comments == comments


# --------------------------------------------------------------------------- what is not a data file

def _within(seconds, call):
    """``call()`` run in a thread: its outcome (value or exception) if it ends within ``seconds``;
    the test fails if it does not (a read that hangs)."""
    box = {}

    def run():
        try:
            box["value"] = call()
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            box["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still reading after {seconds} s"
    return box


def test_a_symlink_to_dev_zero_is_refused_before_reading(tmp_path):
    link = tmp_path / "zero.csv"
    link.symlink_to("/dev/zero")
    box = _within(10, lambda: one_line(link, "a character device, not a regular file"))
    assert "error" not in box, box


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")
def test_a_named_pipe_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    box = _within(10, lambda: one_line(fifo, "a named pipe (FIFO), not a regular file"))
    assert "error" not in box, box


@pytest.mark.parametrize("raw, match", [
    (b"t,Fx,Fy\n0.0,1.0\r2.0,3.0\n", "line 2, character 8: the control character U+000D"),
    (b"t,Fx,Fy\n0.0,\x001.0,2.0\n", "line 2, character 5: the control character U+0000"),
    (b"# fine\nt,Fx\x07,Fy\n", "line 2, character 5: the control character U+0007"),
    (b'# ok\nt,Fx,Fy\n0.0,"1.0"x,2.0\n', "line 3: not a comma-separated row"),
    (b"# a\rb\nt,Fx,Fy\n", "line 1: a carriage return"),
    (b"t,Fx,Fy\n" + b"7" * 300_000 + b"\n", "line 2: 300000 characters; a header or sample row is at most"),
    (b"t,Fx,Fy,\n" + b"1," * 50_000 + b"\n", "line 1, column 4 '': not a known column"),
])
def test_binary_or_malformed_rows_are_one_line_naming_the_line(tmp_path, raw, match):
    path = tmp_path / "odd.csv"
    path.write_bytes(raw)
    one_line(path, match)


@pytest.mark.parametrize("field", ["1_0", "١", "１", "0x10", "1.0.0", "1e", "e5", "--1", "1,0", "\u20071"])
def test_numbers_are_decimal_only(good, tmp_path, field):
    """float() takes ``1_0`` (as 10), Arabic and full-width digits and Unicode spaces; a data file's
    numbers are plain decimal numbers."""
    path = _edit(good, tmp_path, lambda ln: [*ln[:6], f'0.004,"{field}",1.0', *ln[7:]])
    one_line(path, f"line 7, column Fx: {field.strip()!r} is not a number; expected Fx in N, a decimal "
                   f"number such as 0.001, -812.5 or 1.2e3")


@pytest.mark.parametrize("field, value", [("12", 12.0), (" -3.5\t", -3.5), ("+.5", 0.5), ("1E-05", 1e-5),
                                          ("7.", 7.0), ('"2.5e2"', 250.0)])
def test_the_decimal_forms_that_are_read(good, tmp_path, field, value):
    path = _edit(good, tmp_path, lambda ln: [*ln[:6], f"0.004,{field},1.0", *ln[7:]])
    assert read_measured(path, check=False).channels["Fx"][4] == value


def test_forces_beyond_the_float_range_are_one_line_without_warnings(tmp_path):
    path = tmp_path / "huge.csv"
    path.write_text("t,Fx,Fy\n" + "".join(f"{k / 1000!r},{(-1) ** k * 1.7e308!r},1.7e308\n"
                                          for k in range(30)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy overflow warning fails the test
        one_line(path, "columns Fx, Fy: forces too large to compute with")


def test_the_fit_command_refuses_binary_data_with_exit_2(tmp_path, capsys):
    from longjump_ocp import cli

    (tmp_path / "garbage.csv").write_bytes(b"t,Fx,Fy\n0.0,1\r\x00\x01\x02,2\n" * 3)
    (tmp_path / "fit.yaml").write_text("fit:\n  data: garbage.csv\n  parameters:\n"
                                       "    muscle.max_stress: {min: 1.0e5, max: 6.0e5}\n")
    code = cli.main(["fit", str(tmp_path / "fit.yaml")])
    err = capsys.readouterr().err.strip()
    assert code == cli.EXIT_BAD_INPUT and "\n" not in err, err
    assert "garbage.csv: line 2" in err, err
