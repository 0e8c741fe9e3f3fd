"""Every number the README and ``docs/results.md`` state about the project's own results is set
beside the run that gives it (to the digits shown), and every other number on those pages is an
input or a paper value listed here: a new result stated without a check fails the last test.

Was: the README's results had gone stale one by one (timings, fibre phase ends, the design
problem's run time), because nothing tied them to a run. The runs are in ``tests/stated.py``."""

from __future__ import annotations

import re

import pytest
import stated as S

PAGE = (S.REPO / "docs" / "results.md").read_text(encoding="utf-8")
README = (S.REPO / "README.md").read_text(encoding="utf-8")

#: minutes of runs: outside the default run, in CI's second (``pytest -m slow``)
pytestmark = pytest.mark.slow


def fig2(reading: str) -> dict:
    args = {"smoothed": ("simulate", "fig2"),
            "exact": ("simulate", "fig2", "--set", "smoothing.exact=true")}
    return S.reference_fig2() if reading == "reference" else S.run(*args[reading])


def _opt(config: str, *more: str) -> dict:
    return S.run("optimize", config, *more)


def _change(run: list, base: float, i: int) -> float:
    return 100 * (run[i] / base - 1)


def _alpha_opt(*more: str) -> dict:
    return {e["y"]: e["alpha_opt"] for e in S.run("sweep", "alpha_opt_vs_speed", *more)["alpha_opt"]}


def _oaat() -> list:
    return S.run("sweep", "one_at_a_time")["results"]["distance"]


def _knee(phi: float) -> float:
    """cm against 170 deg from the knee_angle sweep."""
    d = S.run("sweep", "knee_angle")["results"]["distance"]
    phis = [150, 155, 160, 165, 170, 175]
    return 100 * (d[phis.index(phi)] - d[phis.index(170)])


def _sens() -> dict:
    return S.sensitivity_at_optimum()


def _cm(key: str) -> float:
    s = _sens()
    return 100 * 0.1 * s["elasticity"][key] * s["value"]


def _reopt(i: int) -> float:
    return _sens()["finite_changes"][i]["recomputed_pct"]


def _fig7_row(variant: str) -> list:
    return S.fig7()[variant]["optimisation"]


def _fig7_sweep_gap() -> float:
    return max(abs(a - b) for v in S.fig7().values()
               for a, b in zip(v["optimisation"], v["sweep"], strict=True))


def _muscle_above(lo: float) -> list:
    d = S.fig7()["muscle"]
    return [a for v, a in zip(d["speeds"], d["optimisation"], strict=True) if v >= lo]


def _pre() -> dict:
    return S.run("simulate", "fig2", *PRE)


def _pre_alpha(lo: float, hi: float) -> list:
    return [a for v, a in _alpha_opt(*PRE).items() if lo <= v <= hi]


def _pct(x: float) -> float:
    return 100 * x


F2 = ("smoothed", "exact", "reference")
SPEEDS = (3, 4, 5, 6, 7, 8, 9, 10, 11, 12)
PRE = ("--set", "activation.dynamics=true", "--set", "activation.preactivation=0.6")
SPRING = ("--set", "model=spring_mass")


def _fig2_row(label: str, key: str, unit: str, scale: float = 1.0, readings=F2) -> tuple:
    cells = " | ".join(f"{{}}{unit}" for _ in readings)
    return f"| {label} | {cells} |", [lambda r=r: fig2(r)[key] * scale for r in readings]


def _oaat_row(label: str, i: int, paper: str = "") -> tuple:
    return (f"| {label} | {{}} % / {{}} % |{paper}",
            [lambda k=k: _change(_oaat(), _oaat()[0], k) for k in (i, i + 1)])


