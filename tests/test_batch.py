"""The compiled batch kernel against the IDAS layer (a different integrator and event location)."""

from __future__ import annotations

import numpy as np
import pytest

from longjump_ocp import load_config, simulate
from longjump_ocp.batch import STATUS, BatchEngine
from longjump_ocp.model import NOT_LONG_JUMP

BASE = load_config(None, ["touchdown.vertical_speed=0", "smoothing.exact=true"])


@pytest.fixture(scope="module")
def engine():
    return BatchEngine.for_config(BASE)


def _run(engine, cfgs, t_max=0.5, min_knee=30.0):
    P = np.array([c.vector() for c in cfgs]).T
    return engine.run(P, t_max=t_max, min_knee_angle=min_knee)


def _compare(engine, cfgs):
    out = _run(engine, cfgs)
    for i, cfg in enumerate(cfgs):
        ref = simulate(cfg).summary
        code = int(out["status"][i])
        if ref["status"] == NOT_LONG_JUMP:  # IDAS: leaves the ground backward or behind the foot
            assert STATUS[code] == NOT_LONG_JUMP and np.isnan(out["distance"][i]), cfg.touchdown
            continue
        assert ref["status"] == "takeoff"
        assert code in (1, 2), STATUS[code]
        # within 0.1 % (of the distance, or of 1 m for jumps that barely leave the foot)
        scale = max(abs(ref["distance"]), 1.0)
        assert abs(out["distance"][i] - ref["distance"]) < 1e-3 * scale, cfg.touchdown
        assert abs(out["contact_time"][i] - ref["contact_time"]) < 5e-4
        assert out["energy_ratio"][i] == pytest.approx(ref["energy_ratio"], abs=1e-3)
        assert out["takeoff_angle_deg"][i] == pytest.approx(ref["takeoff_angle_deg"], abs=0.1)
        if STATUS[code] != ref["ending"]:
            # the two endings can fall within microseconds of each other; then the distance agrees
            assert abs(out["distance"][i] - ref["distance"]) < 5e-4 * scale


def test_agrees_with_idas_over_the_fig5_plane(engine):
    rng = np.random.default_rng(5)
    cfgs = [BASE.replace(**{"touchdown.angle_of_attack": a, "touchdown.speed": v})
            for a, v in zip(rng.uniform(50, 85, 30), rng.uniform(3, 12, 30), strict=True)]
    cfgs += [BASE.replace(**{"touchdown.angle_of_attack": a, "touchdown.speed": v})
             for a, v in [(50, 3), (85, 3), (85, 12), (50, 12), (78, 4)]]
    _compare(engine, cfgs)


DESIGNS = [{"muscle.area_ratio": 10}, {"muscle.area_ratio": 200}, {"muscle.fibre_length_ratio": 0.01},
           {"muscle.fibre_length_ratio": 0.05}, {"muscle.fibre_length_ratio": 0.4},
           {"muscle.mass": 1.0}, {"muscle.mass": 8.0}, {"muscle.tendon_compliance": 0.5},
           {"muscle.tendon_compliance": 2.0}, {"muscle.eccentric_enhancement": 1.4},
           {"muscle.eccentric_enhancement": 2.2}, {"muscle.max_stress": 6e5},
           {"muscle.max_strain_rate": 28.0}, {"muscle.pe_slack_length": 1.0},
           {"touchdown.knee_angle": 150}, {"touchdown.vertical_speed": -0.4}]


def test_agrees_with_idas_across_muscle_designs(engine):
    cfgs = [BASE.replace(**d, **{"touchdown.angle_of_attack": a}) for d in DESIGNS for a in (60, 72)]
    _compare(engine, cfgs)


def test_jumps_that_do_not_take_off_are_flagged_not_numbered(engine):
    cfgs = [BASE, BASE.replace(**{"touchdown.angle_of_attack": 65})]
    out = _run(engine, cfgs, t_max=0.02)
    assert [STATUS[c] for c in out["status"]] == ["no_takeoff", "no_takeoff"]
    assert np.all(np.isnan(out["distance"]))
    out = _run(engine, cfgs, min_knee=130.0)
    assert STATUS[out["status"][0]] == "knee_collapse" and np.isnan(out["distance"][0])
    assert simulate(BASE.replace(**{"simulation.min_knee_angle": 130})).status == "knee_collapse"


def test_parameter_rows_are_independent(engine):
    """Each column is its own jump: a jump's result does not depend on its neighbours."""
    a = BASE.replace(**{"touchdown.angle_of_attack": 62})
    b = BASE.replace(**{"muscle.mass": 6.0})
    alone = _run(engine, [a])["distance"][0]
    together = _run(engine, [b, a, b])["distance"][1]
    assert together == alone


def test_compiled_kernels_are_cached_on_disk_and_agree_with_the_interpreted(tmp_path, monkeypatch):
    import casadi as ca

    from longjump_ocp import batch

    monkeypatch.setenv("LONGJUMP_OCP_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    f = ca.Function("probe", [x], [ca.sin(x[0]) * ca.exp(x[1]) + x[0] ** 1.75])
    g = batch._compile(f)
    libs = list(tmp_path.glob("probe_*.so"))
    assert len(libs) == 1
    stamp = libs[0].stat().st_mtime_ns
    for v in ([0.3, -1.0], [2.0, 0.5]):
        assert float(g(v)) == pytest.approx(float(f(v)), rel=1e-14)
    batch._compile(f)  # the second build loads the library instead of compiling again
    assert libs[0].stat().st_mtime_ns == stamp and len(list(tmp_path.glob("probe_*.so"))) == 1
