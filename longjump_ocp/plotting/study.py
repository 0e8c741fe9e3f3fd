"""The figures of parameter studies: the paper's Figs. 5, 6 and 7 (Seyfarth, Blickhan & Van Leeuwen,
2000).

Every function takes a :class:`~longjump_ocp.studies.StudyResult` and returns a
:class:`matplotlib.figure.Figure` in the style of :mod:`.style`. The grid plots also take an
``xarray.Dataset`` with one or two dimensions named by model keys (a grid's
:meth:`~longjump_ocp.studies.result.StudyResult.to_xarray`, or a factorial design's Dataset cut to two axes
with ``ds.sel``): :func:`as_result`.

- :func:`contour`: a 2-D grid study as labelled contour lines, as in Figs. 5 and 6 (x: the study's x
  key, usually alpha0; y: its y key, e.g. v0, m_MTC, R_A, R_l). Cells that did not take off are a grey
  hatched region; along alpha0 the refined optimum alpha_opt is drawn as a thick ridge line.
- :func:`alpha_opt_curve`: alpha_opt against the y values, as in Fig. 7 (open circles: the muscle
  model), where the take-off ending of the best cell changes marked.
- :func:`line`: a 1-D grid study, one quantity against the x key.
- :func:`one_at_a_time_bars`: % change in distance of each one-at-a-time change vs the baseline.
- :func:`save_study_figures`: the files for a study folder.

Plotted units (:data:`~.labels.QUANTITIES`): distance [m], energy ratio as the percentage of
take-off to touch-down mechanical energy [%], take-off velocity angle [deg], contact time [ms];
axis values in config units, every axis labelled by :func:`~.labels.label`.

Gids: the contour set and the 1-D line carry the quantity name (e.g. ``"distance"``), the no-take-off
region ``"no_takeoff"``, the optimum ``"alpha_opt"`` (optima at the edge of the alpha0 grid, not
bracketed by it, ``"alpha_opt at grid edge"``), a change of the take-off ending along the optimum
``"ending change"``, one-at-a-time bars ``"change <i>"``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

from ..model import TAKEOFF_CODES, from_code
from ..studies import ALPHA, StudyResult
from .labels import factor, label, tick
from .style import (
    CONTOUR_FIGSIZE,
    LEGEND_SIZE,
    STUDY_DPI,
    figure_and_axes,
    panel_and_axes,
    save_as,
    zero_line,
)

N_LEVELS = 10  # about this many contour lines by default
CLABEL_FORMAT = "%.4g"  # levels are round numbers: no trailing zeros

#: File stem of each quantity in :func:`save_study_figures`.
_FILES = (("distance", "distance"), ("energy_ratio", "energy_ratio"), ("takeoff_angle_deg", "takeoff_angle"))

NO_TAKEOFF_FACE = "0.85"
NO_TAKEOFF_HATCH = "//"
#: Cells that took off outside the plausibility limits: a pale red, cross-hatched region.
IMPLAUSIBLE_FACE, IMPLAUSIBLE_EDGE, IMPLAUSIBLE_HATCH = "#f6d5d5", "tab:red", "xx"
RIDGE_COLOR = "tab:red"
ENDING_COLOR = "0.45"


# --------------------------------------------------------------------------------------------------
# helpers

def _quantity(res, quantity: str, shape: tuple) -> np.ndarray:
    """``quantity`` in plotted units, NaN wherever the cell did not take off; checks the shape."""
    if quantity not in res.results:
        raise KeyError(f"study results lack {quantity!r}; they have {sorted(res.results)}")
    z = np.asarray(res.results[quantity], dtype=float)
    if z.shape != shape:
        raise ValueError(f"results[{quantity!r}] has shape {z.shape}, the study axes give {shape}")
    return np.where(_no_takeoff(res, shape), np.nan, z * factor(quantity))


def _no_takeoff(res, shape: tuple) -> np.ndarray:
    status = np.asarray(res.status)
    if status.shape != shape:
        raise ValueError(f"status has shape {status.shape}, the study axes give {shape}")
    return ~np.isin(status, TAKEOFF_CODES)


def _implausible(res, shape: tuple) -> np.ndarray:
    """The cells that took off outside the config's plausibility limits (none if unknown)."""
    pl = getattr(res, "plausible", None)
    if pl is None:
        return np.zeros(shape, dtype=bool)
    return (np.asarray(pl).reshape(shape) == 0) & ~_no_takeoff(res, shape)


