"""Tests of longjump_ocp.config: defaults, YAML round trips, overrides and the one-line errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from longjump_ocp.config import PARAM_KEYS, Config, ConfigError, load_config

# The "Config keys" table of MODEL.md (the model sections): key -> default.
SPEC_DEFAULTS = {
    "model": "two_segment",
    "body.mass": 80, "body.segment_length": 0.6, "body.gravity": 9.81,
    "muscle.moment_arm": 0.04,
    "muscle.mass": 4.0, "muscle.length": 0.5, "muscle.density": 1100,
    "muscle.max_stress": 3.0e5,
    "muscle.area_ratio": 100, "muscle.fibre_length_ratio": 0.16,
    "muscle.max_strain_rate": 14, "muscle.hill_constant": 5,
    "muscle.eccentric_enhancement": 1.8,
    "muscle.pe_area_fraction": 0.01, "muscle.pe_slack_length": 1.4,
    "muscle.tendon_compliance": 1.0,
    "muscle.force_length": False, "muscle.optimal_length_ratio": 1.4, "muscle.force_length_width": 0.4,
    "elastic.exponent": 1.75, "elastic.modulus": 1.5e9,
    "elastic.tendon_critical_strain": 0.035, "elastic.pe_critical_strain": 0.1,
    "spring_mass.stiffness": 16000,
    "touchdown.speed": 9.0, "touchdown.vertical_speed": -0.4,
    "touchdown.angle_of_attack": 60, "touchdown.knee_angle": 170,
}
SPEC_NUMERIC_KEYS = [k for k, v in SPEC_DEFAULTS.items() if not isinstance(v, (bool, str))]


def _write(tmp_path, text, name="cfg.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(*args) -> str:
    """The message of the ConfigError raised by ``load_config(*args)``; it must be one line."""
    with pytest.raises(ConfigError) as info:
        load_config(*args)
    message = str(info.value)
    assert "\n" not in message and "\r" not in message, message
    return message


# --------------------------------------------------------------------------- defaults

@pytest.mark.parametrize("key", list(SPEC_DEFAULTS))
def test_default_matches_model_md_table(key):
    assert Config().get(key) == SPEC_DEFAULTS[key]


def test_load_config_without_file_gives_the_defaults():
    assert load_config() == Config()


def test_derived_geometry_matches_a8_a9_by_hand():
    m_mtc, rho, l_mtc, r_a, r_l = 4.0, 1100.0, 0.5, 100.0, 0.16
    a_t = m_mtc / (rho * l_mtc) / (r_l * (r_a - 1) + 1)
    f_max = 3.0e5 * 0.99 * r_a * a_t
    geo = Config().geometry
    assert geo.A_t == pytest.approx(a_t, rel=1e-12)
    assert geo.F_max == pytest.approx(f_max, rel=1e-12)
    assert geo.l_f == pytest.approx(r_l * l_mtc, rel=1e-12)
    assert geo.v_max == pytest.approx(14.0 * r_l * l_mtc, rel=1e-12)
    # The rounded values MODEL.md prints.
    assert round(geo.A_t * 1e4, 2) == 4.32
    assert round(geo.F_max * 1e-3, 2) == 12.83
    assert round(geo.l_f, 2) == 0.08
    assert round(geo.v_max, 2) == 1.12


def test_fig2_config_file_is_the_defaults():
    assert load_config(Path(__file__).parents[1] / "configs" / "fig2.yaml") == Config()


# --------------------------------------------------------------------------- YAML round trip

def test_save_then_load_round_trips_the_defaults(tmp_path):
    cfg = Config()
    cfg.save(tmp_path / "c.yaml")
    back = load_config(tmp_path / "c.yaml")
    assert back == cfg
    assert back.to_dict() == cfg.to_dict()


def test_save_then_load_round_trips_changed_keys(tmp_path):
    cfg = Config().replace(**{
        "model": "spring_mass", "muscle.area_ratio": 50, "muscle.force_length": True,
        "smoothing.exact": True, "simulation.rtol": 1e-7, "elastic.modulus": 1.2e9,
        "touchdown.vertical_speed": 0.1 + 0.2,  # not a short decimal: needs an exact float round trip
    })
    cfg.save(tmp_path / "c.yaml")
    back = load_config(tmp_path / "c.yaml")
    assert back == cfg
    assert back.to_dict() == cfg.to_dict()
    assert back.touchdown.vertical_speed == 0.1 + 0.2


def test_partial_yaml_takes_defaults_for_the_rest(tmp_path):
    path = _write(tmp_path, "muscle:\n  area_ratio: 50\ntouchdown:\n  angle_of_attack: 65\n")
    cfg = load_config(path)
    assert cfg.muscle.area_ratio == 50
    assert cfg.touchdown.angle_of_attack == 65
    expected = Config().replace(**{"muscle.area_ratio": 50, "touchdown.angle_of_attack": 65})
    assert cfg == expected


@pytest.mark.parametrize("text", ["", "muscle:\n", "{}\n"])
def test_empty_file_or_section_gives_defaults(tmp_path, text):
    assert load_config(_write(tmp_path, text)) == Config()


def test_set_overrides_apply_on_top_of_the_file(tmp_path):
    path = _write(tmp_path, "muscle:\n  area_ratio: 80\n  mass: 5.0\n")
    cfg = load_config(path, ["muscle.area_ratio=50", "smoothing.exact=true", "model=two_segment"])
    assert cfg.muscle.area_ratio == 50  # the override wins over the file
    assert cfg.muscle.mass == 5.0  # the rest of the file stays
    assert cfg.smoothing.exact is True
    assert cfg.model == "two_segment"


def test_dict_overrides_apply_like_set_strings(tmp_path):
    path = _write(tmp_path, "muscle:\n  area_ratio: 80\n")
    assert load_config(path, {"muscle.area_ratio": 50.0}) == load_config(path, ["muscle.area_ratio=50"])


def test_exponent_notation_in_yaml_is_a_number(tmp_path):
    path = _write(tmp_path, "muscle:\n  max_stress: 3.0e5\n  area_ratio: 1e2\n")
    cfg = load_config(path)
    assert cfg.muscle.max_stress == 3.0e5
    assert cfg.muscle.area_ratio == 100.0
    assert isinstance(cfg.muscle.max_stress, float)


def test_exponent_notation_in_set_is_a_number():
    assert load_config(None, ["muscle.max_stress=2.5e5"]).muscle.max_stress == 2.5e5


# --------------------------------------------------------------------------- bad input: one-line errors

@pytest.mark.parametrize("yaml_text, key, value, allowed", [
    ("body:\n  mass: 0\n", "body.mass", "0", "[0.01, 10000]"),
    ("body:\n  mass: -80\n", "body.mass", "-80", "[0.01, 10000]"),
    ("body:\n  mass: 1e-300\n", "body.mass", "1e-300", "[0.01, 10000]"),
    ("body:\n  mass: 1e300\n", "body.mass", "1e+300", "[0.01, 10000]"),
    ("muscle:\n  fibre_length_ratio: 0\n", "muscle.fibre_length_ratio", "0", "[0.001, 1)"),
    ("muscle:\n  fibre_length_ratio: 1\n", "muscle.fibre_length_ratio", "1", "[0.001, 1)"),
    ("muscle:\n  fibre_length_ratio: 1.5\n", "muscle.fibre_length_ratio", "1.5", "[0.001, 1)"),
    ("muscle:\n  area_ratio: 0\n", "muscle.area_ratio", "0", "[0.01, 100000]"),
    ("muscle:\n  area_ratio: -3\n", "muscle.area_ratio", "-3", "[0.01, 100000]"),
    ("touchdown:\n  angle_of_attack: 0\n", "touchdown.angle_of_attack", "0", "(0, 90)"),
    ("touchdown:\n  angle_of_attack: 90\n", "touchdown.angle_of_attack", "90", "(0, 90)"),
    ("touchdown:\n  angle_of_attack: 120\n", "touchdown.angle_of_attack", "120", "(0, 90)"),
    ("touchdown:\n  knee_angle: 0\n", "touchdown.knee_angle", "0", "(0, 180)"),
    ("touchdown:\n  knee_angle: 180\n", "touchdown.knee_angle", "180", "(0, 180)"),
    ("touchdown:\n  knee_angle: 200\n", "touchdown.knee_angle", "200", "(0, 180)"),
    ("muscle:\n  eccentric_enhancement: 1\n", "muscle.eccentric_enhancement", "1", "> 1"),
    ("muscle:\n  eccentric_enhancement: 0.5\n", "muscle.eccentric_enhancement", "0.5", "> 1"),
])
def test_out_of_range_value_names_key_value_and_range(tmp_path, yaml_text, key, value, allowed):
    message = _error(_write(tmp_path, yaml_text))
    assert key in message
    assert f"= {value}:" in message
    assert allowed in message


@pytest.mark.parametrize("key, value, allowed", [
    ("muscle.area_ratio", "-1", "[0.01, 100000]"),
    ("muscle.fibre_length_ratio", "1", "[0.001, 1)"),
    ("touchdown.knee_angle", "200", "(0, 180)"),
])
def test_out_of_range_set_override_names_key_value_and_range(key, value, allowed):
    message = _error(None, [f"{key}={value}"])
    assert key in message and f"= {value}:" in message and allowed in message


@pytest.mark.parametrize("key, text, shown", [
    ("muscle.area_ratio", ".nan", "nan"),
    ("muscle.area_ratio", ".inf", "inf"),
    ("body.mass", "-.inf", "-inf"),
    ("touchdown.vertical_speed", ".nan", "nan"),
    ("touchdown.vertical_speed", ".inf", "inf"),
    ("muscle.area_ratio", "nan", "nan"),  # plain text that Python reads as a float
])
def test_non_finite_value_is_rejected(key, text, shown):
    message = _error(None, [f"{key}={text}"])
    assert key in message and f"= {shown}:" in message and "must be" in message


@pytest.mark.parametrize("key", ["muscle.area_ratio", "body.mass"])
def test_infinite_value_message_says_finite(key):
    assert "finite" in _error(None, [f"{key}=.inf"])


@pytest.mark.parametrize("yaml_text, key, shown, allowed", [
    ("muscle:\n  area_ratio: abc\n", "muscle.area_ratio", "'abc'", "must be a number"),
    ("muscle:\n  area_ratio: true\n", "muscle.area_ratio", "True", "must be a number"),
    ("muscle:\n  area_ratio: [1, 2]\n", "muscle.area_ratio", "[1, 2]", "must be a number"),
    ("smoothing:\n  exact: 1\n", "smoothing.exact", "1", "true or false"),
    ("smoothing:\n  exact: 'true'\n", "smoothing.exact", "'true'", "true or false"),
    ("muscle:\n  force_length: 0.0\n", "muscle.force_length", "0.0", "true or false"),
    ("model: three_segment\n", "model", "'three_segment'", "two_segment, spring_mass"),
])
def test_wrong_type_names_key_value_and_type(tmp_path, yaml_text, key, shown, allowed):
    message = _error(_write(tmp_path, yaml_text))
    assert message.startswith(f"{key} = {shown}:")
    assert allowed in message


@pytest.mark.parametrize("yaml_text, key, suggestion", [
    ("muscle:\n  area_ratoi: 50\n", "muscle.area_ratoi", "muscle.area_ratio"),
    ("touchdown:\n  angle_of_atack: 65\n", "touchdown.angle_of_atack", "touchdown.angle_of_attack"),
    ("body:\n  qqq: 80\n", "body.qqq", None),
])
def test_unknown_key_names_it_and_suggests_the_near_one(tmp_path, yaml_text, key, suggestion):
    message = _error(_write(tmp_path, yaml_text))
    assert message.startswith(f"{key} = ") and ": unknown config key" in message
    assert "allowed keys" in message
    if suggestion:
        assert f"did you mean '{suggestion}'" in message
    else:
        assert "did you mean" not in message


def test_unknown_key_in_set_override_names_it_and_suggests():
    message = _error(None, ["muscle.area_ratoi=50"])
    assert "muscle.area_ratoi" in message and "did you mean 'muscle.area_ratio'" in message


@pytest.mark.parametrize("section", ["solver", "muscel", "musle"])
def test_unknown_section_is_named_with_the_allowed_sections(tmp_path, section):
    message = _error(_write(tmp_path, f"{section}:\n  area_ratio: 50\n"))
    assert message.startswith(f"{section}: unknown config section")
    for allowed in ("body", "muscle", "touchdown", "simulation"):
        assert allowed in message


@pytest.mark.parametrize("section", ["muscel", "musle"])
def test_misspelled_section_suggests_the_section(tmp_path, section):
    assert "did you mean 'muscle'" in _error(_write(tmp_path, f"{section}:\n  area_ratio: 50\n"))


@pytest.mark.parametrize("yaml_text, shown", [
    ("muscle: 5\n", "5"),
    ("muscle: [1, 2]\n", "[1, 2]"),
    ("muscle: text\n", "'text'"),
])
def test_section_that_is_not_a_mapping_is_rejected(tmp_path, yaml_text, shown):
    message = _error(_write(tmp_path, yaml_text))
    assert message.startswith(f"muscle = {shown}:")
    assert "mapping" in message


def test_section_that_is_not_a_mapping_is_rejected_even_with_an_override(tmp_path):
    message = _error(_write(tmp_path, "muscle: 5\n"), ["muscle.area_ratio=50"])
    assert "muscle = 5" in message


def test_yaml_file_that_is_a_list_is_rejected(tmp_path):
    message = _error(_write(tmp_path, "- 1\n- 2\n"))
    assert "must be a mapping" in message
    assert "list" in message


def test_missing_file_is_named(tmp_path):
    path = tmp_path / "nope.yaml"
    message = _error(path)
    assert str(path) in message and "does not exist" in message


def test_malformed_yaml_is_one_line_naming_the_file(tmp_path):
    path = _write(tmp_path, "muscle: {area_ratio: 50\nbody:\n  mass: [\n")
    message = _error(path)
    assert str(path) in message and "not valid YAML" in message


@pytest.mark.parametrize("item", ["muscle.area_ratio", "muscle.area_ratio 50", "=50"])
def test_set_without_equals_sign_is_rejected(item):
    message = _error(None, [item])
    assert repr(item) in message and "KEY=VALUE" in message


def test_set_with_unreadable_value_is_rejected():
    message = _error(None, ["muscle.area_ratio=[1"])
    assert "muscle.area_ratio" in message and "'[1'" in message


def test_huge_integer_is_a_config_error():
    message = _error(None, ["muscle.area_ratio=1" + "0" * 400])
    assert "muscle.area_ratio" in message


def test_knee_angle_at_or_below_the_collapse_floor_is_rejected():
    message = _error(None, ["touchdown.knee_angle=25"])
    assert "touchdown.knee_angle = 25" in message and "simulation.min_knee_angle" in message


# --------------------------------------------------------------------------- replace, PARAM_KEYS, vector

def test_replace_returns_a_new_config_and_keeps_the_original():
    cfg = Config()
    new = cfg.replace(**{"muscle.mass": 8.0})
    assert new.muscle.mass == 8.0
    assert cfg.muscle.mass == 4.0
    assert new == Config().replace(**{"muscle.mass": 8.0})
    assert dataclasses.replace(new.muscle, mass=4.0) == cfg.muscle  # nothing else changed


@pytest.mark.parametrize("changes", [{"muscle.mass": -8.0}, {"muscle.mas": 8.0},
                                     {"touchdown.angle_of_attack": 95}])
def test_replace_validates(changes):
    with pytest.raises(ConfigError):
        Config().replace(**changes)


ACTIVATION_KEYS = ("activation.preactivation", "activation.excitation", "activation.activation_time",
                   "activation.deactivation_time", "activation.min_activation")


FOOT_KEYS = ("foot.length", "foot.ankle_angle", *(f"ankle_muscle.{k}" for k in (
    "moment_arm", "mass", "length", "density", "max_stress", "area_ratio", "fibre_length_ratio",
    "max_strain_rate", "hill_constant", "eccentric_enhancement", "pe_area_fraction", "pe_slack_length",
    "tendon_compliance")))


def test_param_keys_are_every_numeric_key_of_the_model_sections():
    # MODEL.md's table, plus the activation section (a section MODEL.md allows configs to add) and
    # the leg with a foot's sections
    assert len(PARAM_KEYS) == len(set(PARAM_KEYS))
    assert set(PARAM_KEYS) == set(SPEC_NUMERIC_KEYS) | set(ACTIVATION_KEYS) | set(FOOT_KEYS)


def test_vector_follows_param_keys_order():
    # Distinct, valid values per key so that a permutation shows up.
    changes = {"muscle.area_ratio": 77.0, "touchdown.speed": 7.5, "elastic.exponent": 2.25,
               "body.gravity": 9.5, "spring_mass.stiffness": 12345.0, "touchdown.vertical_speed": -0.7}
    cfg = Config().replace(**changes)
    vec = cfg.vector()
    assert len(vec) == len(PARAM_KEYS)
    for key, value in zip(PARAM_KEYS, vec, strict=True):
        assert value == float(cfg.get(key))
    for key, value in changes.items():
        assert vec[PARAM_KEYS.index(key)] == value
    assert all(isinstance(v, float) and math.isfinite(v) for v in vec)


def test_the_task_sections_are_one_table_each_declared_by_its_module_and_a_task_config_simulates():
    """config.TASK_SECTIONS names every task section and the module that declares it (entries,
    defaults and check beside the code that reads them); nothing else can declare one, and no model
    section is one."""
    import importlib

    import longjump_ocp as lj
    from longjump_ocp import config

    assert set(config.task_sections()) >= {"study", "optimize", "sensitivity", "fig7"}
    for name, module in config.TASK_SECTIONS.items():
        assert importlib.import_module(module).SECTION == name
        assert config._declared(name).example
    root = Path(__file__).parent.parent / "configs"
    study_cfg = lj.load_config(root / "fig5.yaml")
    assert study_cfg == lj.load_study(root / "fig5.yaml")[0]
    assert not set(config.TASK_SECTIONS) & {"model", *config.SECTIONS}
    with pytest.raises(ValueError, match="not a task section"):
        config.register_section("muscle", "x.yaml")
    with pytest.raises(ValueError, match="not a task section of config.TASK_SECTIONS"):
        config.register_section("my_study", "x.yaml")


def test_a_saved_config_with_its_task_section_reloads_both():
    import longjump_ocp as lj

    root = Path(__file__).parent.parent / "configs"
    cfg, problem = lj.load_problem(root / "optimal_technique.yaml")
    text = cfg.yaml({"optimize": problem.to_dict()})
    with pytest.raises(ValueError):
        cfg.yaml({"nonsense": {}})
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "config.yaml"
        path.write_text(text)
        assert lj.load_problem(path) == (cfg, problem)


def test_reading_a_config_imports_no_task_layer_until_a_task_section_is_met(tmp_path):
    """``import longjump_ocp.config`` (and load_config of a model config) imports no module that
    declares a task section, nor any task layer; a file with a ``study`` section imports the module
    that declares it, to check it, and refuses a wrong one."""
    import subprocess
    import sys

    bad = tmp_path / "bad_study.yaml"
    bad.write_text("touchdown: {speed: 8.0}\nstudy: {kind: no_such_kind}\n")
    script = (
        "import sys\n"
        "from longjump_ocp import config\n"
        "cfg = config.load_config('fig2')\n"
        "task = ('longjump_ocp.ocp', 'longjump_ocp.studies', 'longjump_ocp.paper', 'longjump_ocp.fit',\n"
        "        'longjump_ocp.plotting', 'longjump_ocp.sensitivity', 'longjump_ocp.gsa_report')\n"
        "print(sorted(m for m in sys.modules if m.startswith(task)))\n"
        "try:\n"
        f"    config.load_config({str(bad)!r})\n"
        "except config.ConfigError as exc:\n"
        "    print('refused:', exc)\n"
        "print(config.TASK_SECTIONS['study'] in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    loaded, refused, declared = out.strip().splitlines()
    assert loaded == "[]"
    assert refused.startswith("refused:") and "study.kind" in refused and "no_such_kind" in refused
    assert declared == "True"


# --------------------------------------------------------------------------- solver settings apart

def test_solver_settings_are_apart_from_the_model_parameters():
    """A config's settings (smoothing, simulation, batch) change how a jump is computed, never its
    parameter vector; every section is a model, a settings or a checks section."""
    from longjump_ocp.config import (
        CHECK_SECTIONS,
        MODEL_SECTIONS,
        SECTIONS,
        SETTINGS_SECTIONS,
        Batch,
        Settings,
        Simulation,
    )

    assert sorted(SECTIONS) == sorted({*MODEL_SECTIONS, *SETTINGS_SECTIONS, *CHECK_SECTIONS})
    assert not {k.partition(".")[0] for k in PARAM_KEYS} & {*SETTINGS_SECTIONS, *CHECK_SECTIONS}
    cfg = load_config(None, ["muscle.area_ratio=80"])
    finer = cfg.with_settings(simulation=Simulation(rtol=1e-10), batch=Batch(step=5e-4))
    assert finer.vector() == cfg.vector() and finer.muscle == cfg.muscle
    assert (finer.simulation.rtol, finer.batch.step) == (1e-10, 5e-4)
    assert cfg.with_settings(finer.settings) == finer and finer.with_settings(cfg.settings) == cfg
    assert cfg.settings == Settings(cfg.smoothing, cfg.simulation, cfg.batch)
    assert load_config(None, ["muscle.area_ratio=80", "simulation.rtol=1e-10", "batch.step=5e-4"]) == finer


@pytest.mark.parametrize("call, words", [
    (lambda c: c.with_settings(muscle=1), "muscle: not a solver settings section"),
    (lambda c: c.with_settings("fast"), "must be a Settings"),
    (lambda c: c.with_settings(simulation=3), "must be a Simulation"),
])
def test_a_wrong_settings_change_is_one_line(call, words):
    with pytest.raises(ConfigError, match=words) as info:
        call(load_config(None))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text, words", [
    ("study:\n  kind: grid\n  x: {key: simulation.rtol, values: [1.0e-9, 1.0e-8]}\n", "numeric model key"),
    ("study:\n  kind: random\n  samples: 8\n  ranges: {batch.step: [0.0005, 0.001]}\n", "numeric model key"),
])
def test_a_study_never_varies_a_solver_setting(tmp_path, text, words):
    from longjump_ocp.studies import load_study

    (tmp_path / "s.yaml").write_text(text)
    with pytest.raises(ConfigError, match=words):
        load_study(tmp_path / "s.yaml")
