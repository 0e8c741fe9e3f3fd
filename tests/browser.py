"""A real browser for the tests: Debian's Chromium, headless, driven by selenium through
chromium-driver, with every request the page makes recorded (Chrome's performance log).

``chromium()`` skips the calling test with the reason when the browser or its driver is not there
(``.ci/run`` installs both: ``apt-get install chromium chromium-driver``); ``serve(folder)`` serves
a folder over HTTP on localhost for the pages to be loaded as a user's browser would.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import json
import shutil
import threading

import pytest

BINARIES = ("chromium", "chromedriver")


def missing() -> str | None:
    """Why no browser test can run here, or None."""
    absent = [b for b in BINARIES if shutil.which(b) is None]
    if absent:
        return f"no {' and no '.join(absent)} on this machine (apt-get install chromium chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install '.[test]')"
    return None


@contextlib.contextmanager
def chromium():
    """A headless Chromium (selenium WebDriver) that logs the page's network requests."""
    reason = missing()
    if reason:
        pytest.skip(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1280,1000"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"performance": "ALL"})
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def requests(driver) -> list[str]:
    """The URLs the page requested since the last call (from the performance log)."""
    out = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message.get("method") == "Network.requestWillBeSent":
            out.append(message["params"]["request"]["url"])
    return out


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # (no access log on the test's output)
        pass


@contextlib.contextmanager
def serve(folder):
    """``folder`` served over HTTP on localhost (a free port): yields the base URL."""
    handler = functools.partial(_Quiet, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
