"""What the toolkit promises, checked through the command line over the whole allowed input range.

Configs are drawn from the allowed range of every numeric key (:data:`longjump_ocp.config.KEY_BOUNDS`),
the model kind and the structural switches. For each, ``simulate`` and a one-cell ``sweep`` must exit
0, 2 or 3 within a time limit, never print a traceback, print one line on standard error when they
refuse, and every take-off the batch kernel reports must agree with IDAS (on the same exact laws, at
IDAS's default tolerances) within 0.5 % of the distance (or of 1 m for jumps shorter than that), or
be flagged with a status that is not a take-off.
"""

from __future__ import annotations

import faulthandler
import json
import math
import sys

import pytest
import yaml
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from longjump_ocp import load_config, simulate
from longjump_ocp.cli import main
from longjump_ocp.config import KEY_BOUNDS, MODELS, bounds
from longjump_ocp.console import DEBUG_ENV

# settings that shape how IDAS integrates, not the jump: the reference run keeps its defaults there
SOLVER_KEYS = ("simulation.rtol", "simulation.atol", "simulation.event_tol", "simulation.output_step",
               "smoothing.strain_width", "smoothing.velocity_width")
TAKEOFF_STATUSES = ("tendon_slack", "knee_extension", "spring_release")
TIME_LIMIT = 300  # s per command: far above any run in the allowed range; a hang kills the test run
TOLERANCE = 5e-3


def _value(key: str) -> st.SearchStrategy[float]:
    """Values over the whole range of ``key``: its ends, and log-uniform across wide positive ranges
    (uniform draws would almost never come near the lower end of [0.01, 1e4])."""
    lo, hi = bounds(key).closed()
    ends = st.sampled_from([lo, hi])
    if lo > 0 and hi / lo > 100:
        inner = st.floats(math.log(lo), math.log(hi)).map(lambda u: min(max(math.exp(u), lo), hi))
    else:
        inner = st.floats(lo, hi)
    return st.one_of(ends, inner, inner)


def _changes() -> st.SearchStrategy[dict]:
    pair = st.sampled_from(sorted(KEY_BOUNDS)).flatmap(lambda k: st.tuples(st.just(k), _value(k)))
    return st.lists(pair, min_size=1, max_size=4).map(dict)


def _nest(flat: dict) -> dict:
    out: dict = {}
    for key, value in flat.items():
        if key == "model":
            out["model"] = value
        else:
            section, name = key.split(".")
            out.setdefault(section, {})[name] = value
    return out


def _run(capsys, argv: list[str]) -> tuple[int, str, str]:
    # a hang ends the whole test run, loudly, with the stacks of every thread
    faulthandler.dump_traceback_later(TIME_LIMIT, exit=True, file=sys.__stderr__)
    try:
        code = main(argv)
    finally:
        faulthandler.cancel_dump_traceback_later()
    out, err = capsys.readouterr()
    return code, out, err


def _well_behaved(code: int, err: str, argv: list[str]) -> None:
    assert code in (0, 2, 3), (code, argv, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert len(err.strip().splitlines()) == 1, (argv, err)


@settings(max_examples=50, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(changes=_changes(), model=st.sampled_from(MODELS), force_length=st.booleans(),
       activation=st.booleans())
# found by this test: no fibre equilibrium at touch-down on the widest smoothing (was a RuntimeError)
@example(changes={"muscle.length": 7.623609917712736, "smoothing.strain_width": 0.1}, model="two_segment",
         force_length=True, activation=False)
@pytest.mark.slow
def test_the_cli_answers_or_refuses_and_batch_takeoffs_agree_with_idas(
        tmp_path_factory, capsys, changes, model, force_length, activation):
    folder = tmp_path_factory.mktemp("guarantee")
    flat = {"model": model, "muscle.force_length": force_length, "activation.dynamics": activation,
            **changes}
    config = folder / "config.yaml"
    config.write_text(yaml.safe_dump(_nest(flat)))
    code, _, err = _run(capsys, ["simulate", str(config), "--json"])
    _well_behaved(code, err, ["simulate", flat])
    if code == 2:  # a combination the config refuses (e.g. knee angle below the collapse floor)
        event("refused")
        return

    alpha = flat.get("touchdown.angle_of_attack", 60.0)
    study = {**_nest(flat), "study": {"kind": "grid",
                                      "x": {"key": "touchdown.angle_of_attack", "values": [alpha]}}}
    sweep_config = folder / "sweep.yaml"
    sweep_config.write_text(yaml.safe_dump(study))
    code, out, err = _run(capsys, ["sweep", str(sweep_config), "--json"])
    _well_behaved(code, err, ["sweep", flat])
    if code != 0:
        return
    doc = json.loads(out)
    status = doc["status_names"][str(doc["status"][0])]
    event(f"batch: {status}")
    if status not in TAKEOFF_STATUSES:
        assert doc["results"]["distance"][0] is None, (status, flat)
        return
    d_batch = doc["results"]["distance"][0]

    reference = {k: v for k, v in flat.items() if k not in SOLVER_KEYS}
    ref_config = folder / "reference.yaml"
    ref_config.write_text(yaml.safe_dump(_nest({**reference, "smoothing.exact": True})))
    code, out, err = _run(capsys, ["simulate", str(ref_config), "--json"])
    _well_behaved(code, err, ["simulate (reference)", flat])
    ref = json.loads(out)
    assert ref["status"] == "takeoff", (ref["status"], ref["reason"], d_batch, flat)
    d_idas = ref["distance"]
    assert abs(d_batch - d_idas) <= TOLERANCE * max(abs(d_idas), 1.0), (d_batch, d_idas, flat)


@pytest.mark.parametrize("command", ["simulate", "sweep", "optimize", "sensitivity", "fig7", "replicate"])
def test_a_missing_config_is_one_line_exit_2(tmp_path, capsys, command):
    code, _, err = _run(capsys, [command, str(tmp_path / "nothing.yaml"), "--out", str(tmp_path / "r")])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_the_solvers_console_output_is_hidden_unless_debugging(capsys, monkeypatch):
    # the exact laws' kink at touch-down makes IDAS report two failed (and recovered) first steps
    cfg = load_config(None, {"smoothing.exact": True})
    monkeypatch.setenv(DEBUG_ENV, "1")
    assert simulate(cfg).ok
    assert "corrector convergence failed" in "".join(capsys.readouterr())
    monkeypatch.delenv(DEBUG_ENV)
    assert simulate(cfg).ok
    assert capsys.readouterr() == ("", "")
