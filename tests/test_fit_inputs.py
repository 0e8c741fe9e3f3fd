"""The fit's inputs from the command line: a copied shipped config brings its data file, and the
data file can be given on the command line (``--data FILE`` or ``--set fit.data=FILE``, relative to
the current folder) instead of the config's ``fit.data`` (relative to the config file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from longjump_ocp import cli
from longjump_ocp.config import ConfigError
from longjump_ocp.fit import load_fit, read_measured

SHIPPED = Path(__file__).resolve().parents[1] / "configs"


def _one_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_a_copied_shipped_config_brings_its_data_and_fits_from_where_it_was_copied(tmp_path, capsys,
                                                                                  monkeypatch):
    """Was: ``configs --copy athlete my.yaml && fit my.yaml`` failed: athlete.csv was not copied."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["configs", "--copy", "athlete", "my.yaml"]) == cli.EXIT_OK
    out = capsys.readouterr().out
    assert "wrote my.yaml" in out and "athlete.csv beside it (the data file it reads)" in out, out
    assert (tmp_path / "my.yaml").read_bytes() == (SHIPPED / "athlete.yaml").read_bytes()
    assert (tmp_path / "athlete.csv").read_bytes() == (SHIPPED / "athlete.csv").read_bytes()
    cfg, spec, _ = load_fit("my.yaml")
    assert spec.data_path.resolve() == (tmp_path / "athlete.csv").resolve()
    read_measured(spec.data_path, body_weight=cfg.body.mass * cfg.body.gravity)
    # into another folder: the data go beside the copy, where its relative reference points
    (tmp_path / "sub").mkdir()
    assert cli.main(["configs", "--copy", "athlete", "sub/a.yaml"]) == cli.EXIT_OK
    assert (tmp_path / "sub" / "athlete.csv").read_bytes() == (SHIPPED / "athlete.csv").read_bytes()
    assert load_fit("sub/a.yaml")[1].data_path.resolve() == (tmp_path / "sub" / "athlete.csv").resolve()
    # a second copy beside the same data says so and writes only the config
    assert cli.main(["configs", "--copy", "athlete", "again.yaml"]) == cli.EXIT_OK
    assert "the data file it reads, athlete.csv, is there already" in capsys.readouterr().out


def test_a_copy_never_overwrites_a_different_data_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "athlete.csv").write_text("mine\n")
    assert cli.main(["configs", "--copy", "athlete", "my.yaml"]) == cli.EXIT_BAD_INPUT
    err = _one_error(capsys)
    assert "athlete.csv exists and differs from the shipped athlete.csv" in err and "not overwritten" in err
    assert (tmp_path / "athlete.csv").read_text() == "mine\n" and not (tmp_path / "my.yaml").exists()
    # a config without data files is copied alone, as before
    assert cli.main(["configs", "--copy", "fig2", "f.yaml"]) == cli.EXIT_OK
    assert "beside it" not in capsys.readouterr().out


def _layout(tmp_path):
    """A config in conf/ reading conf/near.csv, and other data in data/far.csv (both the shipped take-off
    bytes, the far one with its forces in kN so that the fit command refuses it in one line)."""
    (tmp_path / "conf").mkdir()
    (tmp_path / "data").mkdir()
    text = (SHIPPED / "athlete.yaml").read_text(encoding="utf-8")
    text = text.replace("data: athlete.csv", "data: near.csv")
    (tmp_path / "conf" / "fit.yaml").write_text(text, encoding="utf-8")
    (tmp_path / "conf" / "near.csv").write_bytes((SHIPPED / "athlete.csv").read_bytes())
    m = read_measured(SHIPPED / "athlete.csv")
    from longjump_ocp.fit import write_measured

    kn = {c: v / 1000 if c.startswith("F") else v for c, v in m.channels.items()}
    write_measured(tmp_path / "data" / "far.csv", (m.t, kn))
    return tmp_path / "conf" / "fit.yaml"


@pytest.mark.parametrize("given", [{"data": "data/far.csv"}, {"overrides": ["fit.data=data/far.csv"]}])
def test_the_data_file_from_the_command_line_is_relative_to_the_current_folder(tmp_path, monkeypatch,
                                                                              given):
    config = _layout(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert load_fit(config)[1].data_path.resolve() == (tmp_path / "conf" / "near.csv").resolve()  # YAML
    cfg, spec, _ = load_fit(config, given.get("overrides"), data=given.get("data"))
    assert spec.data_path.resolve() == (tmp_path / "data" / "far.csv").resolve()
    assert spec.data == "data/far.csv"
    far = read_measured(spec.data_path)
    np.testing.assert_array_equal(far.t, read_measured(SHIPPED / "athlete.csv").t)


@pytest.mark.parametrize("args", [["--data", "data/far.csv"], ["--set", "fit.data=data/far.csv"]])
def test_the_fit_command_reads_the_data_given_on_its_command_line(tmp_path, monkeypatch, capsys, args):
    """Was: ``--set fit.data=FILE`` was refused (a task-section entry) and there was no --data. The
    far file's forces are in kN: the refusal names it, so it is the file that was read."""
    config = _layout(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["fit", str(config), *args, "--set", "body.mass=72"]) == cli.EXIT_BAD_INPUT
    err = _one_error(capsys)
    assert "far.csv" in err and "the forces look like kN" in err, err


@pytest.mark.parametrize("overrides, data, match", [
    (["fit.starts=2"], None, "fit.starts is an entry of the config file's fit section; on the command "
                             "line only fit.data"),
    (["fit.data=a.csv"], "b.csv", "two data files; give one"),
    (["fit.data="], None, "fit.data = '': must be the path of a CSV, C3D or OpenSim"),
])
def test_command_line_fit_entries_that_are_refused(overrides, data, match):
    with pytest.raises(ConfigError, match=match):
        load_fit(SHIPPED / "athlete.yaml", overrides, data=data)
