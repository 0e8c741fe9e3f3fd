"""Zarr study stores: streamed chunk by chunk, refused when made by another config, loaded back as
xarray Datasets with their checks, and resumed after a SIGKILL with the numbers of an uninterrupted
run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
import zarr

from longjump_ocp import load_config
from longjump_ocp.batch import OUTPUTS
from longjump_ocp.cli import main
from longjump_ocp.studies import (
    StoreError,
    StudyResult,
    chunks,
    load_dataset,
    load_study,
    missing_chunks,
    open_study,
    parse_study,
    run_design,
    run_to_store,
)
from longjump_ocp.studies.store import _PAUSE_ENV

ROOT = Path(__file__).resolve().parents[1]
BASE = load_config(None, ["touchdown.vertical_speed=0"])
SOBOL = {"kind": "sobol", "samples": 96, "seed": 4, "chunk": 16,
         "ranges": {"muscle.mass": {"min": 2, "max": 8}, "touchdown.speed": {"min": 7, "max": 11}}}


def write_config(path: Path, study: dict) -> Path:
    path.write_text(yaml.safe_dump({"touchdown": {"vertical_speed": 0.0}, "study": study}))
    return path


def same(a: xr.Dataset, b: xr.Dataset) -> None:
    """Equal arrays (NaN where NaN), coordinates and attributes."""
    xr.testing.assert_identical(a, b)
    for k in (*OUTPUTS, "status", "method"):
        assert np.array_equal(a[k].values, b[k].values, equal_nan=True), k


def test_a_store_loads_back_as_the_in_memory_dataset_and_a_second_run_computes_nothing(tmp_path):
    study = parse_study(SOBOL)
    store = tmp_path / "s.zarr"
    first = run_to_store(BASE, study, store)
    assert first == {"chunks": 6, "computed": 6, "already": 0}
    same(open_study(store), run_design(BASE, study))
    assert run_to_store(BASE, study, store) == {"chunks": 6, "computed": 0, "already": 6}
    lazy = xr.open_zarr(store, consolidated=False)  # the flat arrays, for any xarray reader
    assert lazy.distance.dims == ("jump",) and lazy.distance.attrs["units"] == "m"


def test_a_store_made_by_another_config_is_refused_in_one_line(tmp_path):
    store = tmp_path / "s.zarr"
    run_to_store(BASE, parse_study(dict(SOBOL, samples=16)), store)
    with pytest.raises(StoreError) as err:
        run_to_store(BASE, parse_study(dict(SOBOL, samples=16, seed=5)), store)
    assert str(err.value) == (f"study store {store}: made by a different config (study.seed: 4 in the store, "
                              "5 now); give another --store, or delete this one to start again")
    with pytest.raises(StoreError, match=r"body.mass: 80.0 in the store, 70.0 now"):
        run_to_store(BASE.replace(**{"body.mass": 70.0}), parse_study(dict(SOBOL, samples=16)), store)
    (tmp_path / "other").mkdir()
    with pytest.raises(StoreError, match="not a study store"):
        open_study(tmp_path / "other")
    with pytest.raises(StoreError, match="no such store"):
        open_study(tmp_path / "none.zarr")


def test_a_store_with_missing_chunks_or_changed_samples_does_not_load(tmp_path):
    study = parse_study(SOBOL)
    store = tmp_path / "s.zarr"
    run_to_store(BASE, study, store)
    root = zarr.open_group(str(store), mode="r+")
    root["done"][2:4] = 0
    root["done"][5] = 0
    assert missing_chunks(store) == [2, 3, 5]
    with pytest.raises(StoreError, match=r"chunks 2-3, 5 of 6 not computed; run the same sweep --store"):
        open_study(store)
    run_to_store(BASE, study, store)
    root["muscle.mass"][0] = 2.5
    with pytest.raises(StoreError, match=r"chunks 0 of 6 are damaged \(done flag neither 0 nor 1, or data "
                                         r"missing, unreadable or not matching the chunk's checksum\); run "
                                         r"the same sweep --store again"):
        open_study(store)


@pytest.mark.parametrize("damage", ["remove distance/c/2", "remove status/c/2", "garbage status/c/2",
                                    "cut method/c/2", "remove muscle.mass/c/2"])
def test_a_damaged_chunk_recorded_as_done_is_named_and_computed_again(damage, tmp_path):
    """Was: a chunk file removed from a complete store left take-offs without a distance, loaded
    without complaint and never recomputed; garbage in a chunk file was an internal error."""
    study = parse_study(SOBOL)
    store = tmp_path / "s.zarr"
    run_to_store(BASE, study, store)
    whole = open_study(store)
    how, name = damage.split()
    path = store / name
    if how == "remove":
        path.unlink()
    elif how == "garbage":
        path.write_bytes(os.urandom(64))
    else:
        path.write_bytes(path.read_bytes()[:10])
    with pytest.raises(StoreError, match=r"chunks 2 of 6 are damaged"):
        open_study(store)
    with pytest.warns(UserWarning, match=r"chunks 2 are damaged \(done flag .*\): computed again"):
        assert run_to_store(BASE, study, store) == {"chunks": 6, "computed": 1, "already": 5}
    same(open_study(store), whole)


@pytest.mark.parametrize("array", ["done", "status", "distance"])
def test_a_store_without_one_of_its_arrays_is_one_line(array, tmp_path):
    study = parse_study(SOBOL)
    store = tmp_path / "s.zarr"
    run_to_store(BASE, study, store)
    import shutil

    shutil.rmtree(store / array)
    for call in (lambda: open_study(store), lambda: run_to_store(BASE, study, store)):
        with pytest.raises(StoreError, match=rf"array '{array}' missing; delete the store to start again$"):
            call()


def test_a_killed_study_resumes_with_the_numbers_of_an_uninterrupted_run(tmp_path):
    """A real SIGKILL of ``sweep --store`` after some chunks are recorded (a test hook sleeps after
    each chunk so that the kill lands mid-run), then the same command again: it computes only the
    missing chunks and the store equals the uninterrupted run, NaN-aware."""
    study = dict(SOBOL, samples=80)
    config = write_config(tmp_path / "study.yaml", study)
    store = tmp_path / "killed.zarr"
    env = dict(os.environ, **{_PAUSE_ENV: "0.4"})
    proc = subprocess.Popen([sys.executable, "-m", "longjump_ocp.cli", "sweep", str(config), "--store",
                             str(store)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    done = 0
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            done = int(np.sum(zarr.open_group(str(store), mode="r")["done"][:]))
        except Exception:  # noqa: BLE001 - not created yet
            done = 0
        if done >= 2:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    missing = missing_chunks(store)
    assert 0 < len(missing) <= 3, missing  # killed mid-run: 2 or 3 of 5 chunks recorded
    with pytest.raises(StoreError, match="not computed"):
        open_study(store)
    assert main(["sweep", str(config), "--store", str(store), "--json"]) == 0
    assert missing_chunks(store) == []
    cfg, parsed = load_study(config)
    same(open_study(store), run_design(cfg, parsed))


def test_resuming_computes_only_the_missing_chunks(tmp_path, capsys):
    config = write_config(tmp_path / "study.yaml", SOBOL)
    store = tmp_path / "s.zarr"
    assert main(["sweep", str(config), "--store", str(store), "--json"]) == 0
    root = zarr.open_group(str(store), mode="r+")
    root["done"][1] = 0
    root["distance"][16:32] = -1.0  # a chunk not recorded is recomputed, whatever it holds
    capsys.readouterr()
    assert main(["sweep", str(config), "--store", str(store), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["computed"], doc["already"], doc["chunks"]) == (1, 5, 6)
    cfg, parsed = load_study(config)
    same(open_study(store), run_design(cfg, parsed))


@pytest.mark.parametrize("name, dims", [
    ("factorial_4d", ("touchdown.angle_of_attack", "touchdown.speed", "muscle.mass", "muscle.max_stress")),
    ("latin_hypercube", ("sample",)),
    ("monte_carlo", ("sample",)),
])
def test_the_shipped_designs_run_into_a_store_and_load_back_as_datasets(name, dims, tmp_path, capsys):
    store = tmp_path / f"{name}.zarr"
    assert main(["sweep", name, "--store", str(store)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {store} (" in out
    ds = open_study(store)
    cfg, study = load_study(name)
    assert ds.distance.dims == dims and ds.distance.size == study.jumps
    assert ds.attrs["kind"] == study.kind
    assert parse_study(yaml.safe_load(ds.attrs["config"])["study"]) == study
    assert np.isfinite(ds.distance.values).mean() > 0.9  # the shipped designs take off almost everywhere
    if study.sampled:
        for key in study.keys:
            assert ds[key].dims == ("sample",)


def test_sweep_fig5_out_writes_a_dataset_labelled_by_the_varied_keys_with_their_units(tmp_path, capsys):
    """Was: a grid's folder held flat arrays only, and its Dataset named the ridge's distance
    alpha_opt_distance where designs say distance_opt."""
    out = tmp_path / "fig5"
    assert main(["sweep", "fig5", "--out", str(out), "--no-figures", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["out"] == str(out)
    ds = load_dataset(out)
    speed, alpha = "touchdown.speed", "touchdown.angle_of_attack"
    assert ds.distance.dims == (speed, alpha) and ds.distance.attrs["units"] == "m"
    assert np.array_equal(ds[speed].values, np.linspace(3, 12, 100))
    assert np.array_equal(ds[alpha].values, np.linspace(50, 85, 100))
    assert (ds[speed].attrs["units"], ds[alpha].attrs["units"]) == ("m s^-1", "deg")
    assert ds[alpha].attrs["symbol"] == "alpha0"
    res = StudyResult.load(out)  # the folder's arrays, and the Dataset beside them, are one result
    assert np.array_equal(ds.distance.values, res.results["distance"], equal_nan=True)
    assert ds.distance_opt.dims == (speed,) and "alpha_opt_distance" not in ds
    assert [e["alpha_opt"] for e in res.alpha_opt] == ds.alpha_opt.values.tolist()
    cell = ds.distance.sel({speed: 9.0, alpha: 60.0}, method="nearest")
    assert 6 < float(cell) < 8  # a labelled cell of the Fig. 5 map


GRID = {"kind": "grid", "chunk": 8, "y": {"key": "touchdown.speed", "values": [7, 9]},
        "x": {"key": "touchdown.angle_of_attack", "start": 55, "stop": 76, "num": 15}}


@pytest.mark.parametrize("study", [GRID, "one_at_a_time", "latin_hypercube"])
def test_every_kind_takes_out_and_store_with_the_numbers_in_memory(study, tmp_path, capsys):
    """Was: --store refused for a grid or one-at-a-time study, --out for a design."""
    config = write_config(tmp_path / "grid.yaml", study) if isinstance(study, dict) else study
    cfg, parsed = load_study(config)
    memory = run_design(cfg, parsed)
    store, out = tmp_path / "s.zarr", tmp_path / "out"
    argv = ["sweep", str(config), "--store", str(store), "--out", str(out), "--no-figures", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["store"], doc["out"], doc["computed"]) == (str(store), str(out), len(chunks(parsed)))
    same(open_study(store), memory)
    same(load_dataset(out), memory)
    if parsed.sampled:
        assert memory.distance.dims == ("sample",) and memory["muscle.mass"].attrs["units"] == "kg"
    if parsed.kind == "one_at_a_time":
        assert memory.change.values[0] == "baseline" and doc["results"]["distance"][0] > 0


def test_a_grid_store_resumes_its_chunks_and_its_ridge(tmp_path, capsys):
    """A grid killed after some chunks, or after its last one before the ridge (alpha_opt per y)
    was computed: the same command finishes it, with the numbers of an uninterrupted run."""
    config = write_config(tmp_path / "grid.yaml", GRID)
    cfg, study = load_study(config)
    store = tmp_path / "g.zarr"
    run_to_store(cfg, study, store)
    root = zarr.open_group(str(store), mode="r+")
    root["done"][1] = 0
    del root.attrs["ridge"]
    with pytest.raises(StoreError, match="chunks 1 of 4 not computed"):
        open_study(store)
    assert main(["sweep", str(config), "--store", str(store), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["computed"], doc["already"]) == (1, 3)
    memory = run_design(cfg, study)
    same(open_study(store), memory)
    ridge = StudyResult.from_xarray(memory).to_json_dict()["alpha_opt"]
    assert doc["alpha_opt"] == json.loads(json.dumps(ridge))
    del zarr.open_group(str(store), mode="r+").attrs["ridge"]
    with pytest.raises(StoreError, match="ridge is not computed"):
        open_study(store)
    assert main(["sweep", str(config), "--store", str(store), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["computed"] == 0
    same(open_study(store), memory)


def test_the_studies_page_states_the_limits_and_its_examples_are_valid_designs():
    import re

    from longjump_ocp import studies
    from longjump_ocp.studies import check_study_cost

    page = (ROOT / "docs" / "studies.md").read_text(encoding="utf-8")
    text = " ".join(page.split())
    for stated in (f"at most {studies.MAX_JUMPS} jumps", f"at most {studies.MAX_STORE_JUMPS}",
                   f"at most {studies.MAX_LHS_SAMPLES} samples", f"default {studies.DEFAULT_CHUNK}",
                   f"about {studies.JUMP_SECONDS * 1e6:.0f} µs per jump", "`seed` (default 0)"):
        assert stated in text, stated
    blocks = re.findall(r"```yaml\n(.*?)```", page, re.S)
    assert len(blocks) == 4
    for block in blocks:
        check_study_cost(BASE, parse_study(yaml.safe_load(block)["study"]))
    refusal = re.search(r"```\n(longjump-ocp: error: study store .*?)\n```", page).group(1)
    assert "study.seed: 4 in the store, 5 now" in refusal  # the message the refusal test checks


def test_an_empty_store_name_and_a_set_on_a_varied_key_are_one_line(tmp_path, capsys):
    """Was: ``--store ""`` ran the study in memory; ``--set muscle.mass=5`` on a design over
    muscle.mass was ignored by the numbers but blocked resuming the store."""
    with pytest.raises(SystemExit) as exit_:
        main(["sweep", "factorial_4d", "--store", ""])
    assert exit_.value.code == 2
    assert "--store '': an empty store name" in capsys.readouterr().err
    assert main(["sweep", "factorial_4d", "--set", "muscle.mass=5"]) == 2
    err = capsys.readouterr().err
    assert "--set muscle.mass=5: muscle.mass is a key the study varies" in err and err.count("\n") == 1
    assert main(["sweep", "fig5", "--set", "touchdown.speed=5"]) == 2  # a grid's y axis
    assert "touchdown.speed is a key the study varies" in capsys.readouterr().err


def test_a_terminated_store_run_says_what_it_kept(tmp_path):
    """Was: SIGTERM during ``sweep --store`` printed only "terminated"."""
    config = write_config(tmp_path / "study.yaml", dict(SOBOL, samples=80))
    store = tmp_path / "t.zarr"
    env = dict(os.environ, **{_PAUSE_ENV: "0.4"})
    proc = subprocess.Popen([sys.executable, "-m", "longjump_ocp.cli", "sweep", str(config), "--store",
                             str(store)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if store.exists() and missing_chunks(store) != list(range(5)):
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    kept = 5 - len(missing_chunks(store))
    assert proc.returncode == 143
    assert err == (f"longjump-ocp: terminated; {store} keeps the {kept} of 5 chunks done: run the same "
                   "command again to compute the rest\n")


def test_a_second_run_on_a_store_being_written_is_refused_at_once(tmp_path):
    """Was: a second run started at once failed on a hidden temporary path ("Directory not empty");
    started later, both computed the same chunks."""
    from longjump_ocp.studies.store import _writing

    study = parse_study(SOBOL)
    store = tmp_path / "s.zarr"
    with _writing(store):  # what a running sweep holds
        with pytest.raises(StoreError, match=r"s.zarr: another run is writing it; wait for that run"):
            run_to_store(BASE, study, store)
    assert run_to_store(BASE, study, store)["computed"] == 6  # free again
    with pytest.raises(StoreError, match=r"study store /proc/nope.zarr: cannot write beside it"):
        run_to_store(BASE, study, "/proc/nope.zarr")
