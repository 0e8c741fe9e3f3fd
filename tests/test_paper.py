"""The paper apart from the engine: the core never imports ``longjump_ocp.paper``, the paper's numbers
live only in ``paper/targets.py``, the targets are well formed, and the Fig. 7 and sensitivity result
folders load back and re-run from their config.yaml with the same numbers (the replication folder's
re-run is in test_report.py)."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import pytest
import stated

import longjump_ocp as lj
from longjump_ocp import sensitivity_report
from longjump_ocp.cli import main
from longjump_ocp.paper import fig7, targets
from longjump_ocp.paper.sensitivity import PAPER_CHANGES

PACKAGE = Path(lj.__file__).resolve().parent
REPO = PACKAGE.parent
#: The top layer may import the paper package; nothing else outside it may.
#: the modules above every layer: they name every kind of result, the paper's included
TOP_LAYER = {"cli.py", "__init__.py", "result_kinds.py", "redraw.py"}


# --------------------------------------------------------------------------- direction of imports

def paper_imports(source: str, module: str) -> list[str]:
    """The imports of ``longjump_ocp.paper`` (absolute or relative) in ``source``, the text of the
    module named ``module`` (e.g. ``"longjump_ocp.ocp.solver"``), as ``"line: import text"``."""
    package = module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                anchor = ".".join(parts[:len(parts) - node.level + 1])
                base = f"{anchor}.{base}" if base else anchor
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):  # importlib.import_module(...)
            names = [node.value] if node.value.startswith("longjump_ocp.paper") else []
        else:
            continue
        if any(n == "longjump_ocp.paper" or n.startswith("longjump_ocp.paper.") for n in names):
            found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


def _core_modules() -> list[Path]:
    def core(p: Path) -> bool:
        rel = p.relative_to(PACKAGE)
        return rel.parts[0] != "paper" and str(rel) not in TOP_LAYER

    return [p for p in sorted(PACKAGE.rglob("*.py")) if core(p)]


@pytest.mark.parametrize("source, module", [
    ("from .paper import targets", "longjump_ocp.studies"),
    ("from . import paper", "longjump_ocp.studies"),
    ("from .paper.targets import TARGETS", "longjump_ocp.report"),
    ("from ..paper import fig7", "longjump_ocp.ocp.solver"),
    ("import longjump_ocp.paper.fig7", "longjump_ocp.batch"),
    ("importlib.import_module('longjump_ocp.paper.targets')", "longjump_ocp.batch"),
])
def test_the_import_check_finds_every_way_of_importing_the_paper(source, module):
    assert paper_imports(source, module)


@pytest.mark.parametrize("source, module", [
    ("from .papers import x", "longjump_ocp.studies"),
    ("from . import plots", "longjump_ocp.studies"),
    ("from ..studies import Change", "longjump_ocp.paper.targets"),
])
def test_the_import_check_passes_other_imports(source, module):
    assert paper_imports(source, module) == []


def test_the_core_never_imports_the_paper():
    modules = _core_modules()
    assert len(modules) > 10 and PACKAGE / "simulate.py" in modules
    bad = {}
    for path in modules:
        # "longjump_ocp.ocp.__init__" for a package: its relative imports start at the package
        name = ".".join(("longjump_ocp", *path.relative_to(PACKAGE).with_suffix("").parts))
        found = paper_imports(path.read_text(), name)
        if found:
            bad[str(path.relative_to(PACKAGE))] = found
    # config.TASK_SECTIONS, the table of task sections, names the paper's modules that declare
    # theirs (fig7, replicate): imported only to check or document a file's such section
    declared = {repr(m) for m in lj.config.TASK_SECTIONS.values() if m.startswith("longjump_ocp.paper.")}
    assert sorted(text.split(": ", 1)[1] for text in bad.pop("config/registry.py", [])) == sorted(declared)
    assert bad == {}


# --------------------------------------------------------------------------- paper numbers, once

def numbers(source: str) -> list[tuple[float, int]]:
    """(value, line) of every numeric literal in ``source``, a negative literal with its sign."""
    tree = ast.parse(source)
    negative = {id(n.operand) for n in ast.walk(tree) if isinstance(n, ast.UnaryOp)
                and isinstance(n.op, ast.USub) and isinstance(n.operand, ast.Constant)}
    literals = [n for n in ast.walk(tree) if isinstance(n, ast.Constant)
                and isinstance(n.value, (int, float)) and not isinstance(n.value, bool)]
    return [(-float(n.value) if id(n) in negative else float(n.value), n.lineno) for n in literals]


#: Target numbers that also mean other things in the engine (defaults, grid values, step counts,
#: unit factors), so their literals elsewhere are not paper numbers.
ORDINARY = {-4.0, -2.0, 0.05, 1.0, 3.0, 5.0, 8.0, 9.0, 10.0, 14.0, 25.0, 30.0, 60.0, 80.0}


def _distinctive() -> set[float]:
    vals = {float(v) for t in targets.TARGETS.values() for v in (t.value, t.low, t.high) if v is not None}
    return vals - ORDINARY


def test_the_check_for_paper_numbers_finds_them():
    """The old report held the phi0 changes as literals inside a closure: the check finds them."""
    assert {-19.0, -38.0, 6.3, 280.0} <= _distinctive()
    old = "paper = {160.0: -19.0, 150.0: -38.0}[phi]\nverdict_value(x, 6.3, 0.05)\n"
    assert {x for x, _ in numbers(old)} & _distinctive() == {-19.0, -38.0, 6.3}


def test_no_paper_number_outside_the_targets():
    """Every module but paper/targets.py (the replication code included) reads the paper's numbers
    from the targets."""
    distinctive = _distinctive()
    hits = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "paper" / "targets.py":
            continue
        found = [f"{line}: {x:g}" for x, line in numbers(path.read_text()) if x in distinctive]
        if found:
            hits[str(path.relative_to(PACKAGE))] = found
    assert hits == {}


def test_every_target_is_well_formed_and_says_where_it_is():
    seen = set()
    for group, ts in targets.GROUPS.items():
        assert ts, group
        for t in ts:
            assert t.id not in seen
            seen.add(t.id)
            assert "Fig." in t.where or "Results" in t.where, t.id
            assert (t.low is None) == (t.high is None), t.id
            if t.low is not None:
                assert t.value is None and t.low < t.high, t.id
            if "{}" in t.words:  # the paper's statement quotes the number: it has one
                assert t.number and t.number in t.paper, t.id
            assert "{" not in t.paper + t.item + t.band_text, t.id
    assert seen == set(targets.TARGETS)
    assert targets.TARGETS["phi0_160.distance"].paper == "-19 cm"
    assert targets.TARGETS["phi0_150.distance"].paper == "-38 cm"
    assert targets.TARGETS["fig2.distance"].paper == "6.3 m"


def test_an_unknown_target_names_the_known_ones():
    with pytest.raises(KeyError, match="no paper target 'fig9.x'; known: fig2.distance"):
        targets.target("fig9.x")


def test_the_one_at_a_time_table_exists_once():
    """The replication's one-at-a-time rows and the sensitivity report's paper column are the same
    records."""
    assert [c for c, _ in PAPER_CHANGES.changes] == [o.change for o in targets.ONE_AT_A_TIME]
    assert [p for _, p in PAPER_CHANGES.changes] == [o.target.paper for o in targets.ONE_AT_A_TIME]
    assert PAPER_CHANGES.changes[0][1] == "-24 %" and PAPER_CHANGES.changes[-1][1] == "< 3 %"
    assert not hasattr(sensitivity_report, "PAPER_CHANGES")


# --------------------------------------------------------------------------- result folders re-run

FIG7_SMALL = """\
touchdown: {vertical_speed: 0.0, speed: 9.0}
optimize:
  decision:
    touchdown.angle_of_attack: {min: 50, max: 89, guess: 65}
  intervals: 20
  refine_check: false
  continuation: {key: touchdown.speed, values: [9, 8]}
