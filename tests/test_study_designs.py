"""Study designs beyond two-axis grids: factorial with any number of axes, random, Latin-hypercube,
Sobol' and Monte Carlo sampling; their validation, their samples against independent truth (numpy's
and scipy's generators called directly, scipy's truncated distributions), and a four-axis factorial
study against the batch kernel run on vectors built independently from validated configs."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import yaml
from scipy import stats
from scipy.stats import qmc

from longjump_ocp import load_config
from longjump_ocp.batch import OUTPUTS, run_checked
from longjump_ocp.config import KEY_BOUNDS, ConfigError
from longjump_ocp.studies import (
    DEFAULT_CHUNK,
    MAX_LHS_SAMPLES,
    MAX_STORE_JUMPS,
    Axis,
    Study,
    check_study_cost,
    design_points,
    parse_study,
    run_design,
    run_study,
    status_names,
)

BASE = load_config(None, ["touchdown.vertical_speed=0"])
RANGES = {"muscle.mass": {"min": 2, "max": 8}, "muscle.max_stress": {"min": 1.5e5, "max": 6e5},
          "touchdown.speed": {"min": 7, "max": 11}}


def sampled(kind: str, samples: int = 64, seed: int = 7, **extra) -> Study:
    return parse_study({"kind": kind, "ranges": RANGES, "samples": samples, "seed": seed, **extra})


# --------------------------------------------------------------------------- validation

@pytest.mark.parametrize("section, message", [
    ({"kind": "factorial"}, "study.axes: missing; a factorial study needs axes"),
    ({"kind": "factorial", "axes": []}, "study.axes = []: must be a non-empty list of axes"),
    ({"kind": "factorial", "axes": [{"key": "touchdown.speed", "values": [8, 9]}], "x": {}},
     "study.x: only for kind: grid (this study is factorial)"),
    ({"kind": "factorial", "axes": [{"key": "touchdown.sped", "values": [8]}]},
     "study.axes[0].key = 'touchdown.sped': must be a numeric model key (did you mean 'touchdown.speed'?)"),
    ({"kind": "factorial", "axes": [{"key": "touchdown.speed", "values": [8]},
                                    {"key": "touchdown.speed", "values": [9]}]},
     "study: touchdown.speed appears twice"),
    ({"kind": "factorial", "axes": [{"key": "touchdown.speed", "values": [800]}]},
     "study.axes[0].values[0]: touchdown.speed = 800: must be in [0.001, 100]"),
    ({"kind": "factorial", "axes": [{"key": k, "start": lo, "stop": hi, "num": 101}
                                    for k, lo, hi in (("touchdown.speed", 5, 10),
                                                      ("touchdown.angle_of_attack", 50, 80),
                                                      ("muscle.mass", 2, 8),
                                                      ("muscle.max_stress", 2e5, 4e5))]},
     f"study.axes: 101 x 101 x 101 x 101 = 104060401 jumps; would need about 173 min (at ~100 us per jump); "
     f"at most {MAX_STORE_JUMPS} allowed"),
    ({"kind": "sobol", "ranges": RANGES}, "study.samples: missing; a sobol study needs samples"),
    ({"kind": "random", "samples": 8}, "study.ranges: missing; a random study needs ranges"),
    ({"kind": "random", "ranges": {}, "samples": 8}, "study.ranges = {}: must be a non-empty mapping"),
    ({"kind": "random", "ranges": {"muscle.mass": {"min": 3, "max": 2}}, "samples": 8},
     "study.ranges.muscle.mass: min = 3 must be below max = 2"),
    ({"kind": "random", "ranges": {"muscle.mass": {"min": 3}}, "samples": 8},
     "study.ranges.muscle.mass: missing 'max'"),
    ({"kind": "random", "ranges": {"muscle.mass": {"min": 0, "max": 2}}, "samples": 8},
     "study.ranges.muscle.mass.min: muscle.mass = 0: must be in [0.001, 1000]"),
    ({"kind": "sobol", "ranges": RANGES, "samples": 0}, "study.samples = 0: must be an integer >= 1"),
    ({"kind": "sobol", "ranges": RANGES, "samples": 8, "seed": -1},
     "study.seed = -1: must be an integer >= 0"),
    ({"kind": "sobol", "ranges": RANGES, "samples": 8, "chunk": 0},
     "study.chunk = 0: must be an integer >= 1"),
    ({"kind": "sobol", "ranges": RANGES, "samples": 8, "distributions": {}},
     "study.distributions: only for kind: monte_carlo (this study is sobol)"),
    ({"kind": "latin_hypercube", "ranges": RANGES, "samples": MAX_LHS_SAMPLES + 1},
     "study.samples = 1000001: a Latin hypercube is drawn whole, samples x keys x 8 bytes; at most 1000000"),
    ({"kind": "random", "ranges": RANGES, "samples": MAX_STORE_JUMPS + 1},
     "study.samples = 100000001: would need about 167 min (at ~100 us per jump); at most 100000000 allowed"),
    ({"kind": "monte_carlo", "samples": 8}, "study.distributions: missing"),
    ({"kind": "monte_carlo", "samples": 8, "distributions": {"muscle.mass": {"gauss": {"mean": 1}}}},
     "study.distributions.muscle.mass.gauss: "),
    ({"kind": "monte_carlo", "samples": 8,
      "distributions": {"muscle.mass": {"normal": {"mean": 4, "sd": 1}, "uniform": {"min": 1, "max": 2}}}},
     "study.distributions.muscle.mass: give exactly one of normal, lognormal, uniform"),
    ({"kind": "monte_carlo", "samples": 8, "distributions": {"muscle.mass": {"normal": {"mean": 4}}}},
     "study.distributions.muscle.mass.normal: missing 'sd'"),
    ({"kind": "monte_carlo", "samples": 8,
      "distributions": {"muscle.mass": {"normal": {"mean": 4, "sd": 0}}}},
     "study.distributions.muscle.mass.normal.sd = 0: must be > 0"),
    ({"kind": "monte_carlo", "samples": 8,
      "distributions": {"muscle.mass": {"lognormal": {"mean": -1, "sd": 1}}}},
     "study.distributions.muscle.mass.lognormal.mean = -1: must be > 0"),
    ({"kind": "monte_carlo", "samples": 8,
      "distributions": {"muscle.mass": {"uniform": {"min": 1, "max": 2000}}}},
     "study.distributions.muscle.mass.uniform.max: muscle.mass = 2000: must be in [0.001, 1000]"),
    ({"kind": "monte_carlo", "samples": 8,
      "distributions": {"muscle.mass": {"normal": {"mean": -50, "sd": 1}}}},
     "study.distributions.muscle.mass: only 0 of the distribution lies in [0.001, 1000]"),
])
def test_each_design_error_is_one_line_naming_the_entry(section, message):
    with pytest.raises(ConfigError) as err:
        parse_study(section)
    text = str(err.value)
    assert "\n" not in text and text.startswith(message), text


def test_a_range_end_that_breaks_a_check_of_the_whole_config_is_refused_before_running():
    """The knee angle must exceed simulation.min_knee_angle: a Monte Carlo knee angle truncated only to
    its allowed range (0, 180) deg could go below it; the entry's own min narrows the truncation."""
    dist = {"touchdown.knee_angle": {"normal": {"mean": 160, "sd": 5}}}
    study = parse_study({"kind": "monte_carlo", "distributions": dist, "samples": 8})
    refusal = r"^study: at an end of its range, touchdown.knee_angle = 4.9\S+: must exceed simulation"
    with pytest.raises(ConfigError, match=refusal):
        check_study_cost(BASE, study)
    dist["touchdown.knee_angle"]["min"] = 120
    narrowed = parse_study({"kind": "monte_carlo", "distributions": dist, "samples": 8})
    check_study_cost(BASE, narrowed)
    assert parse_study(narrowed.to_dict()) == narrowed
    assert design_points(narrowed, 0, 8).min() >= 120


