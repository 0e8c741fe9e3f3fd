"""The figures of one take-off: the paper's Figs. 2, 3 and 4 (Seyfarth, Blickhan & Van Leeuwen,
2000), and an optimum's controls u(t).

Every function takes a result ``res`` with ``res.series`` (a dict of equal-length 1-D arrays, SI units,
angles in degrees, strains as fractions) and ``res.summary`` (a dict), and returns a
:class:`matplotlib.figure.Figure` in the style of :mod:`.style` (no pyplot, a fixed layout).

Plotted units follow the paper: time [ms], forces [kN], strains [%], length changes [cm], power [kW].
Powers are those *delivered* by each element (positive = the element does work on the rest of the
system), so absorption shows up below zero as in the paper's Fig. 4.

Each line carries a ``gid`` (the series key or element name, e.g. ``"F_G"``, ``"CE"``,
``"CE transitions"``) so that tests and notebooks can find a line without relying on drawing order.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .labels import label, tick
from .style import (
    DPI,
    PANEL_FIGSIZE,
    add_note,
    figure_and_axes,
    fixed_figure,
    new_figure,
    save,
    save_as,
    zero_line,
)

if TYPE_CHECKING:  # matplotlib is imported when a figure is drawn
    from matplotlib.figure import Figure

# Conversion factors from the SI series to the plotted units.
MS_PER_S = 1e3
KN_PER_N = 1e-3
CM_PER_M = 1e2
PERCENT = 1e2
KW_PER_W = 1e-3

TIME = "time t [ms]"  #: the time axis of every time series

# Length increments smaller than this fraction of a length's range count as "not moving", so that
# round-off in a plateau does not create spurious shortening/lengthening transitions.
TRANSITION_REL_TOL = 1e-9

# One colour per element in every figure, so that CE in Fig. 3A and in Fig. 4 read as the same thing.
COLORS = {"F_G": "tab:purple", "MTC": "black", "CE": "tab:red", "SE": "tab:blue", "PE": "tab:green"}

# Name of each saved file (without extension) and the function that draws it.
_SAVED = ("fig2a", "fig2b", "fig3a", "fig3b", "fig4")
#: The series each figure draws: a model without them (the spring-mass model has no muscle) has
#: no such figure; :func:`save_figures` and :func:`figure_panel` leave it out.
FIGURE_SERIES = {
    "fig2a": ("t", "F_G", "F_MTC"), "fig2b": ("t", "eps_CE", "eps_SE"),
    "fig3a": ("l_MTC", "l_CE", "l_SE", "F_MTC", "F_CE", "F_SE", "F_PE"), "fig3b": ("leg_length", "F_G"),
    "fig4": ("t", "P_MTC", "P_CE", "P_SE", "P_PE"),
}


def available_figures(res) -> tuple[str, ...]:
    """The figures (:data:`FIGURE_SERIES` names) whose series ``res`` has."""
    return tuple(n for n, keys in FIGURE_SERIES.items() if all(k in res.series for k in keys))


# --------------------------------------------------------------------------------------------------
# helpers

def _series(res, *keys):
    """The series ``keys`` of ``res`` as float arrays; a KeyError names every key that is missing."""
    return _arrays(res.series, *keys)


def _arrays(series: dict, *keys):
    """The entries ``keys`` of ``series`` as float arrays; a KeyError names every key that is missing."""
    missing = [k for k in keys if k not in series]
    if missing:
        raise KeyError(f"result series lacks {missing}; it has {sorted(series)}")
    return tuple(np.asarray(series[k], dtype=float) for k in keys)


def transition_indices(length, rel_tol=TRANSITION_REL_TOL):
    """Sample indices at which a sampled length turns between shortening and lengthening.

    A transition is a sign change of the length rate, taken here as the sign of successive sample
    increments ``diff(length)``: the returned sample is the local extremum of the *plotted* samples,
    so a marker drawn there sits exactly on the turning point of the drawn work loop (a rate series
    such as ``v_CE`` would put it between samples). Increments no larger than ``rel_tol`` times the
    length's range count as no motion; a motionless run between opposite motions gives one
    transition, at its middle sample; NaN samples are skipped; the first and last samples are never
    transitions.

    Args:
        length: 1-D array of lengths, any unit.
        rel_tol: dimensionless threshold, relative to ``max(length) - min(length)``.

    Returns:
        Integer array of sample indices, ascending.
    """
    length = np.asarray(length, dtype=float)
    # Gaps (NaN) are skipped rather than read as motion, so that a marker never lands on a gap.
    kept = np.flatnonzero(np.isfinite(length))
    if kept.size < 3:
        return np.array([], dtype=int)
    step = np.diff(length[kept])
    direction = np.where(np.abs(step) > rel_tol * np.ptp(length[kept]), np.sign(step), 0.0)
    moving = np.flatnonzero(direction)
    flips = np.flatnonzero(direction[moving[1:]] != direction[moving[:-1]])
    last_before, first_after = moving[flips], moving[flips + 1]
    # Step k joins samples k and k+1, so the turning samples are last_before+1 .. first_after.
    return kept[(last_before + 1 + first_after) // 2]


def _plot_loop(ax, length_change, force, name, label):
    """One work loop (force against length change) with open circles at its transitions.

    Args:
        length_change: plotted abscissa, already in the plotted unit.
        force: plotted ordinate, already in the plotted unit.
        name: element name, used for the colour and the lines' gids.
        label: legend text for the loop.
    """
    color = COLORS[name]
    ax.plot(length_change, force, color=color, label=label, gid=name)
    turns = transition_indices(length_change)
    # A leading underscore keeps the markers out of the legend; one legend entry explains them all.
    ax.plot(length_change[turns], force[turns], linestyle="none", marker="o", markersize=5,
            markerfacecolor="white", markeredgecolor=color, label="_transitions",
            gid=f"{name} transitions")


def _transition_legend_entry(ax):
    """An empty line whose only job is the legend entry for the transition circles."""
    ax.plot([], [], linestyle="none", marker="o", markersize=5, markerfacecolor="white",
            markeredgecolor="0.3", label="shortening ↔ lengthening", gid="legend transitions")


def _summary_lines(summary):
    """Short text lines describing a jump, skipping entries the summary does not have."""
    formats = (
        ("distance", "distance {:.2f} m", 1.0),
        ("contact_time", "contact {:.1f} ms", MS_PER_S),
        ("takeoff_angle_deg", "take-off angle {:.1f}°", 1.0),
        ("energy_ratio", "energy ratio {:.3f}", 1.0),
        ("peak_grf", "peak F_G {:.2f} kN", KN_PER_N),
    )
    lines = [fmt.format(summary[key] * scale) for key, fmt, scale in formats
             if summary.get(key) is not None]
    # A run that did not take off normally must not look like one that did.
    for key in ("status", "ending", "reason"):
        if summary.get(key):
            lines.extend(textwrap.wrap(f"{key}: {summary[key]}", width=40,
                                       subsequent_indent="  "))
    return lines


def _annotate_jump(ax, summary):
    """Distance and contact time in the upper right corner, where forces have fallen off at take-off."""
    lines = _summary_lines({k: summary.get(k) for k in ("distance", "contact_time")})
    if lines:
        ax.text(0.98, 0.97, "\n".join(lines), transform=ax.transAxes, ha="right", va="top",
                fontsize="small", gid="summary")


# --------------------------------------------------------------------------------------------------
# the paper's figures

def fig2a_forces(res, ax=None, annotate=True):
    """Paper Fig. 2A: ground reaction force F_G and muscle–tendon force F_MTC against time.

    Plotted: time [ms] on x, force [kN] on y (series ``t`` [s], ``F_G``, ``F_MTC`` [N]).

    Args:
        res: result with ``series`` and ``summary``.
        ax: axes to draw into; a new figure when None.
        annotate: write distance and contact time in the corner.

    Returns:
        The figure holding the axes.
    """
    fig, ax = figure_and_axes(ax)
    t, f_g, f_mtc = _series(res, "t", "F_G", "F_MTC")
    ax.plot(t * MS_PER_S, f_g * KN_PER_N, color=COLORS["F_G"], label="F_G (ground)", gid="F_G")
    ax.plot(t * MS_PER_S, f_mtc * KN_PER_N, color=COLORS["MTC"], linestyle="--",
            label="F_MTC (muscle–tendon)", gid="F_MTC")
    zero_line(ax)
    ax.set(xlabel=TIME, ylabel="force F [kN]", title="Fig. 2A  Forces")
    ax.legend(loc="center right", fontsize="small")
    if annotate:
        _annotate_jump(ax, res.summary)
    return fig


def fig2b_strains(res, ax=None):
    """Paper Fig. 2B: strain of the contractile element (CE) and the tendon (SE) against time.

    Plotted: time [ms] on x, strain [%] on y (series ``t`` [s], ``eps_CE``, ``eps_SE`` as fractions).
    """
    fig, ax = figure_and_axes(ax)
    t, eps_ce, eps_se = _series(res, "t", "eps_CE", "eps_SE")
    ax.plot(t * MS_PER_S, eps_ce * PERCENT, color=COLORS["CE"], label="CE (fibres)", gid="eps_CE")
    ax.plot(t * MS_PER_S, eps_se * PERCENT, color=COLORS["SE"], label="SE (tendon)", gid="eps_SE")
    zero_line(ax)
    ax.set(xlabel=TIME, ylabel="strain ε [%]", title="Fig. 2B  Strains")
    ax.legend(fontsize="small")
    return fig


def fig3a_mtc_work_loops(res, ax=None):
    """Paper Fig. 3A: work loops of the muscle–tendon complex and its elements.

    Plotted: length change relative to touch-down [cm] on x (lengthening positive), force [kN] on y:
    MTC (F_MTC vs l_MTC), CE (F_CE vs l_CE), SE (F_SE vs l_SE), PE (F_PE vs l_CE, the PE lies in
    parallel with the fibres). Open circles mark the transitions between shortening and lengthening
    of each element's length (see :func:`transition_indices`).
    """
    fig, ax = figure_and_axes(ax)
    l_mtc, l_ce, l_se = _series(res, "l_MTC", "l_CE", "l_SE")
    f_mtc, f_ce, f_se, f_pe = _series(res, "F_MTC", "F_CE", "F_SE", "F_PE")
    loops = (("MTC", l_mtc, f_mtc), ("CE", l_ce, f_ce), ("SE", l_se, f_se), ("PE", l_ce, f_pe))
    for name, length, force in loops:
        _plot_loop(ax, (length - length[0]) * CM_PER_M, force * KN_PER_N, name, name)
    _transition_legend_entry(ax)
    ax.set(xlabel="length change from touch-down Δl [cm]", ylabel="force F [kN]",
           title="Fig. 3A  Work loops of the muscle–tendon complex")
    ax.legend(fontsize="small")
    return fig


def fig3b_leg_work_loop(res, ax=None):
    """Paper Fig. 3B: work loop of the leg, ground reaction force against leg shortening.

    Plotted: leg shortening ``leg_length[0] - leg_length`` [cm] on x, F_G [kN] on y. Open circles
    mark the transitions between shortening and lengthening of the leg.
    """
    fig, ax = figure_and_axes(ax)
    leg, f_g = _series(res, "leg_length", "F_G")
    _plot_loop(ax, (leg[0] - leg) * CM_PER_M, f_g * KN_PER_N, "F_G", "leg")
    _transition_legend_entry(ax)
    ax.set(xlabel="leg shortening l_LEG,0 − l_LEG [cm]", ylabel="ground reaction force F_G [kN]",
           title="Fig. 3B  Work loop of the leg")
    ax.legend(fontsize="small")
    return fig


def fig4_power(res, ax=None):
    """Paper Fig. 4: power delivered by the MTC and by its elements CE, SE and PE against time.

    Plotted: time [ms] on x, power [kW] on y (series ``P_MTC``, ``P_CE``, ``P_SE``, ``P_PE`` [W],
    positive = the element does work on the rest of the system, negative = it absorbs).
    """
    fig, ax = figure_and_axes(ax)
    t, = _series(res, "t")
    for name in ("MTC", "CE", "SE", "PE"):
        power, = _series(res, f"P_{name}")
        # MTC dashed: it is the sum of the other three and would otherwise hide them where it overlaps.
        style = "--" if name == "MTC" else "-"
        ax.plot(t * MS_PER_S, power * KW_PER_W, color=COLORS[name], linestyle=style, label=name,
                gid=f"P_{name}")
    zero_line(ax)
    ax.set(xlabel=TIME, ylabel="power delivered P [kW]",
           title="Fig. 4  Power (positive = delivered)")
    ax.legend(fontsize="small")
    return fig


def controls_figure(controls: dict, knots, series: dict | None = None) -> Figure:
    """The optimised controls u(t): one value per collocation interval, drawn as steps over the
    intervals, beside the activation a(t) of the re-simulation when it has one (the excitation
    drives the activation through its first-order dynamics, so a lags u).

    Plotted: time [ms] on x (``knots`` [s], the interval boundaries, one more than the values of
    each control), the control's value [config units] on y; ``series["activation"]`` [-] against
    ``series["t"]`` [s] as a line.
    """
    fig, ax = fixed_figure()
    edges = np.asarray(knots, dtype=float) * MS_PER_S
    for key, values in controls.items():
        ax.stairs(np.asarray(values, dtype=float), edges, baseline=None, linewidth=1.8,
                  label=f"{tick(key)} (per interval)", gid=key)
    if series is not None and "activation" in series and "t" in series:
        t, a = _arrays(series, "t", "activation")
        ax.plot(t * MS_PER_S, a, color="black", linestyle="--", linewidth=1.2, label="activation a(t)",
                gid="activation")
    # one control: its own label and unit; several: each in its config unit, named in the legend
    ylabel = label(next(iter(controls))) if len(controls) == 1 else "control value u [config units]"
    ax.set(xlabel=TIME, ylabel=ylabel, title="Controls u(t) of the optimum")
    ax.legend(loc="lower right", fontsize="small")
    return fig


def save_controls(controls: dict, knots, series: dict | None, folder, fmt: str = "png",
                  note: str | None = None) -> Path:
    """:func:`controls_figure` as ``controls.<fmt>`` into ``folder``, ``note`` at its foot."""
    fig = controls_figure(controls, knots, series)
    if note:
        add_note(fig, note)
    return save_as(fig, folder, "controls", fmt)


# --------------------------------------------------------------------------------------------------
# collections

def _summary_axes(ax, summary):
    """Use a spare grid cell for the jump's summary, as text, without axes."""
    ax.axis("off")
    ax.text(0.05, 0.95, "\n".join(_summary_lines(summary)), transform=ax.transAxes, ha="left",
            va="top", family="monospace", gid="summary")
    ax.set_title("Summary")


