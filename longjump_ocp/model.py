"""The two-segment take-off model as a symbolic CasADi DAE (MODEL.md), the one definition every
layer (integration, batch kernels, collocation, sensitivities) takes its equations from.

Semi-explicit DAE, time t [s] from touch-down:

    differential x = (x, y, vx, vy, l_CE):  x' = vx, y' = vy, vx' = F_G x / (m l_leg),
                                            vy' = F_G y / (m l_leg) - g, l_CE' = v_CE
    algebraic    z = (v_CE,):               0 = (F_CE(v_CE, l_CE) + F_PE(l_CE) - F_SE(l_CE, phi)) / F_max

(with ``activation.dynamics`` a sixth state a, a' = (u - a)/tau, scales F_CE), and the parameter
vector ``p`` holds every numeric model key of the config in the order of
:data:`longjump_ocp.config.PARAM_KEYS`, in config units (angles in degrees), so that derivatives with
respect to ``p`` are derivatives with respect to the config keys a user writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import casadi as ca

from . import laws
from .config import PARAM_KEYS, Config, muscle_geometry

STATE_NAMES = ("x", "y", "vx", "vy", "l_CE")
ALGEBRAIC_NAMES = ("v_CE",)
#: Named outputs of :attr:`TwoSegmentModel.outputs`, SI units, angles in degrees, powers delivered.
OUTPUT_NAMES = (
    "F_G", "F_MTC", "F_SE", "F_CE", "F_PE", "eps_CE", "eps_SE", "eps_PE", "knee_angle", "leg_length",
    "leg_angle", "l_MTC", "l_SE", "P_CE", "P_SE", "P_PE", "P_MTC", "energy", "activation",
)
#: Event functions, each positive during a regular contact: tendon strain (take-off when it returns
#: to zero after loading), room to full knee extension, hip height, knee angle above the floor.
EVENT_NAMES = ("tendon_slack", "knee_extension", "hip_on_ground", "knee_collapse")
#: Quadratures: work delivered by CE, SE, PE [J].
QUAD_NAMES = ("W_CE", "W_SE", "W_PE")

#: Full knee extension counts as reached when 1 - l_leg/(2l) falls to this value (the knee is then
#: within 0.005 deg of 180 deg, about a nanosecond before it straightens). Stopping there keeps the
#: integrator out of the last, singular stretch where d = l cos(phi/2) -> 0 and phi' -> infinity.
KNEE_EXTENSION_GAP = 1e-9
# The integrator may step past the event before it is located; clamping l_leg/(2l) just below the
# event keeps asin, 1/d and their derivatives finite there (fmin(., 1) would give inf * 0 = NaN
# in the Jacobian). Trajectories before the event never reach the clamp.
_MAX_RATIO = 1 - KNEE_EXTENSION_GAP


@dataclass(frozen=True)
class ModelStructure:
    """The structural (non-numeric) choices a model is built for; numeric values go through ``p``."""

    kind: str = "two_segment"
    exact: bool = False
    strain_width: float = 1e-4
    velocity_width: float = 1e-4
    force_length: bool = False
    #: the algebraic unknown: "velocity" (v_CE, the paper's form) or "force" (f = F_CE/(F_max f_L),
    #: with v_CE from the inverse force-velocity law: bounded and well conditioned near the
    #: eccentric plateau, where v_CE is not; used by the collocation layer)
    algebraic: str = "velocity"
    #: first-order activation dynamics: a sixth differential state a (config section ``activation``)
    activation: bool = False

    @classmethod
    def from_config(cls, cfg: Config) -> ModelStructure:
        s = cfg.smoothing
        return cls(kind=cfg.model, exact=s.exact, strain_width=s.strain_width,
                   velocity_width=s.velocity_width, force_length=cfg.muscle.force_length,
                   activation=cfg.activation.dynamics and cfg.model == "two_segment")


class TwoSegmentModel:
    """Symbols, expressions and CasADi Functions of the two-segment model for one structure."""

    nz = len(ALGEBRAIC_NAMES)

    def __init__(self, structure: ModelStructure):
        self.structure = structure
        self.state_names = STATE_NAMES + (("a",) if structure.activation else ())
        self.nx = len(self.state_names)
        self.x = ca.SX.sym("x", self.nx)
        self.z = ca.SX.sym("z", self.nz)
        self.p = ca.SX.sym("p", len(PARAM_KEYS))
        self._build()

    def par(self, key: str):
        """The symbol of config key ``key`` inside ``p``."""
        return self.p[PARAM_KEYS.index(key)]

    def _build(self):
        s, par = self.structure, self.par
        w_eps = None if s.exact else s.strain_width
        w_v = None if s.exact else s.velocity_width
        px, py, vx, vy, l_ce = (self.x[i] for i in range(5))
        G, N_ecc = par("muscle.hill_constant"), par("muscle.eccentric_enhancement")
        m, l_seg, g = par("body.mass"), par("body.segment_length"), par("body.gravity")
        r = par("muscle.moment_arm")
        geo = muscle_geometry(par)
        phi0 = par("touchdown.knee_angle") * math.pi / 180
        c2, c3 = par("elastic.exponent"), par("elastic.modulus")

        l_leg = ca.sqrt(px * px + py * py)
        l_raw = l_leg / (2 * l_seg)
        ratio = ca.fmin(l_raw, _MAX_RATIO)
        phi = 2 * ca.asin(ratio)  # knee angle [rad]
        d = l_seg * ca.sqrt(1 - ratio * ratio)  # = l cos(phi/2)
        l_mtc = par("muscle.length") - r * (phi - phi0)
        eps_se = (l_mtc - l_ce - geo.l_t) / geo.l_t
        f_se = geo.A_t * laws.elastic_stress(eps_se / par("muscle.tendon_compliance"), c2, c3,
                                             par("elastic.tendon_critical_strain"), w_eps)
        l_pe0 = par("muscle.pe_slack_length") * geo.l_f
        eps_pe = (l_ce - l_pe0) / l_pe0
        f_pe = geo.A_PE * laws.elastic_stress(eps_pe, c2, c3, par("elastic.pe_critical_strain"), w_eps)
        if s.algebraic == "force":
            f_v = self.z[0]
            u = (laws.force_velocity_inverse(f_v, G, N_ecc) if s.exact
                 else laws.force_velocity_inverse_smooth(f_v, G, N_ecc, w_v))
            v_ce = geo.v_max * u
        else:
            v_ce = self.z[0]
            f_v = laws.force_velocity(v_ce / geo.v_max, G, N_ecc, w_v)
        f_act = f_v
        if s.activation:
            # a >= 0 from the dynamics; the floor a_min keeps dF_CE/dv_CE > 0 as a falls, so the
            # equilibrium stays solvable for v_CE (a fibre damping would instead change the fully
            # active model the paper uses; the floor leaves a = 1 exact)
            a = self.x[5]
            a_min = par("activation.min_activation")
            self.activation_expr = a_min + (1 - a_min) * a
            f_act = self.activation_expr * f_act
        else:
            self.activation_expr = 1.0 + 0 * px
        if s.force_length:
            f_act = f_act * laws.force_length(l_ce, par("muscle.optimal_length_ratio") * geo.l_f,
                                              par("muscle.force_length_width"), w_eps)
        f_ce = geo.F_max * f_act
        f_g = r * f_se / d  # A5
        ax = f_g * px / (m * l_leg)  # A6: -(F_G/m) cos(alpha), cos(alpha) = -x / l_leg
        ay = f_g * py / (m * l_leg) - g  # A7

        self.ode = ca.vertcat(vx, vy, ax, ay, v_ce)
        if s.activation:
            u = par("activation.excitation")
            t_up, t_down = par("activation.activation_time"), par("activation.deactivation_time")
            rising = 0.5 * (1 + ca.tanh((u - a) / 0.01))  # smooth switch of the time constant
            self.ode = ca.vertcat(self.ode, (u - a) / (t_down + (t_up - t_down) * rising))
        self.alg = (f_ce + f_pe - f_se) / geo.F_max  # scaled to O(1) for the Newton iterations

        l_leg_dot = (px * vx + py * vy) / l_leg
        l_mtc_dot = -r * l_leg_dot / d  # phi' = l_leg' / d
        l_se_dot = l_mtc_dot - v_ce
        p_ce, p_pe, p_se = -f_ce * v_ce, -f_pe * v_ce, -f_se * l_se_dot
        energy = 0.5 * m * (vx * vx + vy * vy) + m * g * py
        named = {
            "F_G": f_g, "F_MTC": f_se, "F_SE": f_se, "F_CE": f_ce, "F_PE": f_pe,
            "eps_CE": (l_ce - geo.l_f) / geo.l_f, "eps_SE": eps_se, "eps_PE": eps_pe,
            "knee_angle": phi * 180 / math.pi, "leg_length": l_leg,
            "leg_angle": ca.atan2(py, -px) * 180 / math.pi, "l_MTC": l_mtc, "l_SE": l_mtc - l_ce,
            "P_CE": p_ce, "P_SE": p_se, "P_PE": p_pe, "P_MTC": -f_se * l_mtc_dot, "energy": energy,
            "activation": self.activation_expr,
        }
        self.named = named
        self.quad = ca.vertcat(p_ce, p_se, p_pe)
        self.event_expr = ca.vertcat(eps_se, 1 - l_raw - KNEE_EXTENSION_GAP, py, phi)

        # touch-down state (MODEL.md: MTC at reference length, tendon at slack, fibres at l_f)
        alpha0 = par("touchdown.angle_of_attack") * math.pi / 180
        l_leg0 = 2 * l_seg * ca.sin(phi0 / 2)
        self.x0_expr = ca.vertcat(-l_leg0 * ca.cos(alpha0), l_leg0 * ca.sin(alpha0),
                                  par("touchdown.speed"), par("touchdown.vertical_speed"), geo.l_f)
        if s.activation:
            self.x0_expr = ca.vertcat(self.x0_expr, par("activation.preactivation"))
        # F_SE = 0 and F_PE = 0 at touch-down: F_CE = 0 there, v_CE = -v_max
        self.z0_guess_expr = 0.0 if s.algebraic == "force" else -geo.v_max
        self.geometry = geo

    # ------------------------------------------------------------------ CasADi functions
    @cached_property
    def dae_function(self) -> ca.Function:
        """(x, z, p) -> (ode, alg)."""
        return ca.Function("dae", [self.x, self.z, self.p], [self.ode, self.alg],
                           ["x", "z", "p"], ["ode", "alg"])

    @cached_property
    def outputs(self) -> ca.Function:
        """(x, z, p) -> column of :data:`OUTPUT_NAMES`."""
        return ca.Function("outputs", [self.x, self.z, self.p],
                           [ca.vertcat(*[self.named[n] for n in OUTPUT_NAMES])], ["x", "z", "p"], ["y"])

    @cached_property
    def events(self) -> ca.Function:
        """(x, z, p) -> (eps_SE, 1 - l_leg/(2l) - gap, y, knee angle [rad]) (:data:`EVENT_NAMES`)."""
        return ca.Function("events", [self.x, self.z, self.p], [self.event_expr], ["x", "z", "p"], ["g"])

    @cached_property
    def geometry_function(self) -> ca.Function:
        """p -> derived muscle geometry (A_t, A_f, ..., F_max, v_max), named outputs."""
        names = list(vars(self.geometry))
        return ca.Function("geometry", [self.p], [getattr(self.geometry, n) for n in names], ["p"], names)

    @cached_property
    def initial(self) -> ca.Function:
        """p -> (x0, z0 guess): the touch-down state."""
        return ca.Function("initial", [self.p], [self.x0_expr, self.z0_guess_expr], ["p"], ["x0", "z0"])

    @cached_property
    def _alg_solver(self) -> ca.Function:
        g = ca.Function("alg", [self.z, ca.vertcat(self.x, self.p)], [self.alg])
        return ca.rootfinder("alg_solve", "newton", g, {"abstol": 1e-13})

    def consistent_z(self, z_guess, x, p):
        """z solving the algebraic equation at (x, p) by Newton from ``z_guess`` (numeric)."""
        return self._alg_solver(z_guess, ca.vertcat(x, p))

    def dae_dict(self, time_scaled: bool = False) -> dict:
        """The DAE as CasADi's integrator dict; ``time_scaled`` appends the duration T to ``p``
        and integrates over tau in [0, 1] (t = T tau), so one integrator serves any duration."""
        if not time_scaled:
            return {"x": self.x, "z": self.z, "p": self.p, "ode": self.ode, "alg": self.alg,
                    "quad": self.quad}
        T = ca.SX.sym("T")
        return {"x": self.x, "z": self.z, "p": ca.vertcat(self.p, T), "ode": T * self.ode,
                "alg": self.alg, "quad": T * self.quad}


def takeoff_quantities(xe, p) -> dict:
    """Distance and take-off measures from the take-off state ``xe`` and parameters ``p``.

    Works on floats/NumPy and CasADi symbols. x_JD = x_E + (v_Ex/g)(v_Ey + sqrt(v_Ey^2 + 2 g y_E)):
    A10 is the flight part; x_E (hip ahead of the foot at take-off) is added (MODEL.md reading).
    """
    g, m = p[PARAM_KEYS.index("body.gravity")], p[PARAM_KEYS.index("body.mass")]
    x_e, y_e, vx_e, vy_e = xe[0], xe[1], xe[2], xe[3]
    flight = vx_e / g * (vy_e + ca.sqrt(vy_e * vy_e + 2 * g * y_e))
    return {"distance": x_e + flight, "flight_distance": flight, "x_E": x_e, "takeoff_vx": vx_e,
            "takeoff_angle_deg": ca.atan2(vy_e, vx_e) * 180 / math.pi,
            "energy": 0.5 * m * (vx_e * vx_e + vy_e * vy_e) + m * g * y_e}


#: Why a jump ended, by ending or status (shared by the IDAS layer and the batch kernel); the
#: placeholders are filled where the numbers are known.
REASONS = {
    "tendon_slack": "take-off: the tendon returned to its slack length (F_G = 0)",
    "spring_release": "take-off: the leg spring regained its rest length (F_G = 0)",
    "knee_extension": "take-off: the knee reached full extension (180 deg) before the tendon unloaded",
    "hip_on_ground": "no take-off: the hip reached the ground",
    "knee_collapse": "no take-off: the knee angle fell below simulation.min_knee_angle = {floor:g} deg",
    "no_takeoff": "no take-off within simulation.t_max = {t_max:g} s",
    "eccentric_limit": "no take-off: at t = {t:.3f} ms the tendon force reached the fibres' eccentric "
                       "limit F_max (N + (N - 1)/(7.56 G)) (v_CE = {u:.3g} v_max): beyond it the "
                       "force-velocity law has no solution",
}

#: Status of a jump that leaves the ground but is not a long jump (every layer uses this name).
NOT_LONG_JUMP = "not_long_jump"


def not_long_jump_reason(tq: dict) -> str | None:
    """Why a take-off with quantities ``tq`` (from :func:`takeoff_quantities`, floats) is not a long
    jump, or None if it is one: the jumper must leave the ground moving forward (v_Ex > 0) and land
    ahead of the foot's contact point (distance > 0)."""
    vx, dist = float(tq["takeoff_vx"]), float(tq["distance"])
    if not vx > 0:
        return f"not a long jump: the jumper leaves the ground moving backward (v_Ex = {vx:.3g} m/s)"
    if not dist > 0:
        return f"not a long jump: the landing is behind the take-off foot (distance = {dist:.3g} m)"
    return None


