"""The shipped configs work by name from any folder, the installed package holds every subpackage
and the configs, and the version comes from the package metadata."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import longjump_ocp as lj
from longjump_ocp import shipped
from longjump_ocp.cli import main

ROOT = Path(__file__).parent.parent


def test_the_installed_package_lists_every_subpackage_on_disk():
    """Was: the subpackages were missing from an installed copy (only ``longjump_ocp`` was listed)."""
    tomllib = pytest.importorskip("tomllib")  # (Python >= 3.11)
    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    package = ROOT / "longjump_ocp"
    on_disk = {".".join(("longjump_ocp", *p.parent.relative_to(package).parts))
               for p in package.rglob("__init__.py")}
    assert set(listed) == on_disk | {"longjump_ocp.configs"}


def test_every_shipped_config_is_listed_with_its_purpose_and_loads_by_name(capsys):
    files = sorted(p.stem for p in (ROOT / "configs").glob("*.yaml"))
    assert shipped.names() == files
    assert main(["configs"]) == 0
    out = capsys.readouterr().out
    for name in files:
        first = (ROOT / "configs" / f"{name}.yaml").read_text().splitlines()[0].lstrip("# ").split()[0]
        line = next(ln for ln in out.splitlines() if ln.split()[:1] == [name])
        assert first in line  # the purpose is the file's own leading comment
        assert lj.load_config(name) == lj.load_config(ROOT / "configs" / f"{name}.yaml")


def test_a_file_in_the_working_folder_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fig2").write_text("touchdown: {speed: 7.5}\n")
    assert lj.load_config("fig2").touchdown.speed == 7.5
    assert lj.load_config("fig5").touchdown.speed == 9.0  # no such file here: the shipped one


def test_an_unknown_name_lists_the_shipped_configs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "fig9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fig2, fig5" in err and "longjump-ocp configs" in err


def test_copy_writes_the_shipped_config_and_never_overwrites(tmp_path, capsys):
    target = tmp_path / "mine.yaml"
    assert main(["configs", "--copy", "fig5", str(target)]) == 0
    assert target.read_bytes() == (ROOT / "configs" / "fig5.yaml").read_bytes()
    target.write_text("# my edits\n")
    assert main(["configs", "--copy", "fig2", str(target)]) == 2
    assert target.read_text() == "# my edits\n"
    assert main(["configs", "--copy", "nope", str(tmp_path / "x.yaml")]) == 2
    assert not (tmp_path / "x.yaml").exists()
    assert "not overwritten" in capsys.readouterr().err


def test_the_version_is_the_package_metadata(capsys):
    assert lj.__version__ == metadata.version("longjump-ocp")
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"longjump-ocp {lj.__version__}"


def test_an_installed_copy_runs_a_shipped_config_by_name_from_an_empty_folder(tmp_path):
    """``pip install .`` (here into a target folder, without the dependencies the test's environment
    has): from an empty folder, the bare name finds the installed config."""
    target, empty = tmp_path / "site", tmp_path / "empty"
    empty.mkdir()
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(target), str(ROOT)], check=True, capture_output=True)
    assert (target / "longjump_ocp" / "configs" / "fig2.yaml").is_file()
    code = ("import longjump_ocp, sys; assert longjump_ocp.__file__.startswith(sys.argv[1]); "
            "from longjump_ocp.cli import main; sys.exit(main(['simulate', 'fig2', '--json']))")
    env = {**os.environ, "PYTHONPATH": str(target)}
    run = subprocess.run([sys.executable, "-c", code, str(target)], cwd=empty, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-500:]
    assert '"distance": 6.19424' in run.stdout


def test_keys_lists_every_model_key_with_its_default_and_range(capsys):
    from longjump_ocp.config import KEY_BOUNDS, PARAM_KEYS, Config

    assert main(["keys", "--json"]) == 0
    table = __import__("json").loads(capsys.readouterr().out)
    cfg = Config()
    for key in PARAM_KEYS:  # every numeric model key, its default the config's, its range the schema's
        assert table[key]["default"] == cfg.get(key)
        assert table[key]["allowed"].startswith(KEY_BOUNDS[key].text("").rstrip())
        assert table[key]["doc"]
    assert table["model"]["default"] == "two_segment" and "smoothing.exact" in table
    assert main(["keys", "muscle"]) == 0
    out = capsys.readouterr().out
    keys = [ln.split()[0] for ln in out.splitlines() if ln and not ln.startswith(" ")]
    assert keys and all(k.startswith("muscle.") for k in keys) and "muscle.area_ratio" in keys
    assert main(["keys", "nothing_like_this"]) == 2


def test_an_unknown_key_points_to_the_key_reference(capsys):
    assert main(["simulate", "fig2", "--set", "muscle.aera_ratio=3"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'muscle.area_ratio'" in err and "longjump-ocp keys muscle" in err


def test_the_command_line_imports_no_heavy_library_it_does_not_need_yet():
    """Was: ``import longjump_ocp`` took ~1.7 s, 1.2 s of it scipy.optimize and scipy.stats imported
    by the fit at module level, paid by every command (a 0.4 s sweep ran in 2 s). The libraries of
    one task are imported by that task."""
    heavy = ("scipy", "matplotlib", "xarray", "dask", "distributed", "zarr", "SALib", "pandas")
    code = f"import sys, longjump_ocp.cli; print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
