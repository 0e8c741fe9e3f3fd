"""The leg with a foot: a point mass on thigh, shank and foot, the foot touching down on the ball
and rolling over it, the knee extended by the paper's Hill-type muscle-tendon complex and the ankle
by a second one (the triceps surae and its Achilles tendon), as a CasADi DAE implementing the model
interface (:mod:`longjump_ocp.model.base`).

Geometry (ball of the foot at the origin, x forward, y up; hip at (x, y), L = |hip|): the thigh and
the shank are ``body.segment_length`` l long, the foot (ankle to ball) ``foot.length`` l_F. The
ankle angle beta is the angle at the ankle between shank and foot, the knee angle phi the angle at
the knee between thigh and shank (180 deg = straight). Three joint angles for a two-coordinate hip
leave one free: with massless segments on a frictionless pivot at the ball, the ground reaction
F_G runs along ball -> hip, and each joint's muscle balances its moment about that joint,

    r_K F_SE,K = F_G d_K,    r_A F_SE,A = F_G d_A,

d_K and d_A the distances of knee and ankle from the ball-hip line. Their ratio fixes beta (one
algebraic equation, written with each side raised to 1/c2 so that it keeps its slope where both
tendons are slack, at touch-down and take-off: in the toe region F_SE^(1/c2) is linear in the
strain), and F_G = (r_K F_SE,K + r_A F_SE,A) / (d_K + d_A).

Semi-explicit DAE, time t [s] from touch-down::

    x = (x, y, vx, vy, l_CE, l_CE_A [, a]):  x' = vx, y' = vy, vx' = F_G x / (m L),
                                             vy' = F_G y / (m L) - g, l_CE' = v_CE, l_CE_A' = v_CE_A
    z = (v_CE, v_CE_A, beta):                0 = knee fibre equilibrium, ankle fibre equilibrium,
                                             moment balance (beta in rad)

(the force form, for the collocation: z = (f_CE, f_CE_A, beta), f = F_CE / (F_max f_L)). With
``activation.dynamics`` both muscles take the one activation a. Take-off when the leg unloads: the
two tendons' strains, which reach zero together (F_G = 0), sum to zero after loading.

The limit that ties it to the paper's model: with a stiff Achilles tendon on a long moment arm and a
strong ankle extensor the ankle stays at beta0, foot and shank are one rigid lower segment of length
D = sqrt(l^2 + l_F^2 - 2 l l_F cos beta0), and with D = l the jump is the two-segment model's with
knee angle phi + theta (theta the constant angle at the knee between shank and ball)
(``tests/test_with_foot.py``).
"""

from __future__ import annotations

import math
from functools import cached_property
from types import MappingProxyType, SimpleNamespace

import casadi as ca
import numpy as np

from .. import laws
from ..config import Config, ConfigError, muscle_geometry
from .base import BODY_UNITS, Event, Model, StiffPart
from .status import Status

STATE_NAMES = ("x", "y", "vx", "vy", "l_CE", "l_CE_A")
#: Muscle outputs of the knee extensor (the two-segment model's names) and of the ankle extensor
#: (suffix ``_A``), then the foot's geometry.
OUTPUT_NAMES = (
    "F_G", "F_MTC", "F_SE", "F_CE", "F_PE", "eps_CE", "eps_SE", "eps_PE", "knee_angle", "leg_length",
    "leg_angle", "l_MTC", "l_SE", "P_CE", "P_SE", "P_PE", "P_MTC", "energy", "activation",
    "F_MTC_A", "F_SE_A", "F_CE_A", "F_PE_A", "eps_CE_A", "eps_SE_A", "eps_PE_A", "ankle_angle",
    "l_MTC_A", "l_SE_A", "P_CE_A", "P_SE_A", "P_PE_A", "P_MTC_A", "P_CE_total", "foot_angle",
    "ankle_moment", "knee_moment",
)
QUAD_NAMES = ("W_CE", "W_SE", "W_PE", "W_CE_A", "W_SE_A", "W_PE_A")
#: Lengthening faster than this (in v_max) puts F_CE within 0.25 % of its eccentric limit.
ECCENTRIC_U = 5.0
#: The force form's unknowns kept this far [F_max] inside the open range of the force-velocity law.
FORCE_MARGIN = 1e-6
_DEG = 180 / math.pi
#: Scale of the moment balance equation [-] (its solution does not depend on it).
BALANCE_SCALE = 1e-3
#: Strain width of the moment balance's slack limit with the exact laws (see ``_Muscle.root_se``).
ROOT_WIDTH = 1e-9
#: The knee counts as on the force line when d_K / l falls to this (before the geometry's acos
#: reaches its singular end, where ball, knee and hip are collinear).
FORCE_LINE_GAP = 0.01
#: Ankle angle [deg] below which the foot counts as folded onto the shank.
MIN_ANKLE_ANGLE = 30.0