def _implausible_handle(mask: np.ndarray) -> Patch:
    from matplotlib.patches import Patch

    n = int(mask.sum())
    return Patch(facecolor=IMPLAUSIBLE_FACE, edgecolor=IMPLAUSIBLE_EDGE, hatch=IMPLAUSIBLE_HATCH,
                 label=f"outside the plausibility limits ({n} cell{'s' if n != 1 else ''})")


def _spans(ax, xs: np.ndarray, mask: np.ndarray, gid: str, **style) -> None:
    """One vertical span per run of consecutive masked cells of a 1-D grid."""
    edges = _edges(xs)
    starts = np.flatnonzero(mask & ~np.r_[False, mask[:-1]])
    stops = np.flatnonzero(mask & ~np.r_[mask[1:], False])
    for i, j in zip(starts, stops, strict=True):
        ax.axvspan(min(edges[i], edges[j + 1]), max(edges[i], edges[j + 1]), linewidth=0, zorder=0,
                   gid=gid, **style)


def _no_takeoff_label(res, mask: np.ndarray) -> str:
    """``"no take-off (N cells: 3 no takeoff, 1 hip on ground)"``, most frequent reason first."""
    counts = sorted(res.reason_counts().items(), key=lambda kv: (-kv[1], kv[0]))
    reasons = ", ".join(f"{n} {name.replace('_', ' ')}" for name, n in counts)
    n = int(mask.sum())
    return f"no take-off ({n} cell{'s' if n != 1 else ''}: {reasons})"


