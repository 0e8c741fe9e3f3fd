"""The public API checks its arguments at the boundary: every function and class in
``longjump_ocp.__all__`` given a wrong type or an out-of-range value raises one
:class:`~longjump_ocp.ConfigError` line (a result folder that is not one: ResultFolderError) naming
the argument, before any computation starts; never a raw TypeError, AttributeError or ValueError
from inside. Also the refusals of values that used to pass silently (a task section of any config,
an activation value with dynamics off, an axis of equal values, a continuation over a decision, a
refused output folder's lock file, a frozen section changed behind its back)."""

from __future__ import annotations

import contextlib
import inspect
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import longjump_ocp as lj
from longjump_ocp import ConfigError, ResultFolderError, folders, shipped, studies
from longjump_ocp.cli import main
from longjump_ocp.config import Config, Touchdown
from longjump_ocp.fit.data import Measured
from longjump_ocp.fit.section import FitSpec
from longjump_ocp.ocp import Attempt, Problem, ScenarioProblem, parse_problem
from longjump_ocp.studies import ALPHA, Axis, Change, Study, gsa, parse_study

REPO = Path(__file__).parents[1]
SPEED = "touchdown.speed"


def _one_line(exc_info, *words) -> str:
    message = str(exc_info.value)
    assert "\n" not in message and "\r" not in message, message
    for w in words:
        assert w in message, message
    return message


# --------------------------------------------------------------------------- the valid objects

CFG = lj.load_config(None)
_, PROBLEM = lj.load_problem("optimal_technique")
STUDY = Study("grid", Axis(SPEED, (9.0,)))
DESIGN = Study("factorial", axes=(Axis(SPEED, (9.0,)),))
_, GSA_SPEC = lj.load_gsa("global_sensitivity")
_, FIT_SPEC, FIT_PROBLEM = lj.load_fit("athlete")
_, SENS_SPEC = lj.load_sensitivity("sensitivity_fig2")
_, FIG7_PROBLEM, FIG7_VARIANTS = lj.load_fig7("fig7")
FIG7_DATA = {"m": {"changes": {}, "alpha_range": [50, 89], "speeds": [9.0], "optimisation": [60.0],
                   "sweep": [60.0]}}
MEASURED = lj.read_measured(REPO / "configs" / "athlete.csv")
GSA_DOC = {"method": "sobol", "keys": {}, "outputs": ["distance"], "indices": {}}
RANGES = lj.load_study("latin_hypercube")[1].ranges


# --------------------------------------------------------------------------- what is valid where

def _loadable(v) -> bool:
    """A str or path that names a config that loads (a shipped name or an existing file)."""
    if isinstance(v, os.PathLike):
        v = os.fspath(v)
    if not isinstance(v, str) or not v.strip() or "\0" in v:
        return False
    return v in shipped.names() or Path(v).exists()


def _text(v) -> bool:
    return isinstance(v, str | os.PathLike) and bool(str(v).strip()) and "\0" not in str(v)


def none(v) -> bool:
    return v is None


def a(*classes):
    return lambda v: isinstance(v, classes)


def either(*tests):
    return lambda v: any(t(v) for t in tests)


def never(v) -> bool:
    return False


CONFIG = either(a(Config), _loadable)  #: a Config, or a config file that loads
FILE = _loadable  #: a config file
OUT = _text  #: an output folder (any text would be written after the computation: not drawn)
PROGRESS = either(none, callable)
FLAG = a(bool, np.bool_)  #: true or false
OVERRIDES = lambda v: v is None or (isinstance(v, list | tuple) and not v)  # noqa: E731
MAPPING_OVERRIDES = lambda v: OVERRIDES(v) or v == {}  # noqa: E731


def number(lo, hi):
    """A number in [lo, hi] (or text that reads as one: the config readers take YAML's 3.0e5)."""
    def test(v):
        if isinstance(v, str):
            try:
                v = float(v)
            except ValueError:
                return False
        return (isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool | np.bool_)
                and math.isfinite(v) and lo <= v <= hi)
    return test


def integer(lo, hi):
    return lambda v: number(lo, hi)(v) and float(v).is_integer()


def whole(v) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_) and v >= 0


