"""How a jump is computed, apart from what it is: the solver settings of a config (``smoothing``:
the smoothed laws and how far they may move a distance; ``simulation``: IDAS and its events;
``batch``: the fixed step of the batch kernel) and its checks (``plausibility``: the physiological
limits a jump is held to). As OpenSim Moco keeps the problem apart from the solver, a config's
model sections (:mod:`.parameters`) say which jump is computed and these say how: changing a
setting never changes the model's parameter vector, and a study, a fit or a sensitivity varies
model parameters only. :class:`Settings` is a config's solver settings as one value
(:attr:`~longjump_ocp.config.Config.settings`, :meth:`~longjump_ocp.config.Config.with_settings`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from .fields import _flag, _limit, _num, _Section


@dataclass(frozen=True)
class Smoothing(_Section):
    NAME: ClassVar[str] = "smoothing"
    exact: bool = _flag(False, "use the exact piecewise laws instead of the smoothed (C-infinity) forms")
    strain_width: float = _num(1e-4, 1e-9, 3e-3,
                               "width of the smoothed kinks of the elastic law, in strain [-]; at the "
                               "top of the range the distance changes by up to ~1 cm")
    velocity_width: float = _num(1e-4, 1e-9, 1e-2,
                                 "width of the smoothed kink of F_CE at v_CE = 0, in v_max [-]; at the "
                                 "top of the range the distance changes by up to ~3 cm")
    tolerance: float = _num(1e-3, 1e-4, 0.05,
                            "largest |distance on the smoothed laws - on the exact ones| of a simulation "
                            "or optimum before it is flagged (an optimum is then inexact) [m]")


# Solver settings are bounded by the time scale of a contact (~0.1-0.3 s): an event tolerance or
# an output step below the float spacing of t could never be reached (the loop would not end), and
# tiny steps only burn memory: a stored point takes ~2.5 kB and ~37 us (measured on the Fig. 2 jump
# at output_step = 2e-6 s, 54,000 points), so t_max <= 2 s and output_step >= 1e-5 s keep the
# worst case at 2e5 points, ~0.5 GB and ~7 s.
MAX_OUTPUT_POINTS = 200_000
@dataclass(frozen=True)
class Simulation(_Section):
    NAME: ClassVar[str] = "simulation"
    t_max: float = _num(0.5, 1e-3, 2, "longest contact simulated before giving up [s]")
    output_step: float = _num(1e-4, 1e-5, 0.05, "spacing of the stored time series [s]")
    # The tolerance ranges are where IDAS answers, with a margin (docs/numerics.md): 10x below, 100x above;
    # measured on the Fig. 2 jump, corner designs and random designs, it fails (retry included) at
    # some designs with rtol 1e-12 or atol 1e-13 (rounding) and with rtol or atol 1e-4 (steps too
    # long for its corrector to converge).
    rtol: float = _num(1e-9, 1e-11, 1e-6, "IDAS relative tolerance [-]; 10x or more inside where IDAS "
                       "fails at some designs (rounding below, steps too long above)")
    atol: float = _num(1e-11, 1e-12, 1e-6, "IDAS absolute tolerance [m, m/s]; 10x or more inside where "
                       "IDAS fails at some designs (rounding below, steps too long above)")
    event_tol: float = _num(1e-9, 1e-12, 1e-4, "accuracy of the take-off time [s]")
    min_knee_angle: float = _num(30.0, 0, 180, "knee angle below which the leg counts as collapsed [deg]",
                                 hi_open=True, unit="degrees")


@dataclass(frozen=True)
class Batch(_Section):
    NAME: ClassVar[str] = "batch"
    step: float = _num(1e-3, 1e-5, 5e-3, "fixed step of the compiled batch kernel (IMEX RK, 2nd order) [s]")


# The physiological domain: limits on the extremes of a jump, each with its source in docs/model.md.
# The defaults keep the paper's Fig. 2 jump (knee 125 deg, fibre strain 0.15, tendon strain 0.050,
# F_MTC 0.99 N_ECC F_max, F_G 5.9 m g, contact 0.108 s) and its Fig. 5 ridge (knee >= 138 deg,
# F_MTC <= 0.98 N_ECC F_max, F_G <= 10.7 m g at 3 m/s) inside, and a leg folded below a right angle
# (the flat-leg optimum of a weak muscle: knee 48 deg, tendon 9.9 %, fibres 55 %) outside; contacts
# up to 0.3 s keep the spring-mass comparison model's slow optima (249 ms at 3 m/s) inside.
@dataclass(frozen=True)
class Plausibility(_Section):
    NAME: ClassVar[str] = "plausibility"
    knee_angle: float | None = _limit(90.0, 0, 180, "smallest knee angle phi along the contact [deg]",
                                      hi_open=True, unit="degrees")
    fibre_strain: float | None = _limit(0.35, 0, 10, "largest fibre strain eps_CE along the contact [-]",
                                        lo_open=True)
    tendon_strain: float | None = _limit(0.08, 0, 1, "largest tendon strain eps_SE along the contact [-]",
                                         lo_open=True)
    mtc_force: float | None = _limit(1.2, 0, 100, "largest F_MTC / (N_ECC F_max) along the contact [-]",
                                        lo_open=True)
    grf: float | None = _limit(15.0, 0, 1000, "largest ground reaction force F_G / (m g) [body weights]",
                               lo_open=True)
    ankle_angle: float | None = _limit(90.0, 0, 180, "smallest ankle angle beta along the contact (with_foot "
                                       "model) [deg]", hi_open=True, unit="degrees")
    achilles_strain: float | None = _limit(0.10, 0, 1, "largest Achilles tendon strain eps_SE,A along the "
                                           "contact (with_foot model) [-]", lo_open=True)
    contact_time: float | None = _limit(0.3, 0, 2, "longest contact t_c [s]", lo_open=True)
    record_distance: float | None = _limit(8.95, 0, 100, "distance d beyond which a jump is flagged as "
                                           "beyond the human record [m] (a flag, not a limit)", lo_open=True)
    constrain: bool = _flag(True, "optimize and scenario problems keep the limits as constraints "
                                  "(false: they only report them)")


#: The solver settings' sections, in config order.
SETTINGS_SECTIONS = ("smoothing", "simulation", "batch")
#: The sections of checks on a computed jump (neither model nor solver).
CHECK_SECTIONS = ("plausibility",)


@dataclass(frozen=True)
class Settings:
    """A config's solver settings, one section each (how a jump is computed, not which jump)."""

    smoothing: Smoothing = field(default_factory=Smoothing)
    simulation: Simulation = field(default_factory=Simulation)
    batch: Batch = field(default_factory=Batch)

    def __post_init__(self):
        for name, cls in (("smoothing", Smoothing), ("simulation", Simulation), ("batch", Batch)):
            if type(getattr(self, name)) is not cls:
                from .schema import ConfigError, short

                raise ConfigError(f"Settings({name}=...) = {short(getattr(self, name))}: must be a "
                                  f"{cls.__name__} (longjump_ocp.config.{cls.__name__}(...))")


__all__ = ["Batch", "CHECK_SECTIONS", "MAX_OUTPUT_POINTS", "Plausibility", "SETTINGS_SECTIONS", "Settings",
           "Simulation", "Smoothing"]
