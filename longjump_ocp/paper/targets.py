"""Every number Seyfarth, Blickhan & Van Leeuwen (2000) report that the replication checks, each once.

One :class:`Target` per row of the replication report: the paper's value (a number, a range or a
bound), its unit, what it is, where in the paper it is (J. Exp. Biol. 203, 741-750: section and
figure), and next to it the tolerance its verdict uses. The report's text quotes a paper number only
through :attr:`Target.paper` / :attr:`Target.band`, formatted from the record.

Where one statement of the paper gives two rows (e.g. "α_opt ≈ 65–70° above 6 m/s", checked above
7 and above 6 m/s), the second row is the first record with another condition (:func:`also`), so the
number itself is still written once.

The cases the paper names (φ0 variants, the one-at-a-time changes, the study grids of Figs. 5-7) are
here too: they are where the numbers were computed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..studies import Change

# --------------------------------------------------------------------------- where in the paper

_FORCES = "Results, 'Forces and work output by muscle and leg'"
_SPEED = "Results, 'Approach speed and angle of attack'"
_KNEE = "Results, 'The influence of the initial knee angle φ0'"
_DESIGN = "Results, 'Optimal muscle design and angle of attack'"
_FIG7 = "Discussion and the caption of Fig. 7"


@dataclass(frozen=True)
class Target:
    """One number (or range, or bound) the paper reports, and how a computed value is judged.

    ``value`` is a single number, ``low``–``high`` a range. ``relation`` is printed before it
    (``"≈ "``, ``"> "``, ``"< "``, ``"≈ ±"``, or nothing for a value printed as exact); ``signed``
    prints a sign (changes). ``words`` is the paper's statement around the number (``{}`` is the
    number with its unit; ``{at}`` the case). ``tolerance`` is the verdict's margin (a number or a
    pair), ``band`` its text (fields ``tol``, ``unit``, ``value``, ``relation``, ``at``). ``at`` is the
    case the number belongs to (a knee angle, an area ratio, a speed threshold), in the unit the
    row's ``what`` names.
    """

    id: str  #: the row id in the report, e.g. "fig2.distance"
    what: str  #: what the number is (the row's item text; ``{at}`` is the case)
    where: str  #: where in the paper
    unit: str = ""  #: as printed after the number, with its leading space (" m", "°", " %")
    value: float | None = None
    low: float | None = None
    high: float | None = None
    relation: str = ""
    signed: bool = False
    words: str = "{}"
    tolerance: float | tuple[float, float] = 0.0
    band: str = "±{tol:g}{unit}"
    at: float | None = None
    #: the verdict's unit where it is not the printed one (" pp" for a "%" read as points)
    judged_in: str = ""

    @property
    def number(self) -> str:
        """The number as the paper prints it, with its relation and unit (``"≈ 65–70°"``)."""
        if self.low is not None:
            n = f"{self.low:g}–{self.high:g}"
        elif self.value is not None:
            n = f"{self.value:+g}" if self.signed else f"{self.value:g}"
        else:
            return ""
        return f"{self.relation}{n}{self.unit}"

    @property
    def paper(self) -> str:
        """What the paper reports, as the report's "paper" column shows it."""
        return self.words.format(self.number, at=self.at)

    @property
    def item(self) -> str:
        """The row's item text."""
        return self.what.format(at=self.at)

    @property
    def band_text(self) -> str:
        """The verdict's tolerance, as the report's "tolerance" column shows it."""
        return self.band.format(tol=self.tolerance, unit=self.unit, value=self.value, relation=self.relation,
                                at=self.at)


def also(target: Target, id: str, **changes) -> Target:
    """A second row of the same statement of the paper (same numbers, another condition)."""
    return dataclasses.replace(target, id=id, **changes)


# --------------------------------------------------------------------------- the Fig. 2 case

