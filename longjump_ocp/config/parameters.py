"""The model's parameters: the model sections of a config (frozen dataclasses whose fields carry
their default, allowed range, symbol and unit), :class:`Config` (the model sections and the
solver settings of :mod:`.settings`), the key tables, building a config from a mapping, and the
checks of control profiles."""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np
import yaml

from .fields import _coerce, _flag, _num, _Section
from .registry import TASK_SECTIONS, _declared
from .schema import Bounds, ConfigError, Entry, _g, _read_real, label, short
from .settings import (
    CHECK_SECTIONS,
    SETTINGS_SECTIONS,
    Batch,
    Plausibility,
    Settings,
    Simulation,
    Smoothing,
)

# --------------------------------------------------------------------------- the model sections

@dataclass(frozen=True)
class Body(_Section):
    NAME: ClassVar[str] = "body"
    mass: float = _num(80.0, 0.01, 1e4, "m: point mass at the hip [kg]")
    segment_length: float = _num(0.6, 0.01, 10, "l: length of each of the two leg segments [m]")
    gravity: float = _num(9.81, 0.1, 100, "g: gravitational acceleration [m s^-2]")


@dataclass(frozen=True)
class Muscle(_Section):
    NAME: ClassVar[str] = "muscle"
    moment_arm: float = _num(0.04, 1e-4, 1, "r: constant moment arm of the knee extensor [m]")
    mass: float = _num(4.0, 1e-3, 1e3, "m_MTC: mass of the muscle-tendon complex [kg] (not accelerated)")
    length: float = _num(0.5, 0.01, 10, "l_MTC: reference length of the muscle-tendon complex [m]")
    density: float = _num(1100.0, 100, 1e5, "rho_MTC: mean MTC density [kg m^-3]")
    max_stress: float = _num(3.0e5, 1e3, 1e8, "sigma_max: maximum isometric fibre stress [Pa]")
    area_ratio: float = _num(100.0, 0.01, 1e5, "R_A = A_f / A_t: fibre to tendon cross-section ratio [-]")
    fibre_length_ratio: float = _num(0.16, 1e-3, 1, "R_l = l_f / l_MTC: relative fibre length [-]",
                                     hi_open=True)
    max_strain_rate: float = _num(14.0, 0.1, 1e3,
                                  "eps_dot_max: max. fibre strain rate [s^-1], v_max = eps_dot_max l_f")
    hill_constant: float = _num(5.0, 0.01, 100, "G: Hill constant of the force-velocity relation [-]")
    eccentric_enhancement: float = _num(1.8, 1, 10,
                                        "N_ECC = F_ECC / F_max: eccentric force enhancement [-]",
                                        lo_open=True)
    pe_area_fraction: float = _num(0.01, 0, 0.99, "A_PE / A_f: area fraction of the PE [-]")
    pe_slack_length: float = _num(1.4, 0.01, 100,
                                  "lambda: PE slack length in units of l_f [-] (1.0 = literal reading)")
    tendon_compliance: float = _num(1.0, 0.01, 100,
                                    "kappa: tendon compliance factor [-] (2 = twice as compliant)")
    force_length: bool = _flag(False, "multiply F_CE by the force-length factor f_L")
    optimal_length_ratio: float = _num(1.4, 0.01, 100,
                                       "l_opt / l_f: optimal fibre length in units of l_f [-]")
    force_length_width: float = _num(0.4, 0.01, 10,
                                     "w: width of the force-length curve in units of l_opt [-]")


@dataclass(frozen=True)
class Elastic(_Section):
    NAME: ClassVar[str] = "elastic"
    exponent: float = _num(1.75, 1, 10, "c2: exponent of the toe region [-]", lo_open=True)
    modulus: float = _num(1.5e9, 1e5, 1e12, "c3: tangent modulus of the linear region [Pa]")
    tendon_critical_strain: float = _num(0.035, 1e-4, 1, "eps_C of the tendon (SE) [-]")
    pe_critical_strain: float = _num(0.1, 1e-4, 10, "eps_C of the parallel element (PE) [-]")


@dataclass(frozen=True)
class SpringMass(_Section):
    NAME: ClassVar[str] = "spring_mass"
    stiffness: float = _num(16000.0, 1, 1e8, "k: leg stiffness of the spring-mass model [N m^-1]")


