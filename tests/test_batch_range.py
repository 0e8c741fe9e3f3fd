"""The default checked batch path (batch.run_checked, no options) over the whole allowed range of every key.

Configs are drawn as in tests/test_guarantees.py (log-uniform across wide positive ranges, plus the
ends) for one to four keys of :data:`longjump_ocp.config.KEY_BOUNDS`, with the model kind and the
structural switches; every accepted take-off must agree with IDAS on the exact laws at IDAS's
default tolerances within 0.5 % of the distance (of 1 m below that), or be flagged with a status
that is not a take-off. ``BATCH_RANGE_EXAMPLES`` (environment) sets the number of examples, and
``BATCH_RANGE_RANDOM=1`` draws fresh ones instead of the fixed derandomized set,
``BATCH_RANGE_KEYS`` the largest number of keys changed at once (default 4).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from test_batch_checked import EXACT
from test_guarantees import SOLVER_KEYS, _value

from longjump_ocp import simulate
from longjump_ocp.batch import (
    CALIBRATED,
    METHODS,
    STATUS,
    TAKEOFF_CODES,
    outside_calibration,
    run_checked,
)
from longjump_ocp.config import KEY_BOUNDS, MODELS, PARAM_KEYS, Config, ConfigError
from longjump_ocp.model import ModelStructure, build_model, not_long_jump_reason

EXAMPLES = int(os.environ.get("BATCH_RANGE_EXAMPLES", "40"))
RANDOM = os.environ.get("BATCH_RANGE_RANDOM") == "1"
KEYS = int(os.environ.get("BATCH_RANGE_KEYS", "4"))  # at most this many keys changed at once


def _changes() -> st.SearchStrategy[dict]:
    pair = st.sampled_from(sorted(KEY_BOUNDS)).flatmap(lambda k: st.tuples(st.just(k), _value(k)))
    return st.lists(pair, min_size=1, max_size=KEYS).map(dict)


@settings(max_examples=EXAMPLES, deadline=None, derandomize=not RANDOM,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(changes=_changes(), model=st.sampled_from(MODELS), force_length=st.booleans(),
       activation=st.booleans())
def test_default_checked_takeoffs_agree_with_idas_over_the_whole_range(changes, model, force_length,
                                                                      activation):
    flat = {"model": model, "muscle.force_length": force_length, "activation.dynamics": activation,
            **changes}
    try:
        cfg = EXACT.replace(**flat)
        build_model(ModelStructure.from_config(cfg))  # (the model refuses what it lacks: activation)
    except ConfigError:  # a combination the config or model refuses (knee angle below the floor)
        assume(False)
    out = run_checked(cfg, np.asarray(cfg.vector(), dtype=float)[:, None])
    event(f"{METHODS[int(out['method'][0])]}: {STATUS[int(out['status'][0])]}")
    code = int(out["status"][0])
    if code not in TAKEOFF_CODES:
        assert np.isnan(out["distance"][0]) and out["reason"][0], flat
        return
    ref = _idas(EXACT.replace(**{k: v for k, v in flat.items() if k not in SOLVER_KEYS}))
    if ref is None:  # no independent truth here (seen: eccentric_enhancement within 1e-5 of 1)
        event("no reference: IDAS fails")
        return
    assert ref["status"] == "takeoff" and not_long_jump_reason(ref) is None, (flat, ref["reason"])
    d, d_ref = out["distance"][0], ref["distance"]
    assert abs(d - d_ref) <= 5e-3 * max(abs(d_ref), 1.0), (flat, METHODS[int(out["method"][0])], d, d_ref)


def _idas(cfg):
    """IDAS's summary at the default tolerances, else at rtol 1e-11; None where it cannot integrate.

    Not tests/reference_impl.py: its LSODA integration of the inverse force-velocity law is wrong
    where the eccentric branch degenerates (eccentric_enhancement -> 1: 4.67 m where the kernel's
    5.6045 m is the limit of IDAS's 5.6094, 5.6048 m at 1 + 1e-2, 1 + 1e-3, hill_constant 0.01).
    """
    for tight in ({}, {"simulation.rtol": 1e-11}):
        try:
            s = simulate(cfg.replace(**tight)).summary
        except Exception:  # noqa: BLE001 - IDAS raising is IDAS failing
            continue
        if s["status"] != "integrator_failure":
            return s
    return None


def test_the_calibration_box_covers_every_parameter_and_lies_in_the_allowed_range():
    # every parameter but the leg with a foot's: its sections have no calibrated range, so its kernel
    # jumps are always verified by step doubling
    assert set(CALIBRATED) == {k for k in PARAM_KEYS if k.partition(".")[0] not in ("foot", "ankle_muscle")}
    for key, (lo, hi) in CALIBRATED.items():
        b = KEY_BOUNDS[key]
        assert b.lo <= lo < hi <= b.hi, key
    # the defaults and the Fig. 5 grid (50-85 deg, 3-12 m/s, no vertical speed) lie inside it
    P = np.tile(np.asarray(Config().vector(), dtype=float)[:, None], (1, 4))
    P[PARAM_KEYS.index("touchdown.vertical_speed")] = 0.0
    P[PARAM_KEYS.index("touchdown.angle_of_attack")] = [50, 85, 50, 85]
    P[PARAM_KEYS.index("touchdown.speed")] = [3, 3, 12, 12]
    assert not outside_calibration(P).any()


@pytest.mark.parametrize("key", ["muscle.tendon_compliance", "touchdown.speed", "activation.min_activation"])
def test_a_jump_outside_the_box_is_outside(key):
    P = np.tile(np.asarray(Config().vector(), dtype=float)[:, None], (1, 3))
    lo, hi = CALIBRATED[key]
    i = PARAM_KEYS.index(key)
    P[i] = [0.5 * (lo + hi), hi * 1.01 + 1e-3, np.nan]
    assert outside_calibration(P).tolist() == [False, True, True]
