"""The documentation site as a reader sees it: built with mkdocs, served on localhost and opened in a
headless Chromium. Every page renders its equations (MathML drawn by the browser, no raw ``$...$``
left in its text) and fetches nothing from outside the site (no CDN: an offline copy is whole)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from browser import chromium, requests, serve

REPO = Path(__file__).resolve().parents[1]
#: Text that is math left unrendered: $...$ or \(...\) outside code
RAW_MATH = re.compile(r"\$[^\s$][^$\n]*\$|\\\(.+?\\\)")
#: The visible text of a page without its code (a shell variable in a code block is no formula)
TEXT = """
const body = document.body.cloneNode(true);
body.querySelectorAll('pre, code, script, style, math').forEach(e => e.remove());
return body.innerText;
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pytest.importorskip("mkdocs", reason="the docs extras are not installed (pip install '.[docs]')")
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                          cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    return out


def _pages(site: Path) -> list[str]:
    return sorted(str(p.relative_to(site)) for p in site.rglob("index.html") if "404" not in str(p))


def test_every_page_renders_its_math_and_fetches_nothing_from_outside(site):
    pages = _pages(site)
    assert len(pages) >= 25 and "model/index.html" in pages
    with serve(site) as base, chromium() as driver:
        for page in pages:
            driver.get(f"{base}/{page}")
            text = driver.execute_script(TEXT)
            raw = RAW_MATH.findall(text)
            assert not raw, f"{page}: unrendered math {raw[:3]}"
            outside = [u for u in requests(driver) if not u.startswith((base, "data:", "about:"))]
            assert not outside, f"{page} fetched from outside the site: {outside[:3]}"
        driver.get(f"{base}/model/index.html")
        sizes = driver.execute_script(
            "return [...document.querySelectorAll('math')].map(m => m.getBoundingClientRect().width)")
        assert len(sizes) >= 100 and min(sizes) > 0  # every formula drawn, none left empty
        assert driver.execute_script("return document.querySelectorAll('.arithmatex').length") == 0


def test_the_front_page_shows_a_figure(site):
    with serve(site) as base, chromium() as driver:
        driver.get(f"{base}/index.html")
        widths = driver.execute_script(
            "return [...document.querySelectorAll('img')].map(i => [i.getAttribute('src'), i.naturalWidth])")
    assert any("fig5" in src and width > 0 for src, width in widths), widths