@dataclass(frozen=True)
class Touchdown(_Section):
    NAME: ClassVar[str] = "touchdown"
    speed: float = _num(9.0, 1e-3, 100, "v0,x: horizontal touch-down speed [m s^-1]")
    vertical_speed: float = _num(-0.4, -100, 100, "v0,y: vertical touch-down velocity, up positive [m s^-1]")
    angle_of_attack: float = _num(60.0, 0, 90, "alpha0: leg angle to the horizontal at touch-down [deg]",
                                  lo_open=True, hi_open=True, unit="degrees")
    knee_angle: float = _num(170.0, 0, 180, "phi0: knee angle at touch-down, 180 = straight [deg]",
                             lo_open=True, hi_open=True, unit="degrees")


# The widths' upper ends are where the smoothing error of the distance (smoothed - exact laws, both
# IDAS) stays within a few cm, measured on the Fig. 2 jump and twelve corner designs
# (docs/numerics.md): at most 1.2 cm at strain_width 3e-3 and 3.3 cm at velocity_width 1e-2, against
# 8.3 cm at strain_width 1e-2, 15 cm at velocity_width 3e-2 and up to 1.5 m (or no take-off) at 0.1.
# At the defaults (1e-4) it is at most 2e-5 m; the tolerance of the exact check, 1 mm by default,
# leaves 50x of margin above that and stays 10x above the two runs' integration noise (~1e-5 m).
@dataclass(frozen=True)
class Activation(_Section):
    NAME: ClassVar[str] = "activation"
    dynamics: bool = _flag(False, "first-order activation dynamics (off: fully active from touch-down)")
    preactivation: float = _num(1.0, 0, 1, "a(0): activation at touch-down [-] (the paper discusses 0.6)")
    excitation: float = _num(1.0, 0, 1, "u: neural excitation during the contact [-]")
    # literature values for first-order activation dynamics: tau_act ~ 10-20 ms, tau_deact ~ 40-60 ms
    # (Zajac 1989, Crit. Rev. Biomed. Eng. 17; He, Levine & Loeb 1991, IEEE TAC 36)
    activation_time: float = _num(0.015, 1e-3, 10, "tau_act: time constant of rising activation [s]")
    deactivation_time: float = _num(0.05, 1e-3, 10, "tau_deact: time constant of falling activation [s]")
    min_activation: float = _num(0.01, 0, 1, "a_min: floor of the effective activation [-]", hi_open=True)


@dataclass(frozen=True)
class Foot(_Section):
    """The foot of the ``with_foot`` model (sources of the defaults in docs/model.md)."""

    NAME: ClassVar[str] = "foot"
    length: float = _num(0.12, 0.01, 1, "l_F: foot segment, ankle joint to the ball of the foot [m]")
    ankle_angle: float = _num(120.0, 0, 180, "beta0: ankle angle at touch-down, between the shank and the "
                              "ankle-to-ball line, 180 = foot in line with the shank [deg]",
                              lo_open=True, hi_open=True, unit="degrees")


@dataclass(frozen=True)
class AnkleMuscle(_Section):
    """The ankle extensor (triceps surae) and its Achilles tendon of the ``with_foot`` model: the
    knee extensor's Hill-type laws with its own numbers (sources in docs/model.md)."""

    NAME: ClassVar[str] = "ankle_muscle"
    moment_arm: float = _num(0.06, 1e-4, 1, "r_A: constant moment arm of the Achilles tendon at the "
                             "ankle [m]")
    mass: float = _num(1.0, 1e-3, 1e3, "m_MTC,A: mass of the triceps surae muscle-tendon complex [kg]")
    length: float = _num(0.45, 0.01, 10, "l_MTC,A: reference length of the triceps surae MTC [m]")
    density: float = _num(1100.0, 100, 1e5, "rho_MTC,A: mean MTC density [kg m^-3]")
    max_stress: float = _num(3.0e5, 1e3, 1e8, "sigma_max,A: maximum isometric fibre stress [Pa]")
    area_ratio: float = _num(200.0, 0.01, 1e5, "R_A,A = A_f / A_t: fibre to Achilles tendon cross-section "
                             "ratio [-]")
    fibre_length_ratio: float = _num(0.11, 1e-3, 1, "R_l,A = l_f / l_MTC: relative fibre length [-]",
                                     hi_open=True)
    max_strain_rate: float = _num(14.0, 0.1, 1e3, "eps_dot_max,A: max. fibre strain rate [s^-1]")
    hill_constant: float = _num(5.0, 0.01, 100, "G_A: Hill constant of the force-velocity relation [-]")
    eccentric_enhancement: float = _num(1.8, 1, 10, "N_ECC,A = F_ECC / F_max: eccentric force "
                                        "enhancement [-]", lo_open=True)
    pe_area_fraction: float = _num(0.01, 0, 0.99, "A_PE / A_f of the ankle extensor [-]")
    pe_slack_length: float = _num(1.4, 0.01, 100, "lambda_A: PE slack length in units of l_f [-]")
    tendon_compliance: float = _num(1.0, 0.01, 100, "kappa_A: Achilles tendon compliance factor [-] "
                                    "(2 = twice as compliant)")