def figure_panel(res):
    """All five plots in one 2 × 3 figure, the sixth cell holding the summary as text.

    Top row: Fig. 2A forces, Fig. 2B strains, Fig. 4 power (the three time series, same time axis);
    bottom row: Fig. 3A MTC work loops, Fig. 3B leg work loop, summary.

    Returns:
        The figure; ``fig.axes`` are in the order above (six axes, the last without frame).
    """
    fig = new_figure(figsize=PANEL_FIGSIZE, layout="constrained")
    axes = fig.subplots(2, 3)
    have = available_figures(res)
    cells = (("fig2a", axes[0, 0], lambda ax: fig2a_forces(res, ax=ax, annotate=False)),  # summary says it
             ("fig2b", axes[0, 1], lambda ax: fig2b_strains(res, ax=ax)),
             ("fig4", axes[0, 2], lambda ax: fig4_power(res, ax=ax)),
             ("fig3a", axes[1, 0], lambda ax: fig3a_mtc_work_loops(res, ax=ax)),
             ("fig3b", axes[1, 1], lambda ax: fig3b_leg_work_loop(res, ax=ax)))
    for name, ax, draw in cells:
        if name in have:
            draw(ax)
        else:  # the model has no such quantities: say so instead of an empty frame
            ax.axis("off")
            ax.text(0.5, 0.5, f"{name}: not available for this model", transform=ax.transAxes,
                    ha="center", va="center", gid=f"{name}_unavailable")
    _summary_axes(axes[1, 2], res.summary)
    # The time series share one time axis, so that events line up by eye across them.
    axes[0, 1].sharex(axes[0, 0])
    axes[0, 2].sharex(axes[0, 0])
    return fig


