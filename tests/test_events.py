"""Take-off events, extrema and the not-a-long-jump rule, independent of the output grid.

The same jump sampled at any ``simulation.output_step`` must take off at the same instant, by the
same ending, with the same distance and summary extrema (against a second integrator, scipy over the
exact laws, and against each other), store the take-off instant as its last sample, and never hang;
a jump that leaves the ground backward or lands behind the foot is no long jump and no optimum.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import reference_impl  # tests/ is on sys.path (pytest's default rootdir-relative import)
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp import load_config, simulate
from longjump_ocp.cli import main
from longjump_ocp.config import ConfigError, bounds
from longjump_ocp.model import NOT_LONG_JUMP
from longjump_ocp.simulate import DETECTION_STEP, MAX_SAMPLES, grid_step
from longjump_ocp.summary import KNEE_PEAK_LIMIT

# the module (the package's name `simulate` is the function)
simulate_module = sys.modules["longjump_ocp.simulate"]

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
FIG2: dict = {}  # the paper's Fig. 2 jump: every default
KNEE = {"touchdown.speed": 4.0, "touchdown.vertical_speed": 0.0, "touchdown.angle_of_attack": 78}
CASES = {"fig2": FIG2, "knee_extension": KNEE}
# From below the detection step to far above the contact time (the largest step config allows).
STEPS = (1e-5, 1e-4, 3.7e-4, 2e-3, 0.02, 0.05)

# Stated tolerances of the grid independence. Measured spread over STEPS: distance 4e-8 (Fig. 2)
# and 1.4e-6 (knee extension, near the singular straight knee) relative, contact time 2e-8 s,
# extrema 2.3e-6 relative, peak instants 1e-6 s, fibre phase ends 1e-8 s.
EXTREMA = ("peak_grf", "peak_mtc_force", "min_knee_angle", "max_tendon_strain", "max_fibre_strain")
PEAK_REL, PEAK_TIME_ABS, CONTACT_ABS, DISTANCE_REL, PHASE_END_ABS = 2e-5, 1e-5, 1e-7, 1e-5, 1e-7


def _summary(case: dict, step: float) -> dict:
    return simulate(load_config(None, {**case, "simulation.output_step": step})).summary


@pytest.fixture(scope="module")
def by_step():
    return {name: {h: _summary(case, h) for h in STEPS} for name, case in CASES.items()}


def _assert_same_jump(s: dict, ref: dict) -> None:
    """``s`` and ``ref`` (the default output step) describe the same jump, to the stated tolerances."""
    assert (s["status"], s["ending"]) == (ref["status"], ref["ending"])
    assert s["contact_time"] == pytest.approx(ref["contact_time"], abs=CONTACT_ABS)
    assert s["distance"] == pytest.approx(ref["distance"], rel=DISTANCE_REL)
    for key in EXTREMA:  # (None where the model has no such series: the same at every step)
        assert (s[key] is None) == (ref[key] is None), key
        if ref[key] is not None:
            assert s[key] == pytest.approx(ref[key], rel=PEAK_REL, abs=1e-9), key
    for key in ("peak_grf_time", "peak_mtc_force_time"):
        assert (s[key] is None) == (ref[key] is None), key
        if ref[key] is not None:
            assert s[key] == pytest.approx(ref[key], abs=PEAK_TIME_ABS), key
    for key in ("fibre_shortening_until", "fibre_lengthening_until"):
        assert (s[key] is None) == (ref[key] is None), key
        if ref[key] is not None:
            assert s[key] == pytest.approx(ref[key], abs=PHASE_END_ABS), key


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("step", STEPS)
def test_takeoff_and_summary_do_not_depend_on_output_step(by_step, name, step):
    _assert_same_jump(by_step[name][step], by_step[name][1e-4])


@pytest.mark.parametrize("name", CASES)
def test_every_output_step_agrees_with_the_independent_integrator(by_step, name):
    ref = reference_impl.reference_jump(CASES[name])  # scipy LSODA over the exact laws
    for step, s in by_step[name].items():
        assert s["ending"] == ref["ending"], step
        assert abs(s["contact_time"] - ref["contact_time"]) < 1e-5, step
        assert s["distance"] == pytest.approx(ref["distance"], rel=1e-4), step
        for key, theirs in (("peak_mtc_force", "peak_mtc_force"), ("min_knee_angle", "min_knee_angle_deg"),
                            ("max_tendon_strain", "max_tendon_strain")):
            assert s[key] == pytest.approx(ref[theirs], rel=2e-3), (step, key)
        if name == "fig2":  # a knee-extension peak_grf depends on the reference's own grid
            assert s["peak_grf"] == pytest.approx(ref["peak_grf"], rel=2e-3), step


VARIED = [
    {"touchdown.angle_of_attack": 50, "touchdown.speed": 9, "touchdown.vertical_speed": -0.4},
    {"touchdown.angle_of_attack": 80, "touchdown.speed": 9, "touchdown.vertical_speed": 0.0},
    {"muscle.area_ratio": 40, "touchdown.angle_of_attack": 65}, {"muscle.fibre_length_ratio": 0.08},
    {"touchdown.knee_angle": 150}, {"model": "spring_mass"},
    {"activation.dynamics": True, "activation.preactivation": 0.6},
]


def _case_id(case: dict) -> str:
    return ",".join(f"{k.split('.')[-1]}={v}" for k, v in case.items())


@pytest.mark.parametrize("case", VARIED, ids=_case_id)
def test_other_jumps_and_models_do_not_depend_on_output_step(case):
    ref = _summary(case, 1e-4)
    for step in (3.7e-4, 0.02):
        _assert_same_jump(_summary(case, step), ref)


@pytest.mark.parametrize("step", (1e-4, 3.7e-4, 0.02))
def test_the_stored_series_is_the_output_grid_plus_the_takeoff_instant(step):
    res = simulate(load_config(None, {"simulation.output_step": step}))
    t = res.series["t"]
    assert t[-1] == res.summary["contact_time"]
    assert abs(res.series["eps_SE"][-1]) < 1e-9  # the tendon-slack instant itself
    np.testing.assert_allclose(t[:-1], step * np.arange(len(t) - 1), rtol=0, atol=1e-12)
    assert 0 < t[-1] - t[-2] <= step * (1 + 1e-9)
    assert all(len(v) == len(t) for v in res.series.values())


def test_knee_extension_peak_grf_is_the_force_where_the_knee_reaches_the_limit():
    """F_G rises up to the knee limit in this jump: the peak is F_G at 178 deg. Here it is found
    from a series ten times finer than the detection grid, by cubic fits of the knee angle and F_G
    over the four samples around the crossing (linear interpolation would overstate the convex F_G)."""
    res = simulate(load_config(None, {**KNEE, "simulation.output_step": 1e-5}))
    t, phi, f = res.series["t"], res.series["knee_angle"], res.series["F_G"]
    k = int(np.nonzero(phi > KNEE_PEAK_LIMIT)[0][0])
    near = slice(k - 2, k + 2)
    tc = t[near].mean()
    roots = np.roots(np.polyfit(t[near] - tc, phi[near] - KNEE_PEAK_LIMIT, 3))
    roots = roots[np.isreal(roots)].real
    t_lim = roots[np.argmin(abs(roots - (t[k] - tc)))]
    at_limit = np.polyval(np.polyfit(t[near] - tc, f[near], 3), t_lim)
    assert res.summary["peak_grf"] == pytest.approx(at_limit, rel=1e-5)
    assert res.summary["peak_grf_time"] == pytest.approx(t_lim + tc, abs=1e-8)
    assert res.summary["peak_grf"] >= np.max(f[phi <= KNEE_PEAK_LIMIT])


@settings(max_examples=8, deadline=None)
@given(log_step=st.floats(math.log10(1e-5), math.log10(0.05)))
def test_any_output_step_gives_the_same_jump(by_step, log_step):
    _assert_same_jump(_summary(FIG2, 10.0**log_step), by_step["fig2"][1e-4])


@given(step=st.floats(1e-7, 10.0))
def test_detection_grid_contains_the_output_grid_and_is_never_coarser_than_its_step(step):
    h, n = grid_step(step)
    assert h <= DETECTION_STEP * (1 + 1e-12)
    assert n * h == pytest.approx(step, rel=1e-14)
    assert n == 1 or step / (n - 1) > DETECTION_STEP  # the coarsest such grid


def test_event_location_terminates_below_the_float_spacing_of_t():
    """An event tolerance far below the spacing of t (1e-30 s) once looped forever: the bracket
    cannot shrink past a few ulps. Run in a subprocess so that a regression cannot hang the suite."""
    script = textwrap.dedent("""
        import numpy as np
        from longjump_ocp import load_config, simulate
        from longjump_ocp import simulate as _s
        import sys
        sim = sys.modules["longjump_ocp.simulate"]
        res = simulate(load_config(None))  # the grid bracket of the take-off
        run = sim._Run(load_config(None))
        run.cfg = type("C", (), {"simulation": type("S", (), {"event_tol": 1e-30})})()
        calls = [0]
        step = run.step
        def counted(a, T):
            calls[0] += 1
            return step(a, T)
        run.step = counted
        t_e = res.summary["contact_time"]
        n = int(t_e / run.h)
        x0 = sim._col(run.model.initial(run.p)[0])
        z0 = sim._col(run.model.consistent_z(run.model.initial(run.p)[1], x0, run.p))
        a = sim._Point(0.0, x0, z0, np.zeros(3))
        pts = [a]
        while len(pts) <= n + 1:
            pts += run.chunk(pts[-1])
        a, b = pts[n], pts[n + 1]
        g = run.event_values([a, b])[0]
        end = run.locate(a, g[0], 0, b, g[1], b.t - a.t)
        print(calls[0], sim._LOCATE_MAX_ITER, end.t - t_e, run.event_values([end])[0, 0])
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    calls, cap, dt, g = (float(v) for v in out.stdout.split())
    assert calls < cap  # it stopped because the bracket could shrink no further, not at the cap
    assert abs(dt) < 1e-9 and abs(g) < 1e-12  # located as well as floating point allows


