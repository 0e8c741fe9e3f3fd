"""Configuration: YAML ⇄ typed, validated parameters, and ``--set`` overrides.

The key names are exactly those of MODEL.md's "Config keys" table (``section.key``); a config file
holds only what differs from the defaults, and every saved result carries the fully resolved config.
Units are SI, angles in degrees.

Every rejection is a :class:`ConfigError` whose message is one line naming the key, the value and
what is allowed, e.g.::

    muscle.area_ratio = -3: must be > 0 (R_A = A_f / A_t, dimensionless)
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A config value or key is not allowed. The message is one line: key, value, what is allowed."""


def _num(default, check, allowed, doc):
    """A numeric field: ``check(value) -> bool`` and the text ``allowed`` shown when it fails."""
    return field(default=default, metadata={"kind": "number", "check": check, "allowed": allowed,
                                            "doc": doc})


def _flag(default, doc):
    return field(default=default, metadata={"kind": "bool", "doc": doc})


def _positive(doc):
    return {"check": lambda v: v > 0, "allowed": "must be > 0", "doc": doc}


def _pos(default, doc):
    return _num(default, **_positive(doc))


@dataclass(frozen=True)
class Body:
    mass: float = _pos(80.0, "m: point mass at the hip [kg]")
    segment_length: float = _pos(0.6, "l: length of each of the two leg segments [m]")
    gravity: float = _pos(9.81, "g: gravitational acceleration [m s^-2]")


@dataclass(frozen=True)
class Muscle:
    moment_arm: float = _pos(0.04, "r: constant moment arm of the knee extensor [m]")
    mass: float = _pos(4.0, "m_MTC: mass of the muscle-tendon complex [kg] (not accelerated)")
    length: float = _pos(0.5, "l_MTC: reference length of the muscle-tendon complex [m]")
    density: float = _pos(1100.0, "rho_MTC: mean MTC density [kg m^-3]")
    max_stress: float = _pos(3.0e5, "sigma_max: maximum isometric fibre stress [Pa]")
    area_ratio: float = _pos(100.0, "R_A = A_f / A_t: fibre to tendon cross-section ratio [-]")
    fibre_length_ratio: float = _num(
        0.16, lambda v: 0 < v < 1, "must be in (0, 1)", "R_l = l_f / l_MTC: relative fibre length [-]")
    max_strain_rate: float = _pos(14.0, "eps_dot_max: max. fibre strain rate [s^-1], v_max = eps_dot_max l_f")
    hill_constant: float = _pos(5.0, "G: Hill constant of the force-velocity relation [-]")
    eccentric_enhancement: float = _num(
        1.8, lambda v: v > 1, "must be > 1", "N_ECC = F_ECC / F_max: eccentric force enhancement [-]")
    pe_area_fraction: float = _num(
        0.01, lambda v: 0 <= v < 1, "must be in [0, 1)", "A_PE / A_f: area fraction of the PE [-]")
    pe_slack_length: float = _pos(1.4, "lambda: PE slack length in units of l_f [-] (1.0 = literal reading)")
    tendon_compliance: float = _pos(1.0, "kappa: tendon compliance factor [-] (2 = twice as compliant)")
    force_length: bool = _flag(False, "multiply F_CE by the force-length factor f_L")
    optimal_length_ratio: float = _pos(1.4, "l_opt / l_f: optimal fibre length in units of l_f [-]")
    force_length_width: float = _pos(0.4, "w: width of the force-length curve in units of l_opt [-]")


@dataclass(frozen=True)
class Elastic:
    exponent: float = _num(1.75, lambda v: v > 1, "must be > 1", "c2: exponent of the toe region [-]")
    modulus: float = _pos(1.5e9, "c3: tangent modulus of the linear region [Pa]")
    tendon_critical_strain: float = _pos(0.035, "eps_C of the tendon (SE) [-]")
    pe_critical_strain: float = _pos(0.1, "eps_C of the parallel element (PE) [-]")


