"""A fit's result folder: save and verified load, the re-run from its own config, a failed fit sealed,
the report and its figures, and ``longjump-ocp fit --out --json``.

One fit of the shipped synthetic take-off (``configs/athlete.yaml``) is shared by the module; its truth
is ``configs/athlete_truth.yaml`` (the values the data were simulated with)."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import longjump_ocp as lj
from longjump_ocp import folders
from longjump_ocp.cli import main
from longjump_ocp.fit import FitFailed, Measured, read_measured, report
from longjump_ocp.fit import folder as fitfolder
from longjump_ocp.fit.estimate import Fit, Start
from longjump_ocp.folders import ResultFolderError
from longjump_ocp.plotting import fit as fit_plots

REPO = Path(__file__).parents[1]
CONFIG = REPO / "configs" / "athlete.yaml"
TRUTH = lj.load_config(str(REPO / "configs" / "athlete_truth.yaml")).muscle
JSON_KEYS = ("status", "estimate", "std_error", "ci95", "correlation", "residual_rms", "identifiable",
             "optimum")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def fresh():
    return lj.run_fit(CONFIG)


@pytest.fixture(scope="module")
def saved(fresh, tmp_path_factory):
    folder = tmp_path_factory.mktemp("fit") / "athlete"
    fresh.save(folder)
    return folder


@pytest.fixture(scope="module")
def loaded(saved):
    return lj.FitResult.load(saved)


@pytest.fixture(scope="module")
def rerun(saved, tmp_path_factory):
    """``longjump-ocp fit DIR/config.yaml --out DIR2 --json``: (exit code, stdout, DIR2)."""
    out = tmp_path_factory.mktemp("rerun") / "again"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["fit", str(saved / "config.yaml"), "--out", str(out), "--json"])
    return code, buf.getvalue(), out


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != folders.MANIFEST}


def test_the_fit_finds_the_truth_within_three_standard_errors(fresh):
    """The independent check that the folder holds a real answer: the synthetic data's truth."""
    s = fresh.summary
    assert s["status"] == "converged" and s["data"]["synthetic"]
    for key, true in (("muscle.max_stress", TRUTH.max_stress), ("muscle.area_ratio", TRUTH.area_ratio)):
        assert abs(s["estimate"][key] - true) < 3 * s["std_error"][key], key


def test_the_folder_has_every_file_and_the_data_byte_for_byte(saved):
    names = {p.name for p in saved.iterdir()}
    assert set(fitfolder.FILES) | set(report.FIGURES) | {folders.MANIFEST} == names
    assert (saved / "data.csv").read_bytes() == (REPO / "configs" / "athlete.csv").read_bytes()
    for fig in report.FIGURES:
        assert (saved / fig).read_bytes()[:8] == PNG, fig
    manifest = json.loads((saved / folders.MANIFEST).read_text())
    assert manifest["kind"] == fitfolder.KIND and set(manifest["files"]) == names - {folders.MANIFEST}


def test_save_then_load_gives_the_same_summary_and_channels(fresh, loaded):
    assert loaded.ok and loaded.summary == json.loads(json.dumps(fitfolder.plain(fresh.summary)))
    assert loaded.estimate == fresh.estimate
    assert loaded.names == fresh.names
    np.testing.assert_array_equal(loaded.t, fresh.t)
    for c in fresh.names:
        np.testing.assert_array_equal(loaded.measured.channels[c], fresh.measured.channels[c])
        np.testing.assert_array_equal(loaded.fitted()[c], fresh.fitted()[c])
        np.testing.assert_allclose(loaded.residuals()[c], fresh.residuals()[c], rtol=0, atol=1e-9)
    assert loaded.cfg == fresh.cfg
    assert loaded.problem.to_dict() == fresh.problem.to_dict()
    assert {**fresh.spec.to_dict(), "data": "data.csv"} == loaded.spec.to_dict()
    assert loaded.measured.synthetic


def test_saving_a_loaded_fit_writes_the_same_files(saved, loaded, tmp_path):
    loaded.save(tmp_path / "again")
    assert _files(tmp_path / "again") == _files(saved)


def test_the_folder_config_re_runs_the_same_fit(fresh, rerun):
    code, out, folder = rerun
    assert code == 0
    doc = json.loads(out)  # the whole of stdout is one JSON object
    assert isinstance(doc, dict) and out.count("\n") == 1
    for key in JSON_KEYS:
        assert key in doc, key
    assert doc["status"] == "converged" and doc["data"]["file"] == "data.csv"
    for key, value in fresh.estimate.items():
        assert doc["estimate"][key] == pytest.approx(value, rel=1e-6), key
    again = fitfolder.load(folder)  # --out wrote the folder, and it loads
    assert again.summary == doc
    assert (folder / "data.csv").read_bytes() == (REPO / "configs" / "athlete.csv").read_bytes()