MODELS = ("two_segment", "spring_mass", "with_foot")
SECTIONS: dict[str, type] = {
    "body": Body, "muscle": Muscle, "elastic": Elastic, "spring_mass": SpringMass,
    "touchdown": Touchdown, "activation": Activation, "foot": Foot, "ankle_muscle": AnkleMuscle,
    "smoothing": Smoothing, "simulation": Simulation, "batch": Batch, "plausibility": Plausibility,
}
#: Sections whose numbers are model parameters (the vector ``p`` of the CasADi functions); the
#: others are the solver settings (:data:`~longjump_ocp.config.settings.SETTINGS_SECTIONS`) and
#: the checks (:data:`~longjump_ocp.config.settings.CHECK_SECTIONS`).
MODEL_SECTIONS = ("body", "muscle", "elastic", "spring_mass", "touchdown", "activation", "foot",
                  "ankle_muscle")
assert set(SECTIONS) == {*MODEL_SECTIONS, *SETTINGS_SECTIONS, *CHECK_SECTIONS}


def _section_keys(section: str, kind: str | None = None) -> list[str]:
    return [f"{section}.{f.name}" for f in fields(SECTIONS[section])
            if kind is None or f.metadata["kind"] == kind]


#: Ordered keys of the numeric model parameters: the layout of the parameter vector ``p``.
PARAM_KEYS: tuple[str, ...] = tuple(k for s in MODEL_SECTIONS for k in _section_keys(s, "number"))
_PARAM_ROWS = {k: i for i, k in enumerate(PARAM_KEYS)}  #: key -> its row in a parameter vector
ALL_KEYS: tuple[str, ...] = ("model",) + tuple(k for s in SECTIONS for k in _section_keys(s))

#: The allowed range of every numeric key (model parameters and solver settings alike).
#: Note the one combined rule: ``touchdown.knee_angle`` must also exceed ``simulation.min_knee_angle``.
KEY_BOUNDS: dict[str, Bounds] = {
    f"{s}.{f.name}": f.metadata["bounds"] for s in SECTIONS for f in fields(SECTIONS[s])
    if f.metadata["kind"] == "number"}


class KeyInfo(NamedTuple):
    """One row of the key reference: the key, its kind, default, what is allowed and its meaning
    (symbol and unit)."""

    key: str
    kind: str
    default: Any
    allowed: str
    doc: str


def key_reference(pattern: str = "") -> list[KeyInfo]:
    """The config keys whose name contains ``pattern`` (all for ""; a section's name: that section's),
    the model sections' keys in
    section order, generated from the fields' metadata, then the entries of every declared task
    section (see :func:`register_section`): the table ``longjump-ocp keys`` prints."""
    rows = [KeyInfo("model", "choice", Config().model, f"one of {', '.join(MODELS)}",
                    "which take-off model every layer runs")]
    for name, cls in SECTIONS.items():
        for f in fields(cls):
            meta = f.metadata
            allowed = meta.get("allowed") or ("true or false" if meta["kind"] == "bool" else "")
            rows.append(KeyInfo(f"{name}.{f.name}", meta["kind"], f.default, allowed, meta.get("doc", "")))
    for section in TASK_SECTIONS:
        declared = _declared(section)
        defaults = declared.defaults
        for name, spec in declared.entries.items():
            default = defaults.get(name)
            if isinstance(spec, Entry):
                rows.append(KeyInfo(f"{section}.{name}", spec.kind, default, _entry_allowed(spec), spec.doc))
            else:  # a structured entry: its short doc says what it holds
                rows.append(KeyInfo(f"{section}.{name}", "structured", default, "see meaning", spec))
    if pattern.lower() in {*SECTIONS, *TASK_SECTIONS}:  # a section's name: that section's keys
        return [r for r in rows if r.key.partition(".")[0] == pattern.lower()]
    return [r for r in rows if pattern.lower() in r.key.lower()]


