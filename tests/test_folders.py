"""Result folders: every edit, cut or removal of a saved file is detected; mixed folders are refused;
folders are replaced whole; readers cope with a swap in progress.

Small results only: a short IDAS simulation, a 3 x 2 study, a one-at-a-time study, a synthetic
optimum and Fig. 7 document, a fixed-technique sensitivity report."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import longjump_ocp as lj
from longjump_ocp import folders
from longjump_ocp.folders import MANIFEST, ResultFolderError
from longjump_ocp.ocp import OptimizationResult
from longjump_ocp.paper.fig7 import save as save_fig7

REPO = Path(__file__).parents[1]
FIG2 = REPO / "configs" / "fig2.yaml"
ALPHA = "touchdown.angle_of_attack"


# --------------------------------------------------------------------------- results and their loaders

@pytest.fixture(scope="module")
def sims():
    """Two different take-offs and one jump without take-off."""
    a = lj.simulate(lj.load_config(FIG2))
    b = lj.simulate(lj.load_config(FIG2, [f"{ALPHA}=65"]))
    c = lj.simulate(lj.load_config(FIG2, ["simulation.t_max=0.01"]))
    assert a.ok and b.ok and not c.ok
    return a, b, c


@pytest.fixture(scope="module")
def studies():
    cfg = lj.load_config(FIG2)
    grid = lj.run_study(cfg, lj.Study("grid", lj.Axis(ALPHA, (60, 65, 70)),
                                      lj.Axis("touchdown.speed", (8.0, 9.0))))
    other = lj.run_study(cfg, lj.Study("grid", lj.Axis(ALPHA, (58, 62, 66, 70)),
                                       lj.Axis("touchdown.speed", (7.0, 8.0, 9.0))))
    oat = lj.run_study(cfg, lj.Study("one_at_a_time", changes=(lj.Change("muscle.mass", factor=0.5),)))
    return grid, other, oat


def _optimum(sim) -> OptimizationResult:
    """A synthetic optimum carrying a real trajectory (the files are what is tested, not IPOPT)."""
    cfg, problem = lj.load_problem(REPO / "configs" / "optimal_technique.yaml")
    summary = {"status": "optimal", "decision": {ALPHA: 60.0}, "distance": sim.summary["distance"]}
    return OptimizationResult(sim.config, problem, "optimal", summary, [], trajectories=[sim],
                              collocation={"t": np.linspace(0, 0.1, 5)})


FIG7_DATA = {"muscle": {"changes": {}, "alpha_range": [50, 80], "speeds": [6.0, 9.0],
                        "optimisation": [61.0, 62.5], "optimisation_distance": [4.0, 6.2],
                        "status": ["optimal", "optimal"], "ending": ["tendon_slack"] * 2,
                        "sweep": [61.1, 62.4], "sweep_distance": [4.0, 6.2]}}


def _same_sim(x, y) -> bool:
    return (x.summary == y.summary and x.config == y.config and list(x.series) == list(y.series)
            and all(np.array_equal(x.series[k], y.series[k]) for k in x.series))


def _same_study(x, y) -> bool:
    return (x.config == y.config and x.study == y.study and np.array_equal(x.status, y.status)
            and set(x.results) == set(y.results)
            and all(np.array_equal(x.results[k], y.results[k], equal_nan=True) for k in x.results))


@pytest.fixture(scope="module")
def saved(tmp_path_factory, sims, studies):
    """One folder of every kind, with the loader that reads it."""
    root = tmp_path_factory.mktemp("saved")
    sens_cfg = (REPO / "configs" / "sensitivity_fig2.yaml").read_text().replace(
        "quantity: distance", "quantity: contact_time")  # no one-at-a-time re-runs: fast
    (root / "sens.yaml").write_text(sens_cfg)
    cfg, spec = lj.load_sensitivity(root / "sens.yaml")
    lj.build_report(cfg, spec, root / "sensitivity")
    sims[0].save(root / "simulation")
    sims[2].save(root / "no_takeoff")
    studies[0].save(root / "grid")
    studies[2].save(root / "oat")
    _optimum(sims[0]).save(root / "optimization")
    save_fig7(FIG7_DATA, root / "fig7", *lj.load_fig7("fig7")[:2])
    return {
        "simulation": lj.SimulationResult.load, "no_takeoff": lj.SimulationResult.load,
        "optimization": lj.SimulationResult.load, "grid": lj.StudyResult.load, "oat": lj.StudyResult.load,
        "fig7": lambda f: lj.read_folder(f, ("fig7",)),
        "sensitivity": lambda f: lj.read_folder(f, ("sensitivity",)),
    }, root


def _cases(root: Path) -> list[tuple[str, str]]:
    return [(kind, p.relative_to(root / kind).as_posix()) for kind in sorted(os.listdir(root))
            if (root / kind).is_dir() for p in sorted((root / kind).rglob("*")) if p.is_file()]


def test_every_kind_loads_back_whole(saved, sims, studies):
    loaders, root = saved
    assert _same_sim(loaders["simulation"](root / "simulation"), sims[0])
    assert _same_sim(loaders["no_takeoff"](root / "no_takeoff"), sims[2])
    assert _same_sim(loaders["optimization"](root / "optimization"), sims[0])  # the optimum's trajectory
    assert _same_study(loaders["grid"](root / "grid"), studies[0])
    assert _same_study(loaders["oat"](root / "oat"), studies[2])
    manifest, files = loaders["fig7"](root / "fig7")
    assert json.loads(files["fig7.json"]) == FIG7_DATA and manifest["kind"] == "fig7"
    manifest, files = loaders["sensitivity"](root / "sensitivity")
    doc = json.loads(files["sensitivity.json"])
    assert files["sensitivity.md"].decode() == doc["markdown"]  # markdown and JSON of one run


def _damaged_copy(root: Path, tmp: Path, kind: str, rel: str, how: str, pos: float = 0.5) -> Path:
    folder = tmp / f"{kind}-{how}"
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(root / kind, folder)
    path = folder / rel
    data = path.read_bytes()
    i = min(int(pos * len(data)), len(data) - 1)
    if how == "flip":
        path.write_bytes(data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:])
    elif how == "truncate":
        path.write_bytes(data[:i])
    elif how == "append":
        path.write_bytes(data + b"\n")
    elif how == "remove":
        path.unlink()
    elif how == "empty":
        path.write_bytes(b"")
    return folder


@pytest.mark.parametrize("how", ["flip", "truncate", "append", "remove", "empty"])
def test_every_damaged_file_of_every_kind_is_refused_naming_folder_and_file(saved, tmp_path, how):
    loaders, root = saved
    cases = _cases(root)
    assert len(cases) > 30 and {k for k, _ in cases} == set(loaders)
    for kind, rel in cases:
        if kind not in loaders:
            continue
        folder = _damaged_copy(root, tmp_path, kind, rel, how)
        with pytest.raises(ResultFolderError) as err:
            loaders[kind](folder)
        message = str(err.value)
        assert len(message.splitlines()) == 1 and str(folder) in message, message
        if rel != MANIFEST and how != "remove":
            assert rel in message, message


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.integers(0, 10_000), pos=st.floats(0, 1), bit=st.integers(0, 7))
def test_any_flipped_bit_anywhere_is_detected(saved, tmp_path, case, pos, bit):
    loaders, root = saved
    kind, rel = _cases(root)[case % len(_cases(root))]
    folder = tmp_path / "flipped"
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(root / kind, folder)
    data = (folder / rel).read_bytes()
    i = min(int(pos * len(data)), len(data) - 1)
    (folder / rel).write_bytes(data[:i] + bytes([data[i] ^ (1 << bit)]) + data[i + 1:])
    with pytest.raises(ResultFolderError):
        loaders[kind](folder)


def test_an_edit_that_keeps_the_json_valid_is_detected(saved, tmp_path):
    loaders, root = saved
    for kind, rel in (("simulation", "summary.json"), ("grid", "study.json"), ("fig7", "fig7.json"),
                      ("sensitivity", "sensitivity.json"), ("simulation", MANIFEST)):
        folder = tmp_path / kind
        shutil.rmtree(folder, ignore_errors=True)
        shutil.copytree(root / kind, folder)
        doc = json.loads((folder / rel).read_text())
        doc["edited"] = 1
        (folder / rel).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
        with pytest.raises(ResultFolderError, match="edited"):
            loaders[kind](folder)


def test_a_summary_of_another_run_beside_the_series_is_refused(saved, sims, tmp_path):
    """Was: a run killed during save left the new summary.json beside the old time series, and
    SimulationResult.load accepted the mix."""
    sims[1].save(tmp_path / "b")
    mixed = tmp_path / "mixed"
    shutil.copytree(saved[1] / "simulation", mixed)
    shutil.copy(tmp_path / "b" / "summary.json", mixed / "summary.json")
    with pytest.raises(ResultFolderError, match="summary.json"):
        lj.SimulationResult.load(mixed)


def test_a_small_study_json_beside_a_large_dataset_is_refused(studies, tmp_path):
    """Was: StudyResult.load accepted a 2 x 3 study.json beside a 3 x 4 study.npz (now study.nc,
    whose own config and study must be those of study.json)."""
    studies[0].save(tmp_path / "small")
    studies[1].save(tmp_path / "large")
    shutil.copy(tmp_path / "large" / "study.nc", tmp_path / "small" / "study.nc")
    with pytest.raises(ResultFolderError, match="study.nc"):
        lj.StudyResult.load(tmp_path / "small")


def test_a_study_folder_holds_its_arrays_once(studies, tmp_path):
    """The arrays are in study.nc only (study.json keeps the readable copy it is checked against);
    a folder of an older version, with study.npz instead, still loads to the same result."""
    folder = studies[0].save(tmp_path / "s")
    assert not (folder / "study.npz").exists() and (folder / "study.nc").exists()
    old = tmp_path / "old"
    shutil.copytree(folder, old)
    res = studies[0]
    np.savez(old / "study.npz", status=res.status, method=np.asarray(res.method, dtype=np.int64),
             plausible=np.asarray(res.plausible, dtype=np.int8), **res.results)
    (old / "study.nc").unlink()
    _remanifest(old, "study", shape=list(res.shape()))
    for back in (lj.StudyResult.load(folder), lj.StudyResult.load(old)):
        assert _same_study(back, res) and back.reasons == res.reasons and back.alpha_opt == res.alpha_opt
        np.testing.assert_array_equal(back.method, res.method)
        np.testing.assert_array_equal(back.plausible, res.plausible)


# A mix whose manifest was re-written over it (so the checksums agree): the consistency checks of
# the loaders alone must refuse it.

def _remanifest(folder: Path, kind: str, **extra) -> None:
    (folder / MANIFEST).unlink()
    folders.finish(folder, kind, **extra)


def test_consistency_checks_refuse_a_mixed_simulation_even_with_a_matching_manifest(sims, tmp_path):
    a, b, _ = sims
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    n = len(a.series["t"])
    for name, problem in (("summary.json", "summary"), ("timeseries.npz", "samples"),
                          ("config.yaml", "config")):
        folder = tmp_path / f"mix-{name}"
        shutil.copytree(tmp_path / "a", folder)
        shutil.copy(tmp_path / "b" / name, folder / name)
        _remanifest(folder, "simulation", samples=n, series=list(a.series))
        with pytest.raises(ResultFolderError) as err:
            lj.SimulationResult.load(folder)
        assert str(folder) in str(err.value), (name, problem)


def test_consistency_checks_refuse_a_series_that_does_not_fit_the_config(sims, tmp_path, monkeypatch):
    from longjump_ocp import results

    a = sims[0]
    for change in ("short", "step"):
        series = dict(a.series)
        if change == "short":
            series = {k: v[:-10] for k, v in series.items()}  # the summary is no longer the last sample
        else:
            series["t"] = series["t"] * 2  # twice the config's output step
        res = lj.SimulationResult(a.config, series, a.summary)
        with pytest.raises(ValueError, match="not saved"):
            res.save(tmp_path / change)
        with monkeypatch.context() as m:  # written anyway, as a careless writer would: load refuses
            m.setattr(results, "derived_problem", lambda *a: None)
            res.save(tmp_path / change)
        with pytest.raises(ResultFolderError, match="summary|output_step"):
            lj.SimulationResult.load(tmp_path / change)


def test_consistency_checks_refuse_a_study_whose_arrays_do_not_fit_its_axes(studies, tmp_path):
    small, large, _ = studies
    small.save(tmp_path / "s")
    large.save(tmp_path / "l")
    folder = tmp_path / "mix"
    shutil.copytree(tmp_path / "s", folder)
    shutil.copy(tmp_path / "l" / "study.nc", folder / "study.nc")
    _remanifest(folder, "study", shape=[2, 3])
    with pytest.raises(ResultFolderError, match="study.nc"):
        lj.StudyResult.load(folder)


def test_a_folder_of_the_wrong_kind_is_refused(saved):
    loaders, root = saved
    with pytest.raises(ResultFolderError, match="'study' result"):
        lj.SimulationResult.load(root / "grid")
    with pytest.raises(ResultFolderError, match="'simulation' result"):
        lj.StudyResult.load(root / "simulation")


def test_a_folder_without_manifest_is_refused_with_a_clear_message(saved, tmp_path):
    """Folders written before manifests existed cannot be told from half-written ones: refused."""
    folder = tmp_path / "legacy"
    shutil.copytree(saved[1] / "simulation", folder)
    (folder / MANIFEST).unlink()
    with pytest.raises(ResultFolderError, match="no manifest.json.*re-run"):
        lj.SimulationResult.load(folder)
    with pytest.raises(ResultFolderError, match="does not exist"):
        lj.SimulationResult.load(tmp_path / "nothing")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ResultFolderError, match="is a file"):
        lj.SimulationResult.load(tmp_path / "file")


# --------------------------------------------------------------------------- writing

def test_saving_replaces_a_result_folder_whole_and_leaves_nothing_behind(sims, tmp_path):
    a, b, _ = sims
    target = tmp_path / "r"
    a.save(target)
    b.save(target)
    assert _same_sim(lj.SimulationResult.load(target), b)
    assert sorted(os.listdir(tmp_path)) == [".r.lock", "r"]


@pytest.mark.parametrize("extra", ["notes.txt", "mywork/data.csv", "fig2a.png.bak"])
def test_a_file_the_user_added_to_a_result_folder_stops_its_replacement(sims, tmp_path, extra):
    """Was: files a user added to a result folder (notes.txt, mywork/data.csv) were silently deleted by
    the next run into it."""
    a, b, _ = sims
    target = tmp_path / "r"
    a.save(target)
    (target / extra).parent.mkdir(exist_ok=True)
    (target / extra).write_text("my own notes")
    before = _tree(target)
    with pytest.raises(ResultFolderError, match=re.escape(extra.split("/")[0])):
        b.save(target)
    assert _tree(target) == before
    assert _same_sim(lj.SimulationResult.load(target), a)


def _tree(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() if p.is_file() else None
            for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("manifest", ["{}", '{"files": {}}', "not json"])
def test_a_folder_with_a_file_called_manifest_json_is_not_a_result_folder(sims, tmp_path, manifest):
    """Was: ``--out T`` deleted T (thesis.tex, chapters/) because it held a file called manifest.json."""
    target = tmp_path / "T"
    (target / "chapters").mkdir(parents=True)
    (target / "thesis.tex").write_text("x")
    (target / "chapters" / "ch1.tex").write_text("x")
    (target / "manifest.json").write_text(manifest)
    before = _tree(target)
    with pytest.raises(ResultFolderError, match="not a result folder"):
        folders.check_target(target)
    with pytest.raises(ResultFolderError, match="not a result folder"):
        sims[0].save(target)
    assert _tree(target) == before


def test_a_copied_manifest_does_not_make_a_folder_replaceable(sims, tmp_path):
    """A genuine manifest beside files it does not list: the first unlisted file is named."""
    a = sims[0]
    a.save(tmp_path / "r")
    target = tmp_path / "T"
    (target / "chapters").mkdir(parents=True)
    (target / "chapters" / "ch1.tex").write_text("x")
    shutil.copy(tmp_path / "r" / "manifest.json", target / "manifest.json")
    with pytest.raises(ResultFolderError, match="'chapters/'"):
        folders.check_target(target)
    assert (target / "chapters" / "ch1.tex").exists()


def test_a_pre_manifest_folder_is_not_replaced_and_a_users_file_in_it_is_named(sims, tmp_path):
    """A folder without manifest cannot be told from a result folder whose manifest was lost: only a
    folder whose manifest checks out is replaced (was: one holding only known names was replaced)."""
    target = tmp_path / "old"
    (target / "sub").mkdir(parents=True)
    for name in ("summary.json", "config.yaml", "timeseries.csv", "sub/fig2a.png"):
        (target / name).write_text("x")
    with pytest.raises(ResultFolderError, match=r"not a result folder whose manifest checks out "
                       r"\(manifest.json: absent\)"):
        folders.check_target(target)
    (target / "sub" / "notes.txt").write_text("mine")
    with pytest.raises(ResultFolderError, match="absent, and it holds 'sub/notes.txt'"):
        folders.check_target(target)


def test_a_folder_that_is_not_a_result_is_never_replaced(sims, tmp_path):
    target = tmp_path / "mine"
    target.mkdir()
    (target / "thesis.tex").write_text("precious")
    with pytest.raises(ResultFolderError, match="not a result folder"):
        sims[0].save(target)
    assert os.listdir(target) == ["thesis.tex"]
    (tmp_path / "a_file").write_text("precious")
    with pytest.raises(ResultFolderError, match="not a folder"):
        sims[0].save(tmp_path / "a_file")
    with pytest.raises(ResultFolderError, match="is a file"):
        sims[0].save(tmp_path / "a_file" / "sub")
    assert (tmp_path / "a_file").read_text() == "precious"


def test_a_reader_in_the_instant_between_the_renames_gets_the_old_result(sims, tmp_path, monkeypatch):
    a, b, _ = sims
    target = tmp_path / "r"
    a.save(target)
    os.rename(target, tmp_path / ".r.old")  # a writer stopped between its two renames
    monkeypatch.setattr(folders, "SWAP_WAIT", 0.05)
    assert _same_sim(lj.SimulationResult.load(target), a)
    b.save(target)  # the next writer supersedes the stranded old folder
    assert _same_sim(lj.SimulationResult.load(target), b)
    assert sorted(os.listdir(tmp_path)) == [".r.lock", "r"]


def test_a_swap_in_the_middle_of_a_read_gives_one_whole_result(sims, tmp_path, monkeypatch):
    a, b, _ = sims
    target = tmp_path / "r"
    a.save(target)
    real, calls = folders._read_at, []

    saving = []

    def swap_after_manifest(fd, rel, *args):
        if not saving or not saving[-1]:  # the writer's checks of the old manifest are not the reader's
            calls.append(rel)
        if len(calls) == 2 and not saving:  # manifest of a read; now another writer replaces the folder
            saving.append(True)
            b.save(target)
            saving.append(False)
        return real(fd, rel, *args)

    monkeypatch.setattr(folders, "_read_at", swap_after_manifest)
    got = lj.SimulationResult.load(target)
    assert _same_sim(got, b)  # a was deleted under the first read
    assert calls.count(MANIFEST) == 2  # the first read found its folder deleted and started again


def test_a_result_folder_of_a_version_before_manifests_is_not_replaced(saved, sims, tmp_path):
    """Re-running ``simulate --out results/fig2`` over a folder without manifest is refused naming the
    manifest (and a user's file in it): the user moves it away, nothing of it is lost."""
    for extra in (None, "notes.txt", "sub/notes.txt"):
        legacy = tmp_path / f"legacy-{extra}".replace("/", "-")
        shutil.copytree(saved[1] / "simulation", legacy)
        (legacy / MANIFEST).unlink()
        if extra:
            (legacy / extra).parent.mkdir(exist_ok=True)
            (legacy / extra).write_text("mine")
        before = _tree(legacy)
        held = f", and it holds '{extra}'" if extra else ""
        with pytest.raises(ResultFolderError, match=re.escape(f"(manifest.json: absent{held})")):
            sims[1].save(legacy)
        assert _tree(legacy) == before


@pytest.mark.parametrize("name", ["summary.json", "manifest.json"])
def test_a_fifo_in_a_result_folder_is_refused_not_waited_on(saved, tmp_path, name):
    """Was: a FIFO in place of summary.json or manifest.json made ``SimulationResult.load`` hang."""
    folder = tmp_path / "r"
    shutil.copytree(saved[1] / "simulation", folder)
    (folder / name).unlink()
    os.mkfifo(folder / name)
    with pytest.raises(ResultFolderError, match=f"{name}: is not a regular file"):
        lj.SimulationResult.load(folder)  # a hang here is the bug (the test run would time out)
    with pytest.raises(ResultFolderError):
        folders.check_target(folder)  # nor replaced: a FIFO is not part of a result


@pytest.mark.parametrize("link", ["/dev/zero", "config.yaml.real"])
def test_a_symlink_in_a_result_folder_is_not_followed(saved, tmp_path, link):
    """Was: config.yaml as a symbolic link to /dev/zero read without limit (MemoryError)."""
    folder = tmp_path / "r"
    shutil.copytree(saved[1] / "simulation", folder)
    os.rename(folder / "config.yaml", folder / "config.yaml.real")
    os.symlink(link, folder / "config.yaml")
    with pytest.raises(ResultFolderError, match="config.yaml: is a symbolic link"):
        lj.SimulationResult.load(folder)


def test_a_file_that_grew_is_read_only_to_its_size_plus_one(saved, tmp_path, monkeypatch):
    folder = tmp_path / "r"
    shutil.copytree(saved[1] / "simulation", folder)
    size = (folder / "config.yaml").stat().st_size
    with open(folder / "config.yaml", "ab") as f:
        f.write(b"#" * 10_000_000)
    got = []
    real = os.read

    def counted(fd, n):
        got.append(len(data := real(fd, n)))
        return data

    monkeypatch.setattr(folders.os, "read", counted)
    with pytest.raises(ResultFolderError, match=f"config.yaml: more than {size} bytes"):
        lj.SimulationResult.load(folder)
    assert sum(got) < 5_000_000  # the 10 MB it grew by were not read


def _manifests_list_exactly_their_files(root: Path) -> int:
    """Assert that every manifest.json under ``root`` lists exactly the files of its folder (sub-folders
    included); returns how many manifests were checked."""
    checked = 0
    for manifest in sorted(root.rglob(MANIFEST)):
        folder = manifest.parent
        present = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()} - {MANIFEST}
        listed = set(json.loads(manifest.read_text())["files"])
        assert listed == present, (folder, sorted(present ^ listed))
        lj.read_folder(folder)  # and each verifies on its own
        checked += 1
    return checked


