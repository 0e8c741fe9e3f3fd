"""How fast the explorer answers a slider: its computation per change, and the whole round trip in a
real browser.

    python benchmarks/bench_explore.py [--changes N]

(a) in this process, what ``N`` changes of one slider each compute: the take-off by IDAS (sent first);
    for a muscle property also its alpha_opt curve on the checked batch kernel (sent second); the
    exact check (sent last); beside a direct ``simulate`` of the same configs;
(b) with Chromium and its driver (tests/browser.py), the page served on localhost and one slider
    moved by one step with the keyboard, ``N`` times: from the keydown to the first frame that shows
    the new distance, timed in the page's own clock (the websocket message, the computation, the
    Bokeh data sent back and the figures drawn).

The target is 0.2 s from a change to the redrawn page. Times depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import logging
import socket
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/explorer.py",
    "longjump_ocp/plotting/live.py",
    "longjump_ocp/simulate.py",
    "longjump_ocp/studies",
    "longjump_ocp/batch.py",
    "longjump_ocp/model",
)


def in_process(n: int) -> None:
    import longjump_ocp as lj
    from longjump_ocp import explorer

    cfg = lj.load_config("fig2")
    curves: dict = {}
    explorer.compute(cfg, curves)  # the kernels built once, as the page's first draw does

    def timed(changes):
        before, after = [], []
        for c in changes:
            t0 = time.perf_counter()
            update = explorer.compute(c, curves, check=False)
            before.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            explorer.checked(update)
            after.append(time.perf_counter() - t0)
        return before, after

    speed, check = timed([cfg.replace(**{"touchdown.speed": 8.0 + 0.1 * k}) for k in range(n)])
    muscle, _ = timed([cfg.replace(**{"muscle.area_ratio": 90.0 + k}) for k in range(n)])
    t_sim = []
    for k in range(n):
        t0 = time.perf_counter()
        lj.simulate(cfg.replace(**{"touchdown.speed": 8.0 + 0.1 * k}))
        t_sim.append(time.perf_counter() - t0)
    print(f"(a) in this process, {n} changes each (median, max) [ms]:")
    print("| what a change computes | median [ms] | max [ms] |\n|---|---:|---:|")
    for what, times in (("speed or angle of attack: the jump (its α_opt curve reused), before the redraw",
                         speed),
                        ("a muscle property: the jump and its α_opt curve (the curve sent after the jump)",
                         muscle),
                        ("the exact check, after the redraw", check),
                        ("for comparison: simulate, the jump with its exact check", t_sim)):
        print(f"| {what} | {1e3 * statistics.median(times):.0f} | {1e3 * max(times):.0f} |")


def in_browser(n: int) -> None:
    import browser

    reason = browser.missing()
    if reason:
        print(f"(b) skipped: {reason}")
        return
    import panel as pn
    from selenium.webdriver.common.keys import Keys

    import longjump_ocp as lj
    from longjump_ocp import explorer

    for name in ("bokeh", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = lj.load_config("fig2")
    server = pn.serve({"/": lambda: explorer.app(cfg)}, port=port, address="127.0.0.1", show=False,
                      threaded=True, websocket_origin=[f"127.0.0.1:{port}"])
    script = ("function all(r, s, o) { r.querySelectorAll(s).forEach(e => o.push(e)); "
              "r.querySelectorAll('*').forEach(el => { if (el.shadowRoot) all(el.shadowRoot, s, o); }); "
              "return o; }")
    distance = script + "const e = all(document, '#distance', [])[0]; return e ? e.textContent : null;"
    # timed in the page's own clock: from the keydown to the first animation frame that shows the new
    # distance (the shadow root that holds it is found once; polling it costs nothing)
    watch = script + """
const host = all(document, '*', []).find(e => e.shadowRoot && e.shadowRoot.querySelector('#distance'));
const before = host.shadowRoot.querySelector('#distance').textContent;
window.__lap = null;
document.addEventListener('keydown', () => {
  const t0 = performance.now();
  const poll = () => {
    const e = host.shadowRoot.querySelector('#distance');
    if (e && e.textContent !== before) { window.__lap = performance.now() - t0; }
    else { requestAnimationFrame(poll); }
  };
  requestAnimationFrame(poll);
}, {once: true, capture: true});
"""
    times: dict = {}
    try:
        with browser.chromium() as driver:
            driver.get(f"http://127.0.0.1:{port}/")
            while not driver.execute_script(distance):
                time.sleep(0.05)
            handles = driver.execute_script(script + "return all(document, '.noUi-handle', []);")
            for which, handle in (("approach speed", handles[0]), ("area ratio", handles[5])):
                handle.click()
                laps = []
                for _ in range(n):
                    driver.execute_script(watch)
                    handle.send_keys(Keys.ARROW_RIGHT)
                    lap = None
                    while lap is None:
                        time.sleep(0.01)
                        lap = driver.execute_script("return window.__lap;")
                    laps.append(lap / 1e3)
                    time.sleep(0.4)  # (the page settles: the curve and the check follow the distance)
                times[which] = laps
    finally:
        server.stop()
    print(f"(b) in headless Chromium, {n} key presses on each slider, keydown to the page's new distance:")
    print("| slider | median [ms] | max [ms] |\n|---|---:|---:|")
    for which, laps in times.items():
        print(f"| {which} | {1e3 * statistics.median(laps):.0f} | {1e3 * max(laps):.0f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--changes", type=int, default=10)
    n = ap.parse_args().changes
    in_process(n)
    in_browser(n)


if __name__ == "__main__":
    main()
