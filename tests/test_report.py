"""The replication report: verdict helpers (made-up numbers), the rows when stages fail, and one full
run of ``longjump-ocp replicate`` whose folder loads back and whose config.yaml re-runs it."""

from __future__ import annotations

import json
import re

import pytest
import stated

from longjump_ocp import load_config
from longjump_ocp.cli import main
from longjump_ocp.paper import cases, replicate, targets, verdicts
from longjump_ocp.paper.compare import (
    combine,
    count_verdicts,
    difference,
    verdict_bound,
    verdict_check,
    verdict_kind,
    verdict_range,
    verdict_value,
)
from longjump_ocp.studies import StudyResult

#: The groups of the paper's reported results, in the report's order.
PAPER_GROUPS = ("Fig. 2 case", "φ0 = 160° / 150° vs 170°", "Fig. 5, v0,y = 0", "Fig. 6A m_MTC",
                     "Fig. 6B R_A", "Fig. 6C R_ℓ", "one at a time, Fig. 2 case", "Fig. 7")
ALPHA_STEP = cases.ALPHA_STEP  # the default grid, as the shared run uses


# --------------------------------------------------------------------------- verdict helpers

def test_verdict_value_agrees_within_tolerance_inclusive():
    assert verdict_value(6.32, 6.3, 0.05, " m") == "agrees"
    assert verdict_value(6.35, 6.3, 0.05, " m") == "agrees"
    assert verdict_value(6.25, 6.3, 0.05, " m") == "agrees"


def test_verdict_value_says_how_much_and_which_way():
    assert verdict_value(7.49, 6.3, 0.05, " m") == "differs: 7.49 m vs 6.3 m (+1.19 m, +19 %)"
    assert verdict_value(6.194, 6.3, 0.05, " m") == "differs: 6.19 m vs 6.3 m (-0.11 m, -1.7 %)"
    assert verdict_value(12.8, 14.0, 1.0, "°", 1) == "differs: 12.8° vs 14° (-1.2°, -8.6 %)"


def test_verdict_value_signed_changes_and_percentage_points():
    v = verdict_value(10.9, 25.0, 2.0, " %", 1, signed=True)
    assert v == "differs: +10.9 % vs +25 % (-14.1 pp)"
    assert verdict_value(-23.2, -19.0, 3.0, " cm", 1, signed=True) == \
        "differs: -23.2 cm vs -19 cm (-4.2 cm, -22 %)"
    assert verdict_value(-20.5, -19.0, 3.0, " cm", 1, signed=True) == "agrees"


def test_verdict_value_without_a_result_differs():
    assert verdict_value(float("nan"), 1.0, 0.1).startswith("differs")
    assert verdict_value(None, 1.0, 0.1).startswith("differs")


def test_difference_zero_target_has_no_relative_part():
    assert difference(0.3, 0.0, "°", 1) == "+0.3°"
    assert difference(-2.0, -4.0, "°", 1) == "+2.0°, +50 %"
    assert difference(3.61, 3.0, " %", 2) == "+0.61 pp"


def test_verdict_range_is_inclusive_with_its_margin():
    assert verdict_range(67.0, 65, 70, 1.0, "°") == "agrees"
    assert verdict_range(64.0, 65, 70, 1.0, "°") == "agrees"
    assert verdict_range(71.0, 65, 70, 1.0, "°") == "agrees"
    assert verdict_range(72.4, 65, 70, 1.0, "°") == "differs: 72.4° vs 65–70° (+2.4° above the range)"
    assert verdict_range(50.0, 65, 70, 1.0, "°") == "differs: 50.0° vs 65–70° (-15.0° below the range)"