def test_every_manifest_of_a_replication_lists_every_file_of_its_folder(sims, studies, tmp_path, monkeypatch):
    """Was: the sub-folders ``studies/*/fig7_fl`` of a replication did not list their distance.png
    (written after the sub-folder's manifest). The stages are replaced by small results."""
    from longjump_ocp.paper import replicate, targets
    from longjump_ocp.paper.cases import Data

    _, _, oat = studies
    grid = lj.run_study(lj.load_config(FIG2), lj.Study("grid", lj.Axis(ALPHA, (60, 65, 70)),
                                                       lj.Axis("touchdown.speed", tuple(targets.SPEEDS))))
    values = {"fig2": sims[0], "fig5": grid, "fig7_fl": grid, "one_at_a_time": oat}
    monkeypatch.setattr(replicate, "compute", lambda cfg, step, tick: Data(cfg, dict(values)))
    out = tmp_path / "rep"
    lj.replicate(None, out)
    assert (out / "studies" / "default" / "fig7_fl" / "distance.png").is_file()
    assert _manifests_list_exactly_their_files(out) == 1 + 2 * 3  # top + 3 studies of each reading
    lj.StudyResult.load(out / "studies" / "default" / "fig7_fl")


def test_every_manifest_of_every_kind_of_folder_lists_exactly_its_files(saved):
    loaders, root = saved
    assert _manifests_list_exactly_their_files(root) == len(loaders)


