"""docs/model.md states no number the code does not give: its defaults tables against
``Config()`` (and the model keys against ``PARAM_KEYS``), its derived geometry against
``Config().geometry``, its Fig. 2 reference numbers against a simulation to the digits stated, and
the numbers quoted in its prose against the laws and the simulations they describe."""

from __future__ import annotations

import math
import re
from dataclasses import fields
from pathlib import Path

import pytest

import longjump_ocp as lj
from longjump_ocp import laws
from longjump_ocp.config import ALL_KEYS, PARAM_KEYS, Config, Plausibility
from longjump_ocp.model.two_segment import ECCENTRIC_U, FORCE_MARGIN, KNEE_EXTENSION_GAP
from longjump_ocp.simulate import DETECTION_STEP

DOC = Path(__file__).parent.parent / "docs" / "model.md"
TEXT = DOC.read_text(encoding="utf-8")
FLAT = " ".join(TEXT.split())  #: the text with its line breaks undone, for phrases of the prose

#: Display unit of a table -> factor to SI (the simulation's summary and the geometry are SI).
SCALE = {"m": 1.0, "deg": 1.0, "–": 1.0, "J": 1.0, "ms": 1e-3, "kN": 1e3, "%": 1e-2, "cm²": 1e-4,
         "m s⁻¹": 1.0}


def _tables(header_start: str) -> list[list[list[str]]]:
    """Every Markdown table whose header row starts with ``header_start``: its body rows' cells."""
    tables, rows, inside = [], None, False
    for line in TEXT.splitlines():
        if line.startswith(header_start):
            rows, inside = [], True
            continue
        if inside:
            if not line.startswith("|"):
                tables.append(rows)
                inside = False
            elif not set(line) <= set("|- "):
                rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    if inside:
        tables.append(rows)
    return tables


def _key(cell: str) -> str:
    m = re.fullmatch(r"`([A-Za-z_.]+)`", cell)
    assert m, f"not a key cell: {cell!r}"
    return m.group(1)


