"""The live explorer: its computation against a direct simulate, and the page in a real browser
(headless Chromium: the page served on localhost, a slider moved with the keyboard, the distance
shown changed to the value ``simulate`` gives at the slider's new value)."""

from __future__ import annotations

import logging
import re
import socket
import time

import numpy as np
import pytest
from browser import chromium

import longjump_ocp as lj
from longjump_ocp import explorer

pytest.importorskip("panel", reason="the explorer needs Panel (pip install '.[explore]')")

#: Every element of the page matching a selector, through Panel's shadow roots.
ALL = """
function all(root, sel, out) {
  root.querySelectorAll(sel).forEach(e => out.push(e));
  root.querySelectorAll('*').forEach(el => { if (el.shadowRoot) all(el.shadowRoot, sel, out); });
  return out;
}
"""
DISTANCE = ALL + "const e = all(document, '#distance', [])[0]; return e ? e.textContent : null;"
HANDLES = ALL + "return all(document, '.noUi-handle', []);"


def test_the_explorer_shows_the_jump_simulate_gives():
    cfg = lj.load_config("fig2", ["muscle.area_ratio=80"])
    update = explorer.compute(cfg)
    assert update.distance == lj.simulate(cfg).summary["distance"]
    html = explorer.summary_html(update)
    assert re.search(r'id="distance">(\d+\.\d{4})<', html).group(1) == f"{update.distance:.4f}"
    # the curve's α_opt is the longest jump at its speed: IDAS 1° either side jumps no farther
    assert [e["y"] for e in update.curve] == list(explorer.CURVE_SPEEDS)
    entry = next(e for e in update.curve if e["y"] == 9.0)
    at = cfg.replace(**{"touchdown.speed": 9.0})
    d = [lj.simulate(at.replace(**{"touchdown.angle_of_attack": entry["alpha_opt"] + da})).summary["distance"]
         for da in (-1.0, 0.0, 1.0)]
    assert d[1] >= max(d[0], d[2]) - 1e-3 * d[1]


def test_every_slider_lies_in_its_keys_range_and_holds_the_configs_value():
    cfg = lj.load_config("fig2", ["touchdown.speed=12.5"])  # beyond the slider's usual end
    for key, lo, hi, step in explorer.SLIDERS:
        a, b = explorer.slider_range(cfg, key, lo, hi)
        allowed = lj.config.bounds(key)
        assert allowed.contains(a) and allowed.contains(b) and a <= cfg.get(key) <= b, key
        assert step > 0 and (b - a) / step >= 10, key


def test_explore_refuses_a_port_it_cannot_listen_on_in_one_line(capsys):
    from longjump_ocp.cli import main

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["explore", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert f"--port {port}: cannot listen there" in err and len(err.strip().splitlines()) == 1
    assert main(["explore", "--port", "0"]) == 2
    assert "must be a port number in 1-65535" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(driver, script, until, timeout: float = 30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = driver.execute_script(script)
        if until(value):
            return value
        time.sleep(0.05)
    raise AssertionError(f"the page did not get there in {timeout:g} s (last: {value!r})")


def test_a_slider_moved_in_the_browser_shows_the_distance_simulate_gives():
    import panel as pn
    from selenium.webdriver.common.keys import Keys

    for name in ("bokeh", "tornado"):  # (a closed page's websocket is logged, not an error)
        logging.getLogger(name).setLevel(logging.CRITICAL)
    cfg = lj.load_config("fig2")
    port = _free_port()
    server = pn.serve({"/": lambda: explorer.app(cfg)}, port=port, address="127.0.0.1", show=False,
                      threaded=True, websocket_origin=[f"127.0.0.1:{port}"])
    try:
        with chromium() as driver:
            driver.get(f"http://127.0.0.1:{port}/")
            before = _wait(driver, DISTANCE, lambda v: bool(v))
            assert float(before) == pytest.approx(lj.simulate(cfg).summary["distance"], abs=5e-5)
            handle = _wait(driver, HANDLES, lambda v: len(v) == len(explorer.SLIDERS))[0]  # approach speed
            handle.click()
            handle.send_keys(Keys.ARROW_RIGHT)
            after = _wait(driver, DISTANCE, lambda v: v and v != before)
            speed = float(handle.get_attribute("aria-valuenow"))
            assert speed == pytest.approx(cfg.touchdown.speed + 0.1, abs=1e-9)
            want = lj.simulate(cfg.replace(**{"touchdown.speed": speed})).summary["distance"]
            assert float(after) == pytest.approx(want, abs=5e-5)  # (shown to 4 decimals)
            assert np.isfinite(float(after))
    finally:
        server.stop()


def test_the_explorers_figures_label_every_axis_with_a_unit():
    from longjump_ocp.plotting import live

    update = explorer.compute(lj.load_config("fig2"))
    figures, sources = live.figures(live.data(update.result, update.curve))
    assert set(figures) == set(live.FIGURES)
    for name, fig in figures.items():
        for axis in (*fig.xaxis, *fig.yaxis):
            assert re.search(r"\[[^\]]+\]", axis.axis_label or ""), (name, axis.axis_label)
            assert "touchdown." not in axis.axis_label and "muscle." not in axis.axis_label, name
    force = sources["force"].data
    np.testing.assert_allclose(np.hypot(force["Fx"], force["Fy"]), update.result.series["F_G"], atol=1e-9)