def test_the_config_ranges_keep_the_sample_count_bounded_and_simulate_guards_it(monkeypatch):
    # the config's ranges alone bound t_max / output_step below MAX_SAMPLES ...
    t_hi, step_lo = bounds("simulation.t_max").closed()[1], bounds("simulation.output_step").closed()[0]
    assert t_hi / step_lo <= MAX_SAMPLES
    # ... and simulate refuses by itself should a smaller limit (or wider ranges) ever apply
    monkeypatch.setattr(simulate_module, "MAX_SAMPLES", 1000)
    cfg = load_config(None, {"simulation.t_max": 0.5, "simulation.output_step": 1e-4})
    with pytest.raises(ConfigError, match=r"simulation\.output_step = 0\.0001") as exc:
        simulate(cfg)
    assert "\n" not in str(exc.value) and "1000" in str(exc.value)


BACKWARD = {"touchdown.angle_of_attack": 30, "touchdown.speed": 3.0}
SLOW = {"touchdown.speed": 0.1}


@pytest.mark.parametrize("case", [BACKWARD, SLOW], ids=["backward", "slow"])
def test_a_backward_or_short_takeoff_is_not_a_long_jump(case):
    res = simulate(load_config(None, case))
    s = res.summary
    # independent truth: the take-off state itself (the jumper moves backward or lands behind)
    vx, x_e = res.series["vx"][-1], res.series["x"][-1]
    g, y, vy = res.config.body.gravity, res.series["y"][-1], res.series["vy"][-1]
    lands_at = x_e + vx / g * (vy + math.sqrt(vy * vy + 2 * g * y))
    assert vx <= 0 or lands_at <= 0
    assert s["status"] == NOT_LONG_JUMP and not res.ok
    assert s["reason"].startswith("not a long jump") and "\n" not in s["reason"]
    assert s["ending"] in ("tendon_slack", "knee_extension")
    assert s["distance"] is None and s["flight_distance"] is None
    assert s["takeoff_vx"] == pytest.approx(vx) and s["contact_time"] == res.series["t"][-1]


