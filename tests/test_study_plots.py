"""Tests of longjump_ocp.plotting.study on synthetic study results with analytic surfaces, and one real
(small) study run on the batch engine."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from longjump_ocp.config import Config, load_config
from longjump_ocp.plotting import study as study_plots
from longjump_ocp.studies import Axis, Change, Study, StudyResult, run_study

ALPHAS = np.linspace(50.0, 85.0, 36)  # [deg]
SPEEDS = np.linspace(3.0, 12.0, 10)   # [m/s]
A_PEAK = 67.0                         # [deg] ridge of the synthetic distance surface
NO_TAKEOFF_CORNER = 8                 # flat angles at low speed: no take-off (status 6) ...
HIP_CELL = (9, 35)                    # ... and one cell with the hip on the ground (status 3)


def _surfaces(alpha, speed):
    """Analytic outputs of a grid; distance is a paraboloid with its ridge at A_PEAK."""
    distance = 9.0 - 0.004 * (alpha - A_PEAK) ** 2 - 0.05 * (speed - 12.0) ** 2
    return {
        "distance": distance,
        "flight_distance": distance - 0.3,
        "x_E": np.full_like(distance, 0.3),
        "energy_ratio": 0.95 + 0.004 * (alpha - A_PEAK) - 0.002 * (speed - 8.0),  # ~0.8 .. 1.1
        "takeoff_angle_deg": 30.0 - 0.3 * (alpha - 50.0) - 1.0 * speed,
        "contact_time": 0.25 - 0.015 * speed + 0.0005 * (alpha - 50.0),  # [s]
    }


def _grid_result():
    alpha, speed = np.meshgrid(ALPHAS, SPEEDS)  # shape (ny, nx)
    results = _surfaces(alpha, speed)
    status = np.ones(alpha.shape, dtype=int)
    corner = (alpha < 56.0) & (speed < 5.5)
    status[corner] = 6
    status[HIP_CELL] = 3
    for k in results:
        results[k][status != 1] = np.nan
    alpha_opt = [{"y": float(v), "alpha_opt": A_PEAK + 0.1 * (v - 8.0), "distance": 9.0,
                  "grid_alpha": 67.0, "at_grid_edge": False} for v in SPEEDS]
    alpha_opt[0]["at_grid_edge"] = True
    study = Study("grid", Axis("touchdown.angle_of_attack", tuple(ALPHAS)),
                  Axis("touchdown.speed", tuple(SPEEDS)))
    return StudyResult(config=Config(), study=study, results=results, status=status, alpha_opt=alpha_opt)


def _line_result():
    results = _surfaces(ALPHAS, 9.0)
    status = np.ones(ALPHAS.shape, dtype=int)
    status[:3] = 4  # knee collapse at the flattest angles
    status[-1] = 6
    for k in results:
        results[k][status != 1] = np.nan
    study = Study("grid", Axis("touchdown.angle_of_attack", tuple(ALPHAS)))
    return StudyResult(config=Config(), study=study, results=results, status=status,
                       alpha_opt=[{"y": None, "alpha_opt": 66.6, "distance": 8.55}])


CHANGES = (Change("muscle.mass", factor=0.5), Change("muscle.mass", factor=2.0),
           Change("muscle.eccentric_enhancement", value=1.4), Change("muscle.max_stress", factor=0.1))
OAT_DISTANCE = np.array([6.3, 4.8, 7.9, 5.8, np.nan])


def _oat_result():
    status = np.array([1, 1, 2, 1, 6])
    results = {k: np.where(status == 6, np.nan, OAT_DISTANCE) for k in
               ("distance", "flight_distance", "x_E", "takeoff_angle_deg", "energy_ratio", "contact_time")}
    return StudyResult(config=Config(), study=Study("one_at_a_time", changes=CHANGES), results=results,
                       status=status)


@pytest.fixture
def grid():
    return _grid_result()


def _by_gid(items, gid):
    found = [a for a in items if a.get_gid() == gid]
    assert len(found) == 1, f"expected one artist with gid {gid!r}, found {len(found)}"
    return found[0]


def _legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def _finite_range(a, scale=1.0):
    a = np.asarray(a, dtype=float) * scale
    return np.nanmin(a), np.nanmax(a)


# --- contour ----------------------------------------------------------------------------------

def test_contour_draws_labelled_levels_within_the_data_range(grid):
    fig = study_plots.contour(grid, "distance")
    assert isinstance(fig, Figure)
    ax, = fig.axes
    cs = _by_gid(ax.collections, "distance")
    lo, hi = _finite_range(grid.results["distance"])
    assert len(cs.levels) >= 3
    assert np.all((cs.levels > lo) & (cs.levels < hi))
    labels = [float(t.get_text()) for t in cs.labelTexts]
    assert labels and all(lo < v < hi for v in labels)
    assert set(labels) <= set(np.round(cs.levels, 10))
    assert ax.get_xlabel() == "angle of attack α0 [deg]"
    assert ax.get_ylabel() == "approach speed v0,x [m/s]"
    assert "[m]" in ax.get_title()
    fig.canvas.draw()


def test_contour_lines_follow_the_analytic_surface(grid):
    ax, = study_plots.contour(grid, "distance", levels=[8.0]).axes
    cs = _by_gid(ax.collections, "distance")
    verts = np.concatenate([p.vertices for p in cs.get_paths() if len(p.vertices)])
    a, v = verts[:, 0], verts[:, 1]
    d = _surfaces(a, v)["distance"]
    # linear interpolation between grid nodes of a quadratic: error <= h^2/8 * |d''|
    h_a, h_v = ALPHAS[1] - ALPHAS[0], SPEEDS[1] - SPEEDS[0]
    tol = (h_a**2 * 0.008 + h_v**2 * 0.1) / 8
    np.testing.assert_allclose(d, 8.0, atol=tol)


def test_energy_ratio_is_contoured_in_percent(grid):
    ax, = study_plots.contour(grid, "energy_ratio").axes
    cs = _by_gid(ax.collections, "energy_ratio")
    lo, hi = _finite_range(grid.results["energy_ratio"], 100.0)
    assert np.all((cs.levels > lo) & (cs.levels < hi))
    assert "[%]" in ax.get_title()


def test_contact_time_is_contoured_in_ms(grid):
    ax, = study_plots.contour(grid, "contact_time").axes
    cs = _by_gid(ax.collections, "contact_time")
    lo, hi = _finite_range(grid.results["contact_time"], 1000.0)
    assert np.all((cs.levels > lo) & (cs.levels < hi))
    assert "[ms]" in ax.get_title()


def test_no_takeoff_cells_are_a_hatched_region_named_in_the_legend(grid):
    ax, = study_plots.contour(grid, "takeoff_angle_deg").axes
    region = _by_gid(ax.collections, "no_takeoff")
    assert list(region.hatches) == [study_plots.NO_TAKEOFF_HATCH]
    # the region covers the no-take-off corner and not the take-off plane
    paths = region.get_paths()
    inside = lambda x, y: any(p.contains_point((x, y)) for p in paths)  # noqa: E731
    assert inside(51.0, 3.5) and not inside(70.0, 9.0)
    n_corner = int(((ALPHAS[None, :] < 56) & (SPEEDS[:, None] < 5.5)).sum())
    text, = [t for t in _legend_texts(ax) if t.startswith("no take-off")]
    assert text == f"no take-off ({n_corner + 1} cells: {n_corner} no takeoff, 1 hip on ground)"
    assert "[deg]" in ax.get_title()


def test_alpha_opt_ridge_goes_through_the_given_points(grid):
    ax, = study_plots.contour(grid).axes
    ridge = _by_gid(ax.lines, "alpha_opt")
    np.testing.assert_array_equal(ridge.get_xdata(), [e["alpha_opt"] for e in grid.alpha_opt])
    np.testing.assert_array_equal(ridge.get_ydata(), SPEEDS)
    assert "α_opt (refined)" in _legend_texts(ax)


def test_alpha_opt_ridge_skips_rows_without_an_optimum(grid):
    grid.alpha_opt[2]["alpha_opt"] = float("nan")
    ax, = study_plots.contour(grid).axes
    ridge = _by_gid(ax.lines, "alpha_opt")
    np.testing.assert_array_equal(ridge.get_ydata(), np.delete(SPEEDS, 2))


def test_no_ridge_when_x_is_not_alpha_and_other_keys_are_labelled(grid):
    study = Study("grid", Axis("muscle.area_ratio", tuple(ALPHAS)), Axis("muscle.fibre_length_ratio",
                                                                         tuple(SPEEDS / 100)))
    res = StudyResult(grid.config, study, grid.results, grid.status, alpha_opt=grid.alpha_opt)
    ax, = study_plots.contour(res).axes
    assert not [line for line in ax.lines if line.get_gid() == "alpha_opt"]
    assert ax.get_xlabel() == "area ratio R_A [-]" and ax.get_ylabel() == "relative fibre length R_ℓ [-]"


def test_contour_without_missing_cells_has_no_region(grid):
    grid.status[:] = 1
    for k, v in _surfaces(*np.meshgrid(ALPHAS, SPEEDS)).items():
        grid.results[k] = v
    ax, = study_plots.contour(grid).axes
    assert not [c for c in ax.collections if c.get_gid() == "no_takeoff"]
    assert _legend_texts(ax) == ["α_opt (refined)"]


def test_contour_when_nothing_took_off_says_so(grid):
    grid.status[:] = 6
    grid.alpha_opt = []
    ax, = study_plots.contour(grid).axes
    assert _by_gid(ax.texts, "empty").get_text() == "no take-off in any cell"
    _by_gid(ax.collections, "no_takeoff")
    assert _legend_texts(ax) == [f"no take-off ({grid.status.size} cells: {grid.status.size} no takeoff)"]


def test_contour_into_given_axes_returns_its_figure(grid):
    fig = Figure()
    left, right = fig.subplots(1, 2)
    assert study_plots.contour(grid, ax=right) is fig
    assert right.collections and not left.collections


def test_wrong_kind_or_shape_is_a_clear_error(grid):
    with pytest.raises(ValueError, match="2-D grid"):
        study_plots.contour(_line_result())
    with pytest.raises(ValueError, match="1-D grid"):
        study_plots.line(grid)
    with pytest.raises(ValueError, match="one_at_a_time"):
        study_plots.one_at_a_time_bars(grid)
    with pytest.raises(KeyError, match="nonsense"):
        study_plots.contour(grid, "nonsense")
    grid.results["distance"] = grid.results["distance"].T
    with pytest.raises(ValueError, match="shape"):
        study_plots.contour(grid)


# --- alpha_opt curve and lines ----------------------------------------------------------------

def test_alpha_opt_curve_plots_alpha_opt_against_y(grid):
    ax, = study_plots.alpha_opt_curve(grid).axes
    curve = _by_gid(ax.lines, "alpha_opt")
    np.testing.assert_array_equal(curve.get_xdata(), SPEEDS)
    np.testing.assert_array_equal(curve.get_ydata(), [e["alpha_opt"] for e in grid.alpha_opt])
    assert curve.get_marker() == "o"
    edge = _by_gid(ax.lines, "alpha_opt at grid edge")
    np.testing.assert_array_equal(edge.get_xdata(), SPEEDS[:1])
    assert ax.get_xlabel() == "approach speed v0,x [m/s]"
    assert ax.get_ylabel() == "optimal angle of attack α_opt [deg]"


def test_alpha_opt_curve_needs_alpha_opt(grid):
    grid.alpha_opt = []
    with pytest.raises(ValueError, match="alpha_opt"):
        study_plots.alpha_opt_curve(grid)


@pytest.mark.parametrize(("quantity", "scale"), [("distance", 1.0), ("energy_ratio", 100.0),
                                                 ("takeoff_angle_deg", 1.0), ("contact_time", 1000.0)])
def test_line_plots_the_quantity_in_plotted_units(quantity, scale):
    res = _line_result()
    ax, = study_plots.line(res, quantity).axes
    curve = _by_gid(ax.lines, quantity)
    np.testing.assert_array_equal(curve.get_xdata(), ALPHAS)
    np.testing.assert_allclose(curve.get_ydata(), res.results[quantity] * scale)
    spans = [p for p in ax.patches if p.get_gid() == "no_takeoff"]
    assert len(spans) == 2  # the first three cells and the last one
    assert _by_gid(ax.lines, "alpha_opt").get_xdata()[0] == 66.6
    assert _legend_texts(ax) == ["no take-off (4 cells: 3 knee collapse, 1 no takeoff)",
                                 "α_opt (refined) = 66.6°"]
    assert ax.get_xlabel() == "angle of attack α0 [deg]"


# --- one at a time ----------------------------------------------------------------------------

def test_one_at_a_time_bars_are_the_percent_change_vs_the_baseline():
    res = _oat_result()
    ax, = study_plots.one_at_a_time_bars(res).axes
    bars = [_by_gid(ax.patches, f"change {i}") for i in range(1, len(CHANGES) + 1)]
    widths = np.array([b.get_width() for b in bars])
    expected = 100 * (OAT_DISTANCE[1:] / OAT_DISTANCE[0] - 1)
    np.testing.assert_allclose(widths, expected)  # NaN where there was no take-off
    assert np.isnan(widths[-1])
    assert [t.get_text() for t in ax.get_yticklabels()] == [  # names and symbols, not config keys
        "muscle mass m_MTC ×0.5", "muscle mass m_MTC ×2", "eccentric enhancement N_ECC = 1.4",
        "fibre stress σ_max ×0.1"]
    assert _by_gid(ax.texts, "no_takeoff 4").get_text() == "no take-off"
    assert _by_gid(ax.texts, "value 1").get_text() == f"{expected[0]:+.1f} %"
    assert "[%]" in ax.get_xlabel() and "6.30 m" in ax.get_title()


# --- files ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("make", "names"), [
    (_grid_result, ["distance", "energy_ratio", "takeoff_angle", "alpha_opt"]),
    (_line_result, ["distance", "energy_ratio", "takeoff_angle"]),
    (_oat_result, ["one_at_a_time"]),
])
def test_save_study_figures_writes_non_empty_files(tmp_path, make, names):
    folder = tmp_path / "new" / "figures"
    paths = study_plots.save_study_figures(make(), folder)
    assert [p.name for p in paths] == [f"{n}.png" for n in names]
    for path in paths:
        assert path.parent == folder and path.stat().st_size > 1000
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_save_study_figures_skips_alpha_opt_without_optimum(tmp_path, grid):
    grid.alpha_opt = []
    paths = study_plots.save_study_figures(grid, tmp_path, fmt="svg")
    assert [p.name for p in paths] == ["distance.svg", "energy_ratio.svg", "takeoff_angle.svg"]


def test_study_plots_never_touch_pyplot(tmp_path):
    paths = [str(Path(__file__).parent), str(Path(study_plots.__file__).parents[2])]
    code = (
        f"import sys; sys.path[:0] = {paths!r}\n"
        "import test_study_plots as t\n"
        "from longjump_ocp.plotting import study as study_plots\n"
        "for make in (t._grid_result, t._line_result, t._oat_result):\n"
        f"    study_plots.save_study_figures(make(), {str(tmp_path)!r})\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


# --- a real study -----------------------------------------------------------------------------

def test_a_small_real_study_plots(tmp_path):
    study = Study("grid", Axis("touchdown.angle_of_attack", tuple(np.linspace(55, 80, 6))),
                  Axis("touchdown.speed", (6.0, 9.0)))
    res = run_study(load_config(None, ["touchdown.vertical_speed=0"]), study)
    ax, = study_plots.contour(res).axes
    cs = _by_gid(ax.collections, "distance")
    lo, hi = _finite_range(res.results["distance"])
    assert np.all((cs.levels > lo) & (cs.levels < hi))
    ridge = _by_gid(ax.lines, "alpha_opt")
    np.testing.assert_allclose(ridge.get_ydata(), [6.0, 9.0])
    assert np.all((55 <= ridge.get_xdata()) & (ridge.get_xdata() <= 80))
    paths = study_plots.save_study_figures(res, tmp_path)
    assert [p.name for p in paths] == ["distance.png", "energy_ratio.png", "takeoff_angle.png",
                                       "alpha_opt.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_a_grid_with_a_single_row_writes_its_figures_without_contours(tmp_path):
    study = Study("grid", Axis("touchdown.angle_of_attack", (55.0, 65.0)), Axis("touchdown.speed", (9.0,)))
    res = run_study(load_config(None), study)
    names = {p.stem for p in study_plots.save_study_figures(res, tmp_path)}
    assert "distance" not in names and names <= {"alpha_opt"}


def test_contour_labels_are_never_clipped_at_the_frame():
    """Was: the Fig. 5 label "8" sat on the top edge, half cut off."""
    import longjump_ocp as lj
    from longjump_ocp.studies import Axis, Study

    cfg = lj.load_config(None, ["touchdown.vertical_speed=0"])
    res = lj.run_study(cfg, Study("grid", Axis("touchdown.angle_of_attack", tuple(np.linspace(50, 85, 15))),
                                  Axis("touchdown.speed", tuple(np.linspace(3, 12, 12)))))
    ax = lj.plotting.study.contour(res).axes[0]
    labels = [t for t in ax.texts if t.get_text().replace(".", "", 1).isdigit()]
    assert labels and not any(t.get_clip_on() for t in labels)


# --------------------------------------------------------------------------------------------------
# xarray Datasets

def _contour_data(fig):
    ax, = fig.axes
    cs = _by_gid(ax.collections, "distance")
    return [np.asarray(cs.levels)] + [p.vertices for p in cs.get_paths()]


def test_a_grid_as_a_dataset_plots_as_the_result_itself(grid):
    ds = grid.to_xarray()
    for a, b in zip(_contour_data(study_plots.contour(grid)), _contour_data(study_plots.contour(ds)),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    ax, = study_plots.contour(ds).axes
    ridge = _by_gid(ax.lines, "alpha_opt")
    y, alpha, _ = study_plots._alpha_opt_points(grid)
    np.testing.assert_allclose(ridge.get_xdata(), alpha)
    np.testing.assert_allclose(ridge.get_ydata(), y)
    assert _legend_texts(ax) == _legend_texts(study_plots.contour(grid).axes[0])  # same reasons
    ax, = study_plots.alpha_opt_curve(ds).axes
    np.testing.assert_allclose(_by_gid(ax.lines, "alpha_opt").get_ydata(), alpha)


def test_a_factorial_design_cut_to_two_axes_plots_its_numbers():
    from longjump_ocp.studies import parse_study, run_design

    study = parse_study({"kind": "factorial", "axes": [
        {"key": "muscle.mass", "values": [3, 5]},
        {"key": "touchdown.speed", "values": [8, 9, 10]},
        {"key": "muscle.max_stress", "values": [2.5e5, 3e5, 3.5e5]}], "alpha_opt": [55, 75]})
    ds = run_design(load_config(None, ["touchdown.vertical_speed=0"]), study)
    cut = ds.sel({"muscle.mass": 5})
    res = study_plots.as_result(cut)
    assert (res.study.y.key, res.study.x.key) == ("touchdown.speed", "muscle.max_stress")
    np.testing.assert_array_equal(res.results["distance"], ds.distance.values[1])
    np.testing.assert_array_equal(res.results["alpha_opt"], ds.alpha_opt.values[1])
    for q in ("distance", "alpha_opt"):
        ax, = study_plots.contour(cut, q).axes
        cs = _by_gid(ax.collections, q)
        lo, hi = np.nanmin(ds[q].values[1]), np.nanmax(ds[q].values[1])
        assert np.all((np.asarray(cs.levels) > lo) & (np.asarray(cs.levels) < hi))  # levels inside the data
    ax, = study_plots.line(cut.sel({"touchdown.speed": 9.0}), "distance").axes
    np.testing.assert_array_equal(_by_gid(ax.lines, "distance").get_ydata(), ds.distance.values[1, 1])
    with pytest.raises(ValueError, match=r"one or two dimensions named by model keys.*select the others"):
        study_plots.contour(ds)
