"""mkdocs hook: the pages' equations as MathML, rendered when the site is built.

``pymdownx.arithmatex`` (generic mode) finds the math of a page (``$...$`` inline, ``$$...$$`` as a
block; never inside code) and leaves it as ``<span class="arithmatex">\\(...\\)</span>`` or
``<div class="arithmatex">\\[...\\]</div>``; this hook turns each into MathML with latex2mathml, which
every current browser draws itself. So the built site needs no math script, fetched or shipped, and
an offline copy shows the equations as the online one does. A formula latex2mathml cannot read
fails the build, naming the page and the formula.
"""

from __future__ import annotations

import html
import re

from latex2mathml.converter import convert

_INLINE = re.compile(r'<span class="arithmatex">\\\((.*?)\\\)</span>', re.S)
_BLOCK = re.compile(r'<div class="arithmatex">\\\[(.*?)\\\]</div>', re.S)


def _mathml(tex: str, display: str, page) -> str:
    source = html.unescape(tex)
    try:
        return convert(source, display=display)
    except Exception as exc:  # noqa: BLE001 - any failure of the converter fails the build, with its input
        raise ValueError(f"{page.file.src_path}: cannot render the formula {source!r} ({exc})") from None


def on_page_content(content: str, page, config, files):
    content = _BLOCK.sub(lambda m: f'<div class="math">{_mathml(m.group(1), "block", page)}</div>', content)
    return _INLINE.sub(lambda m: _mathml(m.group(1), "inline", page), content)