def test_every_design_round_trips_through_its_section():
    for study in (sampled("random"), sampled("sobol", chunk=16), sampled("latin_hypercube"),
                  parse_study({"kind": "factorial", "axes": [{"key": "muscle.mass", "values": [2, 4]},
                                                             {"key": "touchdown.speed", "start": 8,
                                                              "stop": 10, "num": 3}]}),
                  parse_study({"kind": "monte_carlo", "samples": 10, "distributions": {
                      "muscle.mass": {"lognormal": {"mean": 4, "sd": 1}, "max": 9},
                      "touchdown.speed": {"uniform": {"min": 8, "max": 9}}}})):
        assert parse_study(study.to_dict()) == study
    assert sampled("random").chunk == DEFAULT_CHUNK and sampled("random").to_dict()["seed"] == 7


# --------------------------------------------------------------------------- samples

def test_random_samples_are_numpys_default_generator_scaled_to_the_ranges_in_any_chunking():
    study = sampled("random", samples=100, seed=11)
    lo = np.array([r["min"] for r in RANGES.values()])
    hi = np.array([r["max"] for r in RANGES.values()])
    truth = lo + np.random.default_rng(11).random((100, 3)) * (hi - lo)
    assert np.array_equal(design_points(study, 0, 100), truth)
    pieces = np.concatenate([design_points(study, a, min(a + 7, 100)) for a in range(0, 100, 7)])
    assert np.array_equal(pieces, truth)