def test_verdict_bound_both_directions():
    assert verdict_bound(71.2, 70, above=True, tol=1.0, unit="°") == "agrees"
    assert verdict_bound(69.5, 70, above=True, tol=1.0, unit="°") == "agrees"
    assert verdict_bound(57.9, 70, above=True, tol=1.0, unit="°", digits=1) == \
        "differs: 57.9° vs > 70° (-12.1°, -17 %)"
    assert verdict_bound(8.92, 9.0, above=True, unit=" m") == "differs: 8.92 m vs > 9 m (-0.08 m, -0.9 %)"
    assert verdict_bound(0.85, 1.0, above=False, unit=" %") == "agrees"
    assert verdict_bound(3.61, 3.0, above=False, unit=" %") == "differs: 3.61 % vs < 3 % (+0.61 pp)"
    assert verdict_bound(3.0, 3.0, above=False, unit=" %").startswith("differs")  # strict bound


def test_verdict_check_and_combine():
    assert verdict_check(True, "whatever") == "agrees"
    assert verdict_check(False, "it rises") == "differs: it rises"
    assert combine({"start": "agrees", "end": "agrees"}) == "agrees"
    both = combine({"start": "agrees", "end": "differs: 65.3 ms vs 80 ms (-14.7 ms, -18 %)"})
    assert both == "differs: end 65.3 ms vs 80 ms (-14.7 ms, -18 %)"
    two = combine({"a": "differs: 1 vs 2", "b": "differs: 3 vs 4"})
    assert two == "differs: a 1 vs 2; b 3 vs 4"
    assert combine({"a": "not computed: boom"}) == "a: not computed: boom"


def test_verdict_kind_and_counts():
    assert verdict_kind("agrees") == "agrees"
    assert verdict_kind("differs: 1 vs 2") == "differs"
    assert verdict_kind("not computed: IDAS failed") == "not computed"
    rows = {"a": {"verdict_default": "agrees", "verdict_literal_pe": "differs: x"},
            "b": {"verdict_default": "agrees", "verdict_literal_pe": "not computed: IDAS failed"}}
    assert count_verdicts(rows, "default") == {"agrees": 2, "differs": 0, "not computed": 0}
    assert count_verdicts(rows, "literal_pe") == {"agrees": 0, "differs": 1, "not computed": 1}


def test_failed_stages_give_not_computed_rows_not_a_crash():
    """Every stage failing still yields every row, each 'not computed' with the stage's error."""
    cfg = load_config(None)
    failed = {name: RuntimeError("IDAS failed") for name in replicate.STAGES}
    data = {r: cases.Data(cfg, dict(failed)) for r in cases.READINGS}
    rows = verdicts.build_rows(data)
    assert list(rows) == list(targets.TARGETS)
    assert {row["group"] for row in rows.values()} == set(PAPER_GROUPS)
    for rid, row in rows.items():
        for r in cases.READINGS:
            assert row[f"verdict_{r}"] == "not computed: RuntimeError: IDAS failed", rid


def test_a_missing_stage_says_which():
    rows = verdicts.build_rows({r: cases.Data(load_config(None), {}) for r in cases.READINGS})
    assert rows["fig2.distance"]["verdict_default"] == "not computed: fig2 missing"


# --------------------------------------------------------------------------- full run

@pytest.fixture(scope="module")
def replication():
    """The default report, run once for the session (shared with the results page's checks)."""
    out, calls = stated.replication_run()
    return out, stated.replication(), calls


def _number(text: str) -> float:
    return float(re.match(r"[-+]?\d+(\.\d+)?", text).group(0))


@pytest.mark.slow
def test_replication_writes_markdown_json_and_figures(replication):
    out, rows, calls = replication
    md = (out / "replication.md").read_text()
    assert json.loads((out / "replication.json").read_text()) == rows
    for item in PAPER_GROUPS:
        assert f"## {item}\n" in md, item
        assert any(row["group"] == item for row in rows.values()), item
    assert "λ = 1.4 (default)" in md and "λ = 1 (literal PE)" in md
    for row in rows.values():
        assert set(row) >= {"item", "paper", "project_default", "project_literal_pe", "verdict_default",
                            "verdict_literal_pe"}
        assert row["item"] in md
    for name in ("fig2/fig2a.png", "fig2_literal_pe/fig4.png", "alpha_opt_vs_v0.png",
                 "fig6_distance_default.png", "fig6_distance_literal_pe.png", "config.yaml"):
        assert (out / name).is_file(), name
    assert calls and calls[-1][0] == calls[-1][1]  # progress reached the end