fig7:
  variants:
    muscle: {alpha_range: [50, 89]}
"""


def test_fig7_folder_loads_back_and_its_config_reruns_it(tmp_path, capsys):
    (tmp_path / "f7.yaml").write_text(FIG7_SMALL)
    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["fig7", str(tmp_path / "f7.yaml"), "--out", str(first), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    data = fig7.load(first)
    assert data == json.loads(json.dumps(printed))
    assert data["muscle"]["status"] == ["optimal", "optimal"]
    assert math.isclose(data["muscle"]["optimisation"][0], data["muscle"]["sweep"][0], abs_tol=0.5)
    cfg, problem, variants = lj.load_fig7(first / "config.yaml")
    assert cfg == lj.load_fig7(tmp_path / "f7.yaml")[0]
    assert variants == {"muscle": {"changes": {}, "alpha_range": (50.0, 89.0)}}
    assert main(["fig7", str(first / "config.yaml"), "--out", str(again)]) == 0
    assert fig7.load(again) == data


def test_a_fig7_folder_always_has_the_config_that_reruns_it(tmp_path):
    """Its config.yaml re-loads as the config, problem and variants that made the data, and a
    save without the config and problem is refused (a folder without config.yaml does not load)."""
    cfg, problem, _ = lj.load_fig7(REPO / "configs" / "fig7.yaml")
    data = {"muscle": {"changes": {"muscle.force_length": True}, "alpha_range": [52.0, 88.0], "speeds": [9.0],
                       "optimisation": [60.0], "sweep": [60.0]}}
    with pytest.raises(TypeError, match="problem"):
        lj.save_fig7(data, tmp_path / "x", cfg)
    out = lj.save_fig7(data, tmp_path / "y", cfg, problem, figures=False)
    again_cfg, again_problem, variants = lj.load_fig7(out / "config.yaml")
    assert again_cfg == cfg and again_problem == problem
    assert variants == {"muscle": {"changes": {"muscle.force_length": True}, "alpha_range": (52.0, 88.0)}}
    (out / "config.yaml").unlink()
    with pytest.raises(lj.ResultFolderError):
        fig7.load(out)


def test_sensitivity_folder_loads_back_and_its_config_reruns_it(tmp_path):
    src = (REPO / "configs" / "sensitivity_fig2.yaml").read_text().replace(
        "quantity: distance", "quantity: contact_time")  # no finite changes: quick
    (tmp_path / "s.yaml").write_text(src)
    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["sensitivity", str(tmp_path / "s.yaml"), "--out", str(first)]) == 0
    doc = sensitivity_report.load_report(first)
    assert doc["quantity"] == "contact_time" and "finite_changes" not in doc
    cfg, spec = lj.load_sensitivity(first / "config.yaml")
    assert (cfg, spec) == lj.load_sensitivity(tmp_path / "s.yaml")
    assert main(["sensitivity", str(first / "config.yaml"), "--out", str(again)]) == 0
    doc2 = sensitivity_report.load_report(again)
    assert doc2["value"] == doc["value"] and doc2["gradient"] == doc["gradient"]


@pytest.mark.slow
def test_sensitivity_folder_at_the_optimum_reruns_it(tmp_path):
    """At the optimum (the optimize section in config.yaml): the same optimum and derivatives (~25 s:
    two optimisations, each with ten re-optimised one-at-a-time changes)."""
    first, again = stated.folder("sensitivity", "sensitivity_optimum"), tmp_path / "again"  # shared run
    assert main(["sensitivity", str(first / "config.yaml"), "--out", str(again)]) == 0
    a, b = sensitivity_report.load_report(first), sensitivity_report.load_report(again)
    assert b["value"] == a["value"] and b["gradient"] == a["gradient"]
    assert [r["reported"] for r in a["finite_changes"]] == [p for _, p in PAPER_CHANGES.changes]


# --------------------------------------------------------------------------- verdicts read the targets

def _fig2_rows_for(distance: float, angle: float) -> dict:
    from types import SimpleNamespace

    from longjump_ocp.paper import cases, verdicts

    summary = {"distance": distance, "flight_distance": distance - 0.3, "x_E": 0.3,
               "takeoff_angle_deg": angle}
    fig2 = SimpleNamespace(ok=True, summary=summary, reason="")
    data = {r: cases.Data(lj.load_config(None), {"fig2": fig2}) for r in cases.READINGS}
    return verdicts.build_rows(data)


def test_the_verdicts_use_the_targets_value_and_tolerance():
    d, a = targets.TARGETS["fig2.distance"], targets.TARGETS["fig2.takeoff_angle"]
    inside = _fig2_rows_for(d.value + 0.9 * d.tolerance, a.value - 0.9 * a.tolerance)
    outside = _fig2_rows_for(d.value - 2 * d.tolerance, a.value + 2 * a.tolerance)
    assert inside["fig2.distance"]["verdict_default"] == "agrees"
    assert inside["fig2.takeoff_angle"]["verdict_default"] == "agrees"
    assert outside["fig2.distance"]["verdict_default"].startswith(f"differs: 6.20 m vs {d.value:g} m (")
    assert outside["fig2.takeoff_angle"]["verdict_default"].startswith(f"differs: 16.0° vs {a.value:g}° (")
    # a row whose stage has no result says why, the others are unaffected
    assert inside["fig2.peak_grf"]["verdict_default"] == "not computed: KeyError: 'peak_grf'"


def test_fig7_draws_the_sweep_where_it_can_be_seen():
    """Was: the dotted sweep lines the title promised lay hidden under the optimisation's lines."""
    from longjump_ocp.plotting.paper import fig7_figure as figure

    data = {"muscle": {"speeds": [6, 9, 12], "optimisation": [67.4, 66.9, 67.2], "sweep": [67.5, 66.9, 67.1]}}
    ax = figure(data).axes[0]
    by_gid = {line.get_gid(): line for line in ax.lines}
    opt, sweep = by_gid["muscle optimisation"], by_gid["muscle sweep"]
    assert sweep.get_zorder() > opt.get_zorder() and sweep.get_linestyle() == "None"
    assert sweep.get_marker() not in (None, "None", "") and sweep.get_markersize() > opt.get_markersize()
    assert "open squares: sweep" in ax.get_title()