def values_of(key: str):
    """A non-empty list of distinct valid values of ``key``."""
    lo, hi = lj.config.bounds(key).closed()

    def test(v):
        v = v.tolist() if isinstance(v, np.ndarray) and v.ndim == 1 else v
        return isinstance(v, list | tuple) and bool(v) and all(number(lo, hi)(x) for x in v) \
            and len(set(v)) == len(v)
    return test


def alpha_pair(v) -> bool:
    angle = number(1e-9, 90 - 1e-9)
    return v is None or (isinstance(v, list | tuple) and len(v) == 2 and all(angle(x) for x in v)
                         and v[0] < v[1])


DIRECTIONS = ("auto", "+x", "-x", "+y", "-y", "+z", "-z")  #: the running directions a lab file takes

#: Every public callable: (the callable, valid arguments, {argument: what is valid for it}). A value
#: drawn for an argument that its test calls valid is skipped: every other one must be refused.
CALLS = {
    "load_config": (lj.load_config, {}, {"path": either(none, a(Config), FILE),
                                         "overrides": MAPPING_OVERRIDES}),
    "load_study": (lj.load_study, {"path": "fig5"}, {"path": FILE, "overrides": OVERRIDES}),
    "load_problem": (lj.load_problem, {"path": "optimal_technique"}, {"path": FILE, "overrides": OVERRIDES}),
    "load_gsa": (lj.load_gsa, {"path": "global_sensitivity"}, {"path": FILE, "overrides": OVERRIDES}),
    "load_fit": (lj.load_fit, {"path": "athlete"}, {"path": FILE, "overrides": OVERRIDES,
                                                  "data": either(none, _text)}),  # read by fit_athlete
    "load_sensitivity": (lj.load_sensitivity, {"path": "sensitivity_fig2"},
                         {"path": FILE, "overrides": OVERRIDES}),
    "load_fig7": (lj.load_fig7, {"path": "fig7"}, {"path": FILE, "overrides": OVERRIDES}),
    "run_fit": (lj.run_fit, {"path": "athlete"},
                {"path": FILE, "overrides": OVERRIDES, "progress": PROGRESS}),
    "read_measured": (lj.read_measured, {"path": REPO / "configs" / "athlete.csv"},
                      {"path": _text, "body_weight": either(none, number(1e-300, 1e7)), "check": a(bool)}),
    "read_take_off": (lj.read_take_off, {"path": REPO / "configs" / "athlete.csv"},
                      {"path": _text, "body_weight": either(none, number(1e-300, 1e7)), "check": a(bool),
                       "forward": lambda v: isinstance(v, str) and v in DIRECTIONS,
                       "threshold": number(1e-300, 1000),
                       "force": lambda v: isinstance(v, str) and v in ("on_jumper", "on_plate")}),
    "simulate": (lj.simulate, {"cfg": CFG},
                 {"cfg": CONFIG, "controls": either(none, lambda v: isinstance(v, dict) and not v)}),
    "run_study": (lj.run_study, {"cfg": CFG, "study": STUDY},
                  {"cfg": CONFIG, "study": lambda v: isinstance(v, Study) and not v.designed,
                   "progress": PROGRESS}),
    "optimize": (lj.optimize, {"cfg": CFG, "problem": PROBLEM},
                 {"cfg": CONFIG, "problem": a(Problem, ScenarioProblem), "progress": PROGRESS,
                  "warm": either(none, a(Attempt))}),
    "continuation": (lj.continuation, {"cfg": CFG, "problem": PROBLEM, "key": SPEED, "values": [9.0]},
                     {"cfg": CONFIG, "problem": a(Problem), "key": never, "values": values_of(SPEED),
                      "progress": PROGRESS}),
    "run_gsa": (lj.run_gsa, {"cfg": CFG, "spec": GSA_SPEC},
                {"cfg": CONFIG, "spec": never, "progress": PROGRESS}),
    "build_gsa_report": (lj.build_gsa_report, {"cfg": CFG, "spec": GSA_SPEC},
                         {"cfg": CONFIG, "spec": never, "out": either(none, OUT), "progress": PROGRESS,
                          "figures": FLAG}),
    "load_gsa_report": (lj.load_gsa_report, {"folder": "x"}, {"folder": never}),
    "gsa_chart": (lj.gsa_chart, {"doc": GSA_DOC}, {"doc": never}),
    "fit_athlete": (lj.fit_athlete, {"cfg": CFG, "spec": FIT_SPEC, "problem": FIT_PROBLEM},
                    {"cfg": CONFIG, "spec": a(FitSpec), "problem": a(Problem),
                     "measured": either(none, a(Measured)), "progress": PROGRESS}),
    "synthesize": (lj.synthesize, {"cfg": CFG}, {"cfg": CONFIG, "rate": number(20, 1e5),
                                                 "noise": number(0, 1), "seed": whole}),
    "jump_sensitivities": (lj.jump_sensitivities, {"cfg": CFG}, {"cfg": CONFIG}),
    "optimum_sensitivities": (lj.optimum_sensitivities, {"cfg": CFG, "problem": PROBLEM},
                              {"cfg": CONFIG, "problem": a(Problem), "result": none}),
    "ranking": (lj.ranking, {"entry": {"elasticity": {}}},
                {"entry": never, "top": either(none, integer(1, 1e6))}),
    "build_report": (lj.build_report, {"cfg": CFG, "spec": SENS_SPEC},
                     {"cfg": CONFIG, "spec": never, "out": either(none, OUT), "progress": PROGRESS,
                      "figures": FLAG}),
    "replicate": (lj.replicate, {"cfg": CFG, "out_dir": "never-written"},
                  {"cfg": either(none, CONFIG), "out_dir": OUT, "progress": PROGRESS,
                   "alpha_step": number(0.01, 35)}),
    "run_fig7": (lj.run_fig7, {"cfg": CFG, "problem": FIG7_PROBLEM, "variants": FIG7_VARIANTS},
                 {"cfg": CONFIG, "problem": a(Problem), "variants": never, "alpha_step": number(0.01, 35),
                  "progress": PROGRESS}),
    "save_fig7": (lj.save_fig7, {"data": FIG7_DATA, "folder": "never-written", "cfg": CFG,
                                 "problem": FIG7_PROBLEM},
                  {"data": never, "folder": OUT, "cfg": CONFIG, "problem": a(Problem), "figures": FLAG}),
    "read_folder": (lj.read_folder, {"folder": "x"}, {"folder": never}),
    "SimulationResult.load": (lj.SimulationResult.load, {"folder": "x"}, {"folder": never}),
    "OptimizationResult.load": (lj.OptimizationResult.load, {"folder": "x"}, {"folder": never}),
    "StudyResult.load": (lj.StudyResult.load, {"folder": "x"}, {"folder": never}),
    "FitResult.load": (lj.FitResult.load, {"folder": "x"}, {"folder": never}),
    "run_design": (studies.run_design, {"cfg": CFG, "study": DESIGN},
                   {"cfg": CONFIG, "study": a(Study), "progress": PROGRESS}),  # (every kind: one pipeline)
    "run_to_store": (studies.run_to_store, {"cfg": CFG, "study": DESIGN, "store": "never-written"},
                     {"cfg": CONFIG, "study": a(Study), "store": OUT, "progress": PROGRESS}),
    "load_result": (lj.load_result, {"folder": "x"}, {"folder": never}),
    "save_result": (lj.save_result, {"result": CFG, "folder": "never-written"},
                    {"result": never, "folder": OUT, "figures": FLAG}),
    # the public classes' constructors
    "Config": (Config, {}, {"model": never, "body": never, "touchdown": never}),
    "Axis": (Axis, {"key": SPEED, "values": (9.0,)}, {"key": never, "values": values_of(SPEED)}),
    "Change": (Change, {"key": SPEED, "factor": 1.1}, {"key": never, "factor": number(1e-6, 1e6)}),
    "Study": (Study, {"kind": "factorial", "axes": (Axis(SPEED, (9.0,)),)},
              {"kind": never, "x": none, "axes": never, "chunk": integer(1, 1e6), "seed": integer(0, 2 ** 63),
               "alpha_opt": alpha_pair, "samples": lambda v: not isinstance(v, np.ndarray) and v == 0}),
    "Study(sampled)": (Study, {"kind": "random", "ranges": RANGES, "samples": 4},
                       {"ranges": never, "samples": integer(1, 1e8)}),
    "GsaSpec": (lj.GsaSpec, {"factors": GSA_SPEC.factors},
                {"factors": never, "method": never, "samples": integer(2, 2 ** 20),
                 "confidence": lambda v: number(0.5, 1)(v) and v < 1, "outputs": never}),
    "SimulationResult": (lj.SimulationResult, {"config": CFG, "series": {}, "summary": {"status": "takeoff"}},
                         {"config": a(Config), "series": a(dict), "summary": never}),
    "OptimizationResult": (lj.OptimizationResult, {"config": CFG, "problem": PROBLEM, "status": "failed",
                                                   "summary": {}, "attempts": []},
                           {"config": a(Config), "problem": a(Problem), "status": never}),
    "StudyResult": (lj.StudyResult, {"config": CFG, "study": STUDY, "results": {}, "status": np.zeros(1)},
                    {"config": a(Config), "study": a(Study), "results": a(dict)}),
    "FitResult": (lj.FitResult, {"cfg": CFG, "spec": FIT_SPEC, "problem": FIT_PROBLEM, "measured": MEASURED,
                                 "names": (), "fit": None},
                  {"cfg": never, "spec": never, "problem": never, "measured": never, "fit": never}),
}
#: Public names that are not called with arguments to check: exceptions, modules, the version.
NOT_CALLED = {"ConfigError", "GsaFailed", "ResultFolderError", "paper", "plotting", "shipped",
              "__version__"}