# --------------------------------------------------------------------------- a damaged folder at --out

def _damage_in_place(folder: Path, how: str) -> None:
    if how == "edited summary":  # still valid JSON, the manifest not updated
        doc = json.loads((folder / "summary.json").read_text())
        doc["summary"]["distance"] = 99.0
        (folder / "summary.json").write_text(json.dumps(doc, indent=2))
    elif how == "no manifest":
        (folder / MANIFEST).unlink()
    elif how == "truncated npz":
        data = (folder / "timeseries.npz").read_bytes()
        (folder / "timeseries.npz").write_bytes(data[: len(data) // 2])
    else:  # a listed file removed
        (folder / "timeseries.csv").unlink()


DAMAGES = ["edited summary", "no manifest", "truncated npz", "listed file removed"]


@pytest.mark.parametrize("how", DAMAGES)
def test_simulate_out_refuses_a_damaged_result_folder_before_computing(saved, tmp_path, monkeypatch, capsys,
                                                                      how):
    """Was: ``simulate --out DIR`` replaced a result folder whose summary.json was edited, whose
    manifest.json was missing or whose npz was cut short, although only a folder whose manifest
    checks out is replaced."""
    from longjump_ocp import cli

    folder = tmp_path / "r"
    shutil.copytree(saved[1] / "simulation", folder)
    _damage_in_place(folder, how)
    before = _tree(folder)
    monkeypatch.setattr(cli, "simulate", lambda cfg: pytest.fail("computed before --out was checked"))
    assert cli.main(["simulate", str(FIG2), "--out", str(folder)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1, captured.err
    assert str(folder) in captured.err and "not replaced" in captured.err
    assert _tree(folder) == before  # nothing of it lost


@pytest.mark.parametrize("how", DAMAGES)
def test_sweep_out_refuses_a_damaged_result_folder_before_computing(saved, tmp_path, monkeypatch, capsys,
                                                                   how):
    from longjump_ocp import cli

    folder = tmp_path / "r"
    shutil.copytree(saved[1] / "simulation", folder)
    _damage_in_place(folder, how)
    before = _tree(folder)
    monkeypatch.setattr(cli.lj, "run_study", lambda *a, **k: pytest.fail("computed before --out was checked"))
    config = tmp_path / "s.yaml"
    config.write_text("study:\n  kind: grid\n"
                      "  x: {key: touchdown.angle_of_attack, start: 60, stop: 70, num: 2}\n")
    assert cli.main(["sweep", str(config), "--out", str(folder)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert _tree(folder) == before


@pytest.mark.parametrize("how", ["flip", "truncate", "remove"])
def test_no_damaged_result_folder_of_any_kind_is_replaced(saved, sims, tmp_path, how):
    """Every command with --out checks its target with check_target, and every save commits through
    the same check: a folder with any file edited, cut or removed is never replaced."""
    loaders, root = saved
    for kind, rel in _cases(root):
        folder = _damaged_copy(root, tmp_path, kind, rel, how)
        before = _tree(folder)
        with pytest.raises(ResultFolderError) as err:
            folders.check_target(folder)
        message = str(err.value)
        assert len(message.splitlines()) == 1 and str(folder) in message and "not replaced" in message
        assert rel in message, (kind, rel, message)
        with pytest.raises(ResultFolderError):
            sims[0].save(folder)
        assert _tree(folder) == before, (kind, rel)


def test_a_folder_damaged_after_the_check_is_not_replaced_at_the_commit(sims, tmp_path, monkeypatch):
    """The check before the computation is repeated under the lock when the result is moved in."""
    a, b, _ = sims
    target = tmp_path / "r"
    a.save(target)
    real = folders._commit

    def damage_then_commit(tmp, tgt):
        _damage_in_place(target, "edited summary")
        return real(tmp, tgt)

    monkeypatch.setattr(folders, "_commit", damage_then_commit)
    with pytest.raises(ResultFolderError, match="summary.json.*not replaced"):
        b.save(target)
    assert json.loads((target / "summary.json").read_text())["summary"]["distance"] == 99.0


# --------------------------------------------------------------------------- derived numbers

def _tampered(sim, change: str):
    """A copy of ``sim`` with one derived number or series changed in memory."""
    import copy

    res = lj.SimulationResult(sim.config, {k: v.copy() for k, v in sim.series.items()},
                              copy.deepcopy(sim.summary))
    if change == "distance":
        res.summary["distance"] = 99.0
    elif change == "takeoff_angle_deg":
        res.summary["takeoff_angle_deg"] *= 1 + 1e-6
    elif change == "peak_grf":
        res.summary["peak_grf"] *= 1.5
    elif change == "status":
        res.summary["status"] = "no_takeoff"
    elif change == "status and ending":
        res.summary.update(status="not_long_jump")
    elif change == "F_G":
        res.series["F_G"] = res.series["F_G"] * 0.5
    elif change == "F_G sample":
        res.series["F_G"][len(res.series["F_G"]) // 3] = 2 * res.summary["peak_grf"]
    elif change == "x NaN":
        res.series["x"][5] = np.nan
    elif change == "energy":
        res.series["energy"] = res.series["energy"] + 1.0
    return res


CHANGES = {"distance": "distance", "takeoff_angle_deg": "takeoff_angle_deg", "peak_grf": "peak_grf",
           "status": "status", "status and ending": "status", "F_G": "peak_grf", "F_G sample": "peak_grf",
           "x NaN": "series x", "energy": "energy"}


@pytest.mark.parametrize("change", CHANGES)
def test_a_summary_that_the_series_do_not_give_is_refused_on_save(sims, tmp_path, change):
    """Was: ``r.summary["distance"] = 99; r.save(d); load(d)`` gave back 99 (the derived numbers were
    stored beside the series and never checked against them)."""
    res = _tampered(sims[0], change)
    with pytest.raises(ValueError) as err:
        res.save(tmp_path / "r")
    message = str(err.value)
    assert len(message.splitlines()) == 1 and CHANGES[change] in message, message
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("change", CHANGES)
def test_a_summary_that_the_series_do_not_give_is_refused_on_load(sims, tmp_path, monkeypatch, change):
    """The same check on load, for a folder written with a consistent manifest around it."""
    from longjump_ocp import results

    res = _tampered(sims[0], change)
    with monkeypatch.context() as m:
        m.setattr(results, "derived_problem", lambda *a: None)  # written as a careless writer would
        res.save(tmp_path / "r")
    with pytest.raises(ResultFolderError) as err:
        lj.SimulationResult.load(tmp_path / "r")
    message = str(err.value)
    assert len(message.splitlines()) == 1 and "summary.json" in message and CHANGES[change] in message


def test_every_genuine_result_passes_the_derived_check(sims):
    """Take-offs ending by tendon slack and by knee extension, no take-off, and every output step:
    the check never refuses what the simulation computed."""
    from longjump_ocp.results import derived_problem

    runs = list(sims)
    for sets in (["simulation.output_step=0.005"], ["simulation.output_step=0.0001"], ["touchdown.speed=3"],
                 [f"{ALPHA}=85"], [f"{ALPHA}=45"], ["model=spring_mass"]):
        runs.append(lj.simulate(lj.load_config(FIG2, sets)))
    assert {r.ending for r in runs} >= {"tendon_slack", "knee_extension", "spring_release", None}
    for r in runs:
        assert derived_problem(r.series, r.summary, r.config) is None, (r.config, r.status)


@pytest.mark.parametrize("change", ["distance", "NaN distance of a take-off", "distance without take-off",
                                    "status"])
def test_a_study_whose_numbers_disagree_with_each_other_is_refused(studies, tmp_path, monkeypatch, change):
    """Was: a StudyResult's distance changed in memory was saved and loaded back as it was."""
    from longjump_ocp.model import CODE
    from longjump_ocp.studies import result as studies_module

    grid = studies[0]
    res = lj.StudyResult(grid.config, grid.study, {k: v.copy() for k, v in grid.results.items()},
                         grid.status.copy(), grid.alpha_opt, method=grid.method, reasons=grid.reasons)
    took = np.argwhere(np.isfinite(res.results["distance"]))
    cell = tuple(int(i) for i in took[0])
    if change == "distance":
        res.results["distance"][cell] = 99.0
    elif change == "NaN distance of a take-off":
        res.results["distance"][cell] = np.nan
    elif change == "distance without take-off":
        res.status[cell] = CODE["no_takeoff"]
    else:
        res.status[cell] = CODE["knee_collapse"]
    with pytest.raises(ValueError, match="distance") as err:
        res.save(tmp_path / "s")
    assert len(str(err.value).splitlines()) == 1 and str(cell) in str(err.value)
    with monkeypatch.context() as m:
        m.setattr(studies_module, "study_derived_problem", lambda *a: None)
        res.save(tmp_path / "s")
    with pytest.raises(ResultFolderError, match="study.nc: distance"):
        lj.StudyResult.load(tmp_path / "s")
    assert studies_module.study_derived_problem(grid.results, grid.status) is None


def test_the_manifest_is_an_integrity_check_not_a_signature_and_the_page_says_so(saved, tmp_path):
    """A file edited by hand is refused; the same edit with the manifest rewritten to match loads (an
    entry that derives from nothing, the reason text): docs/guarantees.md states exactly this limit,
    for the result folders and for the kernel cache."""
    folder = tmp_path / "r"
    shutil.copytree(saved[1] / "simulation", folder)
    doc = json.loads((folder / "summary.json").read_text())
    doc["summary"]["reason"] = "rewritten"
    (folder / "summary.json").write_text(json.dumps(doc, indent=2))
    with pytest.raises(ResultFolderError, match="summary.json: .*edited"):
        lj.SimulationResult.load(folder)
    old = json.loads((folder / MANIFEST).read_text())
    _remanifest(folder, "simulation", samples=old["samples"], series=old["series"])
    assert lj.SimulationResult.load(folder).reason == "rewritten"  # consistent: not detected
    page = " ".join((REPO / "docs" / "guarantees.md").read_text().split())
    for what in ("The manifest protects a folder's integrity, not its authenticity",
                 "The record protects the cache's integrity, not its authenticity"):
        assert what in page
    assert page.count("not a signature") >= 2


def test_any_folder_loads_as_its_own_result(saved):
    """The one table of result kinds: lj.load_result reads each folder with its kind's own loader."""
    _, root = saved
    expected = {"simulation": lj.SimulationResult, "no_takeoff": lj.SimulationResult,
                "grid": lj.StudyResult, "oat": lj.StudyResult, "fig7": dict, "sensitivity": dict}
    for name, cls in expected.items():
        assert type(lj.load_result(root / name)) is cls, name
        # every folder holds the config that re-runs it, and it loads
        assert isinstance(lj.load_config(root / name / "config.yaml"), lj.Config), name
    assert lj.load_result(root / "fig7") == FIG7_DATA
    with pytest.raises(ResultFolderError, match="does not match its solution"):
        lj.load_result(root / "optimization")  # (a synthetic optimum without its NLP solution)
