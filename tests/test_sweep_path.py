"""The sweep's path: ``longjump-ocp sweep CONFIG --json`` of a grid (no figure, no store) imports
none of dask, SciPy, Matplotlib or Zarr, xarray still knows dask arrays once dask is imported, and a
Dataset's config is read back (by the C loader where PyYAML has one) as the safe loader reads it.

The import checks run in a fresh interpreter: what this test process has imported says nothing.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from longjump_ocp.studies import load_study
from longjump_ocp.studies.dataset import _SAFE_LOADER, config_text

ROOT = Path(__file__).resolve().parents[1]
STUDIES = sorted(p.name for p in (ROOT / "configs").glob("*.yaml") if "\nstudy:" in "\n" + p.read_text())

SWEEP = textwrap.dedent("""
    import json, sys
    from longjump_ocp.cli import main
    code = main(["sweep", sys.argv[1], "--json"])
    heavy = ("dask", "dask.array", "scipy", "matplotlib", "zarr", "SALib")
    print(json.dumps({"code": code, "loaded": [m for m in heavy if m in sys.modules]}))
""")

DASK_AFTER = textwrap.dedent("""
    import numpy as np
    from longjump_ocp.studies.dataset import xarray_module
    xr = xarray_module()
    plain = xr.Dataset({"a": ("x", np.arange(4.0))})
    import dask.array as da
    lazy = xr.Dataset({"a": ("x", da.arange(4.0, chunks=2))})
    assert plain.chunks == {}, plain.chunks
    assert isinstance(lazy.a.data, da.Array) and dict(lazy.chunks) == {"x": (2, 2)}, lazy.chunks
    assert float(lazy.a.sum().compute()) == 6.0
    print("ok")
""")


def _python(code: str, *args: str) -> str:
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip().splitlines()[-1]


def test_a_grid_sweep_imports_no_dask_scipy_matplotlib_or_zarr(tmp_path):
    cfg = tmp_path / "grid.yaml"
    cfg.write_text("study:\n  kind: grid\n"
                   "  x: {key: touchdown.angle_of_attack, values: [60, 62, 64, 66]}\n"
                   "  y: {key: touchdown.speed, values: [8, 9]}\n")
    doc = json.loads(_python(SWEEP, str(cfg)))
    assert doc == {"code": 0, "loaded": []}


def test_xarray_knows_dask_arrays_once_dask_is_imported():
    assert _python(DASK_AFTER) == "ok"


@pytest.mark.parametrize("name", STUDIES)
def test_a_datasets_config_reads_back_as_the_safe_loader_reads_it(name):
    cfg, study = load_study(ROOT / "configs" / name)
    text = config_text(cfg, study)
    assert yaml.load(text, Loader=_SAFE_LOADER) == yaml.safe_load(text)


def test_a_grid_value_the_config_does_not_take_is_refused_in_one_line_before_any_jump(monkeypatch):
    from longjump_ocp import Axis, ConfigError, Study, load_config, run_study
    from longjump_ocp.studies import run as study_run

    cfg = load_config(None, ["simulation.min_knee_angle=100"])
    monkeypatch.setattr(study_run, "run_chunk", lambda *a: pytest.fail("a jump ran"))
    study = Study("grid", Axis("touchdown.knee_angle", (120.0, 100.0, 140.0)))
    with pytest.raises(ConfigError, match=r"^touchdown\.knee_angle = 100: must exceed "
                                          r"simulation\.min_knee_angle = 100$"):
        run_study(cfg, study)
    monkeypatch.undo()
    res = run_study(cfg, Study("grid", Axis("touchdown.knee_angle", (120.0, 140.0))))
    assert res.study.shape == (2,)


def test_an_engine_at_another_step_shares_the_kernels_and_gives_a_fresh_engines_numbers():
    """The alpha_opt window runs at half the step: its engine must not rebuild (and re-map) the
    kernels, whose step is an input, and must give what an engine built for that step gives."""
    import dataclasses

    import numpy as np

    from longjump_ocp import load_config
    from longjump_ocp.batch import BatchEngine, ModelStructure
    from longjump_ocp.config import PARAM_KEYS

    cfg = load_config(None)
    half = cfg.replace(**{"batch.step": cfg.batch.step / 2})
    one, two = BatchEngine.for_config(cfg), BatchEngine.for_config(half)
    assert (two.h, one.h) == (half.batch.step, cfg.batch.step)
    assert two._chunk is one._chunk and two._refine is one._refine
    P = np.tile(np.asarray(cfg.vector())[:, None], (1, 3))
    P[PARAM_KEYS.index("touchdown.angle_of_attack")] = (62.0, 66.0, 70.0)
    structure = dataclasses.replace(ModelStructure.from_config(cfg), exact=True)
    fresh = BatchEngine(structure, half.batch.step)
    sim = cfg.simulation
    got, want = two.run(P, sim.t_max, sim.min_knee_angle), fresh.run(P, sim.t_max, sim.min_knee_angle)
    for key in ("distance", "status", "steps", "contact_time"):
        np.testing.assert_array_equal(got[key], want[key])


def test_a_one_at_a_time_change_the_config_does_not_take_is_refused_in_one_line():
    from longjump_ocp import Change, ConfigError, Study, load_config, run_study

    cfg = load_config(None, ["simulation.min_knee_angle=100", "touchdown.knee_angle=120"])
    study = Study("one_at_a_time", changes=(Change("touchdown.knee_angle", value=90.0),))
    with pytest.raises(ConfigError, match=r"^touchdown\.knee_angle = 90: must exceed "
                                          r"simulation\.min_knee_angle = 100$"):
        run_study(cfg, study)


def test_the_json_document_gives_nan_and_inf_as_null_and_every_other_number_as_it_is():
    import numpy as np

    from longjump_ocp import Axis, Study, load_config, run_study

    res = run_study(load_config(None), Study("grid", Axis("touchdown.angle_of_attack", (60.0, 64.0, 68.0))))
    d = np.array(res.results["distance"], dtype=float)
    res.results["distance"] = np.array([np.nan, np.inf, d[2]])
    doc = json.loads(json.dumps(res.to_json_dict(), allow_nan=False))
    assert doc["results"]["distance"] == [None, None, float(d[2])]
    for k, v in res.results.items():
        if k != "distance":
            assert all(a == b for a, b in zip(doc["results"][k], np.asarray(v).tolist(), strict=True)), k
