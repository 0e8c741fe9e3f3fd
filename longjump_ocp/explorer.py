"""A live explorer of the take-off, served as a page in the browser (``longjump-ocp explore``) or shown
in a notebook: sliders over the run-up (speed, vertical speed), the technique (angle of attack α0,
knee angle φ0) and the muscle and tendon; on every change the jump is simulated again by IDAS
(``simulate``, its exact check included: the distance shown is the one ``longjump-ocp simulate``
gives) and its α_opt curve over the approach speeds recomputed on the checked batch kernel, and the
figures (the hip's path, the ground reaction force, the muscle-tendon force, the work loop, the
α_opt curve) and the plausibility verdicts are redrawn in place.

Built on Panel (with Bokeh's figures): one Python object serves the page (``panel serve``'s server,
on localhost by default) and displays the same widgets in Jupyter, and a slider's change reaches
the server as one websocket message, without a page load. (Voilà would need a Jupyter kernel per
visitor and ipywidgets' matplotlib figures redrawn as images; Panel updates Bokeh's data sources,
the cheapest way to redraw.)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .config import PARAM_KEYS, Config, bounds
from .plausibility import text_lines, violations
from .plotting.labels import label
from .simulate import exact_checked, simulate_without_check
from .studies import Axis, Study, run_study

#: The sliders: (config key, lowest, highest, step), each within the key's allowed range.
SLIDERS = (
    ("touchdown.speed", 3.0, 12.0, 0.1),
    ("touchdown.vertical_speed", -1.5, 0.5, 0.05),
    ("touchdown.angle_of_attack", 40.0, 85.0, 0.5),
    ("touchdown.knee_angle", 140.0, 179.0, 0.5),
    ("muscle.max_stress", 1.0e5, 6.0e5, 5.0e3),
    ("muscle.area_ratio", 20.0, 300.0, 1.0),
    ("muscle.mass", 1.0, 10.0, 0.1),
    ("muscle.fibre_length_ratio", 0.05, 0.5, 0.01),
    ("muscle.max_strain_rate", 5.0, 25.0, 0.5),
    ("muscle.eccentric_enhancement", 1.1, 2.5, 0.05),
    ("muscle.tendon_compliance", 0.3, 3.0, 0.05),
)
#: The α_opt curve: approach speeds [m/s] and angles of attack [deg] of its batch-kernel grid.
CURVE_SPEEDS = tuple(np.linspace(4.0, 12.0, 9))
CURVE_ANGLES = tuple(np.arange(45.0, 88.0, 1.5))
#: The keys the α_opt curve does not depend on (it is over speed and angle of attack): a change of
#: only these reuses the curve.
CURVE_FREE = ("touchdown.speed", "touchdown.angle_of_attack")
#: The page's port and address by default: this machine only.
PORT, ADDRESS = 5006, "127.0.0.1"


@dataclass
class Update:
    """One computed take-off: its simulation, α_opt curve and how long they took [s]."""

    result: object
    curve: list
    seconds: float

    @property
    def distance(self) -> float | None:
        return self.result.summary.get("distance")


def alpha_curve(cfg: Config) -> list:
    """α_opt over :data:`CURVE_SPEEDS` for ``cfg``'s muscle and technique (the batch kernel's ridge of
    a grid over :data:`CURVE_ANGLES`, refined between grid angles)."""
    study = Study("grid", Axis("touchdown.angle_of_attack", CURVE_ANGLES),
                  Axis("touchdown.speed", CURVE_SPEEDS))
    return run_study(cfg, study).alpha_opt


def curve_key(cfg: Config) -> tuple:
    """What the α_opt curve depends on: ``cfg`` without the keys of :data:`CURVE_FREE`."""
    values = zip(PARAM_KEYS, cfg.vector(), strict=True)
    return (*(v for k, v in values if k not in CURVE_FREE), cfg.model)


def compute(cfg: Config, cache: dict | None = None, check: bool = True, curve: bool = True) -> Update:
    """The take-off of ``cfg`` (IDAS, as ``simulate``: with ``check``, its exact check too, else
    :func:`checked` adds it later; the distance is the same) and its α_opt curve
    (:func:`alpha_curve`; ``cache``: curves by :func:`curve_key`, so that moving the speed or the
    angle of attack reuses the curve; ``curve`` False: only a cached one, else None, and
    :func:`with_curve` adds it later)."""
    t0 = time.perf_counter()
    res = simulate_without_check(cfg)
    if check:
        res = exact_checked(res)
    update = Update(res, None if cache is None else cache.get(curve_key(cfg)), time.perf_counter() - t0)
    return with_curve(update, cache) if curve and update.curve is None else update


def with_curve(update: Update, cache: dict | None = None) -> Update:
    """``update`` with its α_opt curve computed (kept in ``cache`` as the only one)."""
    t0 = time.perf_counter()
    cfg = update.result.config
    curve = alpha_curve(cfg)
    if cache is not None:
        cache.clear()  # (one curve kept: the page's present muscle)
        cache[curve_key(cfg)] = curve
    return Update(update.result, curve, update.seconds + time.perf_counter() - t0)


def checked(update: Update) -> Update:
    """``update`` with the exact check of its jump (what ``simulate`` returns)."""
    t0 = time.perf_counter()
    return Update(exact_checked(update.result), update.curve, update.seconds + time.perf_counter() - t0)


def slider_range(cfg: Config, key: str, lo: float, hi: float) -> tuple[float, float]:
    """``[lo, hi]`` within ``key``'s allowed range, and wide enough to hold ``cfg``'s value."""
    a, b = bounds(key).closed()
    value = float(cfg.get(key))
    return max(a, min(lo, value)), min(b, max(hi, value))


def summary_html(update: Update) -> str:
    """The take-off in a few lines of HTML: its status, distance (``id="distance"``, in m, 4 decimals),
    contact time, take-off angle and the plausibility verdicts."""
    s = update.result.summary
    d = update.distance
    verdict = update.result.plausibility
    broken = violations(verdict)
    lines = [f"<b>{s['status']}</b> ({s['reason']})",
             f"distance <span id=\"distance\">{'-' if d is None else f'{d:.4f}'}</span> m",
             f"contact time {1e3 * (s.get('contact_time') or float('nan')):.1f} ms, take-off angle "
             f"{s.get('takeoff_angle_deg') or float('nan'):.1f}°",
             f"<span id=\"plausible\">{'plausible' if not broken else 'NOT PLAUSIBLE'}</span>",
             exact_line(s),
             *(line.strip() for line in text_lines(verdict)[1:]),
             f"<small>computed in {1e3 * update.seconds:.0f} ms</small>"]
    return "<br>".join(lines)


def exact_line(summary: dict) -> str:
    """The exact check of a take-off in one line (or that it is being made)."""
    check = summary.get("smoothing_check")
    if check is None:
        return "<small>checking against the exact laws ...</small>"
    e = summary.get("smoothing_error")
    text = f"exact laws: {check.replace('_', ' ')}"
    return f"<small>{text}{'' if e is None else f', smoothing error {1e3 * e:+.2f} mm'}</small>"


def app(cfg: Config | None = None):
    """The explorer as a Panel layout (serve it, or show it in a notebook: ``app(cfg)``)."""
    import panel as pn

    from .plotting import live

    cfg = Config() if cfg is None else cfg
    curves: dict = {}
    first = compute(cfg, curves)
    figures, sources = live.figures(live.data(first.result, first.curve))
    summary = pn.pane.HTML(summary_html(first), width=430)
    sliders = {}
    for key, lo, hi, step in SLIDERS:
        a, b = slider_range(cfg, key, lo, hi)
        sliders[key] = pn.widgets.FloatSlider(label=label(key), start=a, end=b, step=step,
                                              value=float(cfg.get(key)), width=320)
    state = {"cfg": cfg, "curve": first.curve}

    def changed(event):
        try:
            new = state["cfg"].replace(**{k: w.value for k, w in sliders.items()})
        except Exception as exc:  # noqa: BLE001 - a refused combination: said on the page, nothing redrawn
            summary.object = f"<b>not computed</b>: {exc}"
            return
        # the jump first, in one message (a muscle change keeps the old α_opt curve on the page
        # for a moment), then its α_opt curve if it changed, then the exact check: each sent as
        # soon as it is known
        update = compute(new, curves, check=False, curve=False)
        state["cfg"] = new
        shown = live.data(update.result, update.curve or state["curve"])
        with pn.io.hold():
            for name, cols in shown.items():
                if update.curve is not None or name != "alpha":
                    sources[name].data = cols
            summary.object = summary_html(update)
        if update.curve is None:
            update = with_curve(update, curves)
            sources["alpha"].data = live.data(update.result, update.curve)["alpha"]
        state["curve"] = update.curve
        summary.object = summary_html(checked(update))

    for w in sliders.values():
        w.param.watch(changed, "value_throttled")
    controls = pn.Column("## longjump-ocp explorer", *sliders.values(), summary, width=460)
    plots = pn.GridBox(*(pn.pane.Bokeh(f) for f in figures.values()), ncols=2)
    return pn.Row(controls, plots)


def serve(cfg: Config | None = None, port: int = PORT, address: str = ADDRESS, show: bool = False):
    """Serve :func:`app` at ``http://address:port`` until interrupted (blocking); localhost only by
    default."""
    import panel as pn

    return pn.serve({"/": lambda: app(cfg)}, port=port, address=address, show=show,
                    websocket_origin=[f"{address}:{port}", f"localhost:{port}"],
                    title="longjump-ocp explorer")


__all__ = ["ADDRESS", "CURVE_ANGLES", "CURVE_SPEEDS", "PORT", "SLIDERS", "Update", "app", "compute",
           "serve", "slider_range", "summary_html"]
