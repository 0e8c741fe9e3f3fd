"""The checked batch path where it meets the rest: jumps outside the calibration box, the IDAS
fallback's accuracy and console, the replication report's numbers, saved studies' methods and
reasons, and the sweep command's output. The truth is IDAS on the exact laws, or the saved files.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import yaml

from longjump_ocp import folders, load_config, simulate
from longjump_ocp.batch import (
    CALIBRATED,
    LOCAL_SCREEN,
    METHODS,
    BatchEngine,
    run_checked,
)
from longjump_ocp.cli import main
from longjump_ocp.folders import ResultFolderError
from longjump_ocp.studies import Axis, Study, StudyResult, run_study

DEFAULT = load_config(None)
EXACT = load_config(None, ["smoothing.exact=true"])


def _steps(monkeypatch) -> list:
    """The steps h of every kernel run from now on."""
    calls: list = []
    run = BatchEngine.run

    def spy(self, P, t_max, min_knee_angle, progress=None, h=None):
        calls.append(self.h if h is None else h)
        return run(self, P, t_max, min_knee_angle, progress=progress, h=h)

    monkeypatch.setattr(BatchEngine, "run", spy)
    return calls


def test_a_jump_outside_the_calibration_box_is_verified_by_step_doubling(monkeypatch):
    # was: only the local error screen chose jumps to verify, calibrated inside the box; outside
    # it a design sat just under the screen ~1 % off IDAS
    _, hi = CALIBRATED["touchdown.speed"]
    cfg = EXACT.replace(**{"touchdown.speed": 1.5 * hi})  # faster than calibrated
    P = np.asarray(cfg.vector(), dtype=float)[:, None]
    assert BatchEngine.for_config(cfg).run(P, 0.5, 30.0)["local_error"][0] <= LOCAL_SCREEN
    calls = _steps(monkeypatch)
    out = run_checked(cfg, P)
    assert calls == [1e-3, 2e-3] and METHODS[int(out["method"][0])] == "batch"
    ref = simulate(cfg).summary
    assert out["distance"][0] == pytest.approx(ref["distance"], rel=5e-3)


def test_a_contact_of_a_few_steps_is_never_accepted_at_that_step():
    # was: 0.327 m for IDAS's 0.317 m (1 cm legs, a 0.3 ms contact inside the first step): every
    # indicator zero, and step doubling repeated the same partial step
    cfg = EXACT.replace(**{"body.segment_length": 0.01, "touchdown.angle_of_attack": 89.99})
    P = np.asarray(cfg.vector(), dtype=float)[:, None]
    raw = BatchEngine.for_config(cfg).run(P, 0.5, 30.0)
    assert raw["steps"][0] == 0 and raw["local_error"][0] == 0.0
    out = run_checked(cfg, P)
    assert METHODS[int(out["method"][0])] == "idas"
    ref = simulate(cfg).summary
    assert out["distance"][0] == pytest.approx(ref["distance"], rel=5e-3)


def test_inside_the_box_below_the_screen_there_is_no_second_run(monkeypatch):
    calls = _steps(monkeypatch)
    run_checked(EXACT, np.asarray(EXACT.vector(), dtype=float)[:, None])
    assert calls == [1e-3]


def test_a_coarser_batch_step_than_calibrated_is_always_verified(monkeypatch):
    cfg = EXACT.replace(**{"batch.step": 2e-3})
    calls = _steps(monkeypatch)
    run_checked(cfg, np.asarray(cfg.vector(), dtype=float)[:, None])
    assert calls[:2] == [2e-3, 4e-3]


def _fallback_configs(monkeypatch) -> list:
    seen: list = []

    def fake(cfg, controls=None):
        from types import SimpleNamespace
        seen.append(cfg)
        return SimpleNamespace(summary={"status": "no_takeoff", "ending": None, "reason": "why"})

    monkeypatch.setattr(sys.modules["longjump_ocp.simulate"], "simulate", fake)
    return seen


@pytest.mark.parametrize("rtol, atol, event_tol", [(1e-6, 1e-6, 1e-5), (1e-11, 1e-12, 1e-11)])
def test_the_idas_fallback_runs_at_default_accuracy_or_tighter_on_exact_laws(monkeypatch, rtol, atol,
                                                                          event_tol):
    # was: the fallback took cfg's loose quick-look tolerances and its smoothed laws
    seen = _fallback_configs(monkeypatch)
    cfg = DEFAULT.replace(**{"body.mass": 0.01, "simulation.rtol": rtol, "simulation.atol": atol,
                             "simulation.event_tol": event_tol})
    run_checked(cfg, np.asarray(cfg.vector(), dtype=float)[:, None])
    (used,) = seen
    sim, default = used.simulation, DEFAULT.simulation
    assert used.smoothing.exact
    assert (sim.rtol, sim.atol, sim.event_tol) == (min(rtol, default.rtol), min(atol, default.atol),
                                                   min(event_tol, default.event_tol))
    assert used.body.mass == 0.01


def test_a_fallback_with_a_loose_rtol_gives_the_default_idas_number():
    cfg = DEFAULT.replace(**{"body.mass": 0.01, "simulation.rtol": 1e-6, "simulation.atol": 1e-6})
    out = run_checked(cfg, np.asarray(cfg.vector(), dtype=float)[:, None])
    assert METHODS[int(out["method"][0])] == "idas"
    ref = simulate(EXACT.replace(**{"body.mass": 0.01})).summary
    assert out["distance"][0] == pytest.approx(ref["distance"], rel=1e-9)


def test_fallbacks_print_nothing(capsys):
    # was: screens of "the corrector convergence failed ..." and CasADi NaN warnings on stderr
    cfg = DEFAULT.replace(**{"muscle.pe_slack_length": 0.01})
    out = run_checked(cfg, np.asarray(cfg.vector(), dtype=float)[:, None])
    assert METHODS[int(out["method"][0])] == "idas" and out["reason"][0]
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_the_report_numbers_come_from_the_checked_path():
    # was: the unchecked kernel (energy ratio 6.7 and a negative distance for this tendon)
    from longjump_ocp.paper.replicate import batch_points as _batch_points

    pts = _batch_points(DEFAULT, [{"elastic.modulus": 1e12}])
    ref = simulate(EXACT.replace(**{"elastic.modulus": 1e12})).summary
    assert METHODS[int(pts["method"][0])] != "batch"
    assert pts["energy_ratio"][0] == pytest.approx(ref["energy_ratio"], rel=5e-3)


# --------------------------------------------------------------------------- saved studies

@pytest.fixture(scope="module")
def mixed():
    """A study whose cells come from three integrations (batch, a refined step, IDAS)."""
    return run_study(DEFAULT, Study("grid", Axis("elastic.modulus", (1.5e9, 1e12)),
                                    Axis("body.mass", (80.0, 0.01))))


def test_a_saved_study_keeps_method_and_reason_per_cell(tmp_path, mixed):
    # was: saved without them, a loaded study had method None and no reasons
    assert len(mixed.method_counts()) >= 2
    back = StudyResult.load(mixed.save(tmp_path / "s"))
    assert np.array_equal(back.method, mixed.method)
    assert back.reasons == mixed.reasons and back.method_counts() == mixed.method_counts()
    doc = json.loads((tmp_path / "s" / "study.json").read_text())
    assert doc["method"] == [[METHODS[int(m)] for m in row] for row in mixed.method]


def _copy(res: StudyResult, **changes) -> StudyResult:
    return StudyResult(res.config, res.study, res.results, res.status, res.alpha_opt,
                       method=changes.get("method", res.method), reasons=changes.get("reasons", res.reasons))


def test_a_folder_from_before_methods_loads_with_method_unknown(tmp_path, mixed):
    back = StudyResult.load(_copy(mixed, method=None, reasons=None).save(tmp_path / "old"))
    assert back.method is None and back.reasons is None and back.method_counts() == {}


def _tampered(res: StudyResult, folder, edit):
    """``res`` written to ``folder``, then ``edit(doc, arrays)`` applied to study.json and the
    arrays of study.nc, and the manifest rewritten over the edited files (so only the loader's own
    checks can catch it)."""
    import xarray as xr

    from longjump_ocp.studies.result import write_netcdf

    folder.mkdir()
    res.write(folder)
    doc = json.loads((folder / "study.json").read_text())
    with xr.open_dataset(folder / "study.nc", engine="scipy") as ds:
        ds.load()
    arrays = {k: v.values.copy() for k, v in ds.data_vars.items()}
    edit(doc, arrays)
    dims = ds.status.dims
    data = {k: (dims if v.shape == ds.status.shape else tuple(f"{k}_{i}" for i in range(v.ndim)), v,
                ds[k].attrs if k in ds else {}) for k, v in arrays.items()}
    (folder / "study.json").write_text(json.dumps(doc))
    (folder / "study.nc").unlink()
    write_netcdf(xr.Dataset(data, coords=ds.coords, attrs=ds.attrs), folder / "study.nc")
    (folder / "manifest.json").unlink()
    folders.finish(folder, "study", shape=list(res.shape()))
    return folder


def _drop(d, key):
    d.pop(key)


@pytest.mark.parametrize("edit, words", [
    (lambda doc, a: _drop(a, "method"), "no method array"),
    (lambda doc, a: _drop(doc, "reasons"), "reasons"),
    (lambda doc, a: doc.update(reasons=[["a", "b", "c", "d"]]), "reasons"),
    (lambda doc, a: doc.update(reasons=[["a", 1], ["b", "c"]]), "reasons"),
    (lambda doc, a: a.update(method=np.array([[0, 1], [2, 9]])), "codes"),
    (lambda doc, a: a.update(method=np.array([0, 1, 2, 3])), "shape"),
    (lambda doc, a: doc.update(method=[["batch", "batch"], ["idas", "idas"]]), "method differs"),
], ids=["no_array", "no_reasons", "reasons_shape", "reason_not_text", "bad_code", "method_shape",
        "names_differ"])
def test_inconsistent_methods_or_reasons_are_refused(tmp_path, mixed, edit, words):
    StudyResult.load(_tampered(mixed, tmp_path / "ok", lambda doc, a: None))  # the edit alone is the fault
    with pytest.raises(ResultFolderError, match=words):
        StudyResult.load(_tampered(mixed, tmp_path / "bad", edit))


# --------------------------------------------------------------------------- the sweep command

def test_the_sweep_says_which_integration_settled_the_cells(tmp_path, capsys):
    study = {"study": {"kind": "grid", "x": {"key": "muscle.pe_slack_length", "values": [1.4, 0.01]}}}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(study))
    assert main(["sweep", str(path), "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["method"] == ["batch", "idas"] and doc["method_counts"] == {"batch": 1, "idas": 1}
    assert "CasADi" not in captured.err and "corrector" not in captured.err
    assert main(["sweep", str(path)]) == 0
    captured = capsys.readouterr()
    assert "cells by integration: batch 1, idas 1" in captured.out
    assert captured.err == ""
