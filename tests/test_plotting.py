"""plotting/: every figure of the package is drawn there, in one style, its axes labelled by name,
symbol and unit (never by a raw config key); matplotlib is imported only when a figure is drawn."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_plots import _synthetic_result
from test_study_plots import SPEEDS, _grid_result, _line_result, _oat_result

from longjump_ocp.config import key_reference
from longjump_ocp.plotting import continuation, fit, gsa, jump, labels, paper, sensitivity, study
from longjump_ocp.studies import StudyResult
from longjump_ocp.summary import SUMMARY_UNITS

PACKAGE = Path(__file__).resolve().parents[1] / "longjump_ocp"

# --------------------------------------------------------------------------- no figure outside plotting/

#: What only drawing code calls: matplotlib's figure and axes methods.
DRAWING = {"savefig", "subplots", "add_subplot", "subplots_adjust", "barh", "imshow", "errorbar", "axhline",
           "axvline", "axhspan", "set_xlabel", "set_ylabel", "suptitle", "contourf", "clabel", "colorbar"}


def drawing_lines(source: str) -> list[str]:
    """Where ``source`` draws: its imports of matplotlib and its calls of :data:`DRAWING` methods
    (``line N: what``)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
            found += [f"line {node.lineno}: import {n}" for n in names if n.split(".")[0] == "matplotlib"]
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", None) in DRAWING:
            found.append(f"line {node.lineno}: .{node.func.attr}(")
    return found


def test_the_check_finds_drawing_code():
    assert drawing_lines("from matplotlib.figure import Figure")
    assert drawing_lines("fig = new_figure()\nax = fig.subplots()\nax.barh([0], [1])")
    assert drawing_lines("fig.savefig('a.png', dpi=120)")
    assert drawing_lines("import matplotlib.pyplot as plt")
    assert drawing_lines("from .plotting import study\nstudy.contour(res)\nstyle.save(fig, p)") == []


def test_no_module_outside_plotting_draws():
    """Was: figures drawn in plots.py, study_plots.py, sensitivity_report.py, gsa_report.py,
    fit/report.py, paper/figures.py, paper/fig7.py and ocp/continuation_result.py."""
    outside = [p for p in sorted(PACKAGE.rglob("*.py")) if "plotting" not in p.relative_to(PACKAGE).parts]
    assert len(outside) > 30 and PACKAGE / "results.py" in outside
    drawn = {str(p.relative_to(PACKAGE)): found for p in outside if (found := drawing_lines(p.read_text()))}
    assert drawn == {}


# --------------------------------------------------------------------------- labels


@pytest.mark.parametrize(("key", "text"), [
    ("muscle.max_stress", "fibre stress σ_max [Pa]"),
    ("takeoff_angle_deg", "take-off angle β [deg]"),
    ("touchdown.angle_of_attack", "angle of attack α0 [deg]"),
    ("muscle.area_ratio", "area ratio R_A [-]"),
    ("muscle.mass", "muscle mass m_MTC [kg]"),
    ("muscle.density", "MTC density ρ_MTC [kg/m³]"),
    ("body.gravity", "gravitational acceleration g [m/s²]"),
    ("muscle.max_strain_rate", "fibre strain rate ε̇_max [1/s]"),
    ("contact_time", "contact time t_c [ms]"),
    ("energy_ratio", "take-off / touch-down mechanical energy E_E/E_0 [%]"),
])
def test_a_key_is_labelled_by_name_symbol_and_unit(key, text):
    assert labels.label(key) == text


def test_every_numeric_model_key_has_a_unit_and_no_raw_key():
    numeric = [r.key for r in key_reference() if r.kind == "number" and r.key.split(".")[0] in
               ("body", "muscle", "elastic", "spring_mass", "touchdown", "activation")]
    assert len(numeric) > 25
    for key in numeric:
        text = labels.label(key)
        assert re.search(r"\[[^\]]+\]$", text) and key not in text and "." not in text.split("[")[0], text


#: stored unit -> plotted unit: the factor (independent of the table under test)
CONVERSIONS = {("m", "m"): 1.0, ("s", "ms"): 1e3, ("-", "%"): 100.0, ("deg", "deg"): 1.0, ("N", "kN"): 1e-3}


def test_each_quantity_is_plotted_in_its_stored_unit_times_its_factor():
    shared = [q for q in labels.QUANTITIES if q in SUMMARY_UNITS]
    assert {"distance", "contact_time", "energy_ratio", "takeoff_angle_deg"} <= set(shared)
    for q in shared:
        quantity = labels.QUANTITIES[q]
        assert CONVERSIONS[(SUMMARY_UNITS[q], quantity.unit)] == quantity.factor, q


@pytest.mark.parametrize(("unit", "text"), [("m s^-1", "m/s"), ("kg m^-3", "kg/m³"), ("s^-1", "1/s"),
                                            ("N m^-1", "N/m"), ("Pa", "Pa"), ("-", "-")])
