"""The one style of every figure of the package: how a figure is made, sized, noted and saved.

Figures are built from :class:`~matplotlib.figure.Figure` directly, never through ``pyplot``:
nothing is registered in pyplot's global figure list, so the figures work headless, in notebooks
and in parallel workers, and need no ``plt.close``. The Agg canvas is attached directly (a save
needs no backend lookup), and matplotlib is imported when the first figure is made, not before: a
command that draws no figure starts half a second sooner.

Cost. A single figure has a fixed layout (:data:`SINGLE_MARGINS`: no layout engine, whose
measuring costs a second draw of every figure at each save), plain-text labels (no mathtext, whose
parser takes a noticeable part of a second to build) and at most :data:`TICKS` tick intervals per
axis. Figures of several panels (:func:`panel_figure`) use the constrained layout, which places
their legends and colour bars. ``benchmarks/bench_figures.py`` measures what each of these buys.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # matplotlib is imported when a figure is drawn
    from matplotlib.figure import Figure

SINGLE_FIGSIZE = (6.0, 4.0)  #: a single figure [inches]
PANEL_FIGSIZE = (16.0, 9.0)  #: the 2 x 3 panel of one jump [inches]
CONTOUR_FIGSIZE = (6.5, 5.0)  #: a contour plot with its legend below [inches]
WIDE_FIGSIZE = (6.5, 4.5)  #: a single figure with a long title and legend [inches]
#: Margins of a single figure [fraction of the figure]: room for the tick labels, axis labels and
#: title these figures have, fixed so that no layout engine measures the text at every save.
SINGLE_MARGINS = {"left": 0.11, "right": 0.975, "bottom": 0.125, "top": 0.925}
#: The bottom margin [fraction] when a note line (an optimum's status) sits under the x label.
NOTE_MARGIN = 0.165
#: At most this many intervals between the ticks of a single figure's axes: every tick is a few
#: artists of its own to build and draw, and five read as well on a 6-inch axis.
TICKS = 5
#: Resolution [dots per inch] of the saved raster figures: 600 x 400 pixels for a single figure
#: of a jump; the figures with more panels and text (reports) and the contour plots are saved finer.
DPI = 100
REPORT_DPI = 120  #: the reports' figures (sensitivity, global sensitivity, fit, replication)
STUDY_DPI = 150  #: the studies' contour and line plots, and Fig. 7
#: The formats a result folder's figures can be saved in (``longjump-ocp plot --format``).
FORMATS = ("png", "pdf", "svg")
#: Text sizes: legends, notes and the values written on bars.
LEGEND_SIZE = "small"
NOTE_SIZE = "x-small"
POSITIVE = "tab:blue"  #: the colour of a positive bar
NEGATIVE = "tab:red"  #: the colour of a negative bar


def new_figure(**kwargs) -> Figure:
    """A matplotlib Figure on the Agg canvas (no pyplot, so no global state), importing matplotlib on
    first use. Agg is attached directly: a save needs no backend lookup."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def panel_figure(figsize: tuple[float, float]) -> Figure:
    """A figure of ``figsize`` [inches] whose panels the constrained layout places."""
    return new_figure(figsize=figsize, layout="constrained")


def fixed_figure() -> tuple[Figure, object]:
    """A single-axes figure with the fixed :data:`SINGLE_MARGINS` (no layout engine) and at most
    :data:`TICKS` tick intervals on its axes: ``(figure, axes)``."""
    fig = new_figure(figsize=SINGLE_FIGSIZE)
    fig.subplots_adjust(**SINGLE_MARGINS)
    ax = fig.add_subplot()
    ax.locator_params(nbins=TICKS)
    return fig, ax


def figure_and_axes(ax):
    """A new single-axes figure when ``ax`` is None, else ``ax`` and the top-level figure it is in."""
    if ax is None:
        return fixed_figure()
    # root=True: for an axes inside a SubFigure, return the Figure that can be saved.
    return ax.get_figure(root=True), ax


def panel_and_axes(ax, figsize: tuple[float, float]):
    """A new :func:`panel_figure` of ``figsize`` with one axes when ``ax`` is None, else ``ax`` and
    the top-level figure it is in."""
    if ax is None:
        fig = panel_figure(figsize)
        return fig, fig.add_subplot()
    return ax.get_figure(root=True), ax


def save(fig: Figure, path: Path, fmt: str = "png", dpi: float = DPI) -> Path:
    """Write ``fig`` to ``path`` in ``fmt`` and drop its artists (no pyplot: nothing else holds it).

    PNG metadata carry no software version, so that the same figure is the same bytes."""
    fig.savefig(path, format=fmt, dpi=dpi, metadata={"Software": None} if fmt == "png" else None)
    fig.clear()
    return path


def save_as(fig: Figure, folder: str | Path, stem: str, fmt: str = "png", dpi: float = DPI) -> Path:
    """:func:`save` ``fig`` as ``<stem>.<fmt>`` into ``folder``."""
    fmt = fmt.lstrip(".")
    return save(fig, Path(folder) / f"{stem}.{fmt}", fmt, dpi)


def add_note(fig: Figure, note: str) -> None:
    """``note`` in small type at the foot of the fixed-layout ``fig``, under the x label (whose
    margin grows to :data:`NOTE_MARGIN` for it)."""
    fig.subplots_adjust(bottom=NOTE_MARGIN)
    fig.text(0.5, 0.012, note, ha="center", va="bottom", fontsize=NOTE_SIZE, gid="note")


def zero_line(ax, vertical: bool = False) -> None:
    """A faint line at zero (horizontal, or ``vertical``): for strains, powers and changes the sign
    is the message."""
    line = ax.axvline if vertical else ax.axhline
    line(0.0, color="0.6", linewidth=0.8, zorder=0, gid="zero")


def sign_colors(values) -> list[str]:
    """:data:`POSITIVE` or :data:`NEGATIVE` for each value (NaN counts as positive)."""
    return [NEGATIVE if v < 0 else POSITIVE for v in values]


def value_labels(ax, bars, values, fmt: str, gid: str = "value") -> list:
    """Each bar's value written at its end (outside it, on the side of its sign), so that a bar
    chart reads without a ruler; a NaN value gets no text. Returns the texts."""
    import math

    texts = []
    for i, (bar, v) in enumerate(zip(bars, values, strict=True)):
        if not math.isfinite(v):
            continue
        y = bar.get_y() + bar.get_height() / 2
        texts.append(ax.annotate(fmt.format(v), (v, y), xytext=(3 if v >= 0 else -3, 0),
                                 textcoords="offset points", ha="left" if v >= 0 else "right",
                                 va="center", fontsize=NOTE_SIZE, gid=f"{gid} {i}"))
    return texts


def widen_for_values(ax, values, room: float = 1.35) -> None:
    """Room beyond the longest bar for its written value: the x range of ``ax`` widened to
    ``room`` times the largest |value| on each side that has bars (zero always inside)."""
    import math

    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return
    lo, hi = min(min(finite), 0.0), max(max(finite), 0.0)
    span = max(hi - lo, 1e-12)
    ax.set_xlim(lo - (room - 1) * span if lo < 0 else lo, hi + (room - 1) * span if hi > 0 else hi)