def test_a_tampered_folder_is_refused_naming_it(saved, tmp_path):
    bad = tmp_path / "tampered"
    shutil.copytree(saved, bad)
    path = bad / "report.md"
    path.write_text(path.read_text().replace("converged", "failed", 1))
    with pytest.raises(ResultFolderError, match="tampered.*report.md"):
        lj.FitResult.load(bad)


def test_files_that_disagree_are_refused_even_with_a_fresh_manifest(saved, tmp_path):
    """The loader checks the files against each other, not only against the manifest."""
    for file, edit in (("data.csv", lambda b: b.replace(b"\n0.01,", b"\n0.0105,", 1)),
                       ("config.yaml", lambda b: b.replace(b"data: data.csv", b"data: other.csv"))):
        bad = tmp_path / file.replace(".", "_")
        shutil.copytree(saved, bad)
        (bad / file).write_bytes(edit((bad / file).read_bytes()))
        assert (bad / file).read_bytes() != (saved / file).read_bytes()
        folders.finish(bad, fitfolder.KIND)
        with pytest.raises(ResultFolderError, match=file.replace(".", r"\.")):
            fitfolder.load(bad)


def _failed(fresh):
    fit = Fit(ok=False, reason="no start converged: ended where the model does not take off",
              keys=fresh.fit.keys, starts=[Start(guess=fresh.estimate, estimate=None, cost=None,
                                                 status="ended where the model does not take off")])
    return dataclasses.replace(fresh, fit=fit, uncertainty=None, optimum=None, bootstrap=None)


def test_a_failed_fit_saves_and_loads_sealed(fresh, tmp_path):
    failed = _failed(fresh)
    with pytest.raises(FitFailed):
        _ = failed.estimate
    failed.save(tmp_path / "failed")
    res = lj.FitResult.load(tmp_path / "failed")
    assert not res.ok and res.summary["status"] == "failed"
    assert res.summary["reason"] == failed.fit.reason
    for ask in (lambda: res.estimate, res.fitted, res.residuals):
        with pytest.raises(FitFailed, match="does not take off"):
            ask()
    arrays = np.load(tmp_path / "failed" / "channels.npz")
    assert sorted(arrays.files) == sorted(["t", *(f"{c}_measured" for c in fresh.names)])
    names = {p.name for p in (tmp_path / "failed").iterdir()}
    assert "channels.png" in names and not {"correlation.png", "optimum.png"} & names
    text = (tmp_path / "failed" / "report.md").read_text()
    assert "failed" in text and failed.fit.reason in text and "## Estimate" not in text
    res.save(tmp_path / "again")  # a loaded failed fit saves the same files
    assert _files(tmp_path / "again") == _files(tmp_path / "failed")


def test_the_report_names_every_parameter_and_says_synthetic(saved, fresh):
    text = (saved / "report.md").read_text()
    assert "SYNTHETIC" in text and "synthetic" in text
    for key in fresh.spec.keys:
        assert f"`{key}`" in text
        assert f"{fresh.estimate[key]:.6g}" in text
    for statement in fresh.summary["identifiability"]["statements"]:
        assert statement in text
    for c in fresh.names:
        assert f"| {c} |" in text
    for d in fresh.summary["optimum"]["decision"]:
        assert f"`{d}`" in text
    measured = json.loads(json.dumps(fitfolder.plain(fresh.summary)))
    measured["data"]["synthetic"] = False
    text = report.markdown(measured)
    assert "SYNTHETIC" not in text and "taken to be measured" in text


def test_the_report_compares_the_bootstrap_with_the_propagated_errors(fresh):
    s = json.loads(json.dumps(fitfolder.plain(fresh.summary)))
    s["bootstrap"] = {"replicates": 5, "failed": 1, "std": {"muscle.max_stress": 700.0, "distance": 0.007},
                      "mean": {"muscle.max_stress": 2.6e5, "distance": 6.27}}
    text = report.markdown(s)
    assert "## Bootstrap check" in text and "5 refits" in text and "(1 failed)" in text
    assert f"| `muscle.max_stress` | {s['std_error']['muscle.max_stress']:.3g} | 700 |" in text
    assert f"| `distance` | {s['optimum']['std_error']['distance']:.3g} | 0.007 |" in text
    fig = fit_plots.optimum_figure(s)
    assert any(line.get_gid() == "distance bootstrap" for ax in fig.axes for line in ax.get_children())