def _entry_allowed(spec: Entry) -> str:
    """What a typed task entry allows, in the words of its error message."""
    if spec.kind == "number":
        text = spec.bounds.text()
    elif spec.kind == "int":
        text = f"integer in [{spec.lo}, {spec.hi}]"
    elif spec.kind == "bool":
        text = "true or false"
    else:
        text = f"one of {', '.join(spec.choices)}"
    return text + (" or null" if spec.optional else "")


def bounds(key: str) -> Bounds:
    """The allowed range of a numeric key: ``Bounds(lo, hi, lo_open, hi_open)``.

    ``bounds(key).closed()`` gives the smallest and largest allowed floats, e.g. for drawing values
    (``hypothesis.strategies.floats(*bounds(key).closed())``).
    """
    if key not in KEY_BOUNDS:
        raise ConfigError(_unknown(key) if key not in ALL_KEYS else f"{key}: not a numeric key")
    return KEY_BOUNDS[key]


def _param_row(where: str, key: Any) -> int:
    """The row of numeric model key ``key`` in a parameter vector (one-line ConfigError otherwise)."""
    return _PARAM_ROWS[model_key(where, key)]


@dataclass(frozen=True)
class Config:
    """A complete, validated configuration. Build it with :func:`load_config` or :func:`from_dict`."""

    model: str = "two_segment"
    body: Body = field(default_factory=Body)
    muscle: Muscle = field(default_factory=Muscle)
    elastic: Elastic = field(default_factory=Elastic)
    spring_mass: SpringMass = field(default_factory=SpringMass)
    touchdown: Touchdown = field(default_factory=Touchdown)
    activation: Activation = field(default_factory=Activation)
    foot: Foot = field(default_factory=Foot)
    ankle_muscle: AnkleMuscle = field(default_factory=AnkleMuscle)
    smoothing: Smoothing = field(default_factory=Smoothing)
    simulation: Simulation = field(default_factory=Simulation)
    batch: Batch = field(default_factory=Batch)
    plausibility: Plausibility = field(default_factory=Plausibility)

    def __post_init__(self):
        if not isinstance(self.model, str) or self.model not in MODELS:
            raise ConfigError(f"model = {short(self.model)}: must be one of {', '.join(MODELS)}")
        for name, cls in SECTIONS.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ConfigError(f"Config({name}=...) = {short(value)}: must be a {cls.__name__} "
                                  f"(longjump_ocp.config.{cls.__name__}(...))")
        _check_combined(self)

    def check(self) -> Config:
        """This config, every value checked again (returns ``self``).

        The sections are frozen, but ``object.__setattr__`` still writes past that; what reads a
        config's numbers (:meth:`vector`, and every public function given a config) checks them
        here first, so such a value is refused with the same one-line error as on construction."""
        if not isinstance(self.model, str) or self.model not in MODELS:
            raise ConfigError(f"model = {short(self.model)}: must be one of {', '.join(MODELS)}")
        for name, cls in SECTIONS.items():
            section = getattr(self, name)
            if type(section) is not cls:
                raise ConfigError(f"Config({name}=...) = {short(section)}: must be a {cls.__name__}")
            for f in fields(cls):
                _coerce(f"{name}.{f.name}", f, getattr(section, f.name))
        _check_combined(self)
        return self

    def get(self, key: str) -> Any:
        """Value of a config key such as ``"muscle.area_ratio"``."""
        if key == "model":
            return self.model
        section, name = _split_key(key)
        return getattr(getattr(self, section), name)

    def replace(self, **changes: Any) -> Config:
        """A new config with ``{"section.key": value}`` changes (use ``**{...}``), validated."""
        return from_dict(_merge(self.to_dict(), _nest(changes)))

    def to_dict(self) -> dict:
        """The fully resolved config as a nested plain dict (the YAML layout)."""
        out: dict[str, Any] = {"model": self.model}
        for s in SECTIONS:
            out[s] = dataclasses.asdict(getattr(self, s))
        return out

    def vector(self) -> list[float]:
        """Numeric model parameters in the order of :data:`PARAM_KEYS` (the CasADi ``p`` input),
        every value checked again first (:meth:`check`)."""
        self.check()
        return [float(self.get(k)) for k in PARAM_KEYS]

    def columns(self, changes: dict[str, Any] | list[dict[str, float]], n: int | None = None) -> np.ndarray:
        """Parameter vectors of many jumps as columns (rows in the order of :data:`PARAM_KEYS`, the
        batch engine's ``P``): this config's :meth:`vector` in every column, with ``changes``
        applied. ``changes`` is ``{key: values}`` (one value per column, or one for every column;
        ``n`` columns, or as many as the values have) or a list of ``{key: value}``, one per column.
        Keys are checked (numeric model keys, one-line ConfigError); values are not (check them
        once per distinct value with :meth:`replace`: building 10^4 configs would cost more than
        running their jumps)."""
        base = np.asarray(self.vector(), dtype=float)
        if isinstance(changes, dict):
            values = {_param_row("Config.columns", k): np.asarray(v, dtype=float) for k, v in changes.items()}
            sizes = {v.size for v in values.values() if v.ndim}
            if n is None:
                n = sizes.pop() if len(sizes) == 1 else (1 if not sizes else -1)
            if n < 0 or any(size != n for size in sizes):
                raise ConfigError(f"Config.columns: {short(changes)}: the values of every key must be "
                                  f"as many as the columns ({n if n >= 0 else 'they differ'})")
            P = np.repeat(base[:, None], n, axis=1)
            for row, v in values.items():
                P[row] = v
            return P
        P = np.repeat(base[:, None], len(changes), axis=1)
        for j, change in enumerate(changes):
            for key, value in change.items():
                P[_param_row("Config.columns", key), j] = value
        return P

    def with_column(self, column) -> Config:
        """The config of one column of :meth:`columns`: this config with every key whose value in
        ``column`` differs from its own set to that value (validated, as :meth:`replace`)."""
        column = np.asarray(column, dtype=float)
        if column.shape != (len(PARAM_KEYS),):
            raise ConfigError(f"Config.with_column: shape {column.shape}: one value per numeric key "
                              f"({len(PARAM_KEYS)}) expected")
        base = np.asarray(self.vector(), dtype=float)
        return self.replace(**{k: float(v) for k, v, b in zip(PARAM_KEYS, column, base, strict=True)
                               if v != b})

    @property
    def settings(self) -> Settings:
        """How this config's jumps are computed (its ``smoothing``, ``simulation`` and ``batch``
        sections), apart from which jump: its model sections (:mod:`longjump_ocp.config.settings`)."""
        return Settings(self.smoothing, self.simulation, self.batch)

    def with_settings(self, settings: Settings | None = None, **sections) -> Config:
        """The same jump computed with other solver settings: ``settings`` (a :class:`Settings`)
        or single sections (``with_settings(simulation=Simulation(rtol=1e-10))``) in place of this
        config's; the model sections, and so :meth:`vector`, stay as they are. One-line ConfigError
        for anything but the settings' sections."""
        if settings is not None and not isinstance(settings, Settings):
            raise ConfigError(f"Config.with_settings: settings = {short(settings)}: must be a Settings "
                              "(longjump_ocp.config.Settings(...), or a config's .settings)")
        unknown = sorted(set(sections) - set(SETTINGS_SECTIONS))
        if unknown:
            raise ConfigError(f"Config.with_settings: {unknown[0]}: not a solver settings section (one of "
                              f"{', '.join(SETTINGS_SECTIONS)}; the model sections are changed by replace)")
        new = {name: getattr(settings, name) for name in SETTINGS_SECTIONS} if settings is not None else {}
        new.update(sections)
        out = dataclasses.replace(self, **new)  # (each section checked by Config and by Settings)
        Settings(out.smoothing, out.simulation, out.batch)
        return out

    @property
    def geometry(self) -> MuscleGeometry:
        """Derived muscle geometry (A8, A9) at this config's values."""
        return muscle_geometry(lambda k: self.get(k))

    def save(self, path: str | Path, sections: dict[str, Any] | None = None) -> None:
        """Write the fully resolved config as YAML (round-trips through :func:`load_config`), with
        the task ``sections`` ({name: the section as a dict}) after it, so that the file re-runs the
        command that made it."""
        Path(path).write_text(self.yaml(sections))

    def yaml(self, sections: dict[str, Any] | None = None) -> str:
        """The YAML text :meth:`save` writes."""
        unknown = sorted(set(sections or {}) - set(TASK_SECTIONS))
        if unknown:
            raise ValueError(f"not a declared task section: {unknown[0]!r}")
        return yaml.safe_dump({**self.to_dict(), **(sections or {})}, sort_keys=False)


