"""Global sensitivity analysis: the estimators recover known indices (an additive surrogate, the
Ishigami function, a Morris screen), keys that do not enter the model have zero indices, the
gradient's linear prediction matches the indices where the model is nearly linear, jumps without
take-off are dropped with a warning or refused, the section is checked, and the command writes a
folder that loads and re-runs."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import longjump_ocp as lj
from longjump_ocp import studies
from longjump_ocp.batch import run_checked
from longjump_ocp.cli import EXIT_NO_TAKEOFF, main
from longjump_ocp.config import PARAM_KEYS, ConfigError
from longjump_ocp.gsa_report import _f, markdown
from longjump_ocp.studies import gsa
from longjump_ocp.studies.gsa import Factor, GsaSpec

BASE = "model: two_segment\n"


def _spec(n: int, lo=0.0, hi=1.0, **kw) -> GsaSpec:
    return GsaSpec(tuple(Factor(f"x{i + 1}", lo, hi) for i in range(n)), **kw)


def _within(value: float, truth: float, conf: float, slack: float = 0.0) -> bool:
    return abs(value - truth) <= conf + slack


# --------------------------------------------------------------------------- known answers


def test_an_additive_surrogate_has_its_analytic_indices():
    """y = a x1 + b x2, x uniform on ranges of widths w: S1_i = ST_i = (a_i w_i)^2 / sum (a_j w_j)^2."""
    a, b = 3.0, -1.0
    spec = GsaSpec((Factor("x1", 0.0, 1.0), Factor("x2", -1.0, 2.0)), samples=512, seed=7)
    X = gsa.sample(spec)
    assert X.shape == (512 * 4, 2) and spec.jumps == X.shape[0]
    r = gsa.analyze(spec, X, a * X[:, 0] + b * X[:, 1])
    va, vb = (a * 1.0) ** 2, (b * 3.0) ** 2
    truth = {"x1": va / (va + vb), "x2": vb / (va + vb)}
    for k, t in truth.items():
        assert _within(r["S1"][k], t, r["S1_conf"][k]), (k, r)
        assert _within(r["ST"][k], t, r["ST_conf"][k]), (k, r)


def test_the_ishigami_function_has_its_known_indices():
    """The standard test of variance-based estimators (Ishigami & Homma 1990; a = 7, b = 0.1,
    x uniform on [-pi, pi]): x3 has no first-order effect but a total one through x1."""
    A, B = 7.0, 0.1
    spec = _spec(3, -math.pi, math.pi, samples=1024, seed=3)
    X = gsa.sample(spec)
    y = np.sin(X[:, 0]) + A * np.sin(X[:, 1]) ** 2 + B * X[:, 2] ** 4 * np.sin(X[:, 0])
    r = gsa.analyze(spec, X, y)
    V = 0.5 + A ** 2 / 8 + B * math.pi ** 4 / 5 + B ** 2 * math.pi ** 8 / 18
    V1, V2 = 0.5 * (1 + B * math.pi ** 4 / 5) ** 2, A ** 2 / 8
    V13 = B ** 2 * math.pi ** 8 * (1 / 18 - 1 / 50)
    s1 = {"x1": V1 / V, "x2": V2 / V, "x3": 0.0}
    st = {"x1": (V1 + V13) / V, "x2": V2 / V, "x3": V13 / V}
    for k in s1:
        assert _within(r["S1"][k], s1[k], r["S1_conf"][k]), (k, r)
        assert _within(r["ST"][k], st[k], r["ST_conf"][k], 0.01), (k, r)


def test_second_order_indices_find_the_one_interaction():
    spec = _spec(3, samples=512, seed=2, second_order=True)
    X = gsa.sample(spec)
    assert X.shape[0] == 512 * (2 * 3 + 2)
    r = gsa.analyze(spec, X, X[:, 0] * X[:, 1] + 0.1 * X[:, 2])
    assert max(r["S2"], key=lambda k: abs(r["S2"][k])) == "x1 x x2"


def test_morris_ranks_the_dominant_key_first_and_mu_star_is_the_effect_over_the_range():
    """For y = 5 x3 + x1^2 + 0.1 x2 (x4 inert) mu* of a linear key is |slope| x width of its range."""
    spec = GsaSpec((Factor("x1", 0, 1), Factor("x2", 0, 1), Factor("x3", 0, 2), Factor("x4", 0, 1)),
                   method="morris", samples=20, seed=3)
    X = gsa.sample(spec)
    assert X.shape == (20 * 5, 4)
    r = gsa.analyze(spec, X, 5 * X[:, 2] + X[:, 0] ** 2 + 0.1 * X[:, 1])
    assert gsa.ranks(r["mu_star"])["x3"] == 1
    assert r["mu_star"]["x3"] == pytest.approx(10.0) and r["mu_star"]["x2"] == pytest.approx(0.1)
    assert r["mu_star"]["x4"] == 0 and r["sigma"]["x3"] == pytest.approx(0, abs=1e-9)
    assert r["sigma"]["x1"] > 0  # x1^2: the effect depends on where it is taken


def test_a_constant_output_and_non_finite_outputs_are_refused():
    spec = _spec(2, samples=16)
    X = gsa.sample(spec)
    with pytest.raises(gsa.GsaFailed, match="same at every sample"):
        gsa.analyze(spec, X, np.ones(X.shape[0]))
    y = X[:, 0].copy()
    y[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        gsa.analyze(spec, X, y)


def test_a_failed_jump_drops_its_whole_block():
    spec = _spec(2, samples=8)  # blocks of k + 2 = 4 rows
    ok = np.ones(32, dtype=bool)
    ok[5] = False
    assert gsa.complete_blocks(spec, ok).tolist() == [True] * 4 + [False] * 4 + [True] * 24


def _indices(s1: dict, st: dict, half: float = 0.02, diff_half: float | None = None) -> dict:
    """Sobol indices as analyze gives them, with one half-width for every interval."""
    keys = list(s1)
    d = {k: st[k] - s1[k] for k in keys}
    return {"S1": s1, "ST": st, "S1_conf": dict.fromkeys(keys, half), "ST_conf": dict.fromkeys(keys, half),
            "ST_S1": d, "ST_S1_conf": dict.fromkeys(keys, half if diff_half is None else diff_half),
            "S1_sum": sum(s1.values()), "S1_sum_conf": half}


def test_the_verdicts_name_interactions_and_non_linearity():
    spec = _spec(2, samples=64)
    idx = _indices({"x1": 0.5, "x2": 0.1}, {"x1": 0.52, "x2": 0.5})
    found = gsa.findings(spec, idx, 64)
    assert found["status"] == "resolved" and found["interactions"] == ["x2"]
    assert gsa._verdict(spec, "x1", idx, 0.5, found) == "agrees"
    words = gsa._verdict(spec, "x2", idx, 0.05, found)
    assert "interactions (ST - S1 = 0.40 ± 0.02)" in words and "more over the range" in words
    assert "less over the range" in gsa._verdict(spec, "x1", idx, 0.9, found)
    # the interval of ST, not its point, must lie DISAGREE beyond the gradient's prediction
    assert gsa._verdict(spec, "x1", idx, 0.52 - gsa.DISAGREE - 0.01, found) == "agrees"
    assert gsa.spearman({"a": 1, "b": 2, "c": 3}, {"a": 3, "b": 2, "c": 1}) == -1


# --------------------------------------------------------------------------- the model


def _config(tmp_path, section: str, name: str = "g.yaml"):
    path = tmp_path / name
    path.write_text(BASE + "gsa:\n" + section)
    return path


@pytest.fixture(scope="module")
def inert(tmp_path_factory):
    """Two keys that matter and two that do not enter the two-segment model's distance at all: the
    spring-mass stiffness (another model's key) and the preactivation (activation dynamics off)."""
    path = _config(tmp_path_factory.mktemp("gsa"), (
        "  keys:\n"
        "    muscle.max_stress: {factor: [0.9, 1.1]}\n"
        "    spring_mass.stiffness: {min: 1000, max: 100000}\n"
        "    muscle.fibre_length_ratio: {factor: [0.9, 1.1]}\n"
        "    activation.preactivation: {min: 0.2, max: 1.0}\n"
        "  samples: 64\n  outputs: [distance, contact_time]\n"))
    cfg, spec = lj.load_gsa(path)
    return lj.run_gsa(cfg, spec)


def test_keys_that_do_not_enter_the_model_have_zero_indices(inert):
    assert inert["jumps"] == 64 * 6 and inert["failed_jumps"] == 0
    for out in ("distance", "contact_time"):
        r = inert["indices"][out]
        for k in ("spring_mass.stiffness", "activation.preactivation"):
            assert abs(r["S1"][k]) <= r["S1_conf"][k] + 1e-12 and abs(r["ST"][k]) <= r["ST_conf"][k] + 1e-12
            assert inert["local"][out]["rows"][k]["gradient"] == 0
        for k in ("muscle.max_stress", "muscle.fibre_length_ratio"):
            assert r["ST"][k] > 0.1 and r["ST"][k] > 3 * r["ST_conf"][k]


def test_over_a_narrow_range_the_gradient_predicts_the_indices(tmp_path):
    """Over +-2 % the jump is nearly linear in the keys: the linear index (g w)^2 / sum (g w)^2 from
    the AD gradient at the base point (IDAS) matches S1 and ST of the batch jumps, and the
    comparison says so."""
    path = _config(tmp_path, (
        "  keys:\n"
        "    muscle.max_stress: {factor: [0.98, 1.02]}\n"
        "    muscle.fibre_length_ratio: {factor: [0.98, 1.02]}\n"
        "    muscle.eccentric_enhancement: {factor: [0.98, 1.02]}\n"
        "  samples: 128\n"))
    cfg, spec = lj.load_gsa(path)
    doc = lj.run_gsa(cfg, spec)
    r, local = doc["indices"]["distance"], doc["local"]["distance"]["rows"]
    for k, row in local.items():
        assert _within(r["S1"][k], row["linear"], r["S1_conf"][k], 0.02), (k, r, row)
        assert _within(r["ST"][k], row["linear"], r["ST_conf"][k], 0.02), (k, r, row)
        assert row["verdict"] == "agrees" and row["local_rank"] == row["global_rank"]


def test_jumps_without_take_off_are_dropped_with_a_warning_or_refused(tmp_path):
    section = ("  keys:\n    touchdown.speed: {min: 0.5, max: 9}\n"
               "    muscle.max_stress: {factor: [0.9, 1.1]}\n  samples: 32\n")
    cfg, spec = lj.load_gsa(_config(tmp_path, section))
    with pytest.warns(UserWarning, match=r"jumps do not take off .* dropped"):
        doc = lj.run_gsa(cfg, spec)
    assert doc["failed_jumps"] > 0 and sum(doc["failed_statuses"].values()) == doc["failed_jumps"]
    assert 0 < doc["dropped_blocks"] < 32
    assert doc["analysed_jumps"] == (32 - doc["dropped_blocks"]) * spec.block
    text = markdown(doc)
    assert f"{doc['failed_jumps']} of {doc['jumps']} jumps do not take off" in text
    assert f"{doc['dropped_blocks']} of 32 base samples were dropped" in text
    cfg, spec = lj.load_gsa(_config(tmp_path, section + "  failed: refuse\n", "r.yaml"))
    with pytest.raises(lj.GsaFailed, match="do not take off"):
        lj.run_gsa(cfg, spec)


def test_alpha_opt_per_sample_is_the_best_angle_of_a_fine_scan(tmp_path):
    """alpha_opt of each sample against a brute-force scan at 0.1 deg of the same batch jumps."""
    path = _config(tmp_path, (
        "  keys:\n    muscle.max_stress: {factor: [0.8, 1.2]}\n    touchdown.speed: {min: 7, max: 10}\n"
        "  samples: 8\n  outputs: [alpha_opt]\n  alpha_range: [55, 75]\n"))
    cfg, spec = lj.load_gsa(path)
    assert spec.cost == 8 * 4 * (1 + studies.ALPHA_JUMPS)
    told = []
    doc = lj.run_gsa(cfg, spec, progress=lambda done, total, text: told.append((done, total, text)))
    n = spec.jumps
    assert told[-1] == (n, n, "analysis") and (n, n, "jumps") in told
    assert doc["failed_jumps"] == 0 and "alpha_opt" not in doc["local"]  # no AD gradient of alpha_opt
    assert doc["indices"]["alpha_opt"]["ST"]["touchdown.speed"] > 0
    P = gsa._columns(cfg, spec, gsa.sample(spec)[:3])
    alpha, _, _ = studies.best_alpha(cfg, P, 55, 75)
    grid = np.arange(55, 75.0001, 0.1)
    ia = PARAM_KEYS.index("touchdown.angle_of_attack")
    for j in range(P.shape[1]):
        scan = np.repeat(P[:, j:j + 1], grid.size, axis=1)
        scan[ia] = grid
        assert alpha[j] == pytest.approx(grid[np.nanargmax(run_checked(cfg, scan)["distance"])], abs=0.15)


def test_a_base_point_without_take_off_leaves_the_comparison_out_and_says_why(tmp_path):
    path = _config(tmp_path, "  keys: {touchdown.speed: {min: 8, max: 9.5}}\n  samples: 8\n")
    cfg, spec = lj.load_gsa(path, ["touchdown.speed=1"])  # the base jump does not take off
    with pytest.warns(UserWarning, match="the base point lies outside the range of touchdown.speed"):
        doc = lj.run_gsa(cfg, spec)
    assert doc["failed_jumps"] == 0 and "does not take off" in doc["local"]["distance"]["error"]
    doc["index"] = "ST"
    assert "No comparison with the local view: no sensitivities" in markdown(doc)


# --------------------------------------------------------------------------- the section


@pytest.mark.parametrize("section, message", [
    ("  keys: {touchdown.speed: {min: 8, max: 10}}\n  sample: 16\n", "did you mean 'samples'"),
    ("  samples: 16\n", "missing 'keys'"),
    ("  keys: {}\n", "non-empty mapping"),
    ("  keys: {touchdown.sped: {min: 8, max: 10}}\n", "did you mean 'touchdown.speed'"),
    ("  keys: {touchdown.speed: {min: 10, max: 8}}\n", "must be below max"),
    ("  keys: {touchdown.speed: {min: 8, max: 1000}}\n", "gsa.keys.touchdown.speed.max"),
    ("  keys: {touchdown.speed: {min: 8}}\n", "missing 'max'"),
    ("  keys: {touchdown.speed: [8, 10]}\n", "{min: LO, max: HI} or {factor: [LO, HI]}"),
    ("  keys: {touchdown.speed: {factor: [0.9]}}\n", "two numbers"),
    ("  keys: {touchdown.speed: {factor: [1.1, 0.9]}}\n", "LO < HI"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  samples: 100\n", "power of 2"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  samples: 2097152\n", "would need about"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  method: fast\n", "sobol, morris"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  method: morris\n  levels: 5\n", "even"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  method: morris\n  second_order: true\n",
     "Sobol only"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  levels: 4\n", "Morris only"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  outputs: [distance, height]\n", "must be one of"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  outputs: [distance, distance]\n", "twice"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  outputs: distance\n",
     "gsa.outputs = 'distance': must be a non-empty list of output names"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  confidence: 1.0\n", "gsa.confidence"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  failed: ignore\n", "drop, refuse"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  alpha_range: [50, 70]\n", "only with alpha_opt"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  outputs: [alpha_opt]\n  alpha_range: [70, 50]\n",
     "LO < HI"),
    ("  keys: {touchdown.angle_of_attack: {min: 50, max: 70}}\n  outputs: [alpha_opt]\n", "cannot also be"),
    ("  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n  outputs: [alpha_opt]\n  samples: 1048576\n",
     "batch jumps would need about"),
])
def test_a_bad_section_is_one_line_naming_what_is_wrong(tmp_path, section, message):
    with pytest.raises(ConfigError) as err:
        lj.load_gsa(_config(tmp_path, section))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_relative_range_is_taken_about_the_overridden_value(tmp_path):
    path = _config(tmp_path, "  keys: {touchdown.speed: {factor: [0.9, 1.1]}}\n")
    _, spec = lj.load_gsa(path, ["touchdown.speed=8"])
    assert (spec.factors[0].lo, spec.factors[0].hi) == pytest.approx((7.2, 8.8))
    assert spec.to_dict()["keys"] == {"touchdown.speed": {"factor": [0.9, 1.1]}}


# --------------------------------------------------------------------------- the command


def test_the_command_prints_json_and_writes_a_folder_that_loads_and_reruns(tmp_path, capsys):
    path = _config(tmp_path, (
        "  method: morris\n  keys:\n    muscle.max_stress: {factor: [1.0, 1.6]}\n"
        "    touchdown.angle_of_attack: {min: 55, max: 65}\n"
        "    spring_mass.stiffness: {factor: [0.5, 2]}\n  samples: 8\n  outputs: [distance, x_E]\n"))
    out = tmp_path / "report"
    assert main(["gsa", str(path), "--json", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    doc = json.loads(printed)  # exactly one JSON object
    assert doc["method"] == "morris" and doc["jumps"] == 8 * 4
    loaded = lj.load_gsa_report(out)
    assert loaded["indices"] == doc["indices"]
    assert loaded["indices"]["distance"]["mu_star"]["spring_mass.stiffness"] == 0
    assert "x_E" not in loaded["local"]  # no AD gradient of x_E: no comparison
    md = (out / "gsa.md").read_text()
    assert "## distance" in md and "the local view" in md and "No AD gradient" in md
    assert (out / "gsa.png").stat().st_size > 0
    assert main(["gsa", str(out / "config.yaml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["indices"] == doc["indices"]


def test_the_command_refuses_a_bad_section_and_says_when_there_is_no_analysis(tmp_path, capsys):
    bad = _config(tmp_path, "  keys: {touchdown.speed: {min: 8, max: 10}}\n  samples: 3\n")
    assert main(["gsa", str(bad)]) == 2
    assert "power of 2" in capsys.readouterr().err
    none = _config(tmp_path, "  keys: {touchdown.speed: {min: 0.5, max: 1.5}}\n  samples: 8\n", "n.yaml")
    assert main(["gsa", str(none)]) == 3
    assert "too few" in capsys.readouterr().err


# --------------------------------------------------------------------------- the docs page

ROOT = Path(__file__).parent.parent
PAGE = ROOT / "docs" / "global_sensitivity.md"


def test_the_page_shows_the_shipped_section_and_names_constants_that_exist():
    text = PAGE.read_text(encoding="utf-8")
    block = re.search(r"```yaml\n(gsa:.*?)```", text, re.S).group(1)
    shipped = yaml.safe_load((ROOT / "configs" / "global_sensitivity.yaml").read_text())
    assert yaml.safe_load(block) == {"gsa": shipped["gsa"]}
    for name in re.findall(r"`gsa\.([A-Z_]+)`", text):
        assert hasattr(gsa, name), name
    assert f"exit code {EXIT_NO_TAKEOFF}" in text


def test_what_the_page_says_of_the_shipped_config_is_the_run():
    cfg, spec = lj.load_gsa("global_sensitivity")
    doc = lj.run_gsa(cfg, spec)
    assert doc["failed_jumps"] == 0
    for out in ("distance", "takeoff_angle_deg"):
        rows = doc["local"][out]["rows"]
        for key, row in rows.items():
            if key.startswith("muscle."):
                assert row["verdict"] == "agrees", (out, key, row)
        r = doc["indices"][out]
        assert r["ST"]["spring_mass.stiffness"] == 0 and r["S1"]["spring_mass.stiffness"] == 0
    angle = doc["local"]["takeoff_angle_deg"]["rows"]["touchdown.angle_of_attack"]
    assert abs(angle["elasticity"]) < 0.05  # "nearly zero"
    assert "interactions" in angle["verdict"] and "more over the range" in angle["verdict"]
    ALPHA = "touchdown.angle_of_attack"
    take_off = doc["findings"]["takeoff_angle_deg"]
    assert take_off["status"] == "resolved" and take_off["interactions"] == [ALPHA]
    assert doc["indices"]["takeoff_angle_deg"]["ST_S1"][ALPHA] == pytest.approx(0.11, abs=0.005)
    assert take_off["rank"]["muscle.max_stress"] == take_off["rank"]["muscle.fibre_length_ratio"] == [1, 2]


def test_alpha_opt_at_the_range_end_and_a_base_point_outside_the_range_are_said(tmp_path):
    """Was: 11 of 80 alpha_opt values at the bracket's end were only in gsa.json, alpha_opt's unit
    was [-], and gradients taken outside a key's range were compared without a word."""
    path = _config(tmp_path, "  keys:\n    muscle.max_stress: {factor: [1.0, 1.6]}\n"
                             "    touchdown.speed: {min: 6, max: 7}\n"
                             "  samples: 8\n  outputs: [alpha_opt]\n  alpha_range: [40, 67.5]\n")
    cfg, spec = lj.load_gsa(path)
    assert not 6 <= cfg.get("touchdown.speed") <= 7
    with pytest.warns(UserWarning) as caught:
        doc = lj.run_gsa(cfg, spec)
    said = " ".join(str(w.message) for w in caught)
    assert f"alpha_opt of {doc['alpha_opt_at_edge']} of {doc['analysed_jumps']} analysed jumps" in said
    assert 0 < doc["alpha_opt_at_edge"] < doc["analysed_jumps"]  # the optimum is 65-70 deg here
    assert "the base point lies outside the range of touchdown.speed" in said
    text = markdown(doc)
    assert "## alpha_opt [deg]" in text and "lies at an end of alpha_range [40, 67.5] deg" in text
    assert "The base point lies outside the range of touchdown.speed" in text


def test_an_interaction_needs_the_interval_of_the_difference_above_the_margin():
    """Was: ST - S1 = 0.22 at 8 base samples was announced as an interaction."""
    spec = GsaSpec((Factor("a", 0, 1), Factor("b", 0, 1)), samples=64)
    wide = _indices({"a": 0.2, "b": 0.5}, {"a": 0.42, "b": 0.5}, half=0.05, diff_half=0.2)
    found = gsa.findings(spec, wide, 64)
    assert found["interactions"] == [] and found["unresolved_interactions"] == ["a"]
    assert "interactions" not in gsa._verdict(spec, "a", wide, 0.2, found)
    narrow = _indices({"a": 0.2, "b": 0.5}, {"a": 0.42, "b": 0.5}, half=0.05, diff_half=0.1)
    assert gsa.findings(spec, narrow, 64)["interactions"] == ["a"]


# --------------------------------------------------------------------------- intervals and findings

A_ISHIGAMI, B_ISHIGAMI = 7.0, 0.1
_V = 0.5 + A_ISHIGAMI ** 2 / 8 + B_ISHIGAMI * math.pi ** 4 / 5 + B_ISHIGAMI ** 2 * math.pi ** 8 / 18
_V1, _V2 = 0.5 * (1 + B_ISHIGAMI * math.pi ** 4 / 5) ** 2, A_ISHIGAMI ** 2 / 8
_V13 = B_ISHIGAMI ** 2 * math.pi ** 8 * (1 / 18 - 1 / 50)
ISHIGAMI_S1 = {"x1": _V1 / _V, "x2": _V2 / _V, "x3": 0.0}  # 0.3139, 0.4424, 0
ISHIGAMI_ST = {"x1": (_V1 + _V13) / _V, "x2": _V2 / _V, "x3": _V13 / _V}  # 0.5576, 0.4424, 0.2437


def _ishigami_y(X: np.ndarray) -> np.ndarray:
    return np.sin(X[:, 0]) + A_ISHIGAMI * np.sin(X[:, 1]) ** 2 + B_ISHIGAMI * X[:, 2] ** 4 * np.sin(X[:, 0])


def _ishigami(samples: int, seed: int, **kw) -> tuple[GsaSpec, dict]:
    spec = _spec(3, -math.pi, math.pi, samples=samples, seed=seed, **kw)
    X = gsa.sample(spec)
    return spec, gsa.analyze(spec, X, _ishigami_y(X))


def _additive(coefs, samples: int, seed: int) -> tuple[GsaSpec, dict, dict]:
    """y = sum c_i x_i on [0, 1]^k: S1 = ST = c_i^2 / sum c_j^2, no interactions."""
    spec = _spec(len(coefs), samples=samples, seed=seed)
    X = gsa.sample(spec)
    c = np.asarray(coefs, dtype=float)
    return spec, gsa.analyze(spec, X, X @ c), {f"x{i + 1}": v * v / (c @ c) for i, v in enumerate(c)}


def test_the_intervals_are_salibs_at_the_stated_level_and_the_difference_has_its_own():
    """S1, ST and their half-widths are SALib's (the same estimators and resamples); a level of 0.9
    scales every half-width by z(0.9) / z(0.95); ST - S1 has an interval of its own, narrower than
    the two added (the errors of S1 and ST are correlated), and Morris mu*, sigma and mu are SALib's."""
    from statistics import NormalDist

    from SALib.analyze import morris, sobol

    spec, r = _ishigami(256, 5)
    y = _ishigami_y(gsa.sample(spec))
    s = sobol.analyze(spec.problem(), y, calc_second_order=False, num_resamples=gsa.RESAMPLES, seed=5)
    for name in ("S1", "S1_conf", "ST", "ST_conf"):
        assert list(r[name].values()) == pytest.approx(list(s[name]), rel=1e-12), name
    for k in spec.keys:
        assert r["ST_S1"][k] == pytest.approx(r["ST"][k] - r["S1"][k])
        assert 0 < r["ST_S1_conf"][k] < r["S1_conf"][k] + r["ST_conf"][k]
    spec90 = GsaSpec(spec.factors, samples=256, seed=5, confidence=0.9)
    r90 = gsa.analyze(spec90, gsa.sample(spec90), y)
    z = NormalDist().inv_cdf(0.95) / NormalDist().inv_cdf(0.975)
    for name in ("S1_conf", "ST_conf", "ST_S1_conf"):
        assert list(r90[name].values()) == pytest.approx([z * v for v in r[name].values()]), name
    m = GsaSpec(spec.factors, method="morris", samples=16, seed=4)
    X = gsa.sample(m)
    y = _ishigami_y(X)
    rm, sm = gsa.analyze(m, X, y), morris.analyze(m.problem(), X, y, num_levels=m.levels)
    for name in ("mu", "mu_star", "sigma"):
        assert list(rm[name].values()) == pytest.approx(list(sm[name]), rel=1e-12), name
    assert all(v > 0 for k, v in rm["sigma_conf"].items() if k != "x2")  # x2's effects are all equal


def test_at_adequate_samples_the_ishigami_intervals_cover_the_truth_and_the_verdicts_are_right():
    spec, r = _ishigami(2048, 3)
    for k in spec.keys:
        assert _within(r["S1"][k], ISHIGAMI_S1[k], r["S1_conf"][k]), (k, r)
        assert _within(r["ST"][k], ISHIGAMI_ST[k], r["ST_conf"][k]), (k, r)
        assert _within(r["ST_S1"][k], ISHIGAMI_ST[k] - ISHIGAMI_S1[k], r["ST_S1_conf"][k]), (k, r)
    found = gsa.findings(spec, r, 2048)
    assert found["status"] == "resolved"
    assert found["interactions"] == ["x1", "x3"]  # x1 and x3 interact (0.24 each), x2 acts alone
    assert found["interaction_share"] == "interactions" and found["no_effect"] == []
    assert found["rank"] == {"x1": [1, 1], "x2": [2, 2], "x3": [3, 3]}  # ST 0.56, 0.44, 0.24
    for a, below in found["above"].items():
        assert all(ISHIGAMI_ST[a] > ISHIGAMI_ST[b] for b in below)


def test_at_adequate_samples_an_additive_function_has_no_interaction_and_its_inert_key_no_effect():
    spec, r, truth = _additive([1.0, 0.6, 0.3, 0.0], 4096, 2)  # the sum of S1 to +-0.04
    for k, t in truth.items():
        assert _within(r["S1"][k], t, r["S1_conf"][k]) and _within(r["ST"][k], t, r["ST_conf"][k]), (k, r)
    found = gsa.findings(spec, r, 4096)
    assert found["status"] == "resolved" and found["interactions"] == []
    assert found["interaction_share"] == "one by one" and found["no_effect"] == ["x4"]
    assert found["rank"] == {"x1": [1, 1], "x2": [2, 2], "x3": [3, 3], "x4": [4, 4]}


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(1, 2 ** 31 - 1), log_n=st.integers(3, 7), k=st.sampled_from([2, 4, 8]),
       coefs=st.lists(st.floats(0.05, 1.0), min_size=8, max_size=8))
def test_an_additive_function_never_gets_a_false_finding_whatever_the_seed(seed, log_n, k, coefs):
    """Was: at 8 base samples ST - S1 = 0.22 came out as an interaction, and another seed gave
    another. Below the sample count that findings need the status says so and nothing is found;
    from there on an additive function shows no interaction and no ranking against the truth."""
    n = 2 ** log_n
    spec, r, truth = _additive(coefs[:k], n, seed)
    found = gsa.findings(spec, r, n)
    assert found["interactions"] == [] and found["interaction_share"] != "interactions"
    assert found["no_effect"] == []  # every key has an effect (c >= 0.05)
    for a, below in found["above"].items():
        assert all(truth[a] > truth[b] for b in below), (a, below, truth)
    if n < gsa.reliable_samples("sobol", k):
        assert found["status"] == "too few samples" and found["why"].startswith(f"{n} base samples")
        assert all(v == [1, k] for v in found["rank"].values())


def test_at_few_samples_the_findings_are_withheld_and_say_why():
    spec, r = _ishigami(32, 3)
    found = gsa.findings(spec, r, 32)
    assert found["status"] == "too few samples" and found["needed"] == 64
    assert found["why"] == "32 base samples analysed; findings need 64 for 3 keys (raise gsa.samples)"
    assert found["interactions"] == found["no_effect"] == [] and found["rank"]["x3"] == [1, 3]
    assert gsa._verdict(spec, "x1", r, 0.0, found) == "no verdict (too few samples)"
    assert gsa.reliable_samples("sobol", 16) == 64 and gsa.reliable_samples("sobol", 17) == 128
    assert gsa.reliable_samples("morris", 30) == gsa.RELIABLE_SAMPLES["morris"]


def test_an_index_outside_0_1_beyond_its_interval_or_a_wide_interval_leaves_no_findings():
    spec = _spec(2, samples=64)
    outside = _indices({"x1": 1.2, "x2": 0.1}, {"x1": 1.2, "x2": 0.1}, half=0.05)
    found = gsa.findings(spec, outside, 64)
    assert found["status"] == "unreliable" and "S1 of x1 = 1.20 ± 0.05 lies outside [0, 1]" in found["why"]
    assert found["rank"] == {"x1": [1, 2], "x2": [1, 2]}
    assert gsa.findings(spec, _indices({"x1": 1.02, "x2": 0.0}, {"x1": 1.02, "x2": 0.0}, half=0.05),
                        64)["status"] == "resolved"  # outside, but within its interval
    wide = _indices({"x1": 0.6, "x2": 0.1}, {"x1": 0.6, "x2": 0.1}, half=0.3)
    found = gsa.findings(spec, wide, 64)
    assert found["status"] == "too wide to conclude" and "±0.30, above ±0.25" in found["why"]


def test_fewer_samples_than_the_floor_are_refused_in_one_line(tmp_path, capsys):
    path = _config(tmp_path, "  keys: {touchdown.speed: {min: 8, max: 10}}\n  samples: 4\n")
    with pytest.raises(ConfigError) as err:
        lj.load_gsa(path)
    assert str(err.value) == ("gsa.samples = 4: at least 8 base samples for Sobol' indices (fewer give "
                              "bootstrap intervals that say nothing)")
    assert main(["gsa", str(path)]) == 2
    assert "gsa.samples = 4: at least 8" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="GsaSpec: samples = 2: at least 4 trajectories"):
        _spec(2, method="morris", samples=2)
    _spec(2, method="morris", samples=4)


def test_the_report_shows_every_interval_and_states_only_supported_findings(tmp_path):
    """The markdown shows S1, ST, ST - S1 (and S2) with their intervals, the level and the resamples,
    and the findings paragraph; gsa.json holds the same."""
    spec, r = _ishigami(1024, 3)
    spec2, r2 = _ishigami(64, 3, second_order=True)
    doc = {"method": "sobol", "keys": dict.fromkeys(spec.keys, [-math.pi, math.pi]),
           "base": dict.fromkeys(spec.keys, 0),
           "samples": 1024, "jumps": spec.jumps, "failed_jumps": 0, "analysed_jumps": spec.jumps,
           "confidence": 0.9, "resamples": gsa.RESAMPLES, "outputs": ["y", "z"],
           "indices": {"y": r, "z": r2}, "findings": {"y": gsa.findings(spec, r, 1024),
                                                      "z": gsa.findings(spec2, r2, 64)},
           "local": {}, "time": {"jumps": 0.0, "local": 0.0}}
    text = markdown(doc)
    assert "Intervals: 90 % (bootstrap, 100 resamples of the base samples" in text
    for k in spec.keys:
        for name in ("S1", "ST", "ST_S1"):
            assert f"{_f(r[name][k])} ± {_f(r[name + '_conf'][k])}" in text, (k, name)
    assert "Acts through interactions (the interval of ST - S1 above 0.05): x1, x3." in text
    assert "| x1 x x3 | " in text and f"± {r2['S2_conf']['x1 x x3']:.3f} |" in text
    assert "**No findings: too wide to conclude**" in text  # Ishigami at 64: half-widths about 0.3