def _elastic_root(eps, c2, c3, eps_c, w):
    """sigma(eps)^(1/c2) of the elastic law A4 [Pa^(1/c2)], written so that it is linear in eps in the
    toe region (c1^(1/c2) eps) and finite in every derivative at slack."""
    c1, _ = laws.elastic_constants(c2, c3, eps_c)
    beyond = laws._pos(eps - eps_c, w)
    toe = laws._pos(eps, w) - beyond
    safe = ca.fmax(toe, 1e-12)
    return c1 ** (1 / c2) * toe * (1 + c3 * beyond / (c1 * safe ** c2)) ** (1 / c2)


class _Muscle:
    """One Hill-type muscle-tendon complex (the paper's laws) of config section ``section`` at fibre
    length ``l_ce`` and MTC length ``l_mtc`` with algebraic unknown ``z`` (v_CE, or f in the force form)."""

    def __init__(self, model, section, l_ce, l_mtc, z, activation, w_eps, w_v):
        par, s = model.par, model.structure
        key = f"{section}.{{}}".format
        self.geo = geo = muscle_geometry(par, section)
        G, N = par(key("hill_constant")), par(key("eccentric_enhancement"))
        c2, c3 = par("elastic.exponent"), par("elastic.modulus")
        self.compliance = par(key("tendon_compliance"))
        self.eps_se = (l_mtc - l_ce - geo.l_t) / geo.l_t
        self.f_se = geo.A_t * laws.elastic_stress(self.eps_se / self.compliance, c2, c3,
                                                  par("elastic.tendon_critical_strain"), w_eps)
        # sigma^(1/c2) for the moment balance: at zero load both moments vanish and the balance
        # takes the limit of its smoothed form (width ROOT_WIDTH with the exact laws)
        self.root_se = _elastic_root(self.eps_se / self.compliance, c2, c3,
                                     par("elastic.tendon_critical_strain"), w_eps or ROOT_WIDTH)
        l_pe0 = par(key("pe_slack_length")) * geo.l_f
        self.eps_pe = (l_ce - l_pe0) / l_pe0
        self.f_pe = geo.A_PE * laws.elastic_stress(self.eps_pe, c2, c3, par("elastic.pe_critical_strain"),
                                                   w_eps)
        if s.algebraic == "force":
            f_v = z
            u = (laws.force_velocity_inverse(f_v, G, N) if s.exact
                 else laws.force_velocity_inverse_smooth(f_v, G, N, w_v))
            self.v_ce = geo.v_max * u
        else:
            self.v_ce = z
            f_v = laws.force_velocity(z / geo.v_max, G, N, w_v)
        self.f_ce = geo.F_max * activation * f_v
        self.eps_ce = (l_ce - geo.l_f) / geo.l_f
        self.residual = (self.f_ce + self.f_pe - self.f_se) / geo.F_max
        self.hill = (G, N)