def save_figures(res, folder, fmt="png", dpi=DPI, note: str | None = None) -> list[Path]:
    """Write fig2a, fig2b, fig3a, fig3b and fig4 as ``<name>.<fmt>`` into ``folder`` (those the
    jump's model has the series for, :func:`available_figures`), in one pass on the Agg canvas.

    Args:
        res: result with ``series`` and ``summary``.
        folder: directory, created if missing.
        fmt: file format and extension understood by matplotlib ("png", "pdf", "svg", ...).
        dpi: resolution of raster formats [dots per inch].
        note: a line printed at the foot of every figure (an optimum's status, its decisions on a
            bound and its plausibility verdict), or None.

    Returns:
        The written paths, in the order above.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fmt = fmt.lstrip(".")
    drawers = (fig2a_forces, fig2b_strains, fig3a_mtc_work_loops, fig3b_leg_work_loop, fig4_power)
    paths = []
    have = available_figures(res)
    for name, draw in zip(_SAVED, drawers, strict=True):
        if name not in have:
            continue
        fig = draw(res)
        if note:
            add_note(fig, note)
        paths.append(save(fig, folder / f"{name}.{fmt}", fmt, dpi))
    return paths


def optimum_figures(res, folder, fmt: str = "png") -> list[Path]:
    """The figures of a single problem's optimum (an :class:`~longjump_ocp.ocp.OptimizationResult`)
    into ``folder``: the paper's Figs. 2A-4 of its IDAS re-simulation, each with the optimum's
    ``figure_note()`` (status, decisions on a bound, verdict) at its foot, and the controls u(t) when
    it optimised any (``controls.<fmt>``). None for a failed result (it has no trajectory) or for
    several scenarios (each scenario's re-simulation is a simulation folder of its own)."""
    if res.trajectory is None:
        return []
    note = res.figure_note()
    paths = save_figures(res.trajectory, folder, fmt, note=note)
    if res.summary.get("controls"):
        paths.append(save_controls(res.summary["controls"], res.summary["control_knots"],
                                   res.trajectory.series, folder, fmt, note))
    return paths