def _opt_row(label: str, decisions: str, keys: tuple, config: str, *more: str) -> tuple:
    run = lambda: _opt(config, *more)  # noqa: E731  (one run per row, cached)
    thunks = [lambda k=k: run()["decision"][k] for k in keys]
    if config == "optimal_excitation":  # "u(t) >= X": the smallest excitation, rounded down
        thunks.append(("within_below", lambda: min(run()["controls"]["activation.excitation"])))
    thunks += [lambda: run()["distance"], lambda: _pct(run()["resimulation_difference"]),
               lambda: _pct(run()["refinement_change"])]
    return f"| `{label}` | {decisions} | {{}} m | {{}} % | {{}} % |", thunks


def _sens_row(label: str, key: str) -> tuple:
    return f"| {label} | {{}} cm | {{}} |", [lambda: _cm(key), lambda: _sens()["elasticity"][key]]


def _fig7_cells(label: str, variant: str) -> tuple:
    return (f"| {label} | " + " | ".join(["{}°"] * 10) + " |",
            [lambda i=i: _fig7_row(variant)[i] for i in range(10)])


def _dalpha(key: str) -> float:
    return _sens()["decision_sensitivity"]["touchdown.angle_of_attack"]["gradient"][key]


def _rows_agree(reading: str, i: int) -> int:
    return S.counts(S.replication(), reading)[i]


A, K = "touchdown.angle_of_attack", "touchdown.knee_angle"
REOPT = ("| m_MTC ×0.5 / ×2 | {} % / {} % |\n| σ_max ×0.5 / ×2 | {} % / {} % |\n"
         "| N_ECC 1.4 / 2.2 | {} % / {} % |\n| v_max ×0.5 / ×2 | {} % / {} % |\n"
         "| tendon compliance ×0.5 / ×2 | {} % / {} % |\n\n(the paper's")