@dataclass(frozen=True)
class SpringMass:
    stiffness: float = _pos(16000.0, "k: leg stiffness of the spring-mass model [N m^-1]")


@dataclass(frozen=True)
class Touchdown:
    speed: float = _pos(9.0, "v0,x: horizontal touch-down speed [m s^-1]")
    vertical_speed: float = _num(-0.4, math.isfinite, "must be a finite number",
                                 "v0,y: vertical touch-down velocity, up positive [m s^-1]")
    angle_of_attack: float = _num(60.0, lambda v: 0 < v < 90, "must be in (0, 90) degrees",
                                  "alpha0: leg angle to the horizontal at touch-down [deg]")
    knee_angle: float = _num(170.0, lambda v: 0 < v < 180, "must be in (0, 180) degrees",
                             "phi0: knee angle at touch-down, 180 = straight [deg]")


@dataclass(frozen=True)
class Smoothing:
    exact: bool = _flag(False, "use the exact piecewise laws instead of the smoothed (C-infinity) forms")
    strain_width: float = _pos(1e-4, "width of the smoothed kinks of the elastic law, in strain [-]")
    velocity_width: float = _pos(1e-4, "width of the smoothed kink of F_CE at v_CE = 0, in v_max [-]")


@dataclass(frozen=True)
class Simulation:
    t_max: float = _pos(0.5, "longest contact simulated before giving up [s]")
    output_step: float = _pos(1e-4, "spacing of the stored time series [s]")
    rtol: float = _num(1e-9, lambda v: 0 < v < 1e-2, "must be in (0, 1e-2)", "IDAS relative tolerance [-]")
    atol: float = _num(1e-11, lambda v: 0 < v < 1e-2, "must be in (0, 1e-2)", "IDAS absolute tolerance")
    event_tol: float = _pos(1e-9, "accuracy of the take-off time [s]")
    min_knee_angle: float = _num(30.0, lambda v: 0 <= v < 180, "must be in [0, 180) degrees",
                                 "knee angle below which the leg counts as collapsed [deg]")


@dataclass(frozen=True)
class Activation:
    dynamics: bool = _flag(False, "first-order activation dynamics (off: fully active from touch-down)")
    preactivation: float = _num(1.0, lambda v: 0 <= v <= 1, "must be in [0, 1]",
                                "a(0): activation at touch-down [-] (the paper discusses 0.6)")
    excitation: float = _num(1.0, lambda v: 0 <= v <= 1, "must be in [0, 1]",
                             "u: neural excitation during the contact [-]")
    # literature values for first-order activation dynamics: tau_act ~ 10-20 ms, tau_deact ~ 40-60 ms
    # (Zajac 1989, Crit. Rev. Biomed. Eng. 17; He, Levine & Loeb 1991, IEEE TAC 36)
    activation_time: float = _pos(0.015, "tau_act: time constant of rising activation [s]")
    deactivation_time: float = _pos(0.05, "tau_deact: time constant of falling activation [s]")
    min_activation: float = _num(0.01, lambda v: 0 <= v < 1, "must be in [0, 1)",
                                 "a_min: floor of the effective activation [-]")


@dataclass(frozen=True)
class Batch:
    step: float = _num(1e-3, lambda v: 0 < v <= 5e-3, "must be in (0, 0.005] s",
                       "fixed step of the compiled batch kernel (IMEX RK, 2nd order) [s]")


MODELS = ("two_segment", "spring_mass")
SECTIONS: dict[str, type] = {
    "body": Body, "muscle": Muscle, "elastic": Elastic, "spring_mass": SpringMass,
    "touchdown": Touchdown, "activation": Activation, "smoothing": Smoothing, "simulation": Simulation,
    "batch": Batch,
}
#: Sections whose numbers are model parameters (the vector ``p`` of the CasADi functions).
MODEL_SECTIONS = ("body", "muscle", "elastic", "spring_mass", "touchdown", "activation")


