"""The checked batch path (batch.run_checked): error estimates, refinement, IDAS fallback, statuses.

The truth is IDAS (longjump_ocp.simulate) on the same config, or closed forms; never the kernel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference_impl  # tests/ is on sys.path (pytest's default rootdir-relative import)
from corners import NEEDS, corners
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp import laws, load_config, simulate
from longjump_ocp.batch import (
    CODE,
    METHODS,
    STATUS,
    TAKEOFF_CODES,
    BatchEngine,
    run_checked,
)
from longjump_ocp.config import PARAM_KEYS
from longjump_ocp.laws import elastic_energy_density
from longjump_ocp.model import NOT_LONG_JUMP, not_long_jump_reason
from longjump_ocp.studies import ALPHA, Axis, Study, run_study

DEFAULT = load_config(None)
EXACT = load_config(None, ["smoothing.exact=true"])


def _reference(cfg):
    """IDAS's summary for ``cfg`` (tighter tolerances if the default ones fail); where IDAS cannot
    integrate it, scipy's LSODA on the independent implementation (tests/reference_impl.py, the
    plain two-segment model); None if neither can."""
    try:
        s = simulate(cfg).summary
        if s["status"] == "integrator_failure":
            s = simulate(cfg.replace(**{"simulation.rtol": 1e-11})).summary
        if s["status"] != "integrator_failure":
            return s
    except Exception:  # noqa: BLE001 - try the other reference
        pass
    if cfg.model != "two_segment" or cfg.activation.dynamics or cfg.muscle.force_length:
        return None
    try:
        r = reference_impl.reference_jump({k: cfg.get(k) for k in reference_impl.DEFAULTS},
                                          rtol=1e-10, atol=1e-12, t_max=cfg.simulation.t_max)
    except Exception:  # noqa: BLE001 - no reference to compare with
        return None
    return {**r, "takeoff_vx": r["vx_E"], "reason": f"reference_impl: {r['status']}"}


def _assert_agrees(out: dict, j: int, cfg, what) -> None:
    """A batch take-off agrees with IDAS within 0.5 % (of max(|d|, 1 m)); anything else is NaN."""
    code = int(out["status"][j])
    if code not in TAKEOFF_CODES:
        assert all(math.isnan(out[k][j]) for k in ("distance", "energy_ratio", "contact_time")), what
        assert out["reason"][j], what
        return
    ref = _reference(cfg)
    assert ref is not None and ref["status"] == "takeoff", (what, STATUS[code], ref and ref["reason"])
    assert not_long_jump_reason(ref) is None, (what, "IDAS: not a long jump")
    d, d_ref = out["distance"][j], ref["distance"]
    assert abs(d - d_ref) <= 5e-3 * max(abs(d_ref), 1.0), (what, METHODS[out["method"][j]], d, d_ref)


def _one(cfg) -> dict:
    return run_checked(cfg, np.asarray(cfg.vector(), dtype=float)[:, None])


# --------------------------------------------------------------------------- the reported cases

def test_stiff_tendon_cell_is_refined_instead_of_a_wrong_distance():
    # was: -27.9 m, energy ratio 6.7, status knee_extension for the second cell
    res = run_study(DEFAULT, Study("grid", Axis("elastic.modulus", (1.5e9, 1e12))))
    ref = simulate(DEFAULT.replace(**{"elastic.modulus": 1e12})).summary
    assert STATUS[int(res.status[1])] == ref["ending"]
    assert res.results["distance"][1] == pytest.approx(ref["distance"], rel=5e-3)
    assert res.results["energy_ratio"][1] == pytest.approx(ref["energy_ratio"], rel=5e-3)
    assert METHODS[int(res.method[0])] == "batch" and METHODS[int(res.method[1])] != "batch"
    assert res.method_counts() == {"batch": 1, METHODS[int(res.method[1])]: 1}
    assert res.to_json_dict()["method_counts"] == res.method_counts()  # saved with the study


@pytest.mark.parametrize("changes", [
    {"body.mass": 0.01}, {"muscle.max_stress": 1000.0},
    {"body.mass": 0.01, "elastic.modulus": 1e12, "muscle.tendon_compliance": 0.01, "touchdown.speed": 100}])
def test_out_of_control_jumps_are_refined_or_get_the_idas_answer(changes):
    # was (at values the config now refuses): -4070 m for body.mass = 1e-3, a 3.28 m take-off
    # where IDAS stops for muscle.max_stress = 1; at the allowed ends the fixed step still fails:
    # not_long_jump where IDAS jumps 5.54 m, 3.29 m for 3.39 m
    cfg = DEFAULT.replace(**changes)
    out = _one(cfg)
    # the truth: IDAS on the exact laws (the kernel's, and the fallback's whatever cfg's smoothing)
    ref = simulate(cfg.replace(**{"smoothing.exact": True})).summary
    assert METHODS[int(out["method"][0])] != "batch"
    assert STATUS[int(out["status"][0])] == ref["ending"]
    assert out["distance"][0] == pytest.approx(ref["distance"], rel=5e-3)


def test_a_non_finite_kernel_state_is_never_a_takeoff():
    # was: a take-off with a null (-inf) distance and no reason, for body.mass = 1e-300 (now
    # refused by the config; the kernel takes raw parameter vectors, so it must still guard)
    P = np.asarray(DEFAULT.vector(), dtype=float)[:, None]
    P[PARAM_KEYS.index("body.mass")] = 1e-300
    out = BatchEngine.for_config(DEFAULT).run(P, 0.5, 30.0)
    assert STATUS[int(out["status"][0])] == "numerical_failure" and math.isnan(out["distance"][0])
    out = run_checked(DEFAULT, P)  # IDAS cannot take it either (not a valid config): unresolved
    assert STATUS[int(out["status"][0])] == "unresolved" and math.isnan(out["distance"][0])
    assert "ConfigError" in out["reason"][0]


FOUND = [  # designs where the 1 ms step was off while energy and force balance looked fine
    {"touchdown.angle_of_attack": 54.5, "touchdown.speed": 20.0, "touchdown.vertical_speed": -2.0,
     "body.mass": 5.0, "muscle.area_ratio": 141.42, "muscle.fibre_length_ratio": 0.8440625,
     "muscle.tendon_compliance": 0.05, "elastic.modulus": 1e7, "muscle.max_stress": 316227.8,
     "muscle.eccentric_enhancement": 3.0, "muscle.pe_area_fraction": 0.375, "muscle.mass": 4.472},
    {"touchdown.angle_of_attack": 76.77, "touchdown.speed": 1.205, "touchdown.vertical_speed": 0.2777,
     "body.mass": 13.28, "muscle.area_ratio": 191.6, "muscle.fibre_length_ratio": 0.4693,
     "muscle.tendon_compliance": 0.2841, "elastic.modulus": 2.528e9, "muscle.max_stress": 48102.0,
     "muscle.eccentric_enhancement": 2.4387, "muscle.pe_area_fraction": 0.3674, "muscle.mass": 1.2826},
]


@pytest.mark.parametrize("design", FOUND, ids=["fast_light", "slow_knee_extension"])
def test_slowly_built_errors_are_caught_by_step_doubling(design):
    # was: 18.29 m for 17.87 m (2.4 %), and 0.41 m for 0.59 m (a knee extension 0.2 s early)
    cfg = EXACT.replace(**design)
    out = _one(cfg)
    assert METHODS[int(out["method"][0])] != "batch"
    _assert_agrees(out, 0, cfg, design)


@pytest.mark.parametrize("speed", [3.0, 0.1])
def test_backward_takeoffs_are_not_long_jumps(speed):
    # was: distance -1.72 m at 146 deg (3 m/s) and -1.03 m (0.1 m/s), counted as take-offs
    cfg = DEFAULT.replace(**{"touchdown.angle_of_attack": 30, "touchdown.speed": speed})
    assert simulate(cfg).status == NOT_LONG_JUMP  # IDAS: it leaves the ground, but not forward
    for out in (_one(cfg), BatchEngine.for_config(cfg).run(np.asarray(cfg.vector())[:, None], 0.5, 30.0)):
        assert STATUS[int(out["status"][0])] == NOT_LONG_JUMP
        assert all(math.isnan(out[k][0]) for k in ("distance", "takeoff_angle_deg", "energy_ratio"))


def test_alpha_opt_never_picks_a_backward_takeoff():
    # at 3 m/s the backward take-offs at small alpha0 had the largest |distance|; here all cells
    # below ~35 deg are backward and alpha_opt must come from the long jumps
    cfg = DEFAULT.replace(**{"touchdown.speed": 3.0})
    res = run_study(cfg, Study("grid", Axis(ALPHA, (20, 25, 30, 60, 70, 80))))
    assert res.reason_counts().get(NOT_LONG_JUMP, 0) >= 1
    best = res.alpha_opt[0]
    assert best["alpha_opt"] >= 55 and best["distance"] > 0
    ref = simulate(cfg.replace(**{ALPHA: best["alpha_opt"]})).summary
    assert best["distance"] == pytest.approx(ref["distance"], rel=5e-3)


@pytest.mark.parametrize("idas_status, code", [
    ("eccentric_limit", "eccentric_limit"), ("integrator_failure", "integrator_failure"),
    ("no_takeoff", "no_takeoff"), ("knee_collapse", "knee_collapse"),
    ("hip_on_ground", "hip_on_ground"), (NOT_LONG_JUMP, NOT_LONG_JUMP), ("something_new", "unresolved")])
def test_every_idas_status_maps_onto_a_batch_status_with_its_reason(monkeypatch, idas_status, code):
    import sys
    from types import SimpleNamespace

    def fake(cfg, controls=None):
        summary = {"status": idas_status, "ending": None, "reason": f"why {idas_status}"}
        return SimpleNamespace(summary=summary)

    monkeypatch.setattr(sys.modules["longjump_ocp.simulate"], "simulate", fake)
    cfg = DEFAULT.replace(**{"body.mass": 0.01})  # out of control at every step: IDAS decides
    out = _one(cfg)
    assert STATUS[int(out["status"][0])] == code and METHODS[int(out["method"][0])] == "idas"
    assert math.isnan(out["distance"][0])
    assert out["reason"][0] == f"why {idas_status} (idas)"


def test_an_idas_exception_leaves_the_jump_unresolved_with_its_cause(monkeypatch):
    import sys

    def broken(cfg, controls=None):
        raise AttributeError("'NoneType' object has no attribute 't'")

    monkeypatch.setattr(sys.modules["longjump_ocp.simulate"], "simulate", broken)
    out = _one(DEFAULT.replace(**{"body.mass": 0.01}))
    assert STATUS[int(out["status"][0])] == "unresolved" and math.isnan(out["distance"][0])
    assert "AttributeError" in out["reason"][0] and "h/16" in out["reason"][0]


# --------------------------------------------------------------------------- the error estimate

@given(eps=st.floats(-0.1, 40.0), c2=st.floats(1.01, 4.0), eps_c=st.floats(1e-3, 0.5))
@settings(max_examples=40, deadline=None)
def test_elastic_energy_is_the_integral_of_the_stress(eps, c2, eps_c):
    c3 = 1.5e9
    grid = np.linspace(0.0, max(eps, 0.0), 4001)
    sigma = np.array([laws.elastic_stress_piecewise(e, c2, c3, eps_c) for e in grid])
    # the trapezoidal rule on a fine grid of the paper's literal piecewise law (an independent form)
    exact = float(elastic_energy_density(eps, c2, c3, eps_c))
    quad = float(np.trapezoid(sigma, grid)) if eps > 0 else 0.0
    scale = max(abs(quad), c3 * 1e-12)
    assert exact == pytest.approx(quad, rel=2e-5, abs=scale * 1e-5)


def test_energy_defect_is_a_second_order_error_estimate():
    """On a regular jump the defect shrinks ~16x when the step shrinks 4x (ARS(2,2,2) is second
    order), and the accepted defect comes with a distance error far below 0.5 %."""
    cfg = EXACT
    eng = BatchEngine.for_config(cfg)
    P = np.asarray(cfg.vector())[:, None]
    e1, e4 = (abs(eng.run(P, 0.5, 30.0, h=h)["energy_error"][0]) for h in (1e-3, 2.5e-4))
    assert 8 < e1 / e4 < 32
    out = eng.run(P, 0.5, 30.0)
    ref = simulate(cfg).summary
    assert abs(out["distance"][0] - ref["distance"]) / ref["distance"] < 10 * e1


# --------------------------------------------------------------------------- corners of every key

def _corner_cases():
    groups: dict = {}
    for key in PARAM_KEYS:
        needs = tuple(sorted(NEEDS.get(key, {}).items()))
        groups.setdefault(needs, []).extend((key, v) for v in corners(key))
    return groups


@pytest.mark.parametrize("needs", list(_corner_cases()), ids=lambda n: ",".join(k for k, _ in n) or "base")
def test_every_batch_takeoff_at_the_corners_agrees_with_idas_or_is_flagged(needs):
    base = EXACT.replace(**dict(needs))
    cases = _corner_cases()[needs]
    cfgs = [base.replace(**{key: value}) for key, value in cases]
    out = run_checked(base, np.array([c.vector() for c in cfgs]).T)
    for j, (cfg, case) in enumerate(zip(cfgs, cases, strict=True)):
        _assert_agrees(out, j, cfg, case)


WIDE = {  # key: (low, high, log scale); combinations far outside the paper's ranges
    "touchdown.angle_of_attack": (20.0, 89.0, False), "touchdown.speed": (0.5, 20.0, True),
    "touchdown.vertical_speed": (-2.0, 1.0, False), "body.mass": (5.0, 500.0, True),
    "muscle.area_ratio": (2.0, 1e4, True), "muscle.fibre_length_ratio": (0.005, 0.9, False),
    "muscle.tendon_compliance": (0.05, 20.0, True), "elastic.modulus": (1e7, 1e11, True),
    "muscle.max_stress": (1e4, 1e7, True), "muscle.eccentric_enhancement": (1.05, 3.0, False),
    "muscle.pe_area_fraction": (0.0, 0.5, False), "muscle.mass": (0.5, 40.0, True),
}


@st.composite
def _designs(draw, ranges):
    out = {}
    for key, (lo, hi, log) in ranges.items():
        u = draw(st.floats(0.0, 1.0))
        out[key] = float(lo * (hi / lo) ** u if log else lo + (hi - lo) * u)
    return out


@given(design=_designs(WIDE))
@settings(max_examples=40, deadline=None)
def test_random_extreme_designs_agree_with_idas_or_are_flagged(design):
    # on the default path: outside the calibration box every jump is verified by step doubling
    cfg = EXACT.replace(**design)
    out = _one(cfg)
    _assert_agrees(out, 0, cfg, design)
    assert int(out["status"][0]) in CODE.values()


MODERATE = {  # a factor ~4 around the defaults (and the paper's technique ranges)
    "touchdown.angle_of_attack": (40.0, 85.0, False), "touchdown.speed": (2.0, 13.0, True),
    "touchdown.vertical_speed": (-1.0, 0.5, False), "body.mass": (20.0, 320.0, True),
    "muscle.area_ratio": (25.0, 400.0, True), "muscle.fibre_length_ratio": (0.04, 0.6, True),
    "muscle.tendon_compliance": (0.25, 4.0, True), "elastic.modulus": (4e8, 6e9, True),
    "muscle.max_stress": (7.5e4, 1.2e6, True), "muscle.eccentric_enhancement": (1.2, 2.6, False),
    "muscle.pe_area_fraction": (0.0, 0.1, False), "muscle.mass": (1.0, 16.0, True),
}


@given(design=_designs(MODERATE))
@settings(max_examples=40, deadline=None)
def test_random_designs_agree_with_idas_or_are_flagged(design):
    cfg = EXACT.replace(**design)
    out = _one(cfg)
    _assert_agrees(out, 0, cfg, design)
    assert int(out["status"][0]) in CODE.values()


@pytest.mark.parametrize("t_max, status", [(0.1081, "no_takeoff"), (0.1082, "tendon_slack")])
def test_an_ending_after_t_max_is_no_takeoff_as_in_simulate(t_max, status):
    # Fig. 2 takes off at 108.136 ms; the kernel's chunks run up to 24 steps past t_max
    cfg = load_config(None, {"simulation.t_max": t_max})
    res = run_study(cfg, Study("grid", Axis(ALPHA, (60.0,))))
    assert STATUS[int(res.status[0])] == status
    assert (simulate(cfg).status == "takeoff") == (status == "tendon_slack")
    assert np.isnan(res.results["distance"][0]) == (status == "no_takeoff")
