"""The explorer's figures (``longjump-ocp explore``): Bokeh figures whose data sources are replaced when
a slider moves, so that the browser redraws them without a page load.

:func:`figures` builds them once; :func:`data` gives every source's columns for one take-off (its
IDAS series) and its alpha_opt curve, so that an update is ``source.data = data[name]``. Axes carry
the quantity's name, symbol and unit (:mod:`.labels`).
"""

from __future__ import annotations

import numpy as np

from .labels import label

#: The figures, by name: (title, x label, y label, the lines as (source, y column, legend)).
FIGURES = {
    "path": ("the hip's path in contact", "hip position x [m] (foot at 0)", "hip height y [m]",
             (("path", "y", "hip"), ("legs", "y", "leg at touch-down and take-off"))),
    "grf": ("ground reaction force on the jumper", "time t [ms]", "force F_G [N]",
            (("force", "Fx", "forward F_x"), ("force", "Fy", "upward F_y"))),
    "mtc": ("muscle-tendon force", "time t [ms]", "force F_MTC [N]", (("force", "F_MTC", "F_MTC"),)),
    "loop": ("work loop of the muscle-tendon complex", "MTC length l_MTC [m]", "force F_MTC [N]",
             (("force", "F_MTC", "F_MTC over l_MTC"),)),
    "alpha": ("optimal angle of attack against approach speed", label("touchdown.speed"), label("alpha_opt"),
              (("alpha", "alpha_opt", "α_opt (batch kernel)"), ("now", "alpha", "this take-off"))),
}


def data(res, curve: list[dict]) -> dict[str, dict[str, np.ndarray]]:
    """Every source's columns: ``path`` (the hip's contact path), ``legs`` (the leg at touch-down
    and at take-off, as two segments from the foot), ``force`` (time [ms], the ground reaction's
    components, F_MTC, l_MTC), ``alpha`` (alpha_opt [deg] per approach speed [m/s], ``curve`` as
    :attr:`~longjump_ocp.studies.StudyResult.alpha_opt` holds it) and ``now`` (this take-off's
    speed and angle of attack)."""
    s = res.series
    fx, fy = res.ground_reaction()
    nan = np.array([np.nan])
    legs_x = np.r_[0.0, s["x"][0], nan, 0.0, s["x"][-1]]
    legs_y = np.r_[0.0, s["y"][0], nan, 0.0, s["y"][-1]]
    force = {"t": 1e3 * s["t"], "Fx": fx, "Fy": fy}
    for k in ("F_MTC", "l_MTC"):  # (the spring-mass model has no muscle: NaN lines)
        force[k] = s.get(k, np.full_like(s["t"], np.nan))
    speeds = np.array([e["y"] for e in curve], dtype=float)
    alphas = np.array([e["alpha_opt"] for e in curve], dtype=float)
    cfg = res.config
    return {"path": {"x": s["x"], "y": s["y"]}, "legs": {"x": legs_x, "y": legs_y}, "force": force,
            "alpha": {"speed": speeds, "alpha_opt": alphas},
            "now": {"speed": [cfg.touchdown.speed], "alpha": [cfg.touchdown.angle_of_attack]}}


def figures(columns: dict[str, dict]) -> tuple[dict, dict]:
    """(figures by name, Bokeh ColumnDataSources by name) for :func:`data`'s ``columns``."""
    from bokeh.models import ColumnDataSource
    from bokeh.plotting import figure

    sources = {name: ColumnDataSource(cols) for name, cols in columns.items()}
    x_of = {"path": "x", "legs": "x", "force": "t", "alpha": "speed", "now": "speed"}
    colours = ("#1f77b4", "#d62728", "#2ca02c")
    out = {}
    for name, (title, xl, yl, lines) in FIGURES.items():
        fig = figure(title=title, x_axis_label=xl, y_axis_label=yl, width=430, height=300,
                     tools="pan,wheel_zoom,box_zoom,reset,save")
        for k, (source, y, legend) in enumerate(lines):
            x = "l_MTC" if name == "loop" else x_of[source]
            if source == "now":
                fig.scatter(x, y, source=sources[source], size=10, color=colours[1], legend_label=legend)
            else:
                fig.line(x, y, source=sources[source], line_width=2, color=colours[k % 3],
                         legend_label=legend, line_dash="dashed" if source == "legs" else "solid")
        fig.legend.location = "top_left"
        fig.legend.label_text_font_size = "8pt"
        out[name] = fig
    return out, sources


__all__ = ["FIGURES", "data", "figures"]