def _cells(fig) -> list[str]:
    return [t.get_text() for t in fig.axes[0].texts]


def test_the_correlation_picture_writes_its_values_and_n_a(fresh):
    s = json.loads(json.dumps(fitfolder.plain(fresh.summary)))
    r = s["correlation"]["muscle.max_stress"]["muscle.area_ratio"]
    assert _cells(fit_plots.correlation_figure(s)) == ["+1.00", f"{r:+.2f}", f"{r:+.2f}", "+1.00"]
    one = {"parameters": ["muscle.mass"], "correlation": {"muscle.mass": {"muscle.mass": 1.0}},
           "symbols": {"muscle.mass": "m_MTC"}}
    fig = fit_plots.correlation_figure(one)
    assert _cells(fig) == ["+1.00"] and [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["m_MTC"]
    keys = ["muscle.mass", "muscle.density"]
    nan = {"parameters": keys, "symbols": {},
           "correlation": {a: {b: (1.0 if a == b else None) for b in keys} for a in keys}}
    assert _cells(fit_plots.correlation_figure(nan)) == ["+1.00", "n/a", "n/a", "+1.00"]


def test_data_given_in_memory_are_written_so_that_they_read_back_exactly(fresh, tmp_path):
    m = fresh.measured
    inmemory = dataclasses.replace(fresh, measured=Measured(path="", t=m.t, channels=m.channels,
                                                            comments=m.comments))
    rec = fitfolder.record(inmemory)
    (tmp_path / "d.csv").write_bytes(rec.data)
    again = read_measured(tmp_path / "d.csv")
    np.testing.assert_array_equal(again.t, m.t)
    for c in m.channels:
        np.testing.assert_array_equal(again.channels[c], m.channels[c])
    assert again.synthetic


# --------------------------------------------------------------------------- the docs page

PAGE = (REPO / "docs" / "fitting.md").read_text(encoding="utf-8")


def test_the_fitting_page_lists_the_fit_entries_as_generated():
    from longjump_ocp.config import key_reference
    from longjump_ocp.key_table import keys_markdown

    generated = keys_markdown(key_reference("fit."))
    table = generated[generated.index("| Key |"):].strip()
    block = PAGE.split("<!-- fit-keys:", 1)[1].split("-->", 1)[1].split("<!-- end fit-keys -->", 1)[0]
    assert block.strip() == table, "regenerate the fit table of docs/fitting.md from key_reference('fit.')"


def test_the_fitting_page_states_the_codes_default_optimum_and_labels():
    from longjump_ocp.fit.section import DEFAULT_OPTIMUM

    text = " ".join(PAGE.split())
    d = DEFAULT_OPTIMUM["decision"]
    a, k = d["touchdown.angle_of_attack"], d["touchdown.knee_angle"]
    assert f"α0 ∈ [{a['min']:g}°, {a['max']:g}°]" in text and f"φ0 ∈ [{k['min']:g}°, {k['max']:g}°]" in text
    first = read_measured(REPO / "configs" / "athlete.csv").comments[0]
    assert f"**{first}**" in text
    for name in (*fitfolder.FILES, *report.FIGURES):
        assert f"| `{name}` |" in text, name


def test_a_shipped_fit_config_by_name_reads_the_data_beside_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no athlete.csv here
    _, spec, _ = lj.load_fit("athlete")
    assert spec.data_path.read_bytes() == (REPO / "configs" / "athlete.csv").read_bytes()


def test_the_commands_page_states_the_fit_commands_exit_codes():
    from longjump_ocp.cli import EXIT_BAD_INPUT, EXIT_NO_TAKEOFF

    text = (REPO / "docs" / "commands.md").read_text(encoding="utf-8")
    part = " ".join(text.split("## Fitting an athlete: `fit`", 1)[1].split("\n## ", 1)[0].split())
    assert f"(exit code {EXIT_BAD_INPUT})" in part and f"sealed (exit code {EXIT_NO_TAKEOFF})" in part
    for key in JSON_KEYS:
        assert f"`{key}`" in part, key


def test_a_failed_optimum_is_reported_without_numbers_or_figure(fresh):
    s = json.loads(json.dumps(fitfolder.plain(fresh.summary)))
    s["optimum"] = {"status": "failed", "reason": "no start converged"}
    text = report.markdown(s, ("channels.png", "correlation.png"))
    assert "Not found: failed (no start converged)" in text and "optimum.png" not in text
    rec = dataclasses.replace(fitfolder.record(fresh), summary=s)
    assert report.figure_names(rec) == ("channels.png", "correlation.png")