def _no_takeoff_handle(label: str) -> Patch:
    from matplotlib.patches import Patch

    return Patch(facecolor=NO_TAKEOFF_FACE, edgecolor="0.4", hatch=NO_TAKEOFF_HATCH, label=label)


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around grid values: midpoints inside, half a spacing beyond the ends."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _levels(finite: np.ndarray, levels):
    """Contour levels strictly inside the data range: round numbers from a MaxNLocator (``levels``
    None: about :data:`N_LEVELS`; an int: about that many), or the given sequence as it is.

    Matplotlib keeps auto levels outside the data (as empty contours, with empty labels), so they
    are chosen here, where every level drawn is a level that exists in the data."""
    if levels is not None and not isinstance(levels, (int, np.integer)):
        return np.asarray(levels, dtype=float)
    lo, hi = float(finite.min()), float(finite.max())
    nbins = N_LEVELS if levels is None else max(int(levels), 1)
    from matplotlib.ticker import MaxNLocator

    ticks = MaxNLocator(nbins=nbins + 1, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    inside = ticks[(ticks > lo) & (ticks < hi)]
    return inside if inside.size else np.array([0.5 * (lo + hi)])


def _alpha_opt_points(res) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y, alpha_opt, at_grid_edge) of the entries of ``res.alpha_opt`` with a finite optimum."""
    rows = [e for e in (res.alpha_opt or [])
            if e.get("y") is not None and np.isfinite(float(e.get("alpha_opt", np.nan)))]
    y = np.array([float(e["y"]) for e in rows])
    alpha = np.array([float(e["alpha_opt"]) for e in rows])
    edge = np.array([bool(e.get("at_grid_edge", False)) for e in rows], dtype=bool)
    return y, alpha, edge


def as_result(res):
    """``res`` itself, or, for an ``xarray.Dataset`` with one or two key dimensions (a grid's, or a
    factorial design's cut to one or two axes), the :class:`~longjump_ocp.studies.StudyResult` the
    plots read (:meth:`~longjump_ocp.studies.result.StudyResult.from_xarray`)."""
    if hasattr(res, "data_vars"):
        return StudyResult.from_xarray(res)
    return res


def _require_grid(res, dims: int, what: str):
    st = res.study
    if st.kind != "grid" or st.x is None or (st.y is not None) != (dims == 2):
        have = "a one-at-a-time study" if st.kind != "grid" else (
            "a 2-D grid" if st.y is not None else "a 1-D grid")
        raise ValueError(f"{what} needs a {dims}-D grid study (x{' and y' if dims == 2 else ' only'}); "
                         f"this is {have}")


def _title(quantity: str) -> str:
    return label(quantity)


# --------------------------------------------------------------------------------------------------
# grid studies

def _draw_unclipped(texts) -> None:
    """Contour labels are drawn whole: matplotlib places some at the frame, where the axes clip
    them (a label cannot move without leaving a gap in its line, so it is drawn unclipped)."""
    for text in texts:
        text.set_clip_on(False)


def contour(res, quantity="distance", ax=None, levels=None) -> Figure:
    """A 2-D grid study as labelled contour lines (paper Figs. 5A/B/C and 6A/B/C).

    Plotted: the x key's values on x, the y key's on y (config units), contour lines of ``quantity``
    in plotted units (see :data:`~.labels.QUANTITIES`: energy ratio in %, contact time in ms). Cells that did
    not take off are a grey hatched region, its legend entry giving their number and reasons. When
    x is alpha0 and the study has ``alpha_opt``, the refined optimum is a thick line through
    (alpha_opt, y), legend "α_opt (refined)".

    Args:
        res: :class:`~longjump_ocp.studies.StudyResult` of a grid study with x and y axes;
            ``res.results[quantity]`` and ``res.status`` of shape (ny, nx), ny, nx >= 2; or an
            ``xarray.Dataset`` with two key dimensions (y, x) (:func:`as_result`).
        quantity: a key of ``res.results``.
        ax: axes to draw into; a new figure when None.
        levels: contour levels in plotted units (drawn as given), or about how many round-numbered
            levels inside the data range to choose (about :data:`N_LEVELS` when None).

    Returns:
        The figure holding the axes.
    """
    res = as_result(res)
    _require_grid(res, 2, "contour")
    xs, ys = np.asarray(res.study.x.values, float), np.asarray(res.study.y.values, float)
    shape = (ys.size, xs.size)
    if min(shape) < 2:
        raise ValueError(f"contour needs at least 2 values on each axis; the grid is {shape} (ny, nx)")
    z = _quantity(res, quantity, shape)
    mask = _no_takeoff(res, shape)
    fig, ax = panel_and_axes(ax, CONTOUR_FIGSIZE)
    X, Y = np.meshgrid(xs, ys)
    handles = []

    finite = z[np.isfinite(z)]
    if finite.size and np.ptp(finite) > 0:
        cs = ax.contour(X, Y, np.ma.masked_invalid(z), levels=_levels(finite, levels), colors="black",
                        linewidths=0.8)
        cs.set_gid(quantity)
        _draw_unclipped(ax.clabel(cs, fmt=CLABEL_FORMAT, fontsize=LEGEND_SIZE))
    else:  # nothing to contour: say so rather than leave an empty frame
        msg = "no take-off in any cell" if not finite.size else f"constant {finite[0]:.4g}"
        ax.text(0.5, 0.5, msg, transform=ax.transAxes, ha="center", va="center", gid="empty")

    if mask.any():
        legend = _no_takeoff_label(res, mask)
        if mask.all():
            region = ax.fill_between(_edges(xs)[[0, -1]], ys[0], ys[-1], facecolor=NO_TAKEOFF_FACE,
                                     hatch=NO_TAKEOFF_HATCH, edgecolor="0.4", linewidth=0)
        else:
            region = ax.contourf(X, Y, mask.astype(float), levels=[0.5, 1.5], colors=[NO_TAKEOFF_FACE],
                                 hatches=[NO_TAKEOFF_HATCH], zorder=0.5)
        region.set_gid("no_takeoff")
        handles.append(_no_takeoff_handle(legend))
    implausible = _implausible(res, shape)
    if implausible.any():
        region = ax.contourf(X, Y, implausible.astype(float), levels=[0.5, 1.5], colors=[IMPLAUSIBLE_FACE],
                             hatches=[IMPLAUSIBLE_HATCH], zorder=0.5)
        region.set_gid("implausible")
        handles.append(_implausible_handle(implausible))

    if res.study.x.key == ALPHA:
        y_opt, a_opt, _ = _alpha_opt_points(res)
        if y_opt.size:
            (ridge,) = ax.plot(a_opt, y_opt, color=RIDGE_COLOR, linewidth=2.5, marker="o", markersize=3,
                               label="α_opt (refined)", gid="alpha_opt", zorder=3)
            handles.append(ridge)

    ax.set(xlabel=label(res.study.x.key), ylabel=label(res.study.y.key),
           title=_title(quantity), xlim=(xs.min(), xs.max()), ylim=(ys.min(), ys.max()))
    if handles:
        # below the axes: inside, any place would hide contour lines or their labels
        ax.legend(handles=handles, fontsize=LEGEND_SIZE, loc="upper center", bbox_to_anchor=(0.5, -0.13),
                  frameon=False)
    return fig


def alpha_opt_curve(res, ax=None) -> Figure:
    """Optimal angle of attack against the y values (paper Fig. 7, open circles: the muscle model).

    Plotted: the y key's values on x (config units), alpha_opt [deg] on y, one circle per y value
    with a take-off (gid ``"alpha_opt"``). Optima on the first or last alpha0 grid value are not
    bracketed by the grid (the true optimum may lie outside it): they are marked with crosses, gid
    ``"alpha_opt at grid edge"``.
    """
    res = as_result(res)
    _require_grid(res, 2, "alpha_opt_curve")
    if res.study.x.key != ALPHA or not res.alpha_opt:
        raise ValueError(f"alpha_opt_curve needs a study with x = {ALPHA} and alpha_opt entries")
    fig, ax = figure_and_axes(ax)
    y, alpha, edge = _alpha_opt_points(res)
    _mark_ending_changes(ax, *_ridge_endings(res))
    ax.plot(y, alpha, color="black", marker="o", markerfacecolor="white", label="α_opt (refined)",
            gid="alpha_opt")
    if edge.any():
        ax.plot(y[edge], alpha[edge], linestyle="none", marker="x", color=RIDGE_COLOR, markersize=8,
                label="at grid edge (not bracketed)", gid="alpha_opt at grid edge")
    if not y.size:
        ax.text(0.5, 0.5, "no take-off for any y value", transform=ax.transAxes, ha="center",
                va="center", gid="empty")
    ax.set(xlabel=label(res.study.y.key), ylabel=label("alpha_opt"),
           title="Optimal angle of attack")
    ax.legend(fontsize=LEGEND_SIZE)
    return fig


def _ridge_endings(res) -> tuple[list[float], list[str]]:
    """The y values along the optimum and how the jump of the best grid cell at each ends (its
    take-off status: ``tendon_slack``, ``knee_extension``, ...); rows without a take-off are left
    out. Empty when the study does not say which cell was best."""
    xs = np.asarray(res.study.x.values, float)
    status = np.asarray(res.status)
    ys, endings = [], []
    for j, e in enumerate(res.alpha_opt or []):
        grid = e.get("grid_alpha")
        if grid is None or not np.isfinite(float(grid)) or status.ndim != 2:
            continue
        i = int(np.argmin(np.abs(xs - float(grid))))
        if int(status[j, i]) in TAKEOFF_CODES:
            ys.append(float(e["y"]))
            endings.append(str(from_code(status[j, i])))
    return ys, endings


def _mark_ending_changes(ax, ys: list[float], endings: list[str]) -> None:
    """A dotted vertical line halfway between two y values whose optimal jumps end differently,
    labelled with the two endings (``tendon slack → knee extension``)."""
    for k in range(1, len(ys)):
        if endings[k] != endings[k - 1]:
            change = f"{endings[k - 1]} → {endings[k]}".replace("_", " ")
            ax.axvline(0.5 * (ys[k] + ys[k - 1]), color=ENDING_COLOR, linestyle=":", linewidth=1.2,
                       label=f"take-off ending: {change}", gid="ending change")


def line(res, quantity="distance", ax=None) -> Figure:
    """A 1-D grid study: ``quantity`` (plotted units) against the x key's values (gid = quantity).

    Cells that did not take off are gaps in the line under grey hatched spans; along alpha0 the
    refined optimum is a vertical line (gid ``"alpha_opt"``). ``res`` may be an ``xarray.Dataset``
    with one key dimension (:func:`as_result`).
    """
    res = as_result(res)
    _require_grid(res, 1, "line")
    xs = np.asarray(res.study.x.values, float)
    shape = (xs.size,)
    z = _quantity(res, quantity, shape)
    mask = _no_takeoff(res, shape)
    fig, ax = figure_and_axes(ax)
    ax.plot(xs, z, color="black", marker="." if xs.size <= 50 else None, gid=quantity,
            label=_title(quantity))
    handles = []
    if mask.any():
        _spans(ax, xs, mask, "no_takeoff", facecolor=NO_TAKEOFF_FACE, hatch=NO_TAKEOFF_HATCH, edgecolor="0.4")
        handles.append(_no_takeoff_handle(_no_takeoff_label(res, mask)))
    implausible = _implausible(res, shape)
    if implausible.any():
        _spans(ax, xs, implausible, "implausible", facecolor=IMPLAUSIBLE_FACE, hatch=IMPLAUSIBLE_HATCH,
               edgecolor=IMPLAUSIBLE_EDGE)
        handles.append(_implausible_handle(implausible))
    if res.study.x.key == ALPHA and res.alpha_opt:
        a = float(res.alpha_opt[0].get("alpha_opt", np.nan))
        if np.isfinite(a):
            handles.append(ax.axvline(a, color=RIDGE_COLOR, linewidth=2, gid="alpha_opt",
                                      label=f"α_opt (refined) = {a:.1f}°"))
    ax.set(xlabel=label(res.study.x.key), ylabel=_title(quantity), title=_title(quantity))
    if handles:
        ax.legend(handles=handles, fontsize=LEGEND_SIZE)
    return fig


# --------------------------------------------------------------------------------------------------
# one-at-a-time

def _change_tick(change) -> str:
    """A one-at-a-time change as a tick label: ``fibre stress σ_max ×2``, ``knee angle φ0 = 160``."""
    how = f"×{change.factor:g}" if change.factor is not None else f"= {change.value:g}"
    return f"{tick(change.key)} {how}"


def one_at_a_time_bars(res, ax=None) -> Figure:
    """Horizontal bars: % change in jumping distance of each change vs the baseline (first entry).

    Bar i (gid ``"change <i>"``, i from 1) has width ``100 (d_i / d_0 - 1)``; a change without a
    take-off has a NaN width and is marked "no take-off" with its reason; one outside the
    plausibility limits is hatched and labelled "(implausible)". Each change is labelled by its
    key's name and symbol and the change (``fibre stress σ_max ×2``), the first change on top.
    """
    if res.study.kind != "one_at_a_time":
        raise ValueError(f"one_at_a_time_bars needs a one_at_a_time study; this is a {res.study.kind} study")
    labels = ["baseline", *res.study.changes]
    d = np.asarray(res.results["distance"], dtype=float)
    status = np.asarray(res.status)
    if d.shape != (len(labels),) or status.shape != d.shape:
        raise ValueError(f"distance {d.shape} and status {status.shape} must have one entry per change "
                         f"and the baseline ({len(labels)})")
    took = np.isin(status, TAKEOFF_CODES)
    d = np.where(took, d, np.nan)
    pct = 100.0 * (d[1:] / d[0] - 1.0)
    # wide enough for the change labels, tall enough for the bars
    fig, ax = panel_and_axes(ax, (7.5, max(3.0, 1.5 + 0.45 * pct.size)))
    pos = np.arange(pct.size)
    colors = ["tab:blue" if p >= 0 else "tab:red" for p in np.nan_to_num(pct)]
    bars = ax.barh(pos, pct, color=colors, height=0.6)
    implausible = _implausible(res, d.shape)
    for i, (bar, p) in enumerate(zip(bars, pct, strict=True), start=1):
        bar.set_gid(f"change {i}")
        if implausible[i]:  # outside the plausibility limits: hatched, and said in its label
            bar.set(hatch=IMPLAUSIBLE_HATCH, edgecolor=IMPLAUSIBLE_EDGE, alpha=0.6)
        if np.isfinite(p):
            mark = " (implausible)" if implausible[i] else ""
            ax.annotate(f"{p:+.1f} %{mark}", (p, i - 1), xytext=(4 if p >= 0 else -4, 0),
                        textcoords="offset points", ha="left" if p >= 0 else "right", va="center",
                        fontsize=LEGEND_SIZE, gid=f"value {i}")
        else:
            why = "baseline did not take off" if not took[0] else str(from_code(status[i]))
            text = "no take-off" if why == "no_takeoff" else f"no take-off ({why.replace('_', ' ')})"
            ax.annotate(text, (0, i - 1), ha="center", va="center", fontsize=LEGEND_SIZE, color="0.3",
                        bbox={"facecolor": NO_TAKEOFF_FACE, "edgecolor": "0.6"},
                        gid=f"no_takeoff {i}")
    zero_line(ax, vertical=True)
    ax.set_yticks(pos, [_change_tick(c) for c in res.study.changes])
    ax.set_ylim(pct.size - 0.5, -0.5)  # first change on top; set, since NaN bars do not autoscale
    finite = pct[np.isfinite(pct)]
    span = max(float(np.abs(finite).max()) if finite.size else 0.0, 1.0)
    room = 2.4 if implausible.any() else 1.6  # room for the value labels (longer when marked)
    ax.set_xlim(-room * span, room * span)
    base = f"baseline {d[0]:.2f} m" if np.isfinite(d[0]) else "baseline: no take-off"
    base += ", implausible" if implausible[0] else ""
    ax.set(xlabel="change in jumping distance vs baseline [%]", title=f"One at a time ({base})")
    return fig


# --------------------------------------------------------------------------------------------------
# files

def save_study_figures(res, folder, fmt="png", dpi=STUDY_DPI) -> list[Path]:
    """Write a study's figures as ``<name>.<fmt>`` into ``folder`` (created if missing).

    2-D grid: ``distance``, ``energy_ratio``, ``takeoff_angle`` as contours (paper Fig. 5A/B/C; not
    for a grid with a single row or column) and ``alpha_opt`` when the study has a finite alpha_opt;
    1-D grid: the same three as lines;
    one-at-a-time: ``one_at_a_time``.

    Returns:
        The written paths, in the order above.
    """
    res = as_result(res)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fmt = fmt.lstrip(".")
    if res.study.kind == "one_at_a_time":
        jobs = [("one_at_a_time", lambda: one_at_a_time_bars(res))]
    else:
        draw = contour if res.study.y is not None else line
        # a contour needs two values on each axis: a 2-D grid with a single row or column has none
        flat = res.study.y is not None and min(len(res.study.x.values), len(res.study.y.values)) < 2
        jobs = [] if flat else [(stem, lambda q=q: draw(res, q)) for q, stem in _FILES]
        if res.study.y is not None and res.study.x.key == ALPHA and _alpha_opt_points(res)[0].size:
            jobs.append(("alpha_opt", lambda: alpha_opt_curve(res)))
    return [save_as(make(), folder, stem, fmt, dpi) for stem, make in jobs]