@dataclass(frozen=True)
class MuscleGeometry:
    """Derived muscle-tendon geometry, from equations A3, A8 and A9 of the paper.

    Works for floats and for CasADi symbols alike (only arithmetic), so the model and the config
    share this one definition.
    """

    A_t: Any  #: tendon cross-section [m^2]
    A_f: Any  #: muscle-belly (fibre + PE) cross-section [m^2]
    A_CE: Any  #: contractile cross-section [m^2]
    A_PE: Any  #: parallel-element cross-section [m^2]
    l_f: Any  #: fibre (belly) rest length [m]
    l_t: Any  #: tendon slack length [m]
    F_max: Any  #: maximum isometric force [N]
    v_max: Any  #: maximum shortening velocity [m s^-1]


def muscle_geometry(get, section: str = "muscle") -> MuscleGeometry:
    """Derived geometry from a getter ``get(key)`` returning floats or CasADi expressions, of the
    muscle of config section ``section`` (``muscle``: the knee extensor; ``ankle_muscle``)."""

    def get(name, _get=get):
        return _get(f"{section}.{name}")

    m, l_mtc, rho = get("mass"), get("length"), get("density")
    r_a, r_l = get("area_ratio"), get("fibre_length_ratio")
    a_t = m / (rho * l_mtc) / (r_l * (r_a - 1) + 1)  # A9
    a_f = r_a * a_t
    frac = get("pe_area_fraction")
    a_ce, a_pe = (1 - frac) * a_f, frac * a_f
    l_f = r_l * l_mtc
    return MuscleGeometry(A_t=a_t, A_f=a_f, A_CE=a_ce, A_PE=a_pe, l_f=l_f, l_t=l_mtc - l_f,
                          F_max=get("max_stress") * a_ce,  # A3
                          v_max=get("max_strain_rate") * l_f)


