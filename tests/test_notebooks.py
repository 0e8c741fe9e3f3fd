"""The notebooks run top to bottom on the installed package (nbclient), and are stored clean."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))

#: minutes of runs: outside the default run, in CI's second (``pytest -m slow``)
pytestmark = pytest.mark.slow


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 1


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, "store notebooks without outputs"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_the_docs_show_each_notebook_as_it_is_now_with_its_outputs(path):
    """docs/notebooks/<name>.md is the executed notebook (docs/make_notebooks.py): made from the
    notebook's present cells, with what they printed and drew."""
    import importlib.util

    maker = path.parents[1] / "docs" / "make_notebooks.py"
    spec = importlib.util.spec_from_file_location("make_notebooks", maker)
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    page = path.parents[1] / "docs" / "notebooks" / f"{path.stem}.md"
    assert page.exists(), f"no docs page of {path.name}: python docs/make_notebooks.py {path.stem[:2]}"
    first = page.read_text(encoding="utf-8").splitlines()[0]
    assert first == make.MARK.format(name=path.name, digest=make.digest(path)), \
        f"{page.name} is of an older {path.name}: python docs/make_notebooks.py {path.stem[:2]}"
    text = page.read_text(encoding="utf-8")
    assert "```text" in text  # what the cells printed is on the page


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_top_to_bottom(path):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
