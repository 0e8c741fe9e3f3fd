"""Every shipped study config gives the numbers it gave before the studies became one package.

The expected numbers (tests/data/study_numbers.npz) were computed by the code of commit 6a012e7, run
from that commit's own tree (tests/data/make_study_numbers.py says how); here the same function runs
on the present code. Equal means bit for bit: the same jumps on the same kernel.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"
_spec = importlib.util.spec_from_file_location("make_study_numbers", DATA / "make_study_numbers.py")
make = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make)
EXPECTED = np.load(DATA / "study_numbers.npz")


def test_every_shipped_study_config_is_covered():
    from longjump_ocp import shipped

    with_study = {n for n in shipped.names() if "\nstudy:" in shipped.path(n).read_text(encoding="utf-8")}
    assert with_study == set(make.CONFIGS)


@pytest.mark.parametrize("name", make.CONFIGS)
def test_study_numbers_are_those_before(name):
    now = make.numbers(name)
    before = {k: EXPECTED[k] for k in EXPECTED.files if k.startswith(f"{name}/")}
    assert sorted(now) == sorted(before)
    for k, v in before.items():
        assert np.array_equal(np.asarray(now[k]), v, equal_nan=True), k
