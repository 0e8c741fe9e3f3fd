"""A griffe extension for the API pages: the docstrings' Sphinx roles (``:func:`load_config```,
``:class:`~longjump_ocp.config.Config```) become mkdocstrings cross-references, so the strict build
fails on a reference to something the pages do not document."""

from __future__ import annotations

import builtins
import re

import griffe

ROLE = re.compile(r":(?:func|class|data|meth|attr|mod|exc|obj):`(~?)([A-Za-z_][\w.]*)(\(\))?`")


#: libraries the pages do not document: their names stay code, without a link
EXTERNAL = {"matplotlib", "numpy", "np", "casadi", "ca", "scipy", "yaml", "tqdm"}


def _crossref(match: re.Match) -> str:
    tilde, target, call = match.groups()
    shown = target.rpartition(".")[2] if tilde else target
    head = target.partition(".")[0]
    if head in EXTERNAL or ("." not in target and hasattr(builtins, target)):
        return f"`{shown}{call or ''}`"
    return f"[`{shown}{call or ''}`][{target}]"


class SphinxRoles(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(_crossref, obj.docstring.value)