# --------------------------------------------------------------------------- building and checking

def _split_key(key: str) -> tuple[str, str]:
    section, _, name = key.partition(".")
    if section not in SECTIONS or not name or name not in {f.name for f in fields(SECTIONS[section])}:
        raise ConfigError(_unknown(key))
    return section, name


def _unknown(key: str, value: Any = None) -> str:
    pool = ALL_KEYS if "." in key else ("model", *SECTIONS)
    near = difflib.get_close_matches(key, pool, n=1, cutoff=0.6)
    hint = f" (did you mean '{near[0]}'?)" if near else ""
    shown = f"{label(key)} = {short(value)}" if value is not None else label(key)
    what = "config key" if "." in key else "config section"
    section = key.partition(".")[0]
    if "." in key and section in TASK_SECTIONS:
        return (f"{shown}: not a model key: {section} is a task section, whose entries are set in the "
                f"config file, not by --set (copy a shipped config to edit it: longjump-ocp configs "
                f"--copy NAME FILE)")
    if "." in key and section in SECTIONS:
        listing = f"{section} keys: {', '.join(f.name for f in fields(SECTIONS[section]))}"
    else:
        listing = f"'model' and section.key for sections {', '.join(SECTIONS)}"
        listing += f"; task sections {', '.join(TASK_SECTIONS)}"
    command = f"longjump-ocp keys {section}" if section in SECTIONS else "longjump-ocp keys"
    return f"{shown}: unknown {what}{hint}; allowed keys: {listing} ({command} lists them with their ranges)"