class SpringMassModel(TwoSegmentModel):
    """The spring-mass comparison model (MODEL.md, paper Fig. 7 +): the point mass on a massless
    linear leg spring of stiffness k and rest length l_leg0 (the two-segment touch-down leg
    length), F_G = k (l_leg0 - l_leg) along the leg; take-off when the spring regains its rest length.

    It keeps the two-segment layout so that every layer takes it unchanged: the fifth state (l_CE)
    and the algebraic unknown are inert placeholders (l_CE' = 0, 0 = z), the first event is the
    spring's relative compression (its zero crossing is the take-off, reported as
    ``spring_release``), and the knee events never fire.
    """

    def _build(self):
        par = self.par
        px, py, vx, vy, l_dummy = (self.x[i] for i in range(self.nx))
        m, l_seg, g = par("body.mass"), par("body.segment_length"), par("body.gravity")
        k = par("spring_mass.stiffness")
        phi0 = par("touchdown.knee_angle") * math.pi / 180
        l0 = 2 * l_seg * ca.sin(phi0 / 2)
        l_leg = ca.sqrt(px * px + py * py)
        f_g = k * (l0 - l_leg)
        self.ode = ca.vertcat(vx, vy, f_g * px / (m * l_leg), f_g * py / (m * l_leg) - g, 0)
        self.alg = self.z[0]
        zero = 0 * px
        energy = 0.5 * m * (vx * vx + vy * vy) + m * g * py
        leg_power = f_g * (px * vx + py * vy) / l_leg
        self.named = {
            "F_G": f_g, "F_MTC": zero, "F_SE": zero, "F_CE": zero, "F_PE": zero, "eps_CE": zero,
            "eps_SE": (l0 - l_leg) / l0, "eps_PE": zero, "knee_angle": zero + 180.0, "leg_length": l_leg,
            "leg_angle": ca.atan2(py, -px) * 180 / math.pi, "l_MTC": zero, "l_SE": zero,
            "P_CE": zero, "P_SE": leg_power, "P_PE": zero, "P_MTC": leg_power, "energy": energy,
            "activation": zero,
        }
        # the spring's work is the "SE" quadrature: E(t) - E(0) = W_SE(t) = -1/2 k (l0 - l_leg)^2
        self.quad = ca.vertcat(zero, leg_power, zero)
        self.event_expr = ca.vertcat((l0 - l_leg) / l0, 1 + zero, py, zero + math.pi)
        alpha0 = par("touchdown.angle_of_attack") * math.pi / 180
        self.geometry = muscle_geometry(par)
        self.x0_expr = ca.vertcat(-l0 * ca.cos(alpha0), l0 * ca.sin(alpha0), par("touchdown.speed"),
                                  par("touchdown.vertical_speed"), self.geometry.l_f)
        self.z0_guess_expr = 0.0


#: What the first event's zero crossing means, by model kind.
RELEASE = {"two_segment": "tendon_slack", "spring_mass": "spring_release"}


@lru_cache(maxsize=32)
def build_model(structure: ModelStructure) -> TwoSegmentModel:
    """The model for ``structure``, built once and shared (building and compiling cost time)."""
    if structure.kind == "spring_mass":
        return SpringMassModel(structure)
    return TwoSegmentModel(structure)
