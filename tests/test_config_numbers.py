"""Every shipped config gives the numbers it gave before the config, results, plotting and studies
were split into packages.

The expected numbers (tests/data/config_numbers.npz) were computed by the code of commit 6a012e7,
run from that commit's own tree (tests/data/make_config_numbers.py says how); here the same
functions run on the present code: every shipped config simulated by IDAS (each is a model config,
its task sections aside), and every config with one optimisation problem optimised. The study
configs are compared bit for bit by tests/test_study_numbers.py.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"
_spec = importlib.util.spec_from_file_location("make_config_numbers", DATA / "make_config_numbers.py")
make = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make)
EXPECTED = np.load(DATA / "config_numbers.npz")
#: IDAS at the shipped tolerances gives the same numbers to far below this on any BLAS
SIM_RTOL = 1e-9


def _before(name: str, prefix: str) -> dict:
    return {k.split("/", 1)[1]: EXPECTED[k] for k in EXPECTED.files if k.startswith(f"{name}/{prefix}")}


def test_every_shipped_config_is_covered():
    stored = {k.split("/")[0] for k in EXPECTED.files}
    assert stored == set(make.names())
    assert set(make.OPTIMISED) <= stored


@pytest.mark.parametrize("name", make.names())
def test_each_shipped_config_simulates_as_before(name):
    now, before = make.simulated(name), _before(name, "sim_")
    assert sorted(k.split("/", 1)[1] for k in now) == sorted(before)
    for k, v in before.items():
        got = now[f"{name}/{k}"]
        if v.dtype.kind == "U":
            assert str(got) == str(v), k
        else:
            np.testing.assert_allclose(got, v, rtol=SIM_RTOL, atol=1e-12, equal_nan=True, err_msg=k)


@pytest.mark.slow
@pytest.mark.parametrize("name", make.OPTIMISED)
def test_each_shipped_optimum_is_as_before(name):
    """The same status, the distance within 1e-7 m, each decision within 1e-6 of its range."""
    import longjump_ocp as lj

    now, before = make.optimised(name), _before(name, "opt_")
    assert sorted(k.split("/", 1)[1] for k in now) == sorted(before)
    assert str(now[f"{name}/opt_status"]) == str(before["opt_status"])
    assert float(now[f"{name}/opt_distance"]) == pytest.approx(float(before["opt_distance"]), abs=1e-7)
    _, problem = lj.load_problem(name)
    for d in problem.decisions:
        got, want = float(now[f"{name}/opt_{d.key}"]), float(before[f"opt_{d.key}"])
        assert abs(got - want) <= 1e-6 * (d.upper - d.lower), (d.key, got, want)