#: The public functions' arguments that are not drawn here, and why.
NOT_DRAWN = {
    ("synthesize", "position_noise"): "the same check as noise", ("synthesize", "after"): "as noise",
    ("synthesize", "channels"): "its own check (tests/test_fit_synthetic.py)",
    ("read_folder", "kinds"): "what the loaders accept", ("read_folder", "need"): "what the loaders need",
    ("run_design", "backend"): "a scheduler backend", ("run_to_store", "backend"): "a scheduler backend",
    ("run_study", "backend"): "a scheduler backend",
}

WRONG = st.one_of(
    st.sampled_from([None, 0, -1, 42, 2 ** 70, math.nan, math.inf, -math.inf, 1.5, True, np.nan,
                     b"fig2", b"", "", " ", "nonsense", "k=v", "a\0b", [], [1, 2], ["x"], (), {},
                     {"a": 1}, {1: 2}, CFG, STUDY, object(), np.array([1.0]), Path("does/not/exist")]),
    st.integers(), st.floats(), st.text(max_size=12), st.binary(max_size=6),
    st.lists(st.integers(), max_size=3),
)
CASES = [(name, arg) for name, (_, _, args) in CALLS.items() for arg in args]


SCRATCH = tempfile.mkdtemp(prefix="longjump-ocp-api-")  #: the working folder of the calls


