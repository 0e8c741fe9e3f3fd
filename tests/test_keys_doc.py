"""The key reference is generated from the code and complete: the docs build makes ``keys.md`` from
it (the output of ``longjump-ocp keys --markdown``); every entry each section's parser accepts is
documented there, with the default and the allowed values the parser applies."""

from __future__ import annotations

import importlib.util
from dataclasses import fields
from pathlib import Path
from types import SimpleNamespace

import pytest

import longjump_ocp  # noqa: F401 - registers every task section
from longjump_ocp import sensitivity_report, studies
from longjump_ocp.cli import main
from longjump_ocp.config import ALL_KEYS, ConfigError, Entry, key_reference, task_sections
from longjump_ocp.fit import section as fit_section
from longjump_ocp.key_table import keys_markdown
from longjump_ocp.ocp import design as ocp_design
from longjump_ocp.ocp import problem as ocp_problem
from longjump_ocp.ocp import settings as ocp_settings
from longjump_ocp.paper import fig7, replicate
from longjump_ocp.studies import gsa

ROOT = Path(__file__).parent.parent
KEYS_MD = ROOT / "docs" / "keys.md"

#: what each section's parser accepts (its allowed-entry tuples)
ACCEPTED = {
    "study": studies.STUDY_ENTRIES,
    "optimize": ocp_problem.ENTRY_NAMES,
    "sensitivity": ("at", "quantity"),
    "fig7": ("variants",),
    "replicate": ("alpha_step",),
    "scenarios": ocp_design.SCENARIO_ENTRIES,
    "fit": ("data", "parameters", "channels", "noise", "fix", "time_offset", "lab", *fit_section.ENTRIES),
    "gsa": gsa.ENTRIES,
}


def _hook():
    spec = importlib.util.spec_from_file_location("keys_hook", ROOT / "docs" / "hooks" / "keys.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_docs_build_generates_the_keys_page_and_leaves_the_others():
    hook = _hook()
    assert "docs/hooks/keys.py" in (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    page = SimpleNamespace(file=SimpleNamespace(src_uri="keys.md"))
    generated = hook.on_page_markdown(KEYS_MD.read_text(encoding="utf-8"), page, None, None)
    assert generated == keys_markdown() and "| `optimize.intervals` |" in generated
    for section in task_sections():  # every task section is named in the page's introduction
        assert f"`{section}`" in generated.split("\n## ")[0]
    other = SimpleNamespace(file=SimpleNamespace(src_uri="model.md"))
    assert hook.on_page_markdown("# text", other, None, None) == "# text"


def test_every_key_and_every_section_is_in_the_reference():
    rows = {r.key: r for r in key_reference()}
    assert set(ALL_KEYS) <= set(rows)
    assert set(task_sections()) == set(ACCEPTED)
    for section, accepted in ACCEPTED.items():
        documented = [k.partition(".")[2] for k in rows if k.startswith(section + ".")]
        assert documented == list(accepted), section  # all of them, in the parser's order
        for name in accepted:
            assert rows[f"{section}.{name}"].doc, f"{section}.{name}"


def test_the_sensitivity_and_fig7_parsers_accept_exactly_the_documented_entries(tmp_path):
    """The sections parsed by hand: an undocumented entry is refused by name."""
    for section, loader in (("sensitivity", sensitivity_report.load_sensitivity),
                            ("fig7", fig7.load_fig7)):
        path = tmp_path / f"{section}.yaml"
        path.write_text(f"{section}: {{not_an_entry: 1}}\n", encoding="utf-8")
        with pytest.raises(ConfigError) as err:
            loader(path)
        allowed = str(err.value).split("allowed:")[1]
        assert [a.strip() for a in allowed.split(",")] == list(ACCEPTED[section])
    with pytest.raises(ConfigError, match="allowed: alpha_step"):
        replicate.parse_section({"not_an_entry": 1})


def test_documented_defaults_are_the_ones_the_parsers_apply():
    rows = {r.key: r for r in key_reference()}
    settings, prob = ocp_settings.Settings(), ocp_problem.Problem(
        decisions=(ocp_problem.Decision("touchdown.angle_of_attack", 50, 70, 60),))
    for name in ocp_settings.ENTRIES:
        assert rows[f"optimize.{name}"].default == getattr(settings, name), name
    for name in (*ocp_problem.LIMITS, "ending"):
        assert rows[f"optimize.{name}"].default == getattr(prob, name), name
    assert rows["study.kind"].default == studies.parse_study({"x": {"key": "touchdown.speed",
                                                                    "values": [9]}}).kind
    assert rows["replicate.alpha_step"].default == replicate.parse_section(None)["alpha_step"]
    assert {f.name for f in fields(ocp_settings.Settings)} >= set(ocp_settings.ENTRIES)


def test_documented_choices_and_ranges_are_the_parsers():
    rows = {r.key: r for r in key_reference()}
    assert rows["study.kind"].allowed == f"one of {', '.join(studies.KINDS)}"
    assert "0.01" in rows["replicate.alpha_step"].allowed
    with pytest.raises(ConfigError):
        replicate.parse_section({"alpha_step": 0.001})
    for name, spec in ocp_settings.ENTRIES.items():
        assert isinstance(spec, Entry) and rows[f"optimize.{name}"].kind == spec.kind


@pytest.mark.parametrize("structured,sub", [
    ("study.x", studies.AXIS_ENTRIES), ("study.changes", studies.CHANGE_ENTRIES),
    ("optimize.decision", ("min", "max", "guess")), ("optimize.continuation", ("key", "values")),
    ("fig7.variants", ("alpha_range",)),
])
def test_structured_entries_name_what_they_hold(structured, sub):
    doc = {r.key: r for r in key_reference()}[structured].doc
    for name in sub:
        assert name in doc, (structured, name)


def test_keys_prints_task_entries(capsys):
    assert main(["keys", "optimize.intervals"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("optimize.intervals") and "default 40" in out and "collocation intervals" in out
    assert main(["keys", "--markdown"]) == 0
    assert capsys.readouterr().out == keys_markdown()