def _half_digit(text: str) -> float:
    """Half a unit in the last digit of the number ``text`` (its stated precision)."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0 ** -decimals


DEFAULT_TABLES = _tables("| key | symbol | default | unit | source |")


def _default_rows():
    return [row for table in DEFAULT_TABLES for row in table]


def test_the_defaults_tables_are_found():
    assert len(DEFAULT_TABLES) == 3 and all(len(row) == 5 for row in _default_rows())


def test_the_domain_table_lists_every_plausibility_limit():
    keys = [_key(row[0]) for row in DEFAULT_TABLES[2]]
    assert keys == [f"plausibility.{f.name}" for f in fields(Plausibility)]


def test_the_model_defaults_table_lists_every_model_parameter_once():
    keys = [_key(row[0]) for row in DEFAULT_TABLES[0]]
    assert len(keys) == len(set(keys))
    numeric = [k for k in keys if k in PARAM_KEYS]
    assert numeric == list(PARAM_KEYS), "the table's numeric keys are PARAM_KEYS, in their order"
    assert set(keys) - set(PARAM_KEYS) == {"model", "muscle.force_length", "activation.dynamics"}


@pytest.mark.parametrize("row", _default_rows(), ids=lambda row: row[0].strip("`"))
def test_each_stated_default_is_the_code_default(row):
    key, stated = _key(row[0]), row[2]
    assert key in ALL_KEYS
    actual = Config().get(key)
    if isinstance(actual, bool):
        assert stated == str(actual).lower()
    elif isinstance(actual, str):
        assert stated == actual
    else:
        assert float(stated.replace("−", "-")) == pytest.approx(actual, rel=1e-12, abs=0)


def test_the_stated_derived_geometry_is_the_code_geometry():
    rows = _tables("| symbol | geometry | value | unit |")[0]
    geo = Config().geometry
    assert len(rows) >= 5
    for _, attr, value, unit in rows:
        actual = getattr(geo, _key(attr)) / SCALE[unit]
        assert abs(actual - float(value)) <= _half_digit(value) + 1e-12, (attr, actual, value)


@pytest.fixture(scope="module")
def fig2():
    return lj.simulate(lj.load_config("fig2"))


def test_the_fig2_reference_numbers_are_the_simulation(fig2):
    rows = _tables("| quantity | summary key | project | unit | paper |")[0]
    assert len(rows) >= 12
    summary = fig2.summary
    for name, key, value, unit, _paper in rows:
        actual = summary[_key(key)] / SCALE[unit]
        assert abs(actual - float(value)) <= _half_digit(value) + 1e-12, (name, actual, value)
    assert "The jump ends by `tendon_slack`." in TEXT and summary["ending"] == "tendon_slack"


def test_the_numbers_in_the_text_are_the_code(fig2):
    """Each number the prose states, beside what gives it."""
    m = Config().muscle
    limit = laws.eccentric_limit(m.hill_constant, m.eccentric_enhancement)
    assert "which is 1.821 for the defaults" in FLAT and round(limit, 3) == 1.821
    f_l0 = float(laws.force_length(1.0, m.optimal_length_ratio, m.force_length_width))
    assert "$f_L(l_f) = 0.34$" in FLAT and round(f_l0, 2) == 0.34
    # the smoothed kink at u = 0: ~12.5 w F_max, 0.00125 F_max at the default width
    w = Config().smoothing.velocity_width
    dev = abs(float(laws.force_velocity(0.0, m.hill_constant, m.eccentric_enhancement, w)) - 1)
    assert "about $12.5\\,w$" in FLAT and dev / w == pytest.approx(12.5, rel=0.02)
    assert "0.00125 $F_{max}$ at the default width" in FLAT and round(dev, 5) == 0.00125
    # the constants of the model and the event search
    assert "$v_{CE}$ exceeds $5\\,v_{max}$" in FLAT and ECCENTRIC_U == 5
    assert "$f$ is kept $10^{-6}$ inside the open range" in FLAT and FORCE_MARGIN == 1e-6
    assert "on a grid of at most 0.1 ms" in FLAT and DETECTION_STEP == 1e-4
    # the knee-extension gap: within about 0.005 deg of 180 deg
    assert "10^{-9}" in FLAT and KNEE_EXTENSION_GAP == 1e-9
    gap_deg = 180 - 2 * math.degrees(math.asin(1 - KNEE_EXTENSION_GAP))
    assert "within about 0.005° of 180°" in FLAT and round(gap_deg, 3) == 0.005
    # the spring-mass rest length and the literal PE's stiffness against the tendon's
    cfg = Config()
    l0 = 2 * cfg.body.segment_length * math.sin(math.radians(cfg.touchdown.knee_angle) / 2)
    assert "which is 1.195 m for the defaults" in FLAT and round(l0, 3) == 1.195
    geo = cfg.geometry
    assert "about five times stiffer" in FLAT
    assert geo.A_PE == pytest.approx(geo.A_t) and round(geo.l_t / geo.l_f) == 5
    # the Fig. 2 jump: x_E of the distance, energy lost = CE work, the exact laws within 1e-5 m
    s = fig2.summary
    assert "$x_E$ = 0.309 m of the 6.194 m" in FLAT
    assert round(s["x_E"], 3) == 0.309 and round(s["distance"], 3) == 6.194
    assert s["energy_lost"] == pytest.approx(-s["work_CE"], rel=1e-6)
    # the PE (slack length 1.4 l_f) stays slack in the Fig. 2 jump
    slack = cfg.muscle.pe_slack_length - 1
    assert "the fibres stretch by at most 15.3 %, short of the 40 %" in FLAT
    assert round(s["max_fibre_strain"], 3) == 0.153 and round(slack, 2) == 0.40
    assert s["max_fibre_strain"] < slack
    exact = lj.simulate(lj.load_config("fig2", ["smoothing.exact=true"]))
    assert "agrees with the exact laws to 1e-5 m" in FLAT
    assert abs(exact.summary["distance"] - s["distance"]) < 1e-5


def test_the_readings_effects_stated_are_the_simulations():
    literal = lj.simulate(lj.load_config("fig2", ["muscle.pe_slack_length=1.0"])).summary
    assert "7.49 m at a take-off angle of 20.6°" in FLAT
    assert round(literal["distance"], 2) == 7.49 and round(literal["takeoff_angle_deg"], 1) == 20.6
    steep = lj.simulate(lj.load_config("fig2", ["touchdown.angle_of_attack=70", "touchdown.speed=6",
                                                 "touchdown.vertical_speed=0"]))
    assert ("$\\alpha_0 = 70°$ at 6 m s⁻¹ with $v_{0,y} = 0$ (the studies' touch-down) ends by "
            "`knee_extension`") in FLAT
    assert steep.summary["ending"] == "knee_extension"


def test_the_page_names_nothing_outside_the_repository():
    assert not re.search(r"(?-i:MODEL\.md|DESIGN\.md)|\.\./shared|\bissues? #?\d+", TEXT, re.I)


def test_the_paper_column_is_the_paper_targets():
    """The Fig. 2 table's "paper" column says what the replication's targets say."""
    from longjump_ocp.paper.targets import FIG2

    targets = {t.id: t for t in FIG2}
    paper_of = {"distance": targets["fig2.distance"].value,
                "takeoff_angle_deg": targets["fig2.takeoff_angle"].value,
                "peak_grf": targets["fig2.peak_grf"].value, "energy_lost": targets["fig2.energy_lost"].value,
                "fibre_shortening_until": targets["fig2.concentric_start"].value,
                "fibre_lengthening_until": targets["fig2.lengthening"].high}
    rows = {_key(row[1]): row[4] for row in _tables("| quantity | summary key | project | unit | paper |")[0]}
    for key, value in paper_of.items():
        stated = re.search(r"[\d.]+", rows[key])
        assert stated and float(stated.group()) == pytest.approx(value), (key, rows[key], value)
