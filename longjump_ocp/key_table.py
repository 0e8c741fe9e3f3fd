"""The config key reference as a table: on the terminal (``longjump-ocp keys``) and as the docs'
Markdown page (generated when the site is built, by ``docs/hooks/keys.py``)."""

from __future__ import annotations

from .config import CHECK_SECTIONS, MODEL_SECTIONS, SETTINGS_SECTIONS, key_reference, task_sections


def keys_text(rows) -> str:
    """The rows of :func:`~longjump_ocp.config.key_reference` on the terminal: key, default and what
    is allowed, then the meaning."""
    width = max(len(r.key) for r in rows)
    return "\n".join(f"{r.key:<{width}}  default {default_text(r)!s:<10} {r.allowed}\n{'':<{width}}  {r.doc}"
                     for r in rows)


def default_text(row) -> str:
    """A key's default as the table shows it: ``-`` for a structured entry without one."""
    if row.default is None:
        return "-" if row.kind == "structured" else "null"
    return str(row.default).lower() if isinstance(row.default, bool) else str(row.default)


KEYS_HEADER = """# Config keys

Every key a config file may set, generated from the code when this site is built
(`longjump-ocp keys --markdown` prints the same page; `longjump-ocp keys PATTERN` prints its rows
on the terminal). A config is a YAML file of sections; `--set section.key=value` overrides one key.

The model sections (`body` to `activation`) are the parameters of the jump: which jump is
computed. The solver settings (`smoothing`, `simulation`, `batch`) say how it is computed, and
`plausibility` what it is checked against; as OpenSim Moco keeps the problem apart from its
solver, changing a setting never changes the model's parameters (`Config.settings`,
`Config.with_settings`), and a study, a fit or a sensitivity varies model parameters only.
Each key's meaning gives the paper's symbol first and the unit last, in brackets (`[-]`:
dimensionless). The task sections ({tasks}) are read only by the command that needs them; a model
config may carry any of them. A structured entry (kind `structured`: a mapping or a list) is
described in words, and has no default unless its meaning gives one.
"""


def _md(text: str) -> str:
    """``text`` safe in a Markdown table cell."""
    for ch in "\\|*_[":
        text = text.replace(ch, "\\" + ch)
    return text


#: What each kind of section is, under its heading on the page.
GROUPS = {**{s: "Model parameters: which jump is computed." for s in ("model", *MODEL_SECTIONS)},
          **{s: "Solver settings: how the jump is computed, not which jump." for s in SETTINGS_SECTIONS},
          **{s: "Checks on a computed jump." for s in CHECK_SECTIONS}}


def keys_markdown(rows=None) -> str:
    """The key reference as a Markdown page, one table per section (the docs' ``keys.md``)."""
    rows = key_reference() if rows is None else rows
    out = [KEYS_HEADER.format(tasks=", ".join(f"`{s}`" for s in task_sections()))]
    section = None
    for r in rows:
        name = r.key.partition(".")[0] if "." in r.key else "model"
        if name != section:
            section = name
            what = GROUPS.get(name, "Task section: read by the command that needs it.")
            out.append(f"\n## `{name}`\n\n{what}\n\n| Key | Kind | Default | Allowed | Meaning |\n"
                       "|---|---|---|---|---|")
        out.append(f"| `{r.key}` | {r.kind} | `{default_text(r)}` | {_md(r.allowed)} | {_md(r.doc)} |")
    return "\n".join(out) + "\n"