def test_sobol_samples_are_scipys_scrambled_sequence_in_any_chunking_and_in_the_ranges():
    study = sampled("sobol", samples=128, seed=5)
    lo = np.array([r["min"] for r in RANGES.values()])
    hi = np.array([r["max"] for r in RANGES.values()])
    truth = qmc.scale(qmc.Sobol(3, scramble=True, rng=np.random.default_rng(5)).random_base2(7), lo, hi)
    whole = design_points(study, 0, 128)
    assert np.allclose(whole, truth, rtol=0, atol=1e-12 * hi.max())
    pieces = np.concatenate([design_points(study, a, a + 32) for a in range(0, 128, 32)])
    assert np.array_equal(pieces, whole)
    assert np.all((whole >= lo) & (whole <= hi))


@pytest.mark.parametrize("n", [50, 512])
def test_latin_hypercube_hits_each_of_its_n_strata_exactly_once_per_key(n):
    study = sampled("latin_hypercube", samples=n, seed=3)
    pts = design_points(study, 0, n)
    for j, r in enumerate(RANGES.values()):
        assert np.all((pts[:, j] >= r["min"]) & (pts[:, j] <= r["max"]))
        strata = np.floor((pts[:, j] - r["min"]) / (r["max"] - r["min"]) * n).astype(int)
        assert sorted(strata) == list(range(n))
    assert np.array_equal(np.concatenate([design_points(study, a, min(a + 64, n)) for a in range(0, n, 64)]),
                          pts)
    assert not np.array_equal(design_points(sampled("latin_hypercube", samples=n, seed=4), 0, n), pts)


def test_monte_carlo_samples_follow_their_truncated_distributions_and_stay_in_the_allowed_range():
    """Means and sds against scipy's own truncated distributions (truncnorm and the truncated
    moments by quadrature), with bounds of 5 standard errors: they cannot flake at this fixed seed."""
    n = 20_000
    study = parse_study({"kind": "monte_carlo", "samples": n, "seed": 2000, "distributions": {
        "muscle.mass": {"lognormal": {"mean": 4, "sd": 1}},
        "touchdown.speed": {"normal": {"mean": 9, "sd": 0.5}},
        "muscle.eccentric_enhancement": {"normal": {"mean": 1.2, "sd": 0.3}},  # truncated at 1 (open)
        "touchdown.angle_of_attack": {"uniform": {"min": 58, "max": 66}}}})
    pts = design_points(study, 0, n)
    lo, hi = KEY_BOUNDS["muscle.eccentric_enhancement"].lo, KEY_BOUNDS["muscle.eccentric_enhancement"].hi
    ecc = stats.truncnorm((lo - 1.2) / 0.3, (hi - 1.2) / 0.3, loc=1.2, scale=0.3)
    s2 = math.log1p((1 / 4) ** 2)
    truths = [stats.lognorm(math.sqrt(s2), scale=4 * math.exp(-s2 / 2)), stats.norm(9, 0.5), ecc,
              stats.uniform(58, 8)]
    for j, (key, truth) in enumerate(zip(study.keys, truths, strict=True)):
        x = pts[:, j]
        assert np.all([KEY_BOUNDS[key].contains(v) for v in (x.min(), x.max())]), key
        assert abs(x.mean() - truth.mean()) < 5 * truth.std() / math.sqrt(n), key
        assert abs(x.std() - truth.std()) < 0.05 * truth.std(), key
    assert pts[:, 2].min() > 1.0  # the open end of N_ECC's range is never reached
    assert abs(pts[:, 0].mean() - 4) < 0.05 and abs(pts[:, 0].std() - 1) < 0.05  # the value's mean, sd


# --------------------------------------------------------------------------- running