@contextlib.contextmanager
def _no_computation():
    """Every engine a public function starts raises: a wrong argument must be refused before. (The
    calls run in a scratch folder: a value taken as a relative path names nothing of the checkout.)"""
    def started(*args, **kwargs):
        raise AssertionError("a computation started for a wrong argument")

    targets = ["simulate._simulate", "studies.alpha._run", "ocp.solver._guesses", "ocp.continuation.optimize",
               "studies.gsa.sample", "gsa_report.run_gsa", "fit.athlete.fit_channels",
               "sensitivity_report.compute", "paper.replicate.compute", "paper.fig7.continuation",
               "studies.run.run_chunk", "studies.store.run_chunk", "folders.staging"]
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(SCRATCH)
        for target in targets:  # (by module: a package's attribute may be a function of the same name)
            module, _, name = f"longjump_ocp.{target}".rpartition(".")
            mp.setattr(sys.modules[module], name, started)
        yield


def test_every_public_callable_is_drawn():
    public = set(lj.__all__) - NOT_CALLED
    assert public <= {name.split(".")[0].split("(")[0] for name in CALLS}, public - set(CALLS)
    for name, (fn, _, args) in CALLS.items():
        if inspect.isclass(fn):
            continue
        params = [p for p in inspect.signature(fn).parameters if p != "cls"]
        missing = [p for p in params if p not in args and (name, p) not in NOT_DRAWN]
        assert not missing, f"{name}: {missing} not drawn"