def _section_keys(section: str, kind: str | None = None) -> list[str]:
    return [f"{section}.{f.name}" for f in fields(SECTIONS[section])
            if kind is None or f.metadata["kind"] == kind]


#: Ordered keys of the numeric model parameters: the layout of the parameter vector ``p``.
PARAM_KEYS: tuple[str, ...] = tuple(k for s in MODEL_SECTIONS for k in _section_keys(s, "number"))
ALL_KEYS: tuple[str, ...] = ("model",) + tuple(k for s in SECTIONS for k in _section_keys(s))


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
    smoothing: Smoothing = field(default_factory=Smoothing)
    simulation: Simulation = field(default_factory=Simulation)
    batch: Batch = field(default_factory=Batch)

    def __post_init__(self):
        _check_combined(self)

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
        """Numeric model parameters in the order of :data:`PARAM_KEYS` (the CasADi ``p`` input)."""
        return [float(self.get(k)) for k in PARAM_KEYS]

    @property
    def geometry(self) -> MuscleGeometry:
        """Derived muscle geometry (A8, A9) at this config's values."""
        return muscle_geometry(lambda k: self.get(k))

    def save(self, path: str | Path) -> None:
        """Write the fully resolved config as YAML (round-trips through :func:`load_config`)."""
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))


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


def muscle_geometry(get) -> MuscleGeometry:
    """Derived geometry from a getter ``get(key)`` returning floats or CasADi expressions."""
    m, l_mtc, rho = get("muscle.mass"), get("muscle.length"), get("muscle.density")
    r_a, r_l = get("muscle.area_ratio"), get("muscle.fibre_length_ratio")
    a_t = m / (rho * l_mtc) / (r_l * (r_a - 1) + 1)  # A9
    a_f = r_a * a_t
    frac = get("muscle.pe_area_fraction")
    a_ce, a_pe = (1 - frac) * a_f, frac * a_f
    l_f = r_l * l_mtc
    return MuscleGeometry(A_t=a_t, A_f=a_f, A_CE=a_ce, A_PE=a_pe, l_f=l_f, l_t=l_mtc - l_f,
                          F_max=get("muscle.max_stress") * a_ce,  # A3
                          v_max=get("muscle.max_strain_rate") * l_f)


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
    shown = f"{key} = {value!r}" if value is not None else key
    what = "config key" if "." in key else "config section"
    return f"{shown}: unknown {what}{hint}; allowed keys: 'model' and section.key for sections " \
           f"{', '.join(SECTIONS)} (see MODEL.md 'Config keys')"


def _coerce(key: str, f: dataclasses.Field, value: Any) -> Any:
    kind = f.metadata["kind"]
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{key} = {value!r}: must be true or false")
        return value
    if isinstance(value, str):
        # PyYAML (YAML 1.1) reads 3.0e5 as a string; accept any text Python reads as a number.
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} = {value!r}: must be a number ({f.metadata['doc']})")
    try:
        value = float(value)
    except OverflowError:
        shown = f"{str(value)[:12]}...({len(str(value))} digits)"
        raise ConfigError(f"{key} = {shown}: must be a finite number ({f.metadata['doc']})") from None
    if not math.isfinite(value):
        raise ConfigError(f"{key} = {value:g}: must be a finite number ({f.metadata['doc']})")
    if not f.metadata["check"](value):
        raise ConfigError(f"{key} = {value:g}: {f.metadata['allowed']} ({f.metadata['doc']})")
    return value


def _check_combined(cfg: Config) -> None:
    """Checks that involve more than one key.

    (The hip cannot start below the ground: alpha0 in (0, 90) and phi0 in (0, 180) already give
    y0 = 2 l sin(phi0/2) sin(alpha0) > 0.)
    """
    if cfg.touchdown.knee_angle <= cfg.simulation.min_knee_angle:
        raise ConfigError(f"touchdown.knee_angle = {cfg.touchdown.knee_angle:g}: must exceed "
                          f"simulation.min_knee_angle = {cfg.simulation.min_knee_angle:g}")


