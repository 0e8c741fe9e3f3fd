"""Every input bounded and checked where it is read: solver settings that could never finish,
sizes without a limit, unreadable or hostile config files, the extra sections, the public
dataclasses and control profiles. Each case is refused at once with a one-line ConfigError."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from longjump_ocp import studies
from longjump_ocp.config import (
    KEY_BOUNDS,
    PARAM_KEYS,
    Body,
    Config,
    ConfigError,
    Muscle,
    Touchdown,
    bounds,
    check_controls,
    load_config,
    short,
)
from longjump_ocp.ocp import load_problem, parse_problem
from longjump_ocp.paper.fig7 import load_fig7
from longjump_ocp.sensitivity_report import load_sensitivity
from longjump_ocp.simulate import simulate
from longjump_ocp.studies import Axis, Change, Study, load_study, parse_study
from longjump_ocp.studies.gsa import load_gsa

CONFIGS = Path(__file__).parents[1] / "configs"
ALPHA = "touchdown.angle_of_attack"
DECISION = {"decision": {ALPHA: {"min": 40, "max": 89, "guess": 62}}}


def _one_line(exc_info, *words) -> str:
    message = str(exc_info.value)
    assert "\n" not in message and "\r" not in message, message
    assert len(message) < 600, message[:300]
    for w in words:
        assert w in message, message
    return message


def _write(tmp_path, text: str | bytes, name="cfg.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


# --------------------------------------------------------------------------- settings that hang

@pytest.mark.parametrize("item, key", [
    ("simulation.event_tol=1e-30", "simulation.event_tol"),  # below the float spacing of t: loops
    ("simulation.output_step=1e-300", "simulation.output_step"),
    ("batch.step=1e-300", "batch.step"),
    ("simulation.t_max=1e6", "simulation.t_max"),
    ("simulation.rtol=1e-300", "simulation.rtol"),
])
def test_solver_settings_that_could_not_finish_are_refused(item, key):
    with pytest.raises(ConfigError) as info:
        load_config(None, [item])
    _one_line(info, key, "must be in [")


def test_the_stored_time_series_is_bounded_by_the_ranges_alone():
    from longjump_ocp.config import MAX_OUTPUT_POINTS

    assert bounds("simulation.t_max").hi / bounds("simulation.output_step").lo <= MAX_OUTPUT_POINTS


@pytest.mark.parametrize("key, value", [("body.mass", 1e-300), ("body.mass", 1e300),
                                        ("muscle.max_stress", 1e300), ("elastic.modulus", 1e-300),
                                        ("touchdown.speed", 1e300), ("touchdown.vertical_speed", -1e300)])
def test_absurd_model_values_are_refused(key, value):
    with pytest.raises(ConfigError) as info:
        Config().replace(**{key: value})
    _one_line(info, key)


# --------------------------------------------------------------------------- sizes

def test_a_study_axis_of_ten_million_values_is_refused_at_once(monkeypatch):
    def no_values(*args, **kwargs):
        raise AssertionError("the axis values were allocated before the size was checked")

    monkeypatch.setattr(studies.design.np, "linspace", no_values)
    with pytest.raises(ConfigError) as info:
        parse_study({"x": {"key": ALPHA, "start": 50, "stop": 60, "num": 10**7}})
    _one_line(info, "study.x.num", "GB", "min", "at most")


def test_two_axes_whose_product_is_too_large_are_refused():
    with pytest.raises(ConfigError) as info:
        parse_study({"x": {"key": ALPHA, "start": 50, "stop": 60, "num": 10**5},
                     "y": {"key": "touchdown.speed", "start": 3, "stop": 12, "num": 10**5}})
    _one_line(info, "10000000000 jumps", "GB", "at most")


def test_a_study_at_a_tiny_batch_step_is_limited_by_its_run_time(tmp_path):
    path = _write(tmp_path, "study:\n  x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 1000}\n"
                            "  y: {key: touchdown.speed, start: 3, stop: 12, num: 100}\n")
    assert load_study(path)[1].jumps == 10**5  # allowed at the default step
    with pytest.raises(ConfigError) as info:
        load_study(path, ["batch.step=1e-5"])
    _one_line(info, "100000 jumps at batch.step = 1e-05 s", "min", "at most 2000 jumps")


def test_a_yaml_exponent_as_num_is_read_and_refused_with_the_estimate(tmp_path):
    path = _write(tmp_path, "study:\n  x: {key: touchdown.angle_of_attack, start: 50, stop: 60, num: 1e7}\n")
    with pytest.raises(ConfigError) as info:
        load_study(path)
    _one_line(info, "study.x.num = 10000000", "GB")


@pytest.mark.parametrize("entry, value, words", [
    ("intervals", 10**7, ["optimize.intervals", "GB", "at most 400"]),
    ("sweep_guess", 10**8, ["optimize.sweep_guess", "GB", "at most"]),
    ("degree", 99, ["optimize.degree", "at most 9"]),
    ("degree", 0, ["optimize.degree", ">= 1"]),
])
def test_optimize_sizes_are_limited(entry, value, words):
    with pytest.raises(ConfigError) as info:
        parse_problem({**DECISION, entry: value}, Config())
    _one_line(info, *words)


def test_sweep_guess_over_several_decisions_is_limited_by_the_grid_size():
    section = {"decision": {ALPHA: {"min": 40, "max": 89}, "muscle.area_ratio": {"min": 20, "max": 500},
                            "muscle.fibre_length_ratio": {"min": 0.05, "max": 0.5}}, "sweep_guess": 1000}
    with pytest.raises(ConfigError) as info:
        parse_problem(section, Config())
    _one_line(info, "optimize.sweep_guess = 1000", "1000000000 jumps", "at most")


def test_long_multistart_and_continuation_lists_are_refused():
    with pytest.raises(ConfigError) as info:
        parse_problem({**DECISION, "multistart": [{ALPHA: 60}] * 1000}, Config())
    _one_line(info, "optimize.multistart", "at most")
    with pytest.raises(ConfigError) as info:
        parse_problem({**DECISION, "continuation": {"key": "touchdown.speed", "values": [9.0] * 10**4}},
                      Config())
    _one_line(info, "optimize.continuation.values", "at most")


# --------------------------------------------------------------------------- config files

def test_a_config_that_is_not_utf8_is_one_line(tmp_path):
    path = _write(tmp_path, b"muscle:\n  mass: 4\xff\xfe\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    _one_line(info, str(path), "UTF-8")


def test_an_unreadable_config_is_one_line(tmp_path, monkeypatch):
    path = _write(tmp_path, "muscle:\n  mass: 4\n")

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied")

    # (chmod 000 does not stop root, which runs these tests in containers)
    monkeypatch.setattr(Path, "read_text", refuse)
    monkeypatch.setattr(Path, "read_bytes", refuse)
    for load in (load_config, load_study):
        with pytest.raises(ConfigError) as info:
            load(path)
        _one_line(info, str(path), "Permission denied")


def test_a_folder_given_as_config_says_folder(tmp_path):
    (tmp_path / "d.yaml").mkdir()
    for load in (load_config, load_study, load_sensitivity):
        with pytest.raises(ConfigError) as info:
            load(tmp_path / "d.yaml")
        _one_line(info, str(tmp_path / "d.yaml"), "is a folder, not a file")


def test_thousands_of_nested_brackets_are_one_line(tmp_path):
    path = _write(tmp_path, "muscle: {mass: " + "[" * 5000 + "]" * 5000 + "}\n")
    for load in (load_config, load_study):
        with pytest.raises(ConfigError) as info:
            load(path)
        _one_line(info, str(path), "nested")


def test_deep_nesting_in_a_set_value_is_one_line():
    with pytest.raises(ConfigError) as info:
        load_config(None, ["muscle.mass=" + "[" * 5000 + "]" * 5000])
    _one_line(info, "muscle.mass")


def test_duplicate_keys_are_refused_with_the_key_and_line(tmp_path):
    path = _write(tmp_path, "muscle:\n  mass: 4\n  area_ratio: 50\n  mass: 5\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    _one_line(info, str(path), "duplicate key 'mass'", "line 4")
    path = _write(tmp_path, "study:\n  kind: grid\nstudy:\n  kind: one_at_a_time\n", "s.yaml")
    with pytest.raises(ConfigError) as info:
        load_study(path)
    _one_line(info, "duplicate key 'study'", "line 3")


BILLION_LAUGHS = """a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
muscle: {mass: *f}
"""


def test_an_alias_bomb_is_refused_in_one_short_line(tmp_path):
    path = _write(tmp_path, BILLION_LAUGHS)
    for load in (load_config, load_study):
        with pytest.raises(ConfigError) as info:
            load(path)
        _one_line(info, str(path), "alias", "line 2")


def test_a_huge_value_is_echoed_in_short_form(tmp_path):
    path = _write(tmp_path, "muscle:\n  mass: [" + ", ".join(["1"] * 20000) + "]\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = _one_line(info, "muscle.mass = [1, 1, 1", "must be a number")
    assert len(message) < 300


@pytest.mark.parametrize("value", ["x" * 10**5, list(range(10**5)), {f"k{i}": i for i in range(10**4)}])
def test_short_cuts_every_value_to_a_short_line(value):
    text = short(value)
    assert len(text) <= 80 and "\n" not in text


def test_every_shipped_config_is_valid():
    for path in sorted(CONFIGS.glob("*.yaml")):
        text = path.read_text()
        if "study:" in text:
            load_study(path)
        if "sensitivity:" in text:
            load_sensitivity(path)
        elif "fig7:" in text:
            load_fig7(path)
        elif "optimize:" in text:
            load_problem(path)
        if "gsa:" in text:
            load_gsa(path)
        if not any(s in text for s in ("study:", "optimize:", "sensitivity:", "fig7:", "gsa:")):
            load_config(path)


# --------------------------------------------------------------------------- extra sections

@pytest.mark.parametrize("entry, value", [
    ("controls", [1]), ("multistart", 5), ("grading", -5), ("max_tendon_strain", -1), ("tol", -1),
    ("verify_tolerance", -1), ("trust_region", 2), ("max_iter", 0), ("min_knee_angle", 200),
    ("refine_check", "yes"), ("ending", 3),
])
def test_every_optimize_entry_is_checked(entry, value):
    with pytest.raises(ConfigError) as info:
        parse_problem({**DECISION, entry: value}, Config())
    _one_line(info, f"optimize.{entry}")


@pytest.mark.parametrize("section, words", [
    ({**DECISION, "intervalls": 40}, ["optimize.intervalls", "did you mean 'intervals'"]),
    ({"decision": {ALPHA: {"min": 40, "max": 89, "gues": 62}}},
     [f"optimize.decision.{ALPHA}.gues", "did you mean 'guess'"]),
    ({**DECISION, "continuation": {"key": "touchdown.speed", "valeus": [9]}},
     ["optimize.continuation.valeus", "did you mean 'values'"]),
    ({**DECISION, "multistart": [{"touchdown.angle_of_atack": 60}]},
     ["optimize.multistart[0].touchdown.angle_of_atack", f"did you mean '{ALPHA}'"]),
    ({**DECISION, "multistart": [{ALPHA: 95}]}, ["optimize.multistart[0]", "95"]),
    ({"decision": {"touchdown.angle_of_atack": {"min": 40, "max": 89}}}, [f"did you mean '{ALPHA}'"]),
])
def test_unknown_nested_optimize_entries_suggest_the_near_one(section, words):
    with pytest.raises(ConfigError) as info:
        parse_problem(section, Config())
    _one_line(info, *words)


@pytest.mark.parametrize("section, words", [
    ({"kind": "one_at_a_time", "changes": [{"key": "muscle.mass", "factor": 2, "fatcor": 3}]},
     ["study.changes[0].fatcor", "did you mean 'factor'"]),
    ({"kind": "one_at_a_time", "changes": [{"key": "muscle.mass", "factor": -2}]},
     ["study.changes[0].factor = -2"]),
    ({"kind": "one_at_a_time", "changes": [{"key": "muscle.mass", "value": -2}]},
     ["study.changes[0].value", "muscle.mass = -2"]),
    ({"x": {"key": ALPHA, "vaules": [60]}}, ["study.x.vaules", "did you mean 'values'"]),
    ({"x": {"key": ALPHA, "start": 50, "stop": 95, "num": 3}}, ["study.x.stop", f"{ALPHA} = 95"]),
    ({"x": {"key": ALPHA, "start": 50, "stop": 60, "num": 2.5}}, ["study.x.num = 2.5", "integer"]),
    ({"knd": "grid"}, ["study.knd", "did you mean 'kind'"]),
])
def test_unknown_or_bad_study_entries_are_one_line(section, words):
    with pytest.raises(ConfigError) as info:
        parse_study(section)
    _one_line(info, *words)


def test_sensitivity_and_fig7_sections_are_checked(tmp_path):
    path = _write(tmp_path, "sensitivity:\n  at: fixed_technique\n  quantiy: distance\n")
    with pytest.raises(ConfigError) as info:
        load_sensitivity(path)
    _one_line(info, "sensitivity.quantiy", "did you mean 'quantity'")
    original = (CONFIGS / "fig7.yaml").read_text()
    text = original.replace("alpha_range: [50, 89]}", "alpha_range: [50, 95]}", 1)
    path = _write(tmp_path, text, "f.yaml")
    with pytest.raises(ConfigError) as info:
        load_fig7(path)
    _one_line(info, "fig7.variants.muscle.alpha_range[1]", f"{ALPHA} = 95")
    path = _write(tmp_path, original.replace("muscle.force_length: true", "muscle.force_lenght: true"),
                  "g.yaml")
    with pytest.raises(ConfigError) as info:
        load_fig7(path)
    _one_line(info, "muscle.force_lenght", "did you mean 'muscle.force_length'")


def test_study_to_dict_reads_back_through_the_parser():
    for name in ("fig5", "fig6b_area_ratio", "one_at_a_time", "knee_angle"):
        _, study = load_study(CONFIGS / f"{name}.yaml")
        assert parse_study(study.to_dict()) == study


def test_study_dataclasses_check_themselves():
    with pytest.raises(ConfigError, match=f"{ALPHA} = 95"):
        Axis(ALPHA, (60.0, 95.0))
    with pytest.raises(ConfigError, match="numeric model key"):
        Axis("muscle.force_length", (1.0,))
    with pytest.raises(ConfigError, match="exactly one"):
        Change("muscle.mass", factor=2.0, value=3.0)
    with pytest.raises(ConfigError, match="study.kind"):
        Study("contour", Axis(ALPHA, (60.0,)))
    assert Axis(ALPHA, (np.float32(60.0), np.int64(70))).values == (60.0, 70.0)


# --------------------------------------------------------------------------- the public dataclasses

def test_sections_validate_on_construction():
    with pytest.raises(ConfigError) as info:
        Touchdown(speed=-5.0)
    _one_line(info, "touchdown.speed = -5", "must be in [")
    with pytest.raises(ConfigError) as info:
        Muscle(force_length=1)
    _one_line(info, "muscle.force_length = 1", "true or false")


def test_config_checks_its_model_and_section_types():
    with pytest.raises(ConfigError) as info:
        Config(model="x")
    _one_line(info, "model = 'x'", "two_segment")
    with pytest.raises(ConfigError) as info:
        Config(touchdown=Body())
    _one_line(info, "Config(touchdown=...) = Body(", "must be a Touchdown")
    with pytest.raises(ConfigError) as info:
        Config(body={"mass": 80})
    _one_line(info, "Config(body=...) = {'mass': 80}", "must be a Body")


@pytest.mark.parametrize("value", [np.int64(50), np.int32(50), np.float32(50.0), np.float64(50.0),
                                   np.array(50.0), np.array(50)])
def test_numpy_numbers_are_numbers(value):
    assert Config().replace(**{"muscle.area_ratio": value}).muscle.area_ratio == 50.0
    assert type(Muscle(area_ratio=value).area_ratio) is float
    assert load_config(None, {"muscle.area_ratio": value}).muscle.area_ratio == 50.0


@pytest.mark.parametrize("value", [True, np.bool_(True), np.array([50.0]), "fifty", None])
def test_booleans_and_non_scalars_are_not_numbers(value):
    with pytest.raises(ConfigError) as info:
        Muscle(area_ratio=value)
    _one_line(info, "muscle.area_ratio", "must be a number")


# --------------------------------------------------------------------------- bounds of every key

def test_every_numeric_key_has_finite_bounds_holding_its_default():
    numeric = [k for k in (*PARAM_KEYS, "simulation.t_max", "simulation.event_tol", "batch.step")]
    assert set(numeric) <= set(KEY_BOUNDS)
    for key, b in KEY_BOUNDS.items():
        assert math.isfinite(b.lo) and math.isfinite(b.hi) and b.lo < b.hi, key
        assert b.contains(Config().get(key)), key
        assert bounds(key) == b
    with pytest.raises(ConfigError, match="did you mean"):
        bounds("muscle.mas")


@settings(max_examples=200, deadline=None)
@given(key=st.sampled_from(sorted(KEY_BOUNDS)), u=st.floats(0, 1))
def test_every_value_in_a_keys_range_is_accepted(key, u):
    lo, hi = bounds(key).closed()
    value = min(max(lo + u * (hi - lo), lo), hi)
    changes = {key: value}
    if key == "simulation.min_knee_angle":  # the combined rule: phi0 above the collapse floor
        changes["touchdown.knee_angle"] = bounds("touchdown.knee_angle").closed()[1]
        if value >= changes["touchdown.knee_angle"]:
            return
    if key == "touchdown.knee_angle" and value <= Config().simulation.min_knee_angle:
        changes["simulation.min_knee_angle"] = 0.0
    assert Config().replace(**changes).get(key) == value


@settings(max_examples=200, deadline=None)
@given(key=st.sampled_from(sorted(KEY_BOUNDS)), below=st.booleans(),
       gap=st.floats(1e-9, 1e300, allow_nan=False))
def test_every_value_outside_a_keys_range_is_refused(key, below, gap):
    b = bounds(key)
    value = b.lo - gap * max(1.0, abs(b.lo)) if below else b.hi + gap * max(1.0, abs(b.hi))
    if not math.isfinite(value) or b.contains(value):
        return
    with pytest.raises(ConfigError) as info:
        Config().replace(**{key: value})
    _one_line(info, key)


def test_open_ends_are_refused_and_closed_ends_accepted():
    for key, b in KEY_BOUNDS.items():
        for end, is_open in ((b.lo, b.lo_open), (b.hi, b.hi_open)):
            changes = {key: end}
            if key == "touchdown.knee_angle":  # the combined rule: phi0 above the collapse floor
                changes["simulation.min_knee_angle"] = 0.0
            if key == "simulation.min_knee_angle":
                changes["touchdown.knee_angle"] = bounds("touchdown.knee_angle").closed()[1]
                if end >= changes["touchdown.knee_angle"]:
                    continue
            if is_open:
                with pytest.raises(ConfigError, match=key):
                    Config().replace(**changes)
            else:
                assert Config().replace(**changes).get(key) == end


# --------------------------------------------------------------------------- control profiles

DYNAMIC = load_config(None, {"activation.dynamics": True})  # the excitation acts over the contact


@pytest.mark.parametrize("controls, words", [
    ({"body.mass": ([0.0, 0.1], [-80.0])}, ["controls['body.mass'] values", "body.mass = -80"]),
    ({"activation.excitation": ([0.0, 0.1], [1.0, 2.0])}, ["activation.excitation = 2"]),
    ({"activation.excitation": ([0.1, 0.2], [1.0])}, ["knots", "from 0"]),
    ({"activation.excitation": ([0.0, 0.2, 0.1], [1.0, 1.0])}, ["knots", "strictly"]),
    ({"activation.excitation": ([0.0, float("nan")], [1.0])}, ["knots", "finite"]),
    ({"activation.excitation": ([[0.0, 0.1]], [1.0])}, ["knots", "1-D"]),
    ({"activation.excitation": ([0.0, 0.1, 0.2], [1.0, 1.0, 1.0, 1.0])},
     ["4 values for 3 knots", "one per knot (3) or one per interval (2)"]),
    ({"activation.dynamics": ([0.0, 0.1], [1.0])}, ["numeric model key"]),
    ({"activation.excitaton": ([0.0, 0.1], [1.0])}, ["did you mean 'activation.excitation'"]),
    ({"activation.excitation": [0.0, 0.1, 0.2]}, ["pair (knots, values)"]),
])
def test_bad_control_profiles_are_refused(controls, words):
    with pytest.raises(ConfigError) as info:
        check_controls(DYNAMIC, controls)
    _one_line(info, *words)


def test_simulate_refuses_bad_controls_before_integrating():
    with pytest.raises(ConfigError) as info:
        simulate(Config(), {"body.mass": ([0.0, 0.1], [-80.0])})
    _one_line(info, "body.mass = -80")
    with pytest.raises(ConfigError) as info:
        simulate(DYNAMIC, {"activation.excitation": ([0.0, 0.1], [2.0, 2.0])})
    _one_line(info, "activation.excitation = 2")


def test_good_control_profiles_pass():
    check_controls(DYNAMIC, {"activation.excitation": (np.array([0.0, 0.05, 0.1]), np.array([1.0, 0.5]))})
    check_controls(DYNAMIC, {"activation.excitation": ([0.0, 0.05, 0.1], [1.0, 0.5, 0.5])})
    check_controls(DYNAMIC, None)


def test_a_value_just_outside_its_range_is_shown_in_full():
    with pytest.raises(ConfigError) as info:
        check_controls(DYNAMIC, {"activation.excitation": ([0.0, 0.1], [1.0000000020363702])})
    _one_line(info, "activation.excitation = 1.0000000020363702")


@pytest.mark.parametrize("name", ["optimal_technique", "optimal_design", "optimal_excitation",
                                  "optimal_speed_continuation", "technique_and_knee"])
def test_problem_to_dict_reads_back_through_the_parser(name):
    cfg, problem = load_problem(CONFIGS / f"{name}.yaml")
    assert parse_problem(problem.to_dict(), cfg) == problem


def test_problem_dataclass_checks_itself():
    from longjump_ocp.ocp import Decision, Problem, Settings

    d = (Decision(ALPHA, 40.0, 89.0, 62.0),)
    assert Problem(d, settings=Settings(intervals=np.int64(40))).settings.intervals == 40
    for bad in ({"degree": 99}, {"tol": -1.0}, {"grading": -5.0}, {"refine_check": 1}, {"intervals": 10**7},
                {"trust_region_rounds": 0}):
        with pytest.raises(ConfigError) as info:
            Settings(**bad)
        _one_line(info, f"optimize.{next(iter(bad))}")
    for bad in ({"ending": "landing"}, {"max_tendon_strain": -1.0}):
        with pytest.raises(ConfigError) as info:
            Problem(d, **bad)
        _one_line(info, f"optimize.{next(iter(bad))}")
    with pytest.raises(ConfigError) as info:
        Problem((Decision(ALPHA, 89.0, 40.0, 62.0),))
    _one_line(info, "min < max")


# --------------------------------------------------------------------------- fuzzing the readers

_JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=12), children,
                                                                       max_size=4),
    max_leaves=20)
_SECTION_NAMES = st.sampled_from(["model", "body", "muscle", "touchdown", "simulation", "batch", "x"])


@settings(max_examples=150, deadline=None)
@given(data=st.dictionaries(_SECTION_NAMES, _JSONISH | st.dictionaries(
    st.sampled_from(["mass", "speed", "step", "event_tol", "area_ratio", "exact", "y"]), _JSONISH,
    max_size=3), max_size=4))
def test_any_data_gives_a_config_or_a_one_line_config_error(data):
    from longjump_ocp.config import from_dict

    try:
        from_dict(data)
    except ConfigError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 600


_AXIS = st.fixed_dictionaries(
    {"key": st.sampled_from([ALPHA, "muscle.mass", "x"])},
    optional={"start": _JSONISH, "stop": _JSONISH, "num": _JSONISH, "values": _JSONISH,
              "factor": _JSONISH, "value": _JSONISH})


@settings(max_examples=150, deadline=None)
@given(data=_JSONISH | st.dictionaries(st.sampled_from(["kind", "x", "y", "changes", "z"]),
                                       _JSONISH | _AXIS | st.lists(_AXIS, max_size=2), max_size=3))
def test_any_study_section_gives_a_study_or_a_one_line_config_error(data):
    try:
        parse_study(data)
    except ConfigError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 600


@settings(max_examples=150, deadline=None)
@given(extra=st.dictionaries(st.sampled_from(["intervals", "degree", "multistart", "controls", "continuation",
                                              "ending", "tol", "sweep_guess", "min_knee_angle", "bogus"]),
                             _JSONISH, max_size=3))
@example(extra={"intervals": 2.234634654990433e156})  # was: OverflowError in the cost estimate
def test_any_optimize_section_gives_a_problem_or_a_one_line_config_error(extra):
    try:
        parse_problem({**DECISION, **extra}, Config())
    except ConfigError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 600


@settings(max_examples=100, deadline=None)
@given(text=st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_any_file_text_gives_a_config_or_a_one_line_config_error(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "c.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    try:
        load_config(path)
    except ConfigError as exc:
        assert "\n" not in str(exc)


# ----------------------------------------------------------------- found by a fresh-eyes trial

def test_an_integer_beyond_pythons_conversion_limit_is_one_line(tmp_path):
    digits = "9" + "0" * 4400  # int(str) refuses more than 4300 digits
    path = _write(tmp_path, f"touchdown:\n  speed: {digits}\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    _one_line(info, str(path), "cannot be read")
    with pytest.raises(ConfigError) as info:
        load_config(None, [f"touchdown.speed={digits}"])
    _one_line(info, "touchdown.speed")


def test_one_key_on_both_axes_is_refused():
    with pytest.raises(ConfigError) as info:
        parse_study({"kind": "grid", "x": {"key": "touchdown.angle_of_attack", "values": [50, 60]},
                     "y": {"key": "touchdown.angle_of_attack", "values": [60]}})
    _one_line(info, "study.y.key", "must differ")


@pytest.mark.parametrize("key, dynamics", [("touchdown.speed", True), ("touchdown.angle_of_attack", False),
                                           ("activation.preactivation", True),
                                           ("activation.excitation", False)])
def test_a_control_that_could_have_no_effect_is_refused(key, dynamics):
    cfg = load_config(None, {"activation.dynamics": dynamics})
    value = float(cfg.get(key))
    with pytest.raises(ConfigError) as info:
        simulate(cfg, controls={key: ([0.0, 0.05], [value])})
    _one_line(info, key)
    problem = {"decision": {"touchdown.angle_of_attack": {"min": 55, "max": 70}},
               "controls": {key: {"min": value, "max": value + 0.5 * abs(value) + 0.1}}}
    if key != "touchdown.angle_of_attack":
        with pytest.raises(ConfigError) as info:
            parse_problem(problem, cfg)
        _one_line(info, "optimize.controls")


def test_a_control_that_varies_during_the_contact_changes_the_jump():
    # the one control the refusal above must not catch: with dynamics, the excitation acts
    cfg = load_config(None, {"activation.dynamics": True})
    plain = simulate(cfg).summary["distance"]
    weak = simulate(cfg, controls={"activation.excitation": ([0.0, 0.02], [1.0, 0.3])}).summary["distance"]
    assert weak < plain - 0.01


def test_simulate_of_something_that_is_not_a_config_names_the_argument():
    with pytest.raises(ConfigError) as info:
        simulate({"touchdown": {"speed": 9.0}})
    _one_line(info, "simulate: cfg = {'touchdown': {'speed': 9.0}}", "must be a Config")
