"""The studies package's imports: no circle among its modules, no import of the toolkit inside a
function (was: studies <-> study_store, hidden so), and no upward import of it from ocp/settings.py
(was: JUMP_SECONDS and JUMP_BYTES, now in budget.py)."""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "longjump_ocp"


def _imports(path: Path) -> list[tuple[ast.ImportFrom, bool]]:
    """The relative imports of a module, each with whether it sits inside a function."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    inside = {id(n) for f in ast.walk(tree) if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)
              for n in ast.walk(f)}
    return [(n, id(n) in inside) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level]


def test_no_module_of_the_studies_imports_the_toolkit_inside_a_function_and_no_circle():
    graph = {}
    for path in sorted((PACKAGE / "studies").glob("*.py")):
        deps = set()
        for node, in_function in _imports(path):
            assert not in_function, f"{path.name}:{node.lineno}: an import inside a function"
            if node.level == 1 and node.module:
                deps.add(node.module.split(".")[0])
            elif node.level == 1:
                deps.update(a.name for a in node.names)
        graph[path.stem] = deps - {path.stem}
    order = list(graphlib.TopologicalSorter(graph).static_order())  # raises CycleError on a circle
    assert order.index("design") < order.index("run") < order.index("store")


def test_the_optimal_control_settings_do_not_import_the_studies():
    modules = {node.module for node, _ in _imports(PACKAGE / "ocp" / "settings.py")}
    assert "budget" in modules and not any("studies" in (m or "") for m in modules)
    for old in ("studies.py", "study_store.py", "scheduler.py", "gsa.py"):
        assert not (PACKAGE / old).exists(), old