FIG2 = (
    Target("fig2.distance", "jumping distance", f"{_FORCES}, Fig. 2A", " m", 6.3, tolerance=0.05,
           band="±{tol:g}{unit} (printed precision)"),
    Target("fig2.takeoff_angle", "take-off velocity angle", f"{_FORCES}, Fig. 2A", "°", 14.0, relation="≈ ",
           tolerance=1.0),
    Target("fig2.peak_grf", "peak ground reaction force F_G", f"{_FORCES}, Fig. 3B", " kN", 5.0,
           relation="≈ ", words="up to {}", tolerance=0.5),
    Target("fig2.energy_lost", "energy lost", f"{_FORCES}, Fig. 4", " J", 280.0, relation="≈ ",
           tolerance=20.0),
    Target("fig2.energy_lost_share", "energy lost / initial kinetic energy", f"{_FORCES}, Fig. 4", " %", 9.0,
           relation="≈ ", tolerance=1.0, band="±{tol:g} pp"),
    Target("fig2.lengthening", "fibres lengthen", f"{_FORCES}, Fig. 2B", " ms", low=10.0, high=80.0,
           relation="≈ ", tolerance=5.0, band="±{tol:g}{unit} at each end"),
    Target("fig2.concentric_start", "concentric at the start", f"{_FORCES}, Fig. 2B", " ms", 10.0,
           relation="≈ ", words="first {} (text: first few ms)", tolerance=2.0,
           band="≤ {value:g}{unit} + {tol:g}{unit}"),
    Target("fig2.concentric_end", "concentric at the end", f"{_FORCES}, Fig. 2B", " ms", low=30.0, high=35.0,
           relation="≈ ", words="last {}", tolerance=2.0, band="range ±{tol:g}{unit}"),
)

# --------------------------------------------------------------------------- the knee angle at touch-down

FIG2_KNEE_ANGLE = 170.0  #: φ0 of the Fig. 2 case [deg], against which the variants are compared
#: (φ0 [deg], Δ distance [cm], Δ take-off angle [deg], Δ E_E/E_0 [percentage points]) against φ0 = 170°
_PHI0 = ((160.0, -19.0, -2.0, 1.7), (150.0, -38.0, -4.0, 3.2))
KNEE_ANGLES = tuple(p[0] for p in _PHI0)  #: the φ0 variants of the Fig. 2 case [deg]

PHI0 = tuple(t for phi, dd, da, de in _PHI0 for t in (
    Target(f"phi0_{phi:.0f}.distance", "φ0 = {at:.0f}°: Δ distance", _KNEE, " cm", dd, signed=True,
           tolerance=3.0, at=phi),
    Target(f"phi0_{phi:.0f}.takeoff_angle", "φ0 = {at:.0f}°: Δ take-off angle", _KNEE, "°", da, signed=True,
           tolerance=0.5, at=phi),
    # the paper's "+1.7 %" is read as percentage points of E_E/E_0
    Target(f"phi0_{phi:.0f}.energy_ratio", "φ0 = {at:.0f}°: Δ energy ratio E_E/E_0 (percentage points)",
           _KNEE, " %", de, signed=True, tolerance=0.3, band="±{tol:g} pp", at=phi, judged_in=" pp"),
))

# --------------------------------------------------------------------------- Fig. 5

_FLAT = Target("fig5.alpha_opt_above_6", "α_opt at v0 ≥ {at:g} m/s (insensitive to v0)", f"{_SPEED}, Fig. 5A",
               "°", low=65.0, high=70.0, relation="≈ ", words="{} above {at:g} m/s", tolerance=1.0,
               band="range ±{tol:g}{unit}", at=6.0)
_NET_WORK = Target("fig5.net_work", "net positive work at α_opt for v0 < {at:g} m/s, net loss above",
                   f"{_SPEED}, Fig. 5B", words="E_E > E_0 below {at:g} m/s, E_E < E_0 above",
                   band="sign of E_E/E_0 − 1", at=5.0)
FIG5 = (
    # the project's stricter row first: from 7 m/s on (the paper's statement is "above 6 m/s")
    also(_FLAT, "fig5.alpha_opt_above_7", at=7.0, words="{}"),
    _FLAT,
    Target("fig5.alpha_opt_low", "α_opt at low speeds (v0 ≤ {at:g} m/s)", f"{_SPEED}, Fig. 5B", "°", 70.0,
           relation="> ", tolerance=1.0, band="{relation}{value:g}{unit} − {tol:g}{unit}",
           at=_NET_WORK.at),
    Target("fig5.energy_at_opt", "energy change at α_opt (v0 = 3–12 m/s)", f"{_SPEED}, Fig. 5B", " %", 5.0,
           relation="≈ ±", tolerance=1.0, band="|E_E/E_0 − 1| ≤ {value:g}{unit} + {tol:g} pp"),
    _NET_WORK,
)

# --------------------------------------------------------------------------- Fig. 6

_MASS = Target("fig6a.alpha_opt", "α_opt for m_MTC > {at:g} kg", f"{_DESIGN}, Fig. 6A", "°", 65.0,
               relation="≈ ", tolerance=2.0, band="±{tol:g}{unit} each", at=4.0)