def from_dict(data: dict | None) -> Config:
    """Validate a nested dict (the YAML layout, possibly partial) over the defaults."""
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"config: must be a mapping of sections, got {type(data).__name__}")
    kwargs: dict[str, Any] = {}
    for section, values in data.items():
        if section == "model":
            if values not in MODELS:
                raise ConfigError(f"model = {values!r}: must be one of {', '.join(MODELS)}")
            kwargs["model"] = values
            continue
        if section not in SECTIONS:
            raise ConfigError(_unknown(str(section)))
        if values is None:
            continue
        if not isinstance(values, dict):
            raise ConfigError(f"{section} = {values!r}: must be a mapping of keys to values")
        by_name = {f.name: f for f in fields(SECTIONS[section])}
        clean = {}
        for name, value in values.items():
            key = f"{section}.{name}"
            if name not in by_name:
                raise ConfigError(_unknown(key, value))
            clean[name] = _coerce(key, by_name[name], value)
        kwargs[section] = SECTIONS[section](**clean)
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


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """Parse ``--set section.key=value`` items; values are read as YAML scalars (``1e5``, ``true``)."""
    changes: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: must be KEY=VALUE, e.g. muscle.area_ratio=50")
        if key != "model":
            _split_key(key)
        try:
            changes[key] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"{key} = {text!r}: not a readable value") from None
    return changes


def load_config(path: str | Path | None = None, overrides: list[str] | dict | None = None) -> Config:
    """Load a YAML config (partial: defaults fill the rest) and apply overrides.

    ``overrides`` is a list of ``"section.key=value"`` strings (as from ``--set``) or a flat dict.

    >>> cfg = load_config(None, ["touchdown.angle_of_attack=65"])
    >>> cfg.touchdown.angle_of_attack
    65.0
    """
    data: Any = {}
    where = "config"
    if path is not None:
        path = Path(path)
        where = f"config file {str(path)!r}"
        if not path.exists():
            raise ConfigError(f"{where}: does not exist")
        if not path.is_file():
            raise ConfigError(f"{where}: is not a file")
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise ConfigError(f"{where}: not valid YAML{at} ({problem})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: must be a mapping of sections, got {type(data).__name__}")
    base = from_dict(data)  # the file alone must be valid before overrides are laid over it
    changes = parse_set(overrides) if isinstance(overrides, list) else dict(overrides or {})
    if not changes:
        return base
    return from_dict(_merge(base.to_dict(), _nest(changes)))


def parse_number(where: str, value) -> float:
    """A finite number from a config entry (numbers, or text Python reads as one); one-line error."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ConfigError(f"{where} = {value!r}: must be a number")
    try:
        v = float(value)
    except ValueError:
        raise ConfigError(f"{where} = {value!r}: must be a number") from None
    if not math.isfinite(v):
        raise ConfigError(f"{where} = {value!r}: must be a finite number")
    return v


#: Sections of a config that are not model parameters, each read by its own layer.
EXTRA_SECTIONS = ("study", "optimize", "sensitivity", "fig7")


def load_with_section(path: str | Path, section: str, example: str,
                      overrides: list[str] | None = None) -> tuple[Config, Any]:
    """A model config that carries an extra section (``study``, ``optimize``): the validated
    model config with ``--set`` overrides applied, and the raw extra section for its own parser."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r}: does not exist")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {str(path)!r}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or section not in data:
        raise ConfigError(f"config file {str(path)!r}: has no {section!r} section (see {example})")
    extra = data[section]
    for name in EXTRA_SECTIONS:  # a sensitivity config also carries its optimize section
        data.pop(name, None)
    cfg = from_dict(data)
    if overrides:
        cfg = cfg.replace(**parse_set(overrides))
    return cfg, extra