def _check_combined(cfg: Config) -> None:
    """Checks that involve more than one key.

    (The hip cannot start below the ground: alpha0 in (0, 90) and phi0 in (0, 180) already give
    y0 = 2 l sin(phi0/2) sin(alpha0) > 0.)
    """
    if cfg.touchdown.knee_angle <= cfg.simulation.min_knee_angle:
        raise ConfigError(f"touchdown.knee_angle = {cfg.touchdown.knee_angle:g}: must exceed "
                          f"simulation.min_knee_angle = {cfg.simulation.min_knee_angle:g}")
    if cfg.model == "with_foot":
        _check_foot(cfg)


#: [deg] The least room the with_foot model's touch-down knee needs ahead of the ball-hip line (its
#: flexion beyond the angle theta): closer, the moment balance at touch-down has no solution the
#: rootfinder finds (seen at 0.5 deg with the default foot).
FOOT_KNEE_MARGIN = 2.0


def foot_knee_angle(cfg: Config) -> float:
    """theta [deg]: the angle at the knee between the shank and the line to the ball of the foot at
    ``cfg``'s touch-down ankle angle (law of sines in the ankle-knee-ball triangle)."""
    l_seg, l_f, beta = cfg.body.segment_length, cfg.foot.length, math.radians(cfg.foot.ankle_angle)
    return math.degrees(math.atan2(l_f * math.sin(beta), l_seg - l_f * math.cos(beta)))


def _check_foot(cfg: Config) -> None:
    """The leg with a foot must start with its knee ahead of the ball-hip line: the knee's flexion
    180 - phi0 must exceed :func:`foot_knee_angle` theta, or the knee extensor could not take any load."""
    l_f, theta = cfg.foot.length, foot_knee_angle(cfg)
    flexion = 180 - cfg.touchdown.knee_angle
    if flexion <= theta + FOOT_KNEE_MARGIN:
        raise ConfigError(
            f"touchdown.knee_angle = {_g(cfg.touchdown.knee_angle)}: with the foot (foot.length = {_g(l_f)}, "
            f"foot.ankle_angle = {_g(cfg.foot.ankle_angle)}) it must be below "
            f"{180 - FOOT_KNEE_MARGIN - theta:.1f} deg "
            f"(model with_foot): a straighter knee lies on or behind the line from the ball of the foot "
            f"to the hip, where the knee extensor takes no load")


def from_dict(data: dict | None) -> Config:
    """Validate a nested dict (the YAML layout, possibly partial) over the defaults."""
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"config: must be a mapping of sections, got {type(data).__name__}")
    kwargs: dict[str, Any] = {}
    for section, values in data.items():
        if section == "model":
            if not isinstance(values, str) or values not in MODELS:
                raise ConfigError(f"model = {short(values)}: must be one of {', '.join(MODELS)}")
            kwargs["model"] = values
            continue
        if not isinstance(section, str) or section not in SECTIONS:
            raise ConfigError(_unknown(str(section)))
        if values is None:
            continue
        if not isinstance(values, dict):
            raise ConfigError(f"{section} = {short(values)}: must be a mapping of keys to values")
        names = {f.name for f in fields(SECTIONS[section])}
        for name, value in values.items():
            if name not in names:
                raise ConfigError(_unknown(f"{section}.{name}", value))
        kwargs[section] = SECTIONS[section](**values)  # each section checks its own values
    return Config(**kwargs)


def _nest(flat: dict[str, Any]) -> dict:
    out: dict[str, Any] = {}
    for key, value in flat.items():
        if key == "model":
            out["model"] = value
            continue
        section, name = _split_key(key)
        out.setdefault(section, {})[name] = value
    return out


