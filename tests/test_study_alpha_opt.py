"""alpha_opt per jump of a factorial or sampled design (``study.alpha_opt: [lo, hi]``): the angle is
the longest jump's against a dense scan of the batch kernel and against IDAS (a second integrator),
the numbers do not depend on how the design is cut into chunks, they stream to a store and resume,
and the section's errors are one line. The global sensitivity analysis takes alpha_opt from the same
function, and its rows run chunk by chunk with the numbers of one batch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp import load_config, simulate
from longjump_ocp.batch import run_checked
from longjump_ocp.config import PARAM_KEYS, ConfigError
from longjump_ocp.studies import (
    ALPHA_JUMPS,
    ALPHA_RANGE,
    MAX_STORE_JUMPS,
    best_alpha,
    design_vectors,
    fit_vertex,
    gsa,
    open_study,
    parse_study,
    run_design,
    run_to_store,
)
from longjump_ocp.studies.dataset import variables

BASE = load_config(None, ["touchdown.vertical_speed=0"])
IA = PARAM_KEYS.index("touchdown.angle_of_attack")
RANGES = {"touchdown.speed": {"min": 7, "max": 10}, "muscle.max_stress": {"min": 2e5, "max": 4e5}}


def design(samples=6, chunk=4096, alpha=(55, 75), kind="latin_hypercube"):
    return parse_study({"kind": kind, "ranges": RANGES, "samples": samples, "seed": 3, "chunk": chunk,
                        "alpha_opt": list(alpha)})


@pytest.fixture(scope="module")
def result():
    study = design()
    return study, run_design(BASE, study)


def test_alpha_opt_is_the_longest_jump_of_a_dense_scan_and_of_idas(result):
    study, ds = result
    P = design_vectors(BASE, study, 0, study.samples)
    grid = np.arange(55, 75.0001, 0.1)
    for j in range(study.samples):
        a, d = float(ds.alpha_opt[j]), float(ds.distance_opt[j])
        scan = np.repeat(P[:, j:j + 1], grid.size, axis=1)
        scan[IA] = grid
        D = run_checked(BASE, scan)["distance"]
        assert a == pytest.approx(grid[np.nanargmax(D)], abs=0.15)
        assert d >= np.nanmax(D) - 1e-3  # no scanned angle jumps further (within the kernel's noise)
        assert int(ds.alpha_opt_at_edge[j]) == 0
    # the same search with its standard error: the numbers of the design, the error a fit's
    alpha, dist, _, se = best_alpha(BASE, P, *study.alpha_opt, with_error=True)
    assert np.array_equal(alpha, ds.alpha_opt.values) and np.array_equal(dist, ds.distance_opt.values)
    assert np.all((se > 0) & (se < 0.01))
    # a second integrator: at alpha_opt IDAS jumps as far as the kernel says, and further than 1 deg
    # either side (the optimum is a maximum of the model, not of the kernel's error)
    keys = {k: float(ds[k][0]) for k in study.keys}
    cfg = BASE.replace(**keys)
    a = float(ds.alpha_opt[0])
    at = [simulate(cfg.replace(**{"touchdown.angle_of_attack": a + o})).summary["distance"]
          for o in (-1.0, 0.0, 1.0)]
    assert at[1] == pytest.approx(float(ds.distance_opt[0]), rel=1e-3)
    assert at[1] > at[0] and at[1] > at[2]


def test_alpha_opt_does_not_depend_on_the_chunks(result, tmp_path):
    study, ds = result
    small = run_design(BASE, design(chunk=4))
    for k in variables(study):
        assert np.array_equal(ds[k].values, small[k].values, equal_nan=True), k
    # into a store, killed after its first chunk (the done flags of the others reset), resumed
    store = tmp_path / "a.zarr"
    assert run_to_store(BASE, design(chunk=4), store)["computed"] == 2
    import zarr

    zarr.open_group(str(store), mode="r+")["done"][1] = 0
    assert run_to_store(BASE, design(chunk=4), store) == {"chunks": 2, "computed": 1, "already": 1}
    back = open_study(store)
    for k in variables(study):
        assert np.array_equal(ds[k].values, back[k].values, equal_nan=True), k
    assert back.alpha_opt.attrs["units"] == "deg" and back.distance_opt.attrs["units"] == "m"


def test_an_alpha_opt_at_the_bracket_end_is_flagged():
    study = design(samples=2, alpha=(40, 50), kind="random")
    ds = run_design(BASE, study)
    assert ds.alpha_opt_at_edge.values.tolist() == [1, 1]  # the optimum (~65 deg) lies beyond 50
    assert np.all(ds.alpha_opt.values > 49)


def test_alpha_opt_true_is_the_default_bracket_and_round_trips():
    study = parse_study({"kind": "sobol", "ranges": RANGES, "samples": 4, "alpha_opt": True})
    assert study.alpha_opt == ALPHA_RANGE
    assert parse_study(study.to_dict()) == study
    assert study.batch_jumps == 4 * (1 + ALPHA_JUMPS)


@pytest.mark.parametrize("section, message", [
    ({"kind": "factorial", "axes": [{"key": "touchdown.angle_of_attack", "values": [60, 65]}],
      "alpha_opt": [50, 75]}, "study.alpha_opt: touchdown.angle_of_attack is also varied by the design"),
    ({"kind": "random", "ranges": RANGES, "samples": 4, "alpha_opt": [75, 50]},
     "study.alpha_opt = [75, 50]: must be [LO, HI] with LO < HI [deg]"),
    ({"kind": "random", "ranges": RANGES, "samples": 4, "alpha_opt": 60},
     "study.alpha_opt = 60: must be [LO, HI], angles of attack [deg] (or true for the default)"),
    ({"kind": "random", "ranges": RANGES, "samples": 4, "alpha_opt": [50, 95]},
     "study.alpha_opt: touchdown.angle_of_attack = 95"),
    ({"kind": "grid", "x": {"key": "touchdown.speed", "values": [8]}, "alpha_opt": [50, 75]},
     "study.alpha_opt: only for kind: factorial or random or latin_hypercube or sobol or monte_carlo"),
    ({"kind": "random", "ranges": RANGES, "samples": MAX_STORE_JUMPS // 10, "alpha_opt": True},
     f"batch jumps ({MAX_STORE_JUMPS // 10} x {1 + ALPHA_JUMPS} with alpha_opt)"),
])
def test_a_bad_alpha_opt_is_one_line(section, message):
    with pytest.raises(ConfigError) as err:
        parse_study(section)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_gsa_rows_run_chunk_by_chunk_with_the_numbers_of_one_batch(monkeypatch):
    spec = gsa.GsaSpec((gsa.Factor("touchdown.speed", 7, 10), gsa.Factor("muscle.max_stress", 2e5, 4e5)),
                       samples=8, outputs=("distance", "takeoff_angle_deg"))
    X = gsa.sample(spec)
    whole = run_checked(BASE, gsa._columns(BASE, spec, X))
    monkeypatch.setattr(gsa, "CHUNK", 5)
    done = []
    rows = gsa.run_rows(BASE, spec, X, done.append)
    assert done == [5, 10, 15, 20, 25, 30, 32]
    for k in ("distance", "takeoff_angle_deg", "status", "method"):
        assert np.array_equal(rows[k], whole[k], equal_nan=True), k


def test_the_sweep_command_summarises_alpha_opt(result, tmp_path, capsys):
    import json

    import yaml

    from longjump_ocp.cli import main

    study, ds = result
    path = tmp_path / "pop.yaml"
    path.write_text(yaml.safe_dump({**BASE.to_dict(), "study": study.to_dict()}, sort_keys=False))
    assert main(["sweep", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)["alpha_opt"]
    a = ds.alpha_opt.values
    assert doc["found"] == study.samples and doc["at_edge"] == 0
    assert doc["mean"] == pytest.approx(a.mean()) and doc["sd"] == pytest.approx(a.std(ddof=1))
    assert doc["distance_opt_max"] == pytest.approx(ds.distance_opt.values.max())
    assert main(["sweep", str(path)]) == 0
    n = study.samples
    assert f"alpha_opt in [55, 75] deg found for {n} of {n}" in capsys.readouterr().out


@pytest.mark.parametrize("section, more, message", [
    ({"kind": "factorial", "axes": [{"key": "touchdown.speed", "start": 7, "stop": 10, "num": 100},
                                    {"key": "muscle.mass", "start": 2, "stop": 8, "num": 100}],
      "alpha_opt": True}, [], f"study: {10**4 * (1 + ALPHA_JUMPS)} batch jumps (alpha_opt included) would "
     "need about"),
    ({"kind": "factorial", "axes": [{"key": "touchdown.speed", "start": 7, "stop": 10, "num": 300},
                                    {"key": "muscle.mass", "start": 2, "stop": 8, "num": 300}]},
     ["batch.step=1e-4"], "in memory at most 20000 allowed at batch.step = 0.0001 s; write it to a store"),
])
def test_in_memory_the_limit_counts_the_alpha_opt_jumps_and_the_step(section, more, message):
    """Was: an in-memory design compared its own jumps with the unscaled limit: 470,000 batch jumps
    with alpha_opt ran for minutes, and a tiny batch.step was not counted."""
    cfg = load_config(None, ["touchdown.vertical_speed=0", *more])
    with pytest.raises(ConfigError) as err:
        run_design(cfg, parse_study(section))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_alpha_opt_false_is_off_and_axis_values_are_each_given_once():
    study = parse_study({"kind": "random", "ranges": RANGES, "samples": 4, "alpha_opt": False})
    assert study.alpha_opt is None and study.batch_jumps == 4
    for axis, message in (({"key": "touchdown.speed", "values": [8, 8, 9]},
                           "study.axes[0].values: 8 appears twice"),
                          ({"key": "touchdown.speed", "start": 8, "stop": 10, "num": 1},
                           "study.axes[0].num = 1: one value cannot run from start = 8 to stop = 10")):
        with pytest.raises(ConfigError) as err:
            parse_study({"kind": "factorial", "axes": [axis]})
        assert str(err.value).startswith(message), str(err.value)
    assert parse_study({"kind": "factorial", "axes": [{"key": "touchdown.speed", "start": 8, "stop": 8,
                                                       "num": 1}]}).axes[0].values == (8.0,)


def test_set_on_a_task_section_entry_says_where_it_is_set():
    with pytest.raises(ConfigError) as err:
        load_config(None, ["study.samples=32"])
    assert str(err.value).startswith("study.samples: not a model key: study is a task section, whose "
                                     "entries are set in the config file, not by --set")


@settings(max_examples=40, deadline=None)
@given(curvature=st.floats(1e-3, 1e-1), vertex=st.floats(-0.5, 0.5), width=st.floats(0.3, 3.0),
       points=st.integers(15, 41), noise=st.floats(1e-4, 2e-2), degree=st.sampled_from([2, 3, 4]),
       seed=st.integers(0, 2**32 - 1))
def test_fit_vertex_recovers_a_parabola_within_its_predicted_error(curvature, vertex, width, points, noise,
                                                                   degree, seed):
    """A parabola with its maximum at ``vertex`` (in units of the window's half width) plus white
    noise of known size (``noise`` times the fall of the parabola across the window): the fitted
    maximum lies within 5 standard errors, predicted from the known noise (first-order propagation
    through the least-squares fit, computed here), and the fit's own error estimate is that one
    within the spread of a residual estimate."""
    x = np.linspace(-width, width, points)
    top = vertex * width
    sigma = noise * curvature * width**2
    f = 7.0 - curvature * (x - top) ** 2 + np.random.default_rng(seed).normal(0, sigma, points)
    found, se = fit_vertex(x, f, degree)
    V = x[:, None] ** np.arange(degree + 1)
    coef = np.zeros(degree + 1)
    coef[:3] = 7.0 - curvature * top**2, 2 * curvature * top, -curvature
    grad = np.array([k * top ** (k - 1) if k else 0.0 for k in range(degree + 1)]) / (2 * curvature)
    predicted = sigma * np.sqrt(grad @ np.linalg.inv(V.T @ V) @ grad)
    assert abs(found - top) <= 5 * predicted + 1e-9 * width
    assert 0.3 * predicted <= se <= 3 * predicted


def test_fit_vertex_gives_nan_without_a_maximum():
    x = np.linspace(-1, 1, 11)
    line, valley, gap = 2 + 0.1 * x, 2 + 0.1 * x**2, 2 - 0.1 * x**2
    gap[3] = np.nan
    found, se = fit_vertex(x, np.stack([line, valley, gap, 2 - 0.1 * x**2], axis=1))
    assert np.isnan(found[:3]).all() and np.isnan(se[:3]).all()
    assert found[3] == pytest.approx(0, abs=1e-12) and se[3] < 1e-9