FIG6A = (
    _MASS,
    # "fairly insensitive": read as a spread of alpha_opt below tol over the masses above 4 kg
    Target("fig6a.insensitive", "α_opt insensitive to m_MTC > {at:g} kg", f"{_DESIGN}, Fig. 6A", "°",
           words="insensitive", tolerance=2.5, band="spread < {tol:g}{unit}", at=_MASS.at),
)
FIG6B = (
    Target("fig6b.alpha_opt_100", "α_opt at R_A = {at:g}", f"{_DESIGN}, Fig. 6B", "°", low=65.0, high=70.0,
           relation="≈ ", tolerance=1.0, band="range ±{tol:g}{unit}", at=100.0),
    Target("fig6b.alpha_opt_low", "α_opt for R_A < {at:g} (R_A = 10, 20)", f"{_DESIGN}, Fig. 6B", "°", 70.0,
           relation="> ", tolerance=1.0, band="{relation}{value:g}{unit} − {tol:g}{unit}", at=30.0),
    # "slightly higher distances": read as a gain of at most tol per cent, at alpha0 = 60 deg
    Target("fig6b.longer_high_ra", "longer jumps at R_A > {at:g} and α0 < 65° (α0 = 60°, R_A = 200 vs 100)",
           f"{_DESIGN}, Fig. 6B", " %", words="slightly longer", tolerance=10.0,
           band="0 < gain ≤ {tol:g}{unit}", at=140.0),
)
_RL_005 = Target("fig6c.rl005_alpha", "R_ℓ = {at:g}: α_opt", f"{_DESIGN}, Fig. 6C", "°", 60.0, relation="≈ ",
                 tolerance=2.0, at=0.05)
FIG6C = (
    Target("fig6c.rl001_distance", "R_ℓ = {at:g}: distance at α_opt", f"{_DESIGN}, Fig. 6C", " m", 9.0,
           relation="> ", band="{relation}{value:g}{unit}", at=0.01),
    Target("fig6c.rl001_alpha", "R_ℓ = {at:g}: α_opt", f"{_DESIGN}, Fig. 6C", "°", low=60.0, high=65.0,
           tolerance=1.0, band="range ±{tol:g}{unit}", at=0.01),
    _RL_005,
    Target("fig6c.rl005_distance", "R_ℓ = {at:g}: distance at α_opt", f"{_DESIGN}, Fig. 6C", " m", 9.0,
           relation="≈ ", tolerance=0.5, at=_RL_005.at),
    # "smallest alpha_opt at about 0.05": the minimum of the grid must lie in tol
    Target("fig6c.rl_min", "smallest α_opt at R_ℓ ≈ {at:g}, rising for longer fibres", f"{_DESIGN}, Fig. 6C",
           value=_RL_005.at, relation="≈ ", words="smallest at {}", tolerance=(0.03, 0.08),
           band="minimum at R_ℓ = {tol[0]:g}–{tol[1]:g}", at=_RL_005.at),
    Target("fig6c.rl015_distance", "R_ℓ = {at:g}: distance at α_opt", f"{_DESIGN}, Fig. 6C", " m", 6.7,
           tolerance=0.05, band="±{tol:g}{unit} (printed)", at=0.15),
    Target("fig6c.rl015_alpha", "R_ℓ = {at:g}: α_opt", f"{_DESIGN}, Fig. 6C", "°", low=65.0, high=70.0,
           tolerance=1.0, band="range ±{tol:g}{unit}", at=0.15),
)

# --------------------------------------------------------------------------- one at a time


@dataclass(frozen=True)
class OneAtATime:
    """One of the paper's one-at-a-time changes at the Fig. 2 case and its reported change in distance."""

    key: str  #: short id, e.g. "mass_half"
    label: str  #: the change as the report names it
    change: Change
    target: Target


def _oat(key: str, label: str, change: Change, pct: float, bound: bool = False) -> OneAtATime:
    # a bound ("less than 1 %") is on |Δ|; a value ("-24 %") within 2 percentage points
    t = (Target(f"one_at_a_time.{key}", f"{label}: Δ distance", _DESIGN, " %", pct, relation="< ",
                band="|Δ| {relation}{value:g}{unit}")
         if bound else
         Target(f"one_at_a_time.{key}", f"{label}: Δ distance", _DESIGN, " %", pct, signed=True,
                tolerance=2.0, band="±{tol:g} pp"))
    return OneAtATime(key, label, change, t)


