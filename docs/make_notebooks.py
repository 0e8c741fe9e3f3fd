"""Write the docs' pages of the notebooks, with their outputs: each notebook of ``notebooks/`` executed
top to bottom (nbclient, in its own folder) and written as ``docs/notebooks/<name>.md`` (its
markdown, its code, the text it printed, its figures as PNG files beside the page).

    python docs/make_notebooks.py            # every notebook
    python docs/make_notebooks.py 06         # those whose name starts with 06

A page names the SHA-256 of its notebook's cells in a comment; the test suite checks that every
page is of its notebook as it is now (tests/test_notebooks.py), so a changed notebook needs its page
made again. The notebooks themselves stay stored without outputs.
"""

from __future__ import annotations

import base64
import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
PAGES = ROOT / "docs" / "notebooks"
MARK = "<!-- made by docs/make_notebooks.py from notebooks/{name} (cells sha256 {digest}) -->"


def digest(path: Path) -> str:
    """The SHA-256 (16 hex digits) of a notebook's cells (their types and sources: what it runs)."""
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    text = json.dumps([(c["cell_type"], "".join(c["source"])) for c in cells], ensure_ascii=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def page(path: Path) -> str:
    """The executed notebook ``path`` as a markdown page (its figures written beside it)."""
    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    stem = path.stem
    out = [MARK.format(name=path.name, digest=digest(path)), ""]
    figure = 0
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            out += [cell.source, ""]
            continue
        out += ["```python", cell.source, "```", ""]
        for o in cell.outputs:
            if o.output_type == "stream":
                out += ["```text", o.text.rstrip("\n"), "```", ""]
            elif o.output_type in ("display_data", "execute_result"):
                data = o.get("data", {})
                if "image/png" in data:
                    figure += 1
                    name = f"{stem}_{figure}.png"
                    (PAGES / name).write_bytes(base64.b64decode(data["image/png"]))
                    out += [f"![figure {figure} of {stem}]({name})", ""]
                elif "text/markdown" in data:
                    out += [data["text/markdown"], ""]
                elif "text/plain" in data:
                    out += ["```text", data["text/plain"], "```", ""]
            elif o.output_type == "error":
                raise RuntimeError(f"{path.name}: a cell failed ({o.ename}: {o.evalue})")
    return "\n".join(out).rstrip() + "\n"


def main(prefixes: list[str]) -> None:
    PAGES.mkdir(exist_ok=True)
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        if prefixes and not any(path.name.startswith(p) for p in prefixes):
            continue
        for old in PAGES.glob(f"{path.stem}_*.png"):
            old.unlink()
        (PAGES / f"{path.stem}.md").write_text(page(path), encoding="utf-8")
        print(f"wrote docs/notebooks/{path.stem}.md")


if __name__ == "__main__":
    main(sys.argv[1:])