@pytest.mark.parametrize("name,arg", CASES, ids=[f"{n}-{a}" for n, a in CASES])
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(value=WRONG)
def test_a_wrong_argument_is_one_line_before_anything_runs(name, arg, value):
    fn, base, args = CALLS[name]
    assume(not args[arg](value))
    with _no_computation(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            fn(**{**base, arg: value})
        except (ConfigError, ResultFolderError) as exc:
            text = str(exc)
            assert "\n" not in text and "\r" not in text and text, (name, arg, text)
        else:
            raise AssertionError(f"{name}({arg}={value!r}) was accepted")


# --------------------------------------------------------------------------- the reported ones

@pytest.mark.parametrize("call,words", [
    (lambda: lj.load_config(42), ("load_config: path = 42", "must be a path")),
    (lambda: lj.load_config(b"fig2"), ("load_config: path = b'fig2'", "not bytes")),
    (lambda: lj.load_config(None, "k=v"), ("load_config: overrides = 'k=v'", "in a list")),
    (lambda: lj.run_study(CFG, "grid"), ("run_study: study = 'grid'", "must be a Study")),
    (lambda: lj.run_study(CFG, CFG), ("run_study: study = Config(", "a Config is the first argument")),
    (lambda: Study("factorial", axes=(Axis(SPEED, (9.0,)),), chunk=0), ("study.chunk = 0", ">= 1")),
    (lambda: lj.optimize(None, PROBLEM), ("optimize: cfg = None", "must be a Config")),
    (lambda: lj.optimize(CFG, "optimal_technique"), ("optimize: problem = 'optimal_technique'", "Problem")),
    (lambda: lj.fit_athlete(CFG, None, FIT_PROBLEM), ("fit_athlete: spec = None", "FitSpec")),
    (lambda: lj.run_gsa(CFG, "gsa"), ("run_gsa: spec = 'gsa'", "GsaSpec")),
    (lambda: lj.SimulationResult.load(None), ("result folder = None", "must be a path")),
    (lambda: lj.build_gsa_report(CFG, GSA_SPEC, 42), ("build_gsa_report: out = 42", "must be a path")),
    (lambda: studies.run_to_store(CFG, STUDY, b"s.zarr"), ("run_to_store: store = b's.zarr'", "bytes")),
    (lambda: lj.run_study(CFG, Study("factorial", axes=(Axis(SPEED, (9.0,)),))),
     ("run_study: study", "run_design")),
])
def test_the_reported_wrong_arguments_are_one_line(call, words):
    with _no_computation(), pytest.raises(ConfigError) as info:
        call()
    _one_line(info, *words)


def test_a_config_name_where_a_config_is_taken_loads_it():
    by_name = lj.simulate("fig2")
    assert by_name.summary["distance"] == lj.simulate(lj.load_config("fig2")).summary["distance"]
    assert lj.load_config(CFG, ["touchdown.speed=8"]).touchdown.speed == 8.0  # a Config where a file goes


def _config_file(tmp_path, text: str) -> str:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("section,words", [
    ("study: {kind: nonsense}", ("study.kind = 'nonsense'", "grid")),
    ("optimize: 5", ("optimize = 5", "must be a mapping")),
    ("gsa: {keys: 3}", ("gsa.keys = 3",)),
    ("replicate: {alpha_step: -1}", ("replicate.alpha_step = -1",)),
])
def test_every_task_section_is_checked_whatever_the_command(tmp_path, capsys, section, words):
    path = _config_file(tmp_path, f"touchdown: {{speed: 9.0}}\n{section}\n")
    with pytest.raises(ConfigError) as info:
        lj.load_config(path)
    _one_line(info, *words)
    assert main(["simulate", path, "--json"]) == 2  # not a jump of the model sections, exit 0
    assert words[0] in capsys.readouterr().err


def test_a_task_section_is_checked_when_another_one_is_loaded(tmp_path):
    text = (REPO / "configs" / "optimal_technique.yaml").read_text() + "\nstudy: {kind: grid}\n"
    with pytest.raises(ConfigError) as info:
        lj.load_problem(_config_file(tmp_path, text))
    _one_line(info, "study.x: missing")


def test_an_activation_value_without_activation_dynamics_warns_that_it_has_no_effect():
    with pytest.warns(UserWarning, match=r"activation.excitation = 0: no effect with activation.dynamics = "
                                         r"false"):
        lj.load_config(None, ["activation.excitation=0"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lj.load_config(None, ["activation.excitation=0", "activation.dynamics=true"])  # acts: no warning


@pytest.mark.parametrize("axis", ["{key: touchdown.speed, start: 9, stop: 9, num: 5}",
                                  "{key: touchdown.speed, values: [9, 9]}"])
def test_an_axis_of_equal_values_is_refused_either_way(axis):
    import yaml

    with pytest.raises(ConfigError) as info:
        parse_study(yaml.safe_load(f"{{kind: grid, x: {axis}}}"))
    _one_line(info, "study.x", "9")
    with pytest.raises(ConfigError) as info:
        Axis(ALPHA, (60, 60))
    _one_line(info, "Axis(touchdown.angle_of_attack).values: 60 appears twice")


def test_a_continuation_over_a_decision_key_is_refused():
    key = PROBLEM.keys[0]
    section = {**PROBLEM.to_dict(), "continuation": {"key": key, "values": [60, 61]}}
    with pytest.raises(ConfigError) as info:
        parse_problem(section, CFG)
    _one_line(info, f"optimize.continuation.key = {key}", "decision")
    with _no_computation(), pytest.raises(ConfigError) as info:
        lj.continuation(CFG, PROBLEM, key, [60, 61])
    _one_line(info, f"continuation: key = {key}", "decision")


@pytest.mark.parametrize("call,words", [
    (lambda: lj.continuation(CFG, PROBLEM, SPEED, []), ("continuation: values = []", "non-empty")),
    (lambda: lj.continuation(CFG, PROBLEM, SPEED, [9.0, math.nan]), ("continuation: values[1] = nan",)),
    (lambda: lj.continuation(CFG, PROBLEM, "touchdown.sped", [9.0]), ("continuation: key = 'touchdown.sped'",
                                                                      "did you mean")),
    (lambda: Study("random", ranges=RANGES, samples=-5), ("study.samples = -5", ">= 1")),
    (lambda: Study("grid", Axis(SPEED, (9.0,)), samples=5), ("study.samples = 5", "only for kind")),
])
def test_out_of_range_arguments_are_refused(call, words):
    with _no_computation(), pytest.raises(ConfigError) as info:
        call()
    _one_line(info, *words)


def test_a_refused_output_folder_leaves_no_lock_file(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(ResultFolderError):
        folders.check_target(mine)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no .mine.lock beside it
    with pytest.raises(ResultFolderError, match="file system root"):
        folders.check_target("/")


def test_a_frozen_section_changed_behind_its_back_is_refused_where_it_is_read():
    cfg = lj.load_config(None)
    object.__setattr__(cfg.touchdown, "speed", -5.0)
    with pytest.raises(ConfigError) as info:
        cfg.vector()
    _one_line(info, "touchdown.speed = -5", "must be in")
    with _no_computation(), pytest.raises(ConfigError) as info:
        lj.simulate(cfg)
    _one_line(info, "touchdown.speed = -5")
    object.__setattr__(cfg, "touchdown", {"speed": 9.0})
    with pytest.raises(ConfigError) as info:
        cfg.check()
    _one_line(info, "must be a Touchdown")
    assert Touchdown().speed == 9.0  # the class's default is untouched


def test_a_gsa_factor_outside_its_key_range_is_refused_before_the_jumps():
    spec = lj.GsaSpec((gsa.Factor(SPEED, -1.0, 5.0),))
    with _no_computation(), pytest.raises(ConfigError) as info:
        lj.run_gsa(CFG, spec)
    _one_line(info, "gsa.keys.touchdown.speed lo: touchdown.speed = -1", "must be in")