def test_a_four_axis_factorial_study_is_the_batch_kernel_on_independently_built_configs():
    axes = [("touchdown.angle_of_attack", [58.0, 64.0]), ("touchdown.speed", [8.0, 9.0, 10.0]),
            ("muscle.mass", [3.0, 5.0]), ("muscle.max_stress", [2.5e5, 3.5e5])]
    study = parse_study({"kind": "factorial", "chunk": 5,
                         "axes": [{"key": k, "values": v} for k, v in axes]})
    ds = run_design(BASE, study)
    assert ds.distance.dims == tuple(k for k, _ in axes) and ds.distance.shape == (2, 3, 2, 2)
    combos = list(itertools.product(*(v for _, v in axes)))
    P = np.column_stack([BASE.replace(**{k: v for (k, _), v in zip(axes, c, strict=True)}).vector()
                         for c in combos])
    truth = run_checked(BASE, P)
    for k in OUTPUTS:
        assert np.array_equal(ds[k].values.ravel(), truth[k], equal_nan=True), k
        assert ds[k].attrs["units"]
    assert np.array_equal(ds.status.values.ravel(), truth["status"])
    assert np.array_equal(ds.method.values.ravel(), truth["method"])
    one = ds.sel({"touchdown.angle_of_attack": 64.0, "touchdown.speed": 9.0, "muscle.mass": 5.0,
                  "muscle.max_stress": 2.5e5})
    c = combos.index((64.0, 9.0, 5.0, 2.5e5))
    assert float(one.distance) == truth["distance"][c]
    assert status_names(ds).shape == ds.status.shape
    assert set(status_names(ds).ravel()) <= set(ds.status.attrs["flag_meanings"].split())


def test_a_grid_result_converts_to_a_dataset_with_its_numbers():
    study = Study("grid", Axis("touchdown.angle_of_attack", (60.0, 64.0, 68.0)),
                  Axis("touchdown.speed", (8.0, 9.0)))
    res = run_study(BASE, study)
    ds = res.to_xarray()
    assert ds.distance.dims == ("touchdown.speed", "touchdown.angle_of_attack")
    for k in OUTPUTS:
        assert np.array_equal(ds[k].values, res.results[k], equal_nan=True)
    assert np.array_equal(ds.method.values, res.method) and np.array_equal(ds.status.values, res.status)
    assert list(ds.alpha_opt.values) == [e["alpha_opt"] for e in res.alpha_opt]
    assert parse_study(yaml.safe_load(ds.attrs["config"])["study"]) == study


def test_config_columns_and_with_column_go_both_ways():
    """The parameter matrix of many jumps, built once (was: by hand in the studies and the GSA) and
    read back into a config (was: by diffing a column in batch.py)."""
    from longjump_ocp.config import PARAM_KEYS, Config

    cfg = Config()
    base = np.asarray(cfg.vector())
    P = cfg.columns({"touchdown.speed": [7.0, 8.0, 9.0], "muscle.mass": 4.0})
    speed, mass = PARAM_KEYS.index("touchdown.speed"), PARAM_KEYS.index("muscle.mass")
    assert P.shape == (len(PARAM_KEYS), 3)
    assert P[speed].tolist() == [7.0, 8.0, 9.0] and P[mass].tolist() == [4.0] * 3
    others = [i for i in range(len(PARAM_KEYS)) if i not in (speed, mass)]
    assert np.array_equal(P[others], np.repeat(base[others, None], 3, axis=1))
    listed = cfg.columns([{"touchdown.speed": v, "muscle.mass": 4.0} for v in (7.0, 8.0, 9.0)])
    assert np.array_equal(listed, P)
    assert cfg.with_column(P[:, 1]) == cfg.replace(**{"touchdown.speed": 8.0, "muscle.mass": 4.0})
    assert cfg.with_column(base) == cfg
    with pytest.raises(ConfigError, match=r"^Config.columns = 'touchdown.sped': must be a numeric model key"):
        cfg.columns({"touchdown.sped": [1.0]})
    with pytest.raises(ConfigError, match="as many as the columns"):
        cfg.columns({"touchdown.speed": [7.0, 8.0], "muscle.mass": [1.0, 2.0, 3.0]})
    with pytest.raises(ConfigError, match="with_column: shape"):
        cfg.with_column(base[:-1])


@pytest.mark.parametrize("values", [-4.993592041284211e+304, 1e308, float("inf")])
def test_an_axis_of_one_huge_number_is_one_line_not_an_overflow(values):
    """A number where the list of values belongs: the refusal's cost estimate must not overflow."""
    from longjump_ocp.budget import cost

    with pytest.raises(ConfigError, match="must be a non-empty list of numbers"):
        Axis("touchdown.angle_of_attack", values)
    assert "GB" in cost(10**400) and "GB" in cost(-10**400)
