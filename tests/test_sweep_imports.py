"""What a grid sweep imports: ``longjump-ocp sweep CONFIG --json`` (no figure, no store) loads none
of dask, SciPy, Matplotlib or Zarr, and xarray still knows dask arrays once dask is imported.

Each check runs in a fresh interpreter: what this test process has imported already says nothing.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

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