#: (template on the page, one thunk per ``{}``). A value is compared with the number as shown:
#: equal when rounded to its digits. ``("within", thunk)`` states a bound: the shown number is the
#: value rounded up (``"within_below"``: rounded down).
CLAIMS = [
    _fig2_row("distance", "distance", " m"),
    _fig2_row("take-off angle", "takeoff_angle_deg", "°"),
    _fig2_row("energy ratio", "energy_ratio", ""),
    _fig2_row("energy lost", "energy_lost", " J"),
    _fig2_row("peak F_G", "peak_grf", " kN", 1e-3),
    _fig2_row("contact time", "contact_time", " ms", 1e3),
    _fig2_row("peak F_MTC", "peak_mtc_force", " kN", 1e-3),
    _fig2_row("peak F_MTC at", "peak_mtc_force_time", " ms", 1e3, F2[:2]),
    _fig2_row("fibres shorten until", "fibre_shortening_until", " ms", 1e3, F2[:2]),
    _fig2_row("fibres lengthen until", "fibre_lengthening_until", " ms", 1e3, F2[:2]),
    ("| α_opt | " + " | ".join(["{}°"] * 10) + " |", [lambda v=v: _alpha_opt()[v] for v in SPEEDS]),
    _oaat_row("m_MTC ×0.5 / ×2", 1, " −24 % / +25 % |"),
    _oaat_row("σ_max ×0.5 / ×2", 3, " −22 % / +35 % |"),
    _oaat_row("N_ECC 1.4 / 2.2", 5, " −8 % / +8 % |"),
    _oaat_row("v_max ×0.5 / ×2", 7, " < 1 % |"),
    _oaat_row("tendon compliance ×0.5 / ×2", 9, " < 3 % |"),
    ("| distance | {} cm | {} cm | {} cm | {} cm | {} cm |",
     [lambda p=p: _knee(p) for p in (150, 155, 160, 165, 175)]),
    ("**{} of {} rows agree** in the default reading and **{} of {}** in the literal one",
     [lambda r=r, i=i: _rows_agree(r, i) for r in ("default", "literal_pe") for i in (0, 1)]),
    _opt_row("optimal_technique", "α0 = {}°", (A,), "optimal_technique"),
    _opt_row("technique_and_knee", "α0 = {}°, φ0 = {}°", (A, K), "technique_and_knee"),
    _opt_row("optimal_design", "α0 = {}°, R_A = {}, R_ℓ = {}",
             (A, "muscle.area_ratio", "muscle.fibre_length_ratio"), "optimal_design"),
    _opt_row("optimal_technique --set model=spring_mass", "α0 = {}°", (A,), "optimal_technique", *SPRING),
    _opt_row("optimal_excitation", "α0 = {}°, u(t) ≥ {}", (A,), "optimal_excitation"),
    _sens_row("fibre stress σ_max", "muscle.max_stress"),
    _sens_row("muscle mass m_MTC", "muscle.mass"),
    _sens_row("relative fibre length R_ℓ", "muscle.fibre_length_ratio"),
    _sens_row("eccentric enhancement N_ECC", "muscle.eccentric_enhancement"),
    _sens_row("fibre speed v_max", "muscle.max_strain_rate"),
    ("The optimal angle moves by {}° per kg of muscle mass and by {}° per unit of R_ℓ",
     [lambda: _dalpha("muscle.mass"), lambda: _dalpha("muscle.fibre_length_ratio")]),
    (REOPT, [lambda i=i: _reopt(i) for i in range(10)]),
    _fig7_cells("spring–mass", "spring_mass"),
    _fig7_cells("muscle model", "muscle"),
    _fig7_cells("with force–length", "force_length"),
    ("agrees with the optimisation within {}° at every speed", [("within", _fig7_sweep_gap)]),
    ("the muscle optimum stays within {}° above {} m/s",
     [("within", lambda: max(_muscle_above(6)) - min(_muscle_above(6))), lambda: 6]),
    ("60 % preactivation gives {} m and a first peak of F_G of {} kN (fully active: {} m and {} kN)",
     [lambda: _pre()["distance"], lambda: _pre()["peak_grf"] / 1e3, lambda: fig2("smoothed")["distance"],
      lambda: fig2("smoothed")["peak_grf"] / 1e3]),
    ("keeps α_opt within {}–{}° for {}–{} m/s",
     [lambda: min(_pre_alpha(6, 12)), lambda: max(_pre_alpha(6, 12)), lambda: 6, lambda: 12]),
]


def _agrees(text: str, thunk) -> tuple[bool, float]:
    kind, thunk = thunk if isinstance(thunk, tuple) else ("equal", thunk)
    value, digits = S.shown(text)
    actual = float(thunk())
    step = 10.0 ** -digits
    if kind == "within":  # "within X": the value, rounded up
        return actual <= value + 1e-12 and value - actual < step, actual
    if kind == "within_below":  # "at least X": the value, rounded down
        return actual >= value - 1e-12 and actual - value < step, actual
    return abs(value - actual) <= 0.5 * step * (1 + 1e-9) or (value == 0 and abs(actual) < 0.5 * step), actual


@pytest.mark.parametrize("template,thunks", CLAIMS, ids=[c[0][:50] for c in CLAIMS])
def test_every_stated_result_is_the_run(template, thunks):
    numbers, _ = S.find(PAGE, template)
    assert len(numbers) == len(thunks)
    for text, thunk in zip(numbers, thunks, strict=True):
        ok, actual = _agrees(text, thunk)
        assert ok, f"{template!r}: the page says {text}, the run gives {actual:.6g}"


def test_the_differing_replication_rows_are_the_reports():
    rows = S.replication()
    listed = dict(re.findall(r"^- `([\w.]+)`: (differs: .*)$", PAGE, re.M))
    differ = {k: r["verdict_default"] for k, r in rows.items() if r["verdict_default"] != "agrees"}
    assert listed == differ


