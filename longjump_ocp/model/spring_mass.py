"""The spring-mass comparison model (the paper's Fig. 7, +): the point mass on a massless linear leg
spring of stiffness k and rest length l0 (the two-segment model's touch-down leg length), as a
CasADi ODE implementing the model interface (:mod:`longjump_ocp.model.base`).

    x = (x, y, vx, vy):  x' = vx, y' = vy, vx' = F_G x / (m l_leg), vy' = F_G y / (m l_leg) - g,
                         F_G = k (l0 - l_leg) along the leg [N]

No algebraic unknowns. Take-off when the spring regains its rest length (``spring_release``).
"""

from __future__ import annotations

import math
from types import MappingProxyType

import casadi as ca

from ..config import ConfigError
from .base import BODY_UNITS, Event, Model
from .status import Status

STATE_NAMES = ("x", "y", "vx", "vy")
#: Outputs: F_G [N], leg length [m], leg angle [deg], leg compression (l0 - l_leg)/l0 [-], the power
#: the spring delivers to the body P_leg [W], mechanical energy [J].
OUTPUT_NAMES = ("F_G", "leg_length", "leg_angle", "leg_compression", "P_leg", "energy")
#: Quadrature: work the spring delivers to the body [J] (= -1/2 k (l0 - l_leg)^2).
QUAD_NAMES = ("W_leg",)


class SpringMassModel(Model):
    """Symbols, expressions and CasADi Functions of the spring-mass model."""

    name = "spring_mass"
    units = MappingProxyType({**BODY_UNITS, "F_G": "N", "leg_length": "m", "leg_angle": "deg",
                              "leg_compression": "-", "P_leg": "W", "energy": "J", "W_leg": "J"})
    state_names = STATE_NAMES
    quad_names = QUAD_NAMES
    output_names = OUTPUT_NAMES
    event_records = (
        Event("spring_release", "leg compression (l0 - l_leg)/l0 [-]: the spring regains its rest "
              "length after loading (F_G = 0)", Status.SPRING_RELEASE),
        Event("hip_on_ground", "hip height y [m]", Status.HIP_ON_GROUND),
    )

    def _build(self):
        if self.structure.activation:  # (refused, not ignored: the run would not be what was asked)
            raise ConfigError("activation.dynamics = true: the spring_mass model has no muscle to "
                              "activate; set it false or use model: two_segment")
        par = self.par
        px, py, vx, vy = (self.x[i] for i in range(4))
        m, g, k = par("body.mass"), par("body.gravity"), par("spring_mass.stiffness")
        l0 = self._rest_length(self.p)
        l_leg = ca.sqrt(px * px + py * py)
        f_g = k * (l0 - l_leg)
        self.ode = ca.vertcat(vx, vy, f_g * px / (m * l_leg), f_g * py / (m * l_leg) - g)
        self.alg = ca.SX(0, 1)
        leg_power = f_g * (px * vx + py * vy) / l_leg
        self.named = {
            "F_G": f_g, "leg_length": l_leg, "leg_angle": ca.atan2(py, -px) * 180 / math.pi,
            "leg_compression": (l0 - l_leg) / l0, "P_leg": leg_power,
            "energy": 0.5 * m * (vx * vx + vy * vy) + m * g * py,
        }
        self.quad = leg_power
        self.measure_expr = {"grf": f_g / (m * g)}
        self.event_expr = ca.vertcat((l0 - l_leg) / l0, py)
        alpha0 = par("touchdown.angle_of_attack") * math.pi / 180
        self.x0_expr = ca.vertcat(-l0 * ca.cos(alpha0), l0 * ca.sin(alpha0), par("touchdown.speed"),
                                  par("touchdown.vertical_speed"))
        self.z0_guess_expr = ca.SX(0, 1)
        self.geometry = _Geometry(l0=l0)

    def _rest_length(self, p):
        """l0 = 2 l sin(phi0 / 2) [m]: the two-segment leg's touch-down length."""
        pi = self.param_index
        return 2 * p[pi("body.segment_length")] * ca.sin(p[pi("touchdown.knee_angle")] * math.pi / 360)

    def elastic_energy(self, x, z, p):
        """1/2 k (l0 - l_leg)^2 [J]: the spring's energy (it pushes only: zero beyond l0 is never
        reached in contact, which ends there)."""
        l0 = self._rest_length(p)
        return 0.5 * p[self.param_index("spring_mass.stiffness")] * (l0 - ca.sqrt(x[0] ** 2 + x[1] ** 2)) ** 2


class _Geometry:
    """The spring-mass model's derived constants (for :attr:`Model.geometry_function`)."""

    def __init__(self, l0):
        self.l0 = l0
