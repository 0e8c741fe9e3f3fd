"""The two-segment take-off model: a point mass on a two-segment leg whose knee is extended by a
Hill-type muscle-tendon complex (the paper's model), as a symbolic CasADi DAE implementing the
model interface (:mod:`longjump_ocp.model.base`).

Semi-explicit DAE, time t [s] from touch-down:

    differential x = (x, y, vx, vy, l_CE):  x' = vx, y' = vy, vx' = F_G x / (m l_leg),
                                            vy' = F_G y / (m l_leg) - g, l_CE' = v_CE
    algebraic    z = (v_CE,):               0 = (F_CE(v_CE, l_CE) + F_PE(l_CE) - F_SE(l_CE, phi)) / F_max

(with ``activation.dynamics`` a sixth state a, a' = (u - a)/tau, scales F_CE; with
``structure.algebraic == "force"`` the algebraic unknown is f = F_CE/(F_max f_L) instead), and the
parameter vector ``p`` holds every numeric model key of the config in the order of
:data:`longjump_ocp.config.PARAM_KEYS`, in config units (angles in degrees), so that derivatives with
respect to ``p`` are derivatives with respect to the config keys a user writes.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import casadi as ca
import numpy as np

from .. import laws
from ..config import Config, muscle_geometry
from .base import BODY_UNITS, Event, Model, StiffPart
from .status import Status

STATE_NAMES = ("x", "y", "vx", "vy", "l_CE")
ALGEBRAIC_NAMES = ("v_CE",)
#: Named outputs of :attr:`TwoSegmentModel.outputs`, SI units, angles in degrees, powers delivered.
OUTPUT_NAMES = (
    "F_G", "F_MTC", "F_SE", "F_CE", "F_PE", "eps_CE", "eps_SE", "eps_PE", "knee_angle", "leg_length",
    "leg_angle", "l_MTC", "l_SE", "P_CE", "P_SE", "P_PE", "P_MTC", "energy", "activation",
)
#: The keys that :meth:`TwoSegmentModel.limit_implied` reads: as decisions they leave it undecided.
_IMPLIED_BY = ("muscle.pe_slack_length", "muscle.eccentric_enhancement", "muscle.hill_constant")
#: Knee angle [deg] beyond which the ground reaction force is no peak the leg bears: closer to full
#: extension d = l cos(phi/2) < l cos 89 deg ~ 1 cm, r/d > 4, and F_G = r F_SE / d spikes (integrably)
#: at the knee-extension ending.
PEAK_KNEE_LIMIT = 178.0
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
#: Lengthening faster than this (in v_max) puts F_CE within 0.25 % of its eccentric limit.
ECCENTRIC_U = 5.0
#: In the force form, the fibre-force unknown is kept this far [F_max] inside the open range of the
#: force-velocity law, (-1/G, N + (N - 1)/(7.56 G)), where its inverse (the fibre velocity) is finite.
FORCE_MARGIN = 1e-6


class TwoSegmentModel(Model):
    """Symbols, expressions and CasADi Functions of the two-segment model for one structure.

    Kept from before the model interface (read by the collocation layer): ``named`` (output name ->
    SX), ``event_expr`` (the events' column), ``x0_expr`` and ``geometry``."""

    name = "two_segment"
    units = MappingProxyType({
        **BODY_UNITS, "l_CE": "m", "v_CE": "m/s", "f_CE": "-", "a": "-",
        "F_G": "N", "F_MTC": "N", "F_SE": "N", "F_CE": "N", "F_PE": "N", "eps_CE": "-", "eps_SE": "-",
        "eps_PE": "-", "knee_angle": "deg", "leg_length": "m", "leg_angle": "deg", "l_MTC": "m",
        "l_SE": "m", "P_CE": "W", "P_SE": "W", "P_PE": "W", "P_MTC": "W", "energy": "J",
        "activation": "-", "W_CE": "J", "W_SE": "J", "W_PE": "J",
    })
    algebraic_names = ALGEBRAIC_NAMES
    quad_names = QUAD_NAMES
    output_names = OUTPUT_NAMES
    source_power = "P_CE"
    smoothed = True  # the elastic laws at eps = 0 and eps_C, the force-velocity law at v_CE = 0
    event_records = (
        Event("tendon_slack", "tendon strain eps_SE [-]: the tendon returns to its slack length after "
              "loading (F_G = 0)", Status.TENDON_SLACK),
        Event("knee_extension", "1 - l_leg/(2 l) - gap [-]: room left to full knee extension",
              Status.KNEE_EXTENSION, singular=True),
        Event("hip_on_ground", "hip height y [m]", Status.HIP_ON_GROUND),
        Event("knee_collapse", "knee angle [rad] above simulation.min_knee_angle", Status.KNEE_COLLAPSE,
              floor="min_knee_angle", floor_scale=math.pi / 180),
    )

    def __init__(self, structure):
        if structure.algebraic == "force":  # the unknown is then f = F_CE / (F_max f_L)
            self.algebraic_names = ("f_CE",)
        super().__init__(structure)

    def _state_names(self) -> tuple[str, ...]:
        return STATE_NAMES + (("a",) if self.structure.activation else ())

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
        self.measure_expr = {"knee_angle": named["knee_angle"], "fibre_strain": named["eps_CE"],
                             "tendon_strain": eps_se, "mtc_force": f_se / (N_ecc * geo.F_max),
                             # (beyond PEAK_KNEE_LIMIT d -> 0 makes F_G = r F_SE / d an integrable
                             # spike of the knee-extension ending, not a force the ground feels)
                             "grf": ca.if_else(phi * 180 / math.pi <= PEAK_KNEE_LIMIT, f_g / (m * g), 0)}
        self.quad = ca.vertcat(p_ce, p_se, p_pe)
        self.event_expr = ca.vertcat(eps_se, 1 - l_raw - KNEE_EXTENSION_GAP, py, phi)

        # touch-down state (MTC at reference length, tendon at slack, fibres at l_f)
        alpha0 = par("touchdown.angle_of_attack") * math.pi / 180
        l_leg0 = 2 * l_seg * ca.sin(phi0 / 2)
        self.x0_expr = ca.vertcat(-l_leg0 * ca.cos(alpha0), l_leg0 * ca.sin(alpha0),
                                  par("touchdown.speed"), par("touchdown.vertical_speed"), geo.l_f)
        if s.activation:
            self.x0_expr = ca.vertcat(self.x0_expr, par("activation.preactivation"))
        # F_SE = 0 and F_PE = 0 at touch-down: F_CE = 0 there, v_CE = -v_max
        self.z0_guess_expr = 0.0 if s.algebraic == "force" else -geo.v_max
        self.geometry = geo

    def limit_row(self, name: str, limit: float):
        """As :meth:`Model.limit_row`; the muscle force's limit F_SE <= L N_ECC F_max as the tendon
        strain it takes, eps_SE <= kappa sigma^-1(L N_ECC F_max / A_t) (the exact law's inverse): the
        strain is smooth where F_SE, a power 1.75 of it, has its curvature peak at slack."""
        if name != "mtc_force":
            return super().limit_row(name, limit)
        par, geo = self.par, self.geometry
        c2, c3, eps_c = par("elastic.exponent"), par("elastic.modulus"), par("elastic.tendon_critical_strain")
        c1, c4 = laws.elastic_constants(c2, c3, eps_c)
        stress = limit * par("muscle.eccentric_enhancement") * geo.F_max / geo.A_t
        strain = ca.if_else(stress <= c1 * eps_c ** c2, (stress / c1) ** (1 / c2), (stress - c4) / c3)
        return self.measure_expr["tendon_strain"] - par("muscle.tendon_compliance") * strain

    def limit_implied(self, name: str, cfg: Config, free: tuple[str, ...]) -> bool:
        """The muscle force's limit is implied by the fibre-strain limit when that keeps the fibres
        short of the PE's slack length (F_PE = 0, so F_SE = F_CE, which the force-velocity law keeps
        below N_ECC + (N_ECC - 1)/(7.56 G) F_max) and that bound is within the limit. (Measured:
        the row, inactive there, took ``configs/optimal_design.yaml`` from 61 to 537 iterations.)"""
        pl, m = cfg.plausibility, cfg.muscle
        if name != "mtc_force" or pl.fibre_strain is None or set(free) & set(_IMPLIED_BY):
            return False
        ceiling = laws.eccentric_ceiling(m.hill_constant, m.eccentric_enhancement) / m.eccentric_enhancement
        return pl.fibre_strain <= m.pe_slack_length - 1 and ceiling <= pl.mtc_force

    # ------------------------------------------------------------------ for checkers and kernels
    def elastic_energy(self, x, z, p):
        """Elastic energy stored in tendon and PE at (x, z) [J], closed form (zero when slack):
        F_SE = A_t sigma(eps_SE / c) stores A_t l_t c U(eps_SE / c) (c the tendon compliance,
        U :func:`~longjump_ocp.laws.elastic_energy_density`), the PE A_PE l_PE0 U(eps_PE)."""
        y = self.outputs(x, z, p)
        eps_se, eps_pe = y[OUTPUT_NAMES.index("eps_SE")], y[OUTPUT_NAMES.index("eps_PE")]
        a_t, a_pe, l_t, l_f = (self.geometry_value(k, p) for k in ("A_t", "A_PE", "l_t", "l_f"))
        pi = self.param_index
        c2, c3, comp = p[pi("elastic.exponent")], p[pi("elastic.modulus")], p[pi("muscle.tendon_compliance")]
        u_se = a_t * l_t * comp * laws.elastic_energy_density(
            eps_se / comp, c2, c3, p[pi("elastic.tendon_critical_strain")])
        l_pe0 = p[pi("muscle.pe_slack_length")] * l_f
        u_pe = a_pe * l_pe0 * laws.elastic_energy_density(eps_pe, c2, c3, p[pi("elastic.pe_critical_strain")])
        return u_se + u_pe

    def equilibrium_mismatch(self, x, z, p):
        """Force mismatch |F_CE + F_PE - F_SE| / (F_max + |F_SE|) at (x, z) [-]."""
        y = self.outputs(x, z, p)
        f_ce, f_pe, f_se = (y[OUTPUT_NAMES.index(k)] for k in ("F_CE", "F_PE", "F_SE"))
        return ca.fabs(f_ce + f_pe - f_se) / (self.geometry_value("F_max", p) + ca.fabs(f_se))

    def diagnose_failure(self, t: float, x, z, p) -> tuple[Status, str] | None:
        """The eccentric limit: IDAS fails where the fibres lengthen faster than
        :data:`ECCENTRIC_U` v_max (F_CE within 0.25 % of its limit: beyond it no v_CE solves the
        equilibrium)."""
        if self.structure.algebraic != "velocity":
            return None
        u = float(z[0]) / float(self.geometry_function(p=p)["v_max"])
        if u > ECCENTRIC_U:
            return Status.ECCENTRIC_LIMIT, Status.ECCENTRIC_LIMIT.explain(t=t * 1e3, u=u)
        return None

    def algebraic_range(self, cfg: Config) -> tuple[float, float] | None:
        """The force form's f within the open range of the force-velocity law,
        (-1/G, N + (N - 1)/(7.56 G)), kept :data:`FORCE_MARGIN` inside it (the inverse law is
        singular at both ends); the velocity form's v_CE is free."""
        if self.structure.algebraic != "force":
            return None
        G, N = cfg.muscle.hill_constant, cfg.muscle.eccentric_enhancement
        return laws.concentric_limit(G) + FORCE_MARGIN, laws.eccentric_limit(G, N) - FORCE_MARGIN

    def algebraic_series(self, series: dict, cfg: Config):
        """v_CE, or in the force form f = f_V(v_CE / v_max) (A1, A2), along a simulated trajectory.

        f is taken from the simulated v_CE through the law, not recovered as F_CE / (F_max a_eff f_L):
        that division by a force-length factor near zero (a short fibre stretched past its working
        range) put the collocation's guess far outside the law's range (seen: 5 against at most
        1.82), which cost IPOPT a restoration phase, and it left out the activation."""
        if self.structure.algebraic != "force":
            return [series["v_CE"]]
        m, s = cfg.muscle, cfg.smoothing
        u = np.asarray(series["v_CE"], dtype=float) / cfg.geometry.v_max
        f_v = laws.force_velocity(ca.DM(u), m.hill_constant, m.eccentric_enhancement,
                                  None if s.exact else s.velocity_width)
        return [np.asarray(f_v).ravel()]

    @property
    def stiff(self) -> StiffPart | None:
        """The fibre: l_CE' = v_CE, solved through the bounded force variable f = f_v(v_CE / v_max)
        in (-1/G, N + (N - 1)/(7.56 G)) (velocity form only; the force form has no such split)."""
        if self.structure.algebraic != "velocity":
            return None
        pi = self.param_index

        def hill(p):
            return p[pi("muscle.hill_constant")], p[pi("muscle.eccentric_enhancement")]

        def to_bounded(v, p):
            return laws.force_velocity(v / self.geometry_value("v_max", p), *hill(p))

        def from_bounded(f, p):
            return self.geometry_value("v_max", p) * laws.force_velocity_inverse(f, *hill(p))

        def bounds(p):
            G, N = hill(p)
            return laws.concentric_limit(G) + 1e-12, laws.eccentric_limit(G, N) - 1e-12

        return StiffPart("l_CE", to_bounded, from_bounded, bounds)

    @property
    def _alg_solver(self) -> ca.Function:
        """Old name of :attr:`consistent_z_function`, read only by the baseline kernel that
        ``benchmarks/bench_batch.py`` loads from an old revision of ``batch.py``."""
        return self.consistent_z_function