def test_units_are_written_as_text(unit, text):
    assert labels.unit_text(unit) == text


# --------------------------------------------------------------------------- every figure's labels

#: Raw names no label may show: config keys, and the summary's keys with an underscore
#: (``takeoff_angle_deg``), except those that are symbols themselves (``x_E``).
SYMBOLS = {q.symbol for q in labels.QUANTITIES.values()}
RAW = sorted({r.key for r in key_reference() if "." in r.key}
             | {k for k in SUMMARY_UNITS if "_" in k and k not in SYMBOLS}, key=len, reverse=True)


def _raw_names(text: str) -> list[str]:
    return [k for k in RAW if re.search(rf"(?<![\w.]){re.escape(k)}(?![\w])", text)]


def _rows(n=3, ending=("tendon_slack",) * 3):
    return [{"touchdown.speed": 7.0 + i, "status": "optimal",
             "decision": {"touchdown.angle_of_attack": 60.0 + i},
             "distance": 6.0 + 0.1 * i, "resimulated_distance": 6.0 + 0.1 * i, "ending": ending[i]}
            for i in range(n)]


def _tornado_doc():
    return {"quantity": "distance", "at": "fixed_technique",
            "elasticity": {"muscle.max_stress": 0.42, "muscle.mass": -0.13, "touchdown.speed": 1.21}}


def _gsa_doc(method="morris"):
    keys = {"muscle.max_stress": [2e5, 4e5], "muscle.mass": [3.0, 5.0]}
    one = dict.fromkeys(keys, 0.1)
    idx = {"mu_star": one, "mu_star_conf": one, "sigma": one, "sigma_conf": one, "S1": one, "S1_conf": one,
           "ST": one, "ST_conf": one}
    return {"method": method, "keys": keys, "outputs": ["distance", "contact_time"], "confidence": 0.95,
            "analysed_jumps": 40, "indices": {"distance": idx, "contact_time": idx}}


def _fit_summary():
    keys = ["muscle.max_stress", "muscle.area_ratio"]
    return {"parameters": keys, "correlation": {a: {b: 1.0 if a == b else 0.3 for b in keys} for a in keys},
            "optimum": {"decision": {"touchdown.angle_of_attack": 66.0}, "distance": 6.3,
                        "std_error": {"touchdown.angle_of_attack": 0.4, "distance": 0.02}},
            "contact_time": {"data": 0.1, "model": 0.102}}


READING = "default reading (λ = 1.4)"


def _paper_study():
    res = _grid_result()
    res.study = type(res.study)("grid", res.study.x, type(res.study.y)("muscle.mass", tuple(SPEEDS)))
    return res


FIGURES = {
    "jump panel": lambda: jump.figure_panel(_synthetic_result()),
    "controls": lambda: jump.controls_figure({"activation.excitation": [0.2, 0.9]}, [0.0, 0.05, 0.1]),
    "contour": lambda: study.contour(_grid_result(), "energy_ratio"),
    "alpha_opt": lambda: study.alpha_opt_curve(_grid_result()),
    "line": lambda: study.line(_line_result(), "contact_time"),
    "one at a time": lambda: study.one_at_a_time_bars(_oat_result()),
    "tornado": lambda: sensitivity.tornado(_tornado_doc()),
    "gsa morris": lambda: gsa.bar_chart(_gsa_doc()),
    "gsa sobol": lambda: gsa.bar_chart(_gsa_doc("sobol")),
    "fit channels": lambda: fit.channels_figure(np.linspace(0, 0.1, 5), {"Fx": np.ones(5), "y": np.ones(5)},
                                                {"Fx": np.ones(5), "y": np.ones(5)}, ["Fx", "y"],
                                                {"Fx": "N", "y": "m"}, _fit_summary()),
    "fit correlation": lambda: fit.correlation_figure(_fit_summary()),
    "fit optimum": lambda: fit.optimum_figure(_fit_summary()),
    "continuation": lambda: continuation.continuation_figure("touchdown.speed", _rows(),
                                                             ["touchdown.angle_of_attack"]),
    "fig6": lambda: paper.fig6_figure([("A", _paper_study()), ("B", "no take-off")], READING),
    "alpha_opt vs v0": lambda: paper.alpha_opt_figure(
        [("muscle model", "m", _grid_result(), ("k", "-", "o"))], (55.0, 75.0, "°"), (50.0, 85.0)),
    "fig7": lambda: paper.fig7_figure({"muscle": {"speeds": [7, 8, 9], "optimisation": [60, 61, 62],
                                                  "sweep": [60, 61, 62], "ending": ["tendon_slack"] * 3}}),
}