def test_the_cli_exits_3_on_a_jump_that_is_not_a_long_jump(capsys):
    args = [f"--set={k}={v}" for k, v in BACKWARD.items()]
    assert main(["simulate", str(CONFIGS / "fig2.yaml"), "--json", *args]) == 3
    assert '"status": "not_long_jump"' in capsys.readouterr().out
    assert main(["simulate", str(CONFIGS / "fig2.yaml"), "--json"]) == 0


def test_an_optimum_that_resimulates_as_no_long_jump_is_not_an_answer(monkeypatch):
    """The IDAS re-simulation of a converged optimum decides: if IDAS finds no long jump there,
    the optimisation fails with that reason (here the re-simulation is made one)."""
    from longjump_ocp.ocp import load_problem, optimize

    opt_mod = sys.modules["longjump_ocp.ocp.solver"]
    real = opt_mod.simulate
    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml")
    problem = problem.with_settings(multistart=(), refine_check=False)
    calls = []

    def spy(cfg, controls=None):
        calls.append(controls)
        res = real(cfg, controls)  # (the guesses are simulated without the exact check, not here)
        why = "not a long jump: the jumper leaves the ground moving backward (v_Ex = -0.1 m/s)"
        return dataclasses.replace(res, summary={**res.summary, "status": NOT_LONG_JUMP, "reason": why,
                                                 "distance": None, "flight_distance": None})

    monkeypatch.setattr(opt_mod, "simulate", spy)
    res = optimize(cfg, problem)
    assert len(calls) == 1  # the re-simulation of the optimum
    assert not res.ok and res.summary["status"] == "failed"
    assert res.summary["distance"] is None and res.summary["decision"] is None
    assert "re-simulates with IDAS as not_long_jump: not a long jump" in res.summary["reason"]


