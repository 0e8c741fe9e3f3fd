"""The import graph of the package: no circle between modules, and no import up the layer order.

Every module of ``longjump_ocp`` is parsed with ``ast`` (imports at module level and inside
functions alike, relative imports resolved) into a graph of module -> module. Two rules hold:

- no circle: no module reaches itself through its imports (an import inside a function that
  only hides a circle still counts);
- no upward arrow: each module belongs to one layer of :data:`LAYERS`, read from the block
  ``layer order`` of docs/architecture.md (the one place the order is written), and imports only
  modules of its own layer or of layers below it.

Imports of third-party packages are not part of the graph (lazy ``import matplotlib`` and the
like inside functions, kept for start-up time, are never a circle of the package).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "longjump_ocp"
ARCHITECTURE = ROOT / "docs" / "architecture.md"


def layer_order(text: str) -> list[list[str]]:
    """The layers of the fenced block after the line ``<!-- layer order -->`` in ``text``, bottom
    first: one line per layer, top layer first as the page draws it, its modules (dotted names
    under the package, a package standing for all its modules) separated by spaces."""
    match = re.search(r"<!-- layer order -->\s*```[a-z]*\n(.*?)```", text, re.S)
    if match is None:
        raise AssertionError("docs/architecture.md: no ```-block after <!-- layer order -->")
    lines = [line.split("#")[0].split() for line in match.group(1).splitlines()]
    return [line for line in reversed(lines) if line]


LAYERS = layer_order(ARCHITECTURE.read_text())


def module_names(root: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` under ``root``: dotted name -> file (a package by its name)."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _targets(module: str, is_package: bool, node: ast.Import | ast.ImportFrom, modules) -> list[str]:
    """The package's modules an import statement of ``module`` names (``from a import b``: the
    module ``a.b`` if there is one, else ``a``)."""
    package = module.split(".")[0]
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        if node.level:
            base = module.split(".") if is_package else module.split(".")[:-1]
            base = base[: len(base) - node.level + 1]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        names = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source for a in node.names]
    out = []
    for name in names:
        if name.split(".")[0] != package:
            continue  # a third-party or standard-library module
        while name not in modules:  # an attribute of a module: the module
            name = name.rpartition(".")[0]
        out.append(name)
    return out


def import_graph(root: Path, package: str) -> dict[str, dict[str, int]]:
    """module -> {imported module: the line of its first import}, over every import statement."""
    modules = module_names(root, package)
    graph: dict[str, dict[str, int]] = {m: {} for m in modules}
    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                for target in _targets(module, path.name == "__init__.py", node, modules):
                    if target != module:
                        graph[module].setdefault(target, node.lineno)
    return graph


def circles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:  # (the package's graph is a few dozen levels deep at most)
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def layer_of(module: str, layers: list[list[str]], package: str) -> int | None:
    """The index (0: bottom) of the layer whose entry is ``module`` or a package holding it (the
    longest such entry); the package itself (its ``__init__.py``, the public API) is in the top
    layer, beside the command line built on it."""
    if module == package:
        return len(layers) - 1
    best, at = -1, None
    for i, names in enumerate(layers):
        for name in names:
            full = f"{package}.{name}"
            if (module == full or module.startswith(full + ".")) and len(full) > best:
                best, at = len(full), i
    return at


def upward_imports(graph, layers, package: str) -> list[str]:
    """``a:line (its layer) imports b (its layer)`` for every import of a module of a higher layer."""
    out = []
    for module, targets in sorted(graph.items()):
        here = layer_of(module, layers, package)
        for target, line in sorted(targets.items()):
            there = layer_of(target, layers, package)
            if here is not None and there is not None and there > here:
                out.append(f"{module}:{line} ({' '.join(layers[here])}) imports {target} "
                           f"({' '.join(layers[there])})")
    return out


GRAPH = import_graph(ROOT, PACKAGE)


def test_every_module_has_a_layer():
    missing = [m for m in GRAPH if layer_of(m, LAYERS, PACKAGE) is None]
    assert not missing, f"modules in no layer of docs/architecture.md's layer order: {missing}"


def test_every_layer_entry_is_a_module():
    names = [name for layer in LAYERS for name in layer]
    unknown = [n for n in names if f"{PACKAGE}.{n}" not in GRAPH]
    assert not unknown, f"layer order names no module: {unknown}"
    assert len(names) == len(set(names)), "a module is in two layers"


def test_no_import_circle():
    found = circles(GRAPH)
    assert not found, "import circles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_upward_import():
    found = upward_imports(GRAPH, LAYERS, PACKAGE)
    assert not found, "upward imports:\n" + "\n".join(found)


# --------------------------------------------------------------------------- the checker itself

def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / "pkg" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_the_checker_finds_a_circle_hidden_in_a_function(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "low.py": "import numpy\n\ndef f():\n    from .sub.high import g  # hidden\n    return g\n",
        "sub/__init__.py": "",
        "sub/high.py": "from ..low import f\n\ndef g():\n    import matplotlib\n",
        "alone.py": "from pkg import low\n",
    })
    graph = import_graph(root, "pkg")
    assert graph["pkg.sub.high"] == {"pkg.low": 1}  # third-party imports are not in the graph
    assert graph["pkg.alone"] == {"pkg.low": 1}
    assert circles(graph) == [["pkg.low", "pkg.sub.high"]]


def test_the_checker_finds_an_upward_import(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "from . import top\n",
        "base.py": "def f():\n    from pkg.top import g\n",
        "top.py": "from .base import f\n\ndef g():\n    pass\n",
        "mid/__init__.py": "", "mid/a.py": "from ..base import f\nfrom . import b\n", "mid/b.py": "",
    })
    graph = import_graph(root, "pkg")
    layers = layer_order("<!-- layer order -->\n```\ntop   # the top\nmid\nbase\n```\n")
    assert layers == [["base"], ["mid"], ["top"]]
    assert [line.split(" ")[0] for line in upward_imports(graph, layers, "pkg")] == ["pkg.base:2"]
    assert layer_of("pkg.mid.b", layers, "pkg") == 1 and layer_of("pkg", layers, "pkg") == 2


def test_a_missing_layer_block_is_an_error():
    with pytest.raises(AssertionError, match="layer order"):
        layer_order("no block here")