def _merge(base: dict, over: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = v
    return out


def model_key(where: str, key: Any) -> str:
    """``key`` if it is a numeric model key (an entry of :data:`PARAM_KEYS`), else a one-line error
    with the nearest key."""
    if not isinstance(key, str) or key not in PARAM_KEYS:
        near = difflib.get_close_matches(str(key), PARAM_KEYS, n=1, cutoff=0.6)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        section = str(key).partition(".")[0]
        if section in MODEL_SECTIONS:
            names = [k.partition(".")[2] for k in PARAM_KEYS if k.startswith(section + ".")]
            listing = f"numeric keys of {section}: {', '.join(names)}"
        else:
            listing = f"section.key of the sections {', '.join(MODEL_SECTIONS)}"
        raise ConfigError(f"{where} = {short(key)}: must be a numeric model key{hint}; {listing}")
    return key


def key_value(where: str, key: str, value: Any) -> float:
    """``value`` checked against the allowed range of the numeric ``key`` (error names ``where``)."""
    f = next(f for f in fields(SECTIONS[key.partition(".")[0]]) if f.name == key.partition(".")[2])
    x = _read_real(where, value, f.metadata["doc"])
    if not f.metadata["bounds"].contains(x):
        raise ConfigError(f"{where}: {key} = {_g(x)}: {f.metadata['allowed']} ({f.metadata['doc']})")
    return x


# --------------------------------------------------------------------------- control profiles

MAX_CONTROL_KNOTS = 100_000  #: knots of one control profile (a collocation mesh has ~100)
MIN_KNOT_SPACING = 1e-9  #: [s] closer knots than this cannot be told apart by the simulation


def control_key(where: str, key: str, cfg: Config) -> None:
    """Refuse a numeric model key that cannot vary over the contact (one-line ConfigError)."""
    if key.startswith("touchdown.") or key in ("activation.preactivation", "foot.ankle_angle"):
        raise ConfigError(f"{where}: {key} sets the touch-down state only; a profile over the contact "
                          "would have no effect")
    if key.startswith("activation.") and not cfg.activation.dynamics:
        raise ConfigError(f"{where}: {key} acts only with activation.dynamics = true (without it the "
                          "muscle is fully active throughout)")


def check_controls(cfg: Config, controls: dict | None, where: str = "controls") -> None:
    """Check piecewise-constant control profiles ``{key: (knots, values)}`` for :func:`simulate`.

    ``key`` must be a numeric model key that acts during the contact (not a touch-down value such as
    ``touchdown.speed``; an ``activation`` key only with ``activation.dynamics``); ``knots`` a 1-D
    list of finite times [s] strictly increasing from 0 (at most :data:`MAX_CONTROL_KNOTS`);
    ``values`` 1-D with one value per knot or one per interval (``len(knots) - 1``), each within the
    key's allowed range (and the config with it must be valid). One-line ConfigError naming
    ``where`` otherwise.
    """
    if controls is None:
        return
    if not isinstance(controls, dict):
        raise ConfigError(f"{where} = {short(controls)}: must be a mapping {{config key: (knots, values)}}")
    for key, profile in controls.items():
        at = f"{where}[{short(key)}]"
        model_key(f"{where} key", key)
        control_key(at, key, cfg)
        if not isinstance(profile, (tuple, list)) or len(profile) != 2:
            raise ConfigError(f"{at} = {short(profile)}: must be a pair (knots, values)")
        knots, values = _vector(f"{at} knots", profile[0]), _vector(f"{at} values", profile[1])
        n = len(knots)
        if not 1 <= n <= MAX_CONTROL_KNOTS:
            raise ConfigError(f"{at} knots: {n} knots; must be 1 to {MAX_CONTROL_KNOTS}")
        if knots[0] != 0 or np.any(np.diff(knots) < MIN_KNOT_SPACING):
            raise ConfigError(f"{at} knots = {short(knots.tolist())}: must increase strictly from 0 [s], "
                              f"at least {MIN_KNOT_SPACING:g} s apart")
        if len(values) not in (n, n - 1) or len(values) == 0:
            raise ConfigError(f"{at} values: {len(values)} values for {n} knots; must be one per knot "
                              f"({n}) or one per interval ({n - 1})")
        for v in (float(values.min()), float(values.max())):
            key_value(f"{at} values", key, v)
            cfg.replace(**{key: v})  # the config with this value must be valid as a whole


def _vector(where: str, value: Any) -> np.ndarray:
    """A 1-D array of finite floats; one-line ConfigError otherwise."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} = {short(value)}: must be a 1-D list of numbers") from None
    if a.size and np.asarray(value).dtype == bool:
        raise ConfigError(f"{where} = {short(value)}: must be a 1-D list of numbers, not true/false")
    if a.ndim != 1:
        raise ConfigError(f"{where} = {short(value)}: must be a 1-D list of numbers (got {a.ndim}-D)")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{where} = {short(a.tolist())}: must be finite numbers")
    return a