def test_fig7_says_where_the_endings_change():
    d = S.fig7()["muscle"]
    endings = dict(zip(d["speeds"], d["ending"], strict=True))
    assert "At 5 m/s and below the muscle model's optimal take-off\nends by full knee extension" in PAGE
    assert all(e == ("knee_extension" if v <= 5 else "tendon_slack") for v, e in endings.items()), endings


#: Numbers on the results page that are inputs (config values, axes, commands) or the paper's values,
#: and not results of the project: each is checked to appear, so the list cannot outlive the page.
INPUTS = [
    "Fig. 2", "smoothing.exact=true", "6.3 m |", "≈ 14°", "≈ 280 J", "up to ≈ 5 kN", "by 15 ms", "≈ 10 ms",
    "≈ 80 ms", "1e-4 relative", "0.01 ms", "v0,y = 0",
    "| v0 [m/s] | 3 | 4 | 5 | 6 | 7 | 8 | 9 | 10 | 11 | 12 |",
    "65–70°", "above 6 m/s", "above 70°", "At 3 m/s", "85° edge", "| φ0 | 150° | 155° | 160° | 165° | 175° |",
    "against 170°", "−19 cm at 160°", "−38 cm at 150°", "λ = 1.4", "λ = 1)", "v0 = 9 m/s",
    "4 kg", "8 % tendon", "60 % preactivation", "starting at 0.8", "drives\n  it to 1", "10 % more",
    "| v0 [m/s] | 12 | 11 | 10 | 9 | 8 | 7 | 6 | 5 | 4 | 3 |", "12 down to 3 m/s", "l_opt = 1.4 l_f",
    "α0 ≥ 50°", "Fig. 7", "fig7 fig7", "7–8 kN", "activation.preactivation=0.6", "2N intervals",
    "R_A", "–", "At 5 m/s", "175° bound",
]


def test_every_other_number_on_the_page_is_an_input_or_the_papers():
    flat = re.sub(r"\s+", " ", PAGE)
    for template, _ in CLAIMS:  # the claims' spans are checked above
        _, m = S.find(PAGE, template)
        flat = flat[:m.start()] + " " * (m.end() - m.start()) + flat[m.end():]
    for line in re.findall(r"- `[\w.]+`: differs: .*?(?= - `|\s*## )", flat):
        flat = flat.replace(line, " ")
    for text in INPUTS:
        norm = re.sub(r"\s+", " ", text)
        assert norm in flat, f"listed as an input but not on the page: {text!r}"
        flat = flat.replace(norm, " ")
    left = re.findall(r".{0,30}(?<![\w.])\d.{0,10}", flat)  # a number, not a symbol's index (v0, fig2)
    assert not left, f"numbers on the results page with no check: {left}"


def test_the_readme_states_no_result():
    """The README is the front door: its numbers are versions, citations and commands, not results
    (those are on the results page, checked above)."""
    prose = re.sub(r"```.*?```", "", README, flags=re.S)
    prose = re.sub(r"Figs?\. \d+(–\d+)?", " ", prose)  # the paper's figures, by name
    for text in ("(2000)", "J. Exp. Biol. 203, 741–750", "Python ≥ 3.10", "Python ≥ 3.11"):
        assert text in prose, text
        prose = prose.replace(text, " ")
    left = re.findall(r".{0,30}(?<![\w.])\d.{0,10}", prose)
    assert not left, left


def test_the_check_tells_a_stale_number_from_a_rounded_one():
    assert _agrees("6.19424", lambda: 6.1942413)[0] and not _agrees("6.19425", lambda: 6.1942413)[0]
    assert _agrees("−0.004", lambda: -0.00405)[0] and _agrees("+0.000", lambda: -4e-5)[0]
    assert _agrees("0.29", ("within", lambda: 0.281))[0] and not _agrees("0.30", ("within", lambda: 0.281))[0]
    assert _agrees("0.99999", ("within_below", lambda: 0.9999962))[0]
    assert not _agrees("0.99999", ("within_below", lambda: 0.9999899))[0]