def test_a_tiny_speed_gives_no_optimum():
    """At 0.1 m/s with alpha0 in [40, 80] deg every jump leaves the ground backward or lands behind
    the foot. The collocation still converges (to -0.25 m at the bound, once reported as optimal);
    its IDAS re-simulation is no long jump, so there is no optimum."""
    from longjump_ocp.ocp import load_problem, optimize

    cfg, problem = load_problem(CONFIGS / "optimal_technique.yaml")
    alpha = dataclasses.replace(problem.decisions[0], lower=40.0, upper=80.0, guess=62.0)
    problem = dataclasses.replace(problem, decisions=(alpha,))
    problem = problem.with_settings(multistart=(), refine_check=False)
    res = optimize(cfg.replace(**{"touchdown.speed": 0.1}), problem)
    assert not res.ok and res.summary["status"] == "failed"
    assert res.summary["distance"] is None and res.summary["decision"] is None
    assert "re-simulates with IDAS as not_long_jump: not a long jump" in res.summary["reason"]


def test_a_takeoff_after_t_max_is_no_takeoff():
    # Fig. 2 takes off at 108.136 ms; the detection chunks may run up to 5 ms past t_max
    before = simulate(load_config(CONFIGS / "fig2.yaml", {"simulation.t_max": 0.1081}))
    assert before.status == "no_takeoff" and before.summary["distance"] is None
    assert before.series["t"][-1] <= 0.1081 + 1e-12
    after = simulate(load_config(CONFIGS / "fig2.yaml", {"simulation.t_max": 0.1082}))
    assert after.status == "takeoff" and after.summary["contact_time"] == pytest.approx(0.108136, abs=1e-6)