def test_fig2_case_of_both_readings(replication):
    _, rows, _ = replication
    row = rows["fig2.distance"]
    assert _number(row["project_default"]) == pytest.approx(6.194, abs=2e-3)  # the exact laws, independently
    assert _number(row["project_literal_pe"]) == pytest.approx(7.5, abs=0.05)  # the literal reading: 7.5 m
    angle = rows["fig2.takeoff_angle"]
    assert _number(angle["project_literal_pe"]) == pytest.approx(21.0, abs=0.5)  # the literal reading: 21 deg
    assert _number(angle["project_default"]) == pytest.approx(12.83, abs=0.05)
    assert row["verdict_literal_pe"].startswith("differs: 7.49 m vs 6.3 m (+")


def test_alpha_opt_at_9_m_s_default_reading(replication):
    out, _, _ = replication
    fig5 = StudyResult.load(out / "studies" / "default" / "fig5")
    entry = next(e for e in fig5.alpha_opt if e["y"] == 9.0)
    assert entry["alpha_opt"] == pytest.approx(67.0, abs=1.0)


def test_spring_mass_row_is_computed_and_falls_with_speed(replication):
    _, rows, _ = replication
    row = rows["fig7.spring_mass"]
    assert row["verdict_default"] == "agrees"  # the spring-mass alpha_opt falls with speed
    assert re.search(r"\d", row["project_default"])


@pytest.mark.slow
def test_replication_folder_loads_back_and_its_config_reruns_it(replication, tmp_path, capsys):
    """The folder's config.yaml (base config + replicate section) re-runs the command: same rows."""
    out, rows, _ = replication
    assert replicate.load(out) == rows
    assert replicate.load_replicate(out / "config.yaml") == (load_config(None), {"alpha_step": ALPHA_STEP})
    again = tmp_path / "again"
    assert main(["replicate", str(out / "config.yaml"), "--out", str(again)]) == 0
    assert f"of {len(rows)} rows agree" in capsys.readouterr().out
    assert replicate.load(again) == rows


def test_replicate_alpha_step_is_checked(tmp_path, capsys):
    assert main(["replicate", "--out", str(tmp_path / "r"), "--alpha-step", "0"]) == 2
    assert "replicate.alpha_step = 0: must be in [0.01, 35] deg" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("replicate: {alpha_stp: 1}\n")
    assert main(["replicate", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "alpha_stp" in capsys.readouterr().err


def test_replicate_refuses_a_model_the_paper_did_not_replicate_with(tmp_path, capsys):
    """Was: ``replicate --set model=<a spring model>`` graded it against the muscle paper (7 of 44)."""
    from longjump_ocp.cli import main

    assert main(["replicate", "--set", "model=spring_mass", "--out", str(tmp_path / "r")]) == 2
    assert "the replication checks the paper's two-segment" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_replicate_says_how_many_rows_agree_and_writes_to_a_default_folder(tmp_path, monkeypatch, capsys):
    """Was: ``replicate`` printed only the path, and needed --out where other commands do not."""
    import json

    from longjump_ocp.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["replicate", "--alpha-step", "2"]) == 0
    out = capsys.readouterr().out
    doc = json.loads((tmp_path / "replication" / "replication.json").read_text())
    rows = doc
    agree = sum(1 for row in rows.values() if str(row["verdict_default"]).startswith("agrees"))
    assert f"default reading (λ = 1.4): {agree} of {len(rows)} rows agree" in out
    assert "wrote replication/" in out
