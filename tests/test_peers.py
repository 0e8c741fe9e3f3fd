"""The peer benchmark and the random-start benchmark (benchmarks/bench_peers.py,
benchmarks/bench_robustness.py), run in process at their quick size.

Two independent methods, IPOPT on the collocation NLP and a grid with Nelder-Mead on the checked
batch kernel, must find the same optimum: the same decisions within what the two discretisations
allow (the kernel integrates the exact laws with a 1 ms step, the collocation the smoothed laws on
its mesh; the distance is flat at the optimum, so a small difference of the laws moves the argmax
more than the maximum) and the same IDAS distance within 1 mm. And a start that must fail is
reported as failed, sealed, with IPOPT's status.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from longjump_ocp.batch import run_checked
from longjump_ocp.config import PARAM_KEYS
from longjump_ocp.ocp import OptimizationFailed, load_problem, optimize

ROOT = Path(__file__).resolve().parents[1]
ALPHA = "touchdown.angle_of_attack"
#: decisions of the two methods agree within this fraction of the decision's range (0.35 deg of
#: alpha0's 69 deg): the grid step after Nelder-Mead's refinement is far finer, the rest is the
#: two discretisations of a flat maximum
DECISION_TOL = 0.005
DISTANCE_TOL = 1e-3  # [m], IDAS distances of the two answers


def _bench(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


peers = _bench("bench_peers")
robust = _bench("bench_robustness")


def _agree(res: dict):
    coll, peer = res["rows"]
    assert coll["method"] == "collocation" and not coll.get("failed")
    assert peer["method"] == "grid + Nelder-Mead" and not peer.get("failed")
    _, problem = load_problem(ROOT / "configs" / f"{res['config']}.yaml")
    for d in problem.decisions:
        gap = abs(coll["decision"][d.key] - peer["decision"][d.key])
        assert gap <= DECISION_TOL * (d.upper - d.lower), (d.key, coll["decision"], peer["decision"])
    assert abs(coll["idas"] - peer["idas"]) <= DISTANCE_TOL, (coll["idas"], peer["idas"])
    # each method's own distance is its discretisation of the same jump
    assert abs(coll["distance"] - coll["idas"]) < 5e-3 and abs(peer["distance"] - peer["idas"]) < 5e-3


@pytest.mark.parametrize("name", ["optimal_technique", "technique_and_knee"])
def test_collocation_and_grid_search_find_the_same_optimum(name):
    res = peers.compare(name, peers.QUICK_GRID, repeat=False)
    _agree(res)
    table = peers.table([res])
    assert table.count("\n") == 3 and name in table  # header, rule, one row per method


def test_the_peer_rejects_what_breaks_the_tendon_strain_limit():
    cfg, problem = load_problem(ROOT / "configs" / "optimal_design.yaml")
    obj = peers.KernelObjective(cfg, problem.decisions, problem.max_tendon_strain)
    S = peers.grid_points(3, 3)
    d = obj.evaluate(S)
    # the same jumps straight from the checked kernel
    P = np.tile(np.asarray(cfg.vector(), dtype=float)[:, None], (1, len(S)))
    for k, dec in enumerate(problem.decisions):
        P[PARAM_KEYS.index(dec.key)] = dec.lower + S[:, k] * (dec.upper - dec.lower)
    out = run_checked(cfg, P)
    over = out["max_tendon_strain"] > problem.max_tendon_strain
    assert 0 < over.sum() < len(S)  # the limit matters on this grid
    np.testing.assert_array_equal(np.isnan(d), over | np.isnan(out["distance"]))
    np.testing.assert_array_equal(d[~np.isnan(d)], out["distance"][~np.isnan(d)])
    took_off = ~np.isnan(out["distance"])
    assert obj.jumps == len(S) and obj.rejected["tendon strain"] == int((over & took_off).sum())
    assert obj.best_d == np.nanmax(d) and np.array_equal(obj.best_s, S[np.nanargmax(d)])


def test_a_start_that_must_fail_is_reported_failed_and_sealed():
    cfg, problem = load_problem(ROOT / "configs" / "optimal_technique.yaml")
    start = robust.solve_start(cfg, problem.with_settings(max_iter=1), {ALPHA: 70.0})
    assert not start.ok and start.sealed
    assert math.isnan(start.distance) and math.isnan(start.idas) and not start.decision
    assert any("Maximum_Iterations_Exceeded" in s for s in start.statuses), start.statuses
    # the same failure through optimize: no distance in the summary, and asking for one raises
    res = optimize(cfg, robust.single(problem.with_settings(max_iter=1)).with_guess({ALPHA: 70.0}))
    assert not res.ok and res.summary["distance"] is None and robust.is_sealed(res)
    with pytest.raises(OptimizationFailed):
        _ = res.distance
    good = robust.solve_start(cfg, problem, {ALPHA: 55.0})
    assert good.ok and abs(good.idas - good.distance) < 5e-3
    result = {"config": "optimal_technique", "problem": problem, "starts": [good, start],
              "optima": robust.clusters(problem, [good, start])}
    summary = robust.summary_table([result])
    assert "| 2 | 1/2 (50 %) | 1/2 (50 %) | 1 |" in summary and "| 1/1 |" in summary
    failures = robust.failures_table([result])
    assert "Maximum_Iterations_Exceeded" in failures and "| yes |" in failures


def test_the_starts_are_seeded_uniform_in_the_bounds():
    _, problem = load_problem(ROOT / "configs" / "optimal_design.yaml")
    a = robust.random_starts(problem, 50, seed=1)
    assert a == robust.random_starts(problem, 50, seed=1) != robust.random_starts(problem, 50, seed=2)
    for d in problem.decisions:
        v = np.array([s[d.key] for s in a])
        assert np.all((v >= d.lower) & (v <= d.upper)) and np.ptp(v) > 0.5 * (d.upper - d.lower)


def test_distinct_optima_are_counted_apart_best_first():
    _, problem = load_problem(ROOT / "configs" / "technique_and_knee.yaml")
    S = robust.Start

    def ok(a, phi, d):
        return S({}, True, 1.0, 10, {ALPHA: a, "touchdown.knee_angle": phi}, d, d)

    starts = [ok(60.0, 160.0, 6.5), ok(68.0, 175.0, 6.847), ok(68.1, 175.0, 6.8468),
              S({}, False, 1.0, 3, statuses=["Infeasible_Problem_Detected"])]
    found = robust.clusters(problem, starts)
    assert [c["count"] for c in found] == [2, 1] and found[0]["idas"] == 6.847
    assert "local 1" in robust.optima_table([{"config": "x", "optima": found}])


def test_the_peers_page_states_the_benchmarks_settings_and_pastes_their_tables():
    text = (ROOT / "docs" / "peers.md").read_text(encoding="utf-8")
    flat = " ".join(text.split())
    g, q = peers.GRID, peers.QUICK_GRID
    assert f"({g[1]}, {g[2]} and {g[3]} values per decision for 1, 2 and 3 decisions)" in flat
    assert f"grids of {q[1]}, {q[2]} and {q[3]} values per decision" in flat
    assert f"stopping tolerances {peers.XATOL:.0e} (scaled decisions) and {peers.FATOL:.0e} m".replace(
        "e-0", "e-") in flat
    assert f"draws {robust.STARTS} starts" in flat and f"(seed {robust.SEED})" in flat
    assert f"within {100 * robust.SAME_DECISION:g} % of its range, the IDAS distances within " \
           f"{1e3 * robust.SAME_DISTANCE:g} mm" in flat
    assert f"±{100 * robust.PERTURB:g} % of its range" in flat
    assert f"gains more than {1e3 * robust.GAIN_TOL:g} mm" in flat
    assert f"within {100 * DECISION_TOL:g} % of each range and the same IDAS distance within " \
           f"{1e3 * DISTANCE_TOL:g} mm" in flat
    # the tables are the scripts' own output: their headers as printed
    for header in (peers.table([]), peers.verdict([]), robust.summary_table([]), robust.optima_table([])):
        assert header.splitlines()[0] in text
