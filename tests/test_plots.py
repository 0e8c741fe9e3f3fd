"""Tests of longjump_ocp.plots on a synthetic result built from analytic time series."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure

from longjump_ocp.plotting import jump as plots

T_END = 0.1  # contact time of the synthetic jump [s]
N = 334      # samples; chosen so that no analytic turning point falls on a sample


def _synthetic_result():
    """A result whose lengths turn at known instants.

    l_CE turns at 25 and 75 ms (two transitions), l_SE at 50 ms (one), l_MTC at 40 ms (one), the
    leg at 30 and 90 ms (two). Forces, strains and powers are smooth shapes with distinct scales so that
    a wrong unit conversion or a swapped series shows up.
    """
    t = np.linspace(0.0, T_END, N)
    w = 2 * np.pi / T_END
    hump = np.sin(np.pi * t / T_END)  # 0 at touch-down and take-off, 1 in the middle
    l_ce = 0.08 + 0.005 * np.sin(w * t)
    l_se = 0.42 + 0.02 * hump
    l_mtc = 0.5 + 0.03 * np.sin(0.5 * np.pi * t / 0.04)  # turns at 40 ms within [0, 100] ms
    leg = 0.80 - 0.05 * np.sin(0.5 * np.pi * t / 0.03)   # shortest at 30 ms, again longest at 90 ms
    series = {
        "t": t, "x": -0.4 + 9.0 * t, "y": np.full(N, 0.7), "vx": np.full(N, 9.0),
        "vy": np.zeros(N), "l_CE": l_ce, "v_CE": 0.005 * w * np.cos(w * t), "l_MTC": l_mtc,
        "l_SE": l_se, "F_G": 4600.0 * hump, "F_MTC": 22900.0 * hump, "F_SE": 22900.0 * hump,
        "F_CE": 22000.0 * hump, "F_PE": 900.0 * hump**2, "eps_CE": 0.15 * hump,
        "eps_SE": 0.05 * hump, "eps_PE": 0.02 * hump, "knee_angle": 170.0 - 45.0 * hump,
        "leg_length": leg, "leg_angle": 60.0 + 40.0 * t / T_END,
        "P_CE": -3000.0 * np.sin(w * t), "P_SE": 2000.0 * np.cos(w * t),
        "P_PE": 100.0 * hump, "energy": 3500.0 - 2870.0 * t,
        "W_CE": -np.cumsum(hump), "W_SE": np.zeros(N), "W_PE": np.zeros(N),
    }
    series["P_MTC"] = series["P_CE"] + series["P_SE"] + series["P_PE"]
    summary = {"distance": 6.194, "contact_time": T_END, "takeoff_angle_deg": 12.83,
               "energy_ratio": 0.9292, "peak_grf": 4640.0, "status": "ok", "ending": "grf_zero"}
    return SimpleNamespace(series=series, summary=summary)


@pytest.fixture
def res():
    return _synthetic_result()


def _line(ax, gid):
    """The single line with ``gid`` in ``ax``."""
    found = [line for line in ax.lines if line.get_gid() == gid]
    assert len(found) == 1, f"expected one line with gid {gid!r}, found {len(found)}"
    return found[0]


def _data_gids(ax):
    """Gids of the lines that show data (not the zero line, not the legend helper)."""
    return sorted(line.get_gid() for line in ax.lines
                  if line.get_gid() not in ("zero", "legend transitions"))


def _legend_texts(ax):
    return [text.get_text() for text in ax.get_legend().get_texts()]


# --- transition detection ---------------------------------------------------------------------

def test_transitions_are_the_local_extrema_of_the_samples():
    length = np.array([0.0, 1.0, 2.0, 1.5, 1.0, 1.2, 3.0])
    np.testing.assert_array_equal(plots.transition_indices(length), [2, 4])


def test_a_flat_run_between_opposite_motions_gives_one_transition_at_its_middle():
    length = np.array([0.0, 1.0, 2.0, 2.0, 2.0, 2.0, 2.0, 1.0])
    np.testing.assert_array_equal(plots.transition_indices(length), [4])


def test_a_pause_within_one_direction_is_not_a_transition():
    length = np.array([0.0, 1.0, 1.0, 1.0, 2.0])
    assert plots.transition_indices(length).size == 0


def test_round_off_in_a_plateau_is_not_a_transition():
    length = np.array([0.0, 1.0, 1.0 + 1e-13, 1.0 - 1e-13, 1.0, 2.0])
    assert plots.transition_indices(length).size == 0


def test_monotone_short_constant_and_nan_lengths_have_no_transitions():
    assert plots.transition_indices(np.linspace(0, 1, 50)).size == 0
    assert plots.transition_indices([1.0, 2.0]).size == 0
    assert plots.transition_indices(np.ones(10)).size == 0
    assert plots.transition_indices(np.full(10, np.nan)).size == 0
    np.testing.assert_array_equal(plots.transition_indices([0.0, 1.0, np.nan, 0.5, 0.0]), [1])


# --- Fig. 2 -----------------------------------------------------------------------------------

def test_fig2a_plots_forces_in_kn_against_time_in_ms(res):
    fig = plots.fig2a_forces(res)
    assert isinstance(fig, Figure)
    ax, = fig.axes
    assert _data_gids(ax) == ["F_G", "F_MTC"]
    s = res.series
    for key in ("F_G", "F_MTC"):
        line = _line(ax, key)
        np.testing.assert_allclose(line.get_xdata(), s["t"] * 1000)
        np.testing.assert_allclose(line.get_ydata(), s[key] / 1000)
    assert "[ms]" in ax.get_xlabel() and "[kN]" in ax.get_ylabel()
    assert len(_legend_texts(ax)) == 2


def test_fig2a_corner_text_gives_distance_and_contact_time(res):
    ax, = plots.fig2a_forces(res).axes
    text, = [t.get_text() for t in ax.texts if t.get_gid() == "summary"]
    assert "6.19 m" in text and "100.0 ms" in text
    ax, = plots.fig2a_forces(res, annotate=False).axes
    assert not ax.texts


def test_fig2b_plots_strains_in_percent(res):
    ax, = plots.fig2b_strains(res).axes
    assert _data_gids(ax) == ["eps_CE", "eps_SE"]
    for key in ("eps_CE", "eps_SE"):
        line = _line(ax, key)
        np.testing.assert_allclose(line.get_xdata(), res.series["t"] * 1000)
        np.testing.assert_allclose(line.get_ydata(), res.series[key] * 100)
    assert "[%]" in ax.get_ylabel() and "[ms]" in ax.get_xlabel()


# --- Fig. 3 -----------------------------------------------------------------------------------

LOOPS = {"MTC": ("l_MTC", "F_MTC"), "CE": ("l_CE", "F_CE"), "SE": ("l_SE", "F_SE"),
         "PE": ("l_CE", "F_PE")}


def test_fig3a_plots_each_loop_in_kn_against_cm_from_touchdown(res):
    ax, = plots.fig3a_mtc_work_loops(res).axes
    expected = sorted([*LOOPS, *(f"{name} transitions" for name in LOOPS)])
    assert _data_gids(ax) == expected
    for name, (length_key, force_key) in LOOPS.items():
        line = _line(ax, name)
        length = res.series[length_key]
        np.testing.assert_allclose(line.get_xdata(), (length - length[0]) * 100)
        np.testing.assert_allclose(line.get_ydata(), res.series[force_key] / 1000)
    assert _legend_texts(ax) == ["MTC", "CE", "SE", "PE", "shortening ↔ lengthening"]
    assert "[cm]" in ax.get_xlabel() and "[kN]" in ax.get_ylabel()


@pytest.mark.parametrize(("name", "turns_ms"),
                         [("MTC", [40.0]), ("CE", [25.0, 75.0]), ("SE", [50.0]), ("PE", [25.0, 75.0])])
def test_fig3a_circles_sit_where_the_length_rate_changes_sign(res, name, turns_ms):
    ax, = plots.fig3a_mtc_work_loops(res).axes
    loop, markers = _line(ax, name), _line(ax, f"{name} transitions")
    t_ms = res.series["t"] * 1000
    dt_ms = t_ms[1] - t_ms[0]
    xdata, ydata = np.asarray(loop.get_xdata()), np.asarray(loop.get_ydata())
    marker_x = np.asarray(markers.get_xdata())
    assert marker_x.size == len(turns_ms)
    for mx, my, turn in zip(marker_x, markers.get_ydata(), turns_ms, strict=True):
        i = int(np.flatnonzero(xdata == mx)[0])  # the marker is a vertex of the drawn loop ...
        assert ydata[i] == my
        assert abs(t_ms[i] - turn) <= dt_ms  # ... the sample next to the analytic turning point
        # ... and a local extremum: the length rate changes sign there (a tie counts as flat)
        near = xdata[i - 2:i + 3]
        assert xdata[i] in (near.max(), near.min())
        assert near.min() < xdata[i] or xdata[i] < near.max()


def test_fig3b_plots_grf_against_leg_shortening_with_circles_at_turns(res):
    ax, = plots.fig3b_leg_work_loop(res).axes
    assert _data_gids(ax) == ["F_G", "F_G transitions"]
    leg, f_g = res.series["leg_length"], res.series["F_G"]
    loop = _line(ax, "F_G")
    np.testing.assert_allclose(loop.get_xdata(), (leg[0] - leg) * 100)
    np.testing.assert_allclose(loop.get_ydata(), f_g / 1000)
    markers = _line(ax, "F_G transitions")
    late = res.series["t"] > 0.06
    # shortest (most compressed) near 30 ms, then longest again near 90 ms
    turns = [int(np.argmin(leg)), int(np.flatnonzero(late)[np.argmax(leg[late])])]
    np.testing.assert_allclose(markers.get_xdata(), (leg[0] - leg[turns]) * 100)
    np.testing.assert_allclose(markers.get_ydata(), f_g[turns] / 1000)
    assert "[cm]" in ax.get_xlabel() and "[kN]" in ax.get_ylabel()


# --- Fig. 4 -----------------------------------------------------------------------------------

def test_fig4_plots_power_in_kw_against_time_in_ms(res):
    ax, = plots.fig4_power(res).axes
    keys = ["P_CE", "P_MTC", "P_PE", "P_SE"]
    assert _data_gids(ax) == keys
    for key in keys:
        line = _line(ax, key)
        np.testing.assert_allclose(line.get_xdata(), res.series["t"] * 1000)
        np.testing.assert_allclose(line.get_ydata(), res.series[key] / 1000)
    assert _legend_texts(ax) == ["MTC", "CE", "SE", "PE"]
    assert "[kW]" in ax.get_ylabel() and "[ms]" in ax.get_xlabel()


# --- axes, panel, files -----------------------------------------------------------------------

@pytest.mark.parametrize("draw", [plots.fig2a_forces, plots.fig2b_strains,
                                  plots.fig3a_mtc_work_loops, plots.fig3b_leg_work_loop,
                                  plots.fig4_power])
def test_drawing_into_a_given_axes_returns_its_figure(res, draw):
    fig = Figure()
    left, right = fig.subplots(1, 2)
    assert draw(res, ax=right) is fig
    assert right.lines and not left.lines
    sub_ax = fig.subfigures(1, 1).add_subplot()  # inside a SubFigure: still the savable Figure
    assert draw(res, ax=sub_ax) is fig


def test_missing_series_is_named_in_the_error(res):
    del res.series["F_PE"]
    with pytest.raises(KeyError, match="F_PE"):
        plots.fig3a_mtc_work_loops(res)


def test_panel_has_the_five_plots_and_a_summary(res):
    fig = plots.figure_panel(res)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 6
    titles = [ax.get_title() for ax in fig.axes]
    assert [title.split()[:2] for title in titles[:5]] == [
        ["Fig.", "2A"], ["Fig.", "2B"], ["Fig.", "4"], ["Fig.", "3A"], ["Fig.", "3B"]]
    assert titles[5] == "Summary"
    summary_text, = [t.get_text() for t in fig.axes[5].texts]
    for part in ("6.19 m", "100.0 ms", "12.8°", "0.929", "4.64 kN", "status: ok",
                 "ending: grf_zero"):
        assert part in summary_text
    fig.canvas.draw()  # the whole layout renders without error


def test_summary_skips_missing_entries_and_wraps_the_reason():
    assert plots._summary_lines({"distance": 6.0, "ending": None}) == ["distance 6.00 m"]
    lines = plots._summary_lines({"status": "no_takeoff", "reason": "no take-off " * 8})
    assert lines[0] == "status: no_takeoff"
    assert len(lines) > 2 and all(len(line) <= 40 for line in lines)


@pytest.mark.parametrize("fmt", ["png", "svg"])
def test_save_figures_writes_five_non_empty_files(res, tmp_path, fmt):
    folder = tmp_path / "new" / "figures"
    paths = plots.save_figures(res, folder, fmt=fmt)
    assert [p.name for p in paths] == [f"{n}.{fmt}" for n in
                                       ("fig2a", "fig2b", "fig3a", "fig3b", "fig4")]
    for path in paths:
        assert isinstance(path, Path) and path.parent == folder
        assert path.stat().st_size > 1000
    if fmt == "png":
        assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plots_never_touch_pyplot(tmp_path):
    """Building and saving figures must not import pyplot (no global figure state, headless-safe)."""
    paths = [str(Path(__file__).parent), str(Path(plots.__file__).parents[2])]
    code = (
        f"import sys; sys.path[:0] = {paths!r}\n"
        "import test_plots\n"
        "from longjump_ocp.plotting import jump as plots\n"
        "res = test_plots._synthetic_result()\n"
        f"plots.figure_panel(res); plots.save_figures(res, {str(tmp_path)!r})\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