ONE_AT_A_TIME = (
    _oat("mass_half", "m_MTC x0.5", Change("muscle.mass", factor=0.5), -24.0),
    _oat("mass_double", "m_MTC x2", Change("muscle.mass", factor=2.0), 25.0),
    _oat("stress_half", "σ_max x0.5", Change("muscle.max_stress", factor=0.5), -22.0),
    _oat("stress_double", "σ_max x2", Change("muscle.max_stress", factor=2.0), 35.0),
    _oat("necc_14", "N_ECC = 1.4", Change("muscle.eccentric_enhancement", value=1.4), -8.0),
    _oat("necc_22", "N_ECC = 2.2", Change("muscle.eccentric_enhancement", value=2.2), 8.0),
    _oat("vmax_half", "v_max x0.5", Change("muscle.max_strain_rate", factor=0.5), 1.0, bound=True),
    _oat("vmax_double", "v_max x2", Change("muscle.max_strain_rate", factor=2.0), 1.0, bound=True),
    _oat("tendon_half", "tendon compliance x0.5", Change("muscle.tendon_compliance", factor=0.5), 3.0,
         bound=True),
    _oat("tendon_double", "tendon compliance x2", Change("muscle.tendon_compliance", factor=2.0), 3.0,
         bound=True),
)

# --------------------------------------------------------------------------- Fig. 7

#: Fig. 7's leg stiffness of the spring-mass model [N/m] and its fibre length l_opt / l_f
SPRING_STIFFNESS = 16e3
OPTIMAL_LENGTH_RATIO = 1.4

FIG7 = (
    also(_FLAT, "fig7.muscle", what="muscle model: α_opt against v0 (from Fig. 5)", where=_FIG7,
         relation="", words="flat at {}", band="range ±{tol:g}{unit} for v0 ≥ {at:g} m/s"),
    # "slightly increased dependency on running speed": a spread over v0 larger by 0 to tol degrees
    Target("fig7.force_length", f"with force–length (l_opt = {OPTIMAL_LENGTH_RATIO:g} l_f): α_opt against v0",
           _FIG7, "°", words="slightly more speed-dependent", tolerance=5.0,
           band="spread over v0 = {at:g}–12 m/s 0–{tol:g}{unit} larger", at=_FLAT.at),
    Target("fig7.spring_mass", f"spring–mass (k = {SPRING_STIFFNESS / 1e3:g} kN/m): α_opt against v0", _FIG7,
           "°", words="falls with speed", tolerance=2.0,
           band="α_opt falls by > {tol:g}{unit} over v0 = {at:g}–12 m/s", at=_FLAT.at),
)

# --------------------------------------------------------------------------- all of them

#: The groups of the report, in order, each with its targets.
GROUPS: dict[str, tuple[Target, ...]] = {
    "Fig. 2 case": FIG2,
    f"φ0 = {KNEE_ANGLES[0]:.0f}° / {KNEE_ANGLES[1]:.0f}° vs {FIG2_KNEE_ANGLE:.0f}°": PHI0,
    "Fig. 5, v0,y = 0": FIG5,
    "Fig. 6A m_MTC": FIG6A,
    "Fig. 6B R_A": FIG6B,
    "Fig. 6C R_ℓ": FIG6C,
    "one at a time, Fig. 2 case": tuple(o.target for o in ONE_AT_A_TIME),
    "Fig. 7": FIG7,
}

#: Every target by row id.
TARGETS: dict[str, Target] = {t.id: t for group in GROUPS.values() for t in group}

#: The case values of the paper's studies (Figs. 5-7 at v0,y = 0).
SPEEDS = (3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0)  #: Fig. 5 / Fig. 7 [m/s]
MASSES = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)  #: Fig. 6A, m_MTC [kg]
AREA_RATIOS = (10.0, 20.0, 30.0, 50.0, 100.0, 140.0, 200.0)  #: Fig. 6B, R_A
FIBRE_RATIOS = (0.01, 0.03, 0.05, 0.08, 0.1, 0.15, 0.2, 0.3)  #: Fig. 6C, R_ℓ


def target(row_id: str) -> Target:
    """The target of one row (KeyError naming the id and the known ids)."""
    try:
        return TARGETS[row_id]
    except KeyError:
        raise KeyError(f"no paper target {row_id!r}; known: {', '.join(TARGETS)}") from None