class WithFootModel(Model):
    """Symbols, expressions and CasADi Functions of the leg with a foot for one structure."""

    name = "with_foot"
    units = MappingProxyType({
        **BODY_UNITS, "l_CE": "m", "l_CE_A": "m", "v_CE": "m/s", "v_CE_A": "m/s", "f_CE": "-",
        "f_CE_A": "-", "beta": "rad", "a": "-",
        "F_G": "N", "F_MTC": "N", "F_SE": "N", "F_CE": "N", "F_PE": "N", "eps_CE": "-", "eps_SE": "-",
        "eps_PE": "-", "knee_angle": "deg", "leg_length": "m", "leg_angle": "deg", "l_MTC": "m",
        "l_SE": "m", "P_CE": "W", "P_SE": "W", "P_PE": "W", "P_MTC": "W", "energy": "J", "activation": "-",
        "F_MTC_A": "N", "F_SE_A": "N", "F_CE_A": "N", "F_PE_A": "N", "eps_CE_A": "-", "eps_SE_A": "-",
        "eps_PE_A": "-", "ankle_angle": "deg", "l_MTC_A": "m", "l_SE_A": "m", "P_CE_A": "W", "P_SE_A": "W",
        "P_PE_A": "W", "P_MTC_A": "W", "P_CE_total": "W", "foot_angle": "deg", "ankle_moment": "N m",
        "knee_moment": "N m",
        "W_CE": "J", "W_SE": "J", "W_PE": "J", "W_CE_A": "J", "W_SE_A": "J", "W_PE_A": "J",
    })
    algebraic_names = ("v_CE", "v_CE_A", "beta")
    quad_names = QUAD_NAMES
    output_names = OUTPUT_NAMES
    source_power = "P_CE_total"
    smoothed = True
    # (the knee can touch the force line and leave it again within 0.5 ms, the default grid of the
    # exact check, which then missed an ending its smoothed run had: seen at 9 m/s, 62.5 deg)
    exact_check_step = 1e-4
    own_limit_rows = frozenset({"tendon_strain"})
    event_records = (
        Event("tendon_slack", "eps_SE + eps_SE,A [-]: the leg unloads, both tendons at their slack length "
              "(F_G = 0)", Status.TENDON_SLACK),
        Event("knee_extension", "180 deg - knee angle [rad]: room left to full knee extension",
              Status.KNEE_EXTENSION),
        Event("hip_on_ground", "hip height y [m]", Status.HIP_ON_GROUND),
        Event("knee_collapse", "knee angle [rad] above simulation.min_knee_angle", Status.KNEE_COLLAPSE,
              floor="min_knee_angle", floor_scale=math.pi / 180),
        Event("knee_on_force_line", "d_K / l - gap [-]: the knee's distance ahead of the ball-hip line",
              Status.KNEE_ON_FORCE_LINE),
        Event("ankle_collapse", "ankle angle beta - 30 deg [rad]", Status.ANKLE_COLLAPSE),
        Event("ankle_extension", "180 deg - ankle angle beta [rad]", Status.ANKLE_EXTENSION),
    )

    def __init__(self, structure):
        if structure.algebraic == "force":
            self.algebraic_names = ("f_CE", "f_CE_A", "beta")
        super().__init__(structure)

    def _state_names(self) -> tuple[str, ...]:
        return STATE_NAMES + (("a",) if self.structure.activation else ())

    # ------------------------------------------------------------------ geometry
    def _joints(self, px, py, beta):
        """Knee angle phi [rad], moment distances d_K, d_A [m] of knee and ankle from the ball-hip
        line, foot elevation [rad] and leg length L [m] at hip (px, py) and ankle angle beta [rad]."""
        par = self.par
        l_s, l_f = par("body.segment_length"), par("foot.length")
        L = ca.sqrt(px * px + py * py)
        D = ca.sqrt(l_s * l_s + l_f * l_f - 2 * l_s * l_f * ca.cos(beta))  # ball to knee
        # angle at the knee between shank and knee->ball (law of sines/cosines, smooth for D > 0)
        theta_ka = ca.atan2(l_f * ca.sin(beta), l_s - l_f * ca.cos(beta))
        # angle at the ball between ball->knee and ball->ankle
        theta_ba = ca.atan2(l_s * ca.sin(beta), l_f - l_s * ca.cos(beta))
        cos_k = (D * D + l_s * l_s - L * L) / (2 * D * l_s)  # angle at the knee in ball-knee-hip
        cos_b = (D * D + L * L - l_s * l_s) / (2 * D * L)  # angle at the ball in ball-knee-hip
        theta_k = ca.acos(ca.fmax(ca.fmin(cos_k, 1 - 1e-15), -1 + 1e-15))
        theta_b = ca.acos(ca.fmax(ca.fmin(cos_b, 1 - 1e-15), -1 + 1e-15))
        phi = theta_k - theta_ka
        d_k = D * ca.sin(theta_b)  # knee ahead of the ball-hip line
        d_a = l_f * ca.sin(theta_ba - theta_b)  # ankle behind it
        psi = ca.atan2(py, px)  # direction of ball -> hip
        foot = math.pi - (psi - theta_b + theta_ba)  # elevation of ball -> ankle, seen from behind
        return SimpleNamespace(phi=phi, d_k=d_k, d_a=d_a, foot=foot, L=L)

    def touchdown_position(self):
        """Hip distance from the ball L0 [m] at touch-down (knee angle phi0, ankle angle beta0)."""
        par = self.par
        l_s, l_f = par("body.segment_length"), par("foot.length")
        phi0, beta0 = par("touchdown.knee_angle") / _DEG, par("foot.ankle_angle") / _DEG
        # ankle at the origin, shank up: knee (0, l); ball at angle beta0 from the shank, forward
        bx, by = l_f * ca.sin(beta0), l_f * ca.cos(beta0)
        hx, hy = -l_s * ca.sin(phi0), l_s - l_s * ca.cos(phi0)  # the hip behind the knee
        return ca.sqrt((hx - bx) ** 2 + (hy - by) ** 2)

    def _build(self):
        s, par = self.structure, self.par
        w_eps = None if s.exact else s.strain_width
        w_v = None if s.exact else s.velocity_width
        px, py, vx, vy, l_ce, l_ce_a = (self.x[i] for i in range(6))
        beta = self.z[2]
        m, g = par("body.mass"), par("body.gravity")
        r_k, r_a = par("muscle.moment_arm"), par("ankle_muscle.moment_arm")
        c2 = par("elastic.exponent")
        phi0, beta0 = par("touchdown.knee_angle") / _DEG, par("foot.ankle_angle") / _DEG
        j = self._joints(px, py, beta)
        if s.activation:
            a = self.x[6]
            a_min = par("activation.min_activation")
            act = a_min + (1 - a_min) * a
        else:
            act = 1.0 + 0 * px
        if s.force_length:
            raise ConfigError("muscle.force_length = true: the with_foot model has the paper's muscle "
                             "without the force-length relation; set it false")
        l_mtc = par("muscle.length") - r_k * (j.phi - phi0)
        l_mtc_a = par("ankle_muscle.length") - r_a * (beta - beta0)
        knee = _Muscle(self, "muscle", l_ce, l_mtc, self.z[0], act, w_eps, w_v)
        ankle = _Muscle(self, "ankle_muscle", l_ce_a, l_mtc_a, self.z[1], act, w_eps, w_v)
        self.knee, self.ankle = knee, ankle
        # the moment balance r_K F_K / d_K = r_A F_A / d_A as the knee's share of the two moments,
        # d_K / (d_K + d_A) = M_K / (M_K + M_A), the moments' ratio written through their 1/c2 roots
        # (q = R_K / (R_K + R_A), M_K / M_A = (R_K / R_A)^c2): bounded, and with its slope in beta
        # where both tendons are slack (in the toe region F^(1/c2) is linear in the strain)
        root_k = (r_k * knee.geo.A_t) ** (1 / c2) * knee.root_se
        root_a = (r_a * ankle.geo.A_t) ** (1 / c2) * ankle.root_se
        q = root_k / (root_k + root_a)
        qk, qa = ca.fmax(q, 1e-300) ** c2, ca.fmax(1 - q, 1e-300) ** c2
        # (times BALANCE_SCALE: near zero load the share swings from one joint to the other within
        # ~1e-3 rad of beta, a slope of ~1e3 that would leave the rootfinder's residual at its
        # floating-point floor above its tolerance)
        balance = BALANCE_SCALE * (j.d_k / (j.d_k + j.d_a) - qk / (qk + qa))
        f_g = (r_k * knee.f_se + r_a * ankle.f_se) / (j.d_k + j.d_a)
        L = j.L
        ax = f_g * px / (m * L)
        ay = f_g * py / (m * L) - g
        self.ode = ca.vertcat(vx, vy, ax, ay, knee.v_ce, ankle.v_ce)
        if s.activation:
            u = par("activation.excitation")
            t_up, t_down = par("activation.activation_time"), par("activation.deactivation_time")
            rising = 0.5 * (1 + ca.tanh((u - a) / 0.01))
            self.ode = ca.vertcat(self.ode, (u - a) / (t_down + (t_up - t_down) * rising))
        self.alg = ca.vertcat(knee.residual, ankle.residual, balance)

        # joint rates: beta' from the moment balance differentiated along the motion
        xs = ca.vertcat(px, py, l_ce, l_ce_a)
        xs_dot = ca.vertcat(vx, vy, knee.v_ce, ankle.v_ce)
        beta_dot = -ca.mtimes(ca.jacobian(balance, xs), xs_dot) / ca.jacobian(balance, beta)
        phi_dot = ca.mtimes(ca.jacobian(j.phi, ca.vertcat(px, py)), ca.vertcat(vx, vy)) + \
            ca.jacobian(j.phi, beta) * beta_dot
        l_mtc_dot, l_mtc_a_dot = -r_k * phi_dot, -r_a * beta_dot
        powers = {}
        for tag, mu, lm_dot in (("", knee, l_mtc_dot), ("_A", ankle, l_mtc_a_dot)):
            powers["P_CE" + tag] = -mu.f_ce * mu.v_ce
            powers["P_PE" + tag] = -mu.f_pe * mu.v_ce
            powers["P_SE" + tag] = -mu.f_se * (lm_dot - mu.v_ce)
            powers["P_MTC" + tag] = -mu.f_se * lm_dot
        energy = 0.5 * m * (vx * vx + vy * vy) + m * g * py
        self.named = {
            "F_G": f_g, "F_MTC": knee.f_se, "F_SE": knee.f_se, "F_CE": knee.f_ce, "F_PE": knee.f_pe,
            "eps_CE": knee.eps_ce, "eps_SE": knee.eps_se, "eps_PE": knee.eps_pe, "knee_angle": j.phi * _DEG,
            "leg_length": L, "leg_angle": ca.atan2(py, -px) * _DEG, "l_MTC": l_mtc, "l_SE": l_mtc - l_ce,
            "energy": energy, "activation": act,
            "F_MTC_A": ankle.f_se, "F_SE_A": ankle.f_se, "F_CE_A": ankle.f_ce, "F_PE_A": ankle.f_pe,
            "eps_CE_A": ankle.eps_ce, "eps_SE_A": ankle.eps_se, "eps_PE_A": ankle.eps_pe,
            "ankle_angle": beta * _DEG, "l_MTC_A": l_mtc_a, "l_SE_A": l_mtc_a - l_ce_a,
            "P_CE_total": powers["P_CE"] + powers["P_CE_A"], "foot_angle": j.foot * _DEG,
            "ankle_moment": r_a * ankle.f_se, "knee_moment": r_k * knee.f_se, **powers,
        }
        self.quad = ca.vertcat(*(powers[k] for k in ("P_CE", "P_SE", "P_PE", "P_CE_A", "P_SE_A", "P_PE_A")))
        n_ecc = par("muscle.eccentric_enhancement")
        self.measure_expr = {
            "knee_angle": j.phi * _DEG, "fibre_strain": knee.eps_ce, "tendon_strain": knee.eps_se,
            "mtc_force": knee.f_se / (n_ecc * knee.geo.F_max), "grf": f_g / (m * g),
            "ankle_angle": beta * _DEG, "achilles_strain": ankle.eps_se,
        }
        self.event_expr = ca.vertcat(knee.eps_se + ankle.eps_se, math.pi - j.phi, py, j.phi,
                                     j.d_k / par("body.segment_length") - FORCE_LINE_GAP,
                                     beta - MIN_ANKLE_ANGLE / _DEG, math.pi - beta)

        alpha0 = par("touchdown.angle_of_attack") / _DEG
        L0 = self.touchdown_position()
        self.x0_expr = ca.vertcat(-L0 * ca.cos(alpha0), L0 * ca.sin(alpha0), par("touchdown.speed"),
                                  par("touchdown.vertical_speed"), knee.geo.l_f, ankle.geo.l_f)
        if s.activation:
            self.x0_expr = ca.vertcat(self.x0_expr, par("activation.preactivation"))
        if s.algebraic == "force":
            self.z0_guess_expr = ca.vertcat(0.0, 0.0, beta0)
        else:
            self.z0_guess_expr = ca.vertcat(-knee.geo.v_max, -ankle.geo.v_max, beta0)
        kg, ag = knee.geo, ankle.geo
        self.geometry = SimpleNamespace(
            A_t=kg.A_t, A_f=kg.A_f, A_CE=kg.A_CE, A_PE=kg.A_PE, l_f=kg.l_f, l_t=kg.l_t, F_max=kg.F_max,
            v_max=kg.v_max, A_t_A=ag.A_t, A_f_A=ag.A_f, A_CE_A=ag.A_CE, A_PE_A=ag.A_PE, l_f_A=ag.l_f,
            l_t_A=ag.l_t, F_max_A=ag.F_max, v_max_A=ag.v_max, L0=L0)

    # ------------------------------------------------------------------ for checkers and kernels
    def elastic_energy(self, x, z, p):
        """Energy stored in both tendons and both PEs at (x, z) [J], closed form."""
        y = self.outputs(x, z, p)
        pi = self.param_index
        c2, c3 = p[pi("elastic.exponent")], p[pi("elastic.modulus")]
        eps_t, eps_p = p[pi("elastic.tendon_critical_strain")], p[pi("elastic.pe_critical_strain")]
        total = 0
        for tag, section in (("", "muscle"), ("_A", "ankle_muscle")):
            eps_se, eps_pe = y[OUTPUT_NAMES.index("eps_SE" + tag)], y[OUTPUT_NAMES.index("eps_PE" + tag)]
            a_t, a_pe, l_t, l_f = (self.geometry_value(k + tag, p) for k in ("A_t", "A_PE", "l_t", "l_f"))
            comp = p[pi(f"{section}.tendon_compliance")]
            total += a_t * l_t * comp * laws.elastic_energy_density(eps_se / comp, c2, c3, eps_t)
            l_pe0 = p[pi(f"{section}.pe_slack_length")] * l_f
            total += a_pe * l_pe0 * laws.elastic_energy_density(eps_pe, c2, c3, eps_p)
        return total

    def equilibrium_mismatch(self, x, z, p):
        """The larger of the two fibres' force mismatches |F_CE + F_PE - F_SE| / (F_max + |F_SE|) [-]."""
        y = self.outputs(x, z, p)
        out = []
        for tag in ("", "_A"):
            f_ce, f_pe, f_se = (y[OUTPUT_NAMES.index(k + tag)] for k in ("F_CE", "F_PE", "F_SE"))
            out.append(ca.fabs(f_ce + f_pe - f_se) / (self.geometry_value("F_max" + tag, p) + ca.fabs(f_se)))
        return ca.fmax(*out)

    def diagnose_failure(self, t: float, x, z, p) -> tuple[Status, str] | None:
        """The eccentric limit of either muscle (see the two-segment model); otherwise an IDAS failure
        with the leg's state at that instant: a massless three-segment leg can lose its static
        equilibrium (the moment balance's slope in beta falls to zero and the leg buckles), which
        the integrator meets as a corrector that no longer converges."""
        if self.structure.algebraic != "velocity":
            return None
        geo = self.geometry_function(p=p)
        u = [float(z[i]) / float(geo["v_max" + tag]) for i, tag in ((0, ""), (1, "_A"))]
        y = dict(zip(self.output_names, np.asarray(self.outputs(x, z, p)).ravel().tolist(), strict=True))
        pi = self.param_index
        for ui, tag, sec in zip(u, ("", "_A"), ("muscle", "ankle_muscle"), strict=True):
            ceiling = float(geo["F_max" + tag]) * laws.eccentric_limit(
                float(p[pi(f"{sec}.hill_constant")]), float(p[pi(f"{sec}.eccentric_enhancement")]))
            # lengthening faster than v_max with the tendon force at 98 % of what the fibres can hold:
            # on the eccentric plateau, where the leg yields as fast as the load pushes it
            if ui > ECCENTRIC_U or (ui > 1 and y["F_SE" + tag] > 0.98 * ceiling):
                return Status.ECCENTRIC_LIMIT, Status.ECCENTRIC_LIMIT.explain(t=t * 1e3, u=ui)
        slope = float(self._balance_slope(x, z, p))
        return Status.INTEGRATOR_FAILURE, Status.INTEGRATOR_FAILURE.explain(message=(
            f"IDAS failed at t = {t * 1e3:.3f} ms with knee {y['knee_angle']:.1f} deg, ankle "
            f"{y['ankle_angle']:.1f} deg, fibres at v_CE = {u[0]:.2f} and {u[1]:.2f} v_max, F_SE = "
            f"{y['F_SE']:.0f} N, F_SE,A = {y['F_SE_A']:.0f} N, moment balance slope in beta {slope:.2g} "
            "(near 0: the three-segment leg loses its equilibrium and buckles)"))

    @cached_property
    def _balance_slope(self) -> ca.Function:
        """(x, z, p) -> d(moment balance)/d(beta) [1/rad]."""
        return ca.Function("balance_slope", [self.x, self.z, self.p], [ca.jacobian(self.alg[2], self.z[2])])

    def algebraic_range(self, cfg: Config):
        """Bounds of (f_CE, f_CE_A, beta) in the force form (each f inside its law's open range,
        beta in (0, 180) deg); the velocity form is free."""
        if self.structure.algebraic != "force":
            return None
        lo, hi = [], []
        for m in (cfg.muscle, cfg.ankle_muscle):
            lo.append(laws.concentric_limit(m.hill_constant) + FORCE_MARGIN)
            hi.append(laws.eccentric_limit(m.hill_constant, m.eccentric_enhancement) - FORCE_MARGIN)
        return np.array(lo + [1e-3]), np.array(hi + [math.pi - 1e-3])

    def algebraic_series(self, series: dict, cfg: Config):
        """(v_CE, v_CE_A, beta), or in the force form (f_CE, f_CE_A, beta), along a simulated trajectory."""
        beta = np.asarray(series["ankle_angle"], dtype=float) / _DEG
        if self.structure.algebraic != "force":
            return [series["v_CE"], series["v_CE_A"], beta]
        w = None if cfg.smoothing.exact else cfg.smoothing.velocity_width
        out = []
        for name, section in (("v_CE", "muscle"), ("v_CE_A", "ankle_muscle")):
            m, geo = getattr(cfg, section), muscle_geometry(cfg.get, section)
            u = np.asarray(series[name], dtype=float) / geo.v_max
            out.append(np.asarray(laws.force_velocity(ca.DM(u), m.hill_constant, m.eccentric_enhancement,
                                                      w)).ravel())
        return out + [beta]

    @property
    def stiff(self) -> StiffPart | None:
        """The two fibres (l_CE, l_CE_A) with the bounded force variables of the force-velocity law,
        and the ankle angle beta as a free algebraic unknown in (0, pi) (velocity form only)."""
        if self.structure.algebraic != "velocity":
            return None
        pi = self.param_index

        def muscle(i, p):
            sec = ("muscle", "ankle_muscle")[i]
            tag = ("", "_A")[i]
            return (p[pi(f"{sec}.hill_constant")], p[pi(f"{sec}.eccentric_enhancement")],
                    self.geometry_value("v_max" + tag, p))

        def to_bounded(z, p):
            out = []
            for i in (0, 1):
                G, N, v_max = muscle(i, p)
                out.append(laws.force_velocity(z[i] / v_max, G, N))
            return ca.vertcat(*out, z[2])

        def from_bounded(f, p):
            out = []
            for i in (0, 1):
                G, N, v_max = muscle(i, p)
                out.append(v_max * laws.force_velocity_inverse(f[i], G, N))
            return ca.vertcat(*out, f[2])

        def bounds(p):
            lo, hi = [], []
            for i in (0, 1):
                G, N, _ = muscle(i, p)
                lo.append(laws.concentric_limit(G) + 1e-12)
                hi.append(laws.eccentric_limit(G, N) - 1e-12)
            return ca.vertcat(*lo, 1e-6), ca.vertcat(*hi, math.pi - 1e-6)

        return StiffPart(("l_CE", "l_CE_A"), to_bounded, from_bounded, bounds)