@pytest.mark.parametrize("name", FIGURES)
def test_every_axis_label_is_a_symbol_with_a_unit_and_no_text_a_raw_key(name):
    fig = FIGURES[name]()
    axis_labels = [t for ax in fig.axes for t in (ax.get_xlabel(), ax.get_ylabel()) if t]
    assert axis_labels or name == "fit correlation"
    for text in axis_labels:
        assert re.search(r"\[[^\]]+\]", text), f"{name}: axis label without a unit: {text!r}"
    texts = axis_labels + [ax.get_title() for ax in fig.axes] + [
        t.get_text() for ax in fig.axes for t in (*ax.get_yticklabels(), *ax.get_xticklabels())]
    texts += [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    raw = {t: _raw_names(t) for t in texts if _raw_names(t)}
    assert raw == {}, f"{name}: raw keys in {raw}"


# --------------------------------------------------------------------------- what the figures say


def test_a_fit_optimum_on_its_bound_is_marked_so():
    summary = _fit_summary()
    summary["optimum"]["decision"]["touchdown.knee_angle"] = 175.0
    summary["optimum"]["std_error"]["touchdown.knee_angle"] = 0.0
    summary["optimum"]["at_bound"] = {"touchdown.angle_of_attack": False, "touchdown.knee_angle": True}
    summary["optimum"]["on_bound"] = [{"key": "touchdown.knee_angle", "bound": "upper", "value": 175.0}]
    fig = fit.optimum_figure(summary)
    notes = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert notes.count("on its upper bound") == 1
    marked = [line.get_gid() for ax in fig.axes for line in ax.lines if line.get_gid()]
    assert "touchdown.knee_angle bound" in marked and "touchdown.angle_of_attack bound" not in marked


def test_tornado_bars_carry_their_values_largest_on_top():
    """Was: bars without their values, ticks named by config keys."""
    ax, = sensitivity.tornado(_tornado_doc()).axes
    bars = [p for p in ax.patches if p.get_width() != 0]
    assert [round(b.get_width(), 6) for b in bars] == [-0.13, 0.42, 1.21]  # largest |e| on top
    values = sorted((t for t in ax.texts if (t.get_gid() or "").startswith("value")),
                    key=lambda t: t.get_gid())
    assert [t.get_text() for t in values] == ["-0.130", "+0.420", "+1.210"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["muscle mass m_MTC", "fibre stress σ_max",
                                                            "approach speed v0,x"]
    lo, hi = ax.get_xlim()
    assert lo < -0.13 and hi > 1.21  # room for the values beyond the bars


def _ending_grid(codes):
    """The synthetic grid with the best cell of each speed ending by ``codes[j]``."""
    res = _grid_result()
    col = int(np.argmin(np.abs(np.asarray(res.study.x.values) - 67.0)))
    for j, code in enumerate(codes):
        res.status[j, col] = code
    return res


def test_the_alpha_opt_curve_marks_where_the_take_off_ending_changes():
    codes = [1] * 6 + [2] * 4  # tendon slack up to 8 m/s, knee extension from 9 m/s
    ax, = study.alpha_opt_curve(_ending_grid(codes)).axes
    marks = [line for line in ax.lines if line.get_gid() == "ending change"]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(0.5 * (SPEEDS[5] + SPEEDS[6]))
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "take-off ending: tendon slack → knee extension" in legend
    ax, = study.alpha_opt_curve(_ending_grid([1] * 10)).axes
    assert not [line for line in ax.lines if line.get_gid() == "ending change"]


def test_fig7_marks_where_a_variants_optimal_ending_changes():
    data = {"muscle": {"speeds": [7, 8, 9], "optimisation": [60, 61, 62], "sweep": [60, 61, 62],
                       "ending": ["tendon_slack", "knee_extension", "knee_extension"]}}
    ax, = paper.fig7_figure(data).axes
    marks = [line for line in ax.lines if line.get_gid() == "muscle ending change"]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(7.5)


def test_fig6_titles_read_cleanly():
    """Was: "Fig. 6A: m_MTC (default reading (λ = 1.4))"."""
    fig = paper.fig6_figure([("A", _paper_study()), ("B", "no take-off")], READING)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["Fig. 6A: muscle mass m_MTC [kg]", "Fig. 6B"]
    assert fig.get_suptitle().endswith(": default reading (λ = 1.4)") and "((" not in fig.get_suptitle()
    assert isinstance(_paper_study(), StudyResult)


# --------------------------------------------------------------------------- matplotlib only when drawing

def test_importing_every_plotting_module_imports_no_matplotlib_until_a_figure_is_drawn():
    code = ("import sys; import longjump_ocp.cli\n"
            "from longjump_ocp.plotting import style, labels, jump, study, sensitivity, gsa, fit, paper, "
            "continuation\n"
            "print('matplotlib' in sys.modules)\n"
            "labels.label('muscle.max_stress'); print('matplotlib' in sys.modules)\n"
            "style.new_figure(); print('matplotlib' in sys.modules, 'matplotlib.pyplot' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "False", "True", "False"]
