"""Independent reference of the Seyfarth, Blickhan & Van Leeuwen (2000) long-jump take-off model.

Written from ``MODEL.md`` alone, with numpy and scipy only, so that tests can compare the main
CasADi/IDAS implementation against a second, unrelated integrator.  The laws are the exact,
unsmoothed, piecewise ones.  The DAE is reduced to an ODE: every right-hand-side evaluation solves
the equilibrium F_CE(v_CE) + F_PE(l_CE) = F_SE(l_CE, phi) for v_CE by inverting the force-velocity
law in closed form (both branches are Moebius maps of u = v_CE / v_max).

Units: SI throughout (m, s, kg, N); angles in degrees at the interface, radians inside.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

DEFAULTS: dict = {
    "body.mass": 80.0, "body.segment_length": 0.6, "body.gravity": 9.81,
    "muscle.moment_arm": 0.04, "muscle.mass": 4.0, "muscle.length": 0.5, "muscle.density": 1100.0,
    "muscle.max_stress": 3.0e5, "muscle.area_ratio": 100.0, "muscle.fibre_length_ratio": 0.16,
    "muscle.max_strain_rate": 14.0, "muscle.hill_constant": 5.0,
    "muscle.eccentric_enhancement": 1.8, "muscle.pe_area_fraction": 0.01,
    "muscle.pe_slack_length": 1.4, "muscle.tendon_compliance": 1.0, "muscle.force_length": False,
    "muscle.optimal_length_ratio": 1.4, "muscle.force_length_width": 0.4,
    "elastic.exponent": 1.75, "elastic.modulus": 1.5e9,
    "elastic.tendon_critical_strain": 0.035, "elastic.pe_critical_strain": 0.1,
    "spring_mass.stiffness": 16000.0,
    "touchdown.speed": 9.0, "touchdown.vertical_speed": -0.4,
    "touchdown.angle_of_attack": 60.0, "touchdown.knee_angle": 170.0,
}

KNEE_FLOOR_DEG = 30.0  # failure floor for the knee angle [deg]; far below any sensible jump
RATIO_CLIP = 1.0 - 1e-12  # l_leg/(2l) is clipped to this inside the RHS so asin and d stay finite
SAT_MARGIN = 1e-9  # relative margin below the eccentric force asymptote (see _fibre_velocity)
SAMPLE_DT = 1e-5  # dense-output sampling step for peak values [s] (0.01 ms, the paper's step)


def _elastic(eps: float, c2: float, c3: float, eps_c: float) -> float:
    """Stress [Pa] of law A4 at strain ``eps``; c1, c4 from value and slope continuity at eps_c."""
    if eps <= 0.0:
        return 0.0
    if eps < eps_c:
        return c3 / (c2 * eps_c ** (c2 - 1.0)) * eps**c2
    return c3 * eps - c3 * eps_c * (c2 - 1.0) / c2


def _fibre_velocity(f: float, n_ecc: float, g_hill: float) -> float:
    """Invert F_CE/F_max = f(u) exactly for u = v_CE/v_max (dimensionless, lengthening positive).

    Concentric (f <= 1): u = (f - 1)/(1 + G f).  Eccentric (f >= 1):
    u = (1 - f)/(7.56 G (f - N) - (N - 1)).  The eccentric branch only tends to
    f_sat = N + (N - 1)/(7.56 G) as u -> inf, so a demanded ratio at or above f_sat is clipped to
    f_sat (1 - SAT_MARGIN): the fibres then yield very fast, which unloads the tendon at once.
    Below -1/G the concentric branch has no preimage (the CE cannot push); clip there likewise.
    """
    if f <= 1.0:
        f = max(f, -(1.0 - SAT_MARGIN) / g_hill)
        return (f - 1.0) / (1.0 + g_hill * f)
    f_sat = n_ecc + (n_ecc - 1.0) / (7.56 * g_hill)
    f = min(f, f_sat * (1.0 - SAT_MARGIN))
    return (1.0 - f) / (7.56 * g_hill * (f - n_ecc) - (n_ecc - 1.0))


class _Model:
    """Parameters, derived design (A8, A9) and state functions of the two-segment model."""

    def __init__(self, p: dict):
        self.p = p
        self.m, self.l, self.g = p["body.mass"], p["body.segment_length"], p["body.gravity"]
        self.r = p["muscle.moment_arm"]
        l_mtc, r_a, r_l = p["muscle.length"], p["muscle.area_ratio"], p["muscle.fibre_length_ratio"]
        self.a_t = p["muscle.mass"] / (p["muscle.density"] * l_mtc) / (r_l * (r_a - 1.0) + 1.0)
        a_f = r_a * self.a_t
        self.a_pe = p["muscle.pe_area_fraction"] * a_f
        self.l_mtc_ref, self.l_f = l_mtc, r_l * l_mtc
        self.l_t = l_mtc - self.l_f
        self.f_max = p["muscle.max_stress"] * (a_f - self.a_pe)
        self.v_max = p["muscle.max_strain_rate"] * self.l_f
        self.phi0 = math.radians(p["touchdown.knee_angle"])

    def leg(self, y: np.ndarray, clip: bool = True) -> tuple[float, float, float]:
        """Leg length [m], knee angle phi [rad] and GRF moment arm d [m] of state ``y``."""
        l_leg = math.hypot(y[0], y[1])
        ratio = l_leg / (2.0 * self.l)
        if clip:  # keep asin and sqrt real near full extension; the event sees the true length
            ratio = min(ratio, RATIO_CLIP)
        return l_leg, 2.0 * math.asin(ratio), self.l * math.sqrt(1.0 - ratio * ratio)

    def tendon_strain(self, y: np.ndarray) -> float:
        """Tendon strain eps_SE [-] from hip position and fibre length."""
        l_mtc = self.l_mtc_ref - self.r * (self.leg(y)[1] - self.phi0)
        return (l_mtc - y[4] - self.l_t) / self.l_t

    def forces(self, y: np.ndarray) -> tuple[float, float, float]:
        """Tendon force F_SE [N], fibre velocity v_CE [m/s] and ground reaction force F_G [N]."""
        p = self.p
        c2, c3 = p["elastic.exponent"], p["elastic.modulus"]
        eps_se = self.tendon_strain(y)
        f_se = self.a_t * _elastic(eps_se / p["muscle.tendon_compliance"], c2, c3,
                                   p["elastic.tendon_critical_strain"])
        lam_lf = p["muscle.pe_slack_length"] * self.l_f
        f_pe = self.a_pe * _elastic((y[4] - lam_lf) / lam_lf, c2, c3,
                                    p["elastic.pe_critical_strain"])
        f_l = 1.0
        if p["muscle.force_length"]:
            l_opt = p["muscle.optimal_length_ratio"] * self.l_f
            x = abs((y[4] - l_opt) / (p["muscle.force_length_width"] * l_opt))
            f_l = max(math.exp(math.log(0.05) * x**3), 1e-300)  # avoid 0/0 far off the optimum
        u = _fibre_velocity((f_se - f_pe) / (self.f_max * f_l),
                            p["muscle.eccentric_enhancement"], p["muscle.hill_constant"])
        d = self.leg(y)[2]
        return f_se, u * self.v_max, self.r * f_se / d

    def rhs(self, _t: float, y: np.ndarray) -> list[float]:
        """Time derivative of (x, y, vx, vy, l_CE); the GRF acts along foot->hip (A6, A7)."""
        _, v_ce, f_g = self.forces(y)
        a = f_g / (self.m * math.hypot(y[0], y[1]))
        return [y[2], y[3], a * y[0], a * y[1] - self.g, v_ce]


def _event(fun, direction: float):
    """Mark ``fun`` as a terminal solve_ivp event with the given crossing direction."""
    fun.terminal, fun.direction = True, direction
    return fun


def reference_jump(overrides: dict | None = None, method: str = "LSODA", rtol: float = 1e-10,
                   atol: float = 1e-12, t_max: float = 0.5) -> dict:
    """Simulate one take-off from touch-down; keys of ``overrides`` are MODEL.md config keys.

    Returns status ('takeoff', 'no_takeoff', 'knee_floor', 'hip_ground'), ending ('tendon_slack',
    'knee_extension' or None), contact_time [s], distance and flight_distance [m] (NaN unless
    take-off), take-off hip state x_E, y_E [m], vx_E, vy_E [m/s], takeoff_angle_deg [deg],
    energy_ratio [-], energy_lost [J], and peaks over contact: peak_grf, peak_mtc_force [N],
    min_knee_angle_deg [deg], max_tendon_strain, max_fibre_strain [-] (fibre strain is
    (l_CE - l_f)/l_f).  Peaks are extremes of the dense output sampled every 0.01 ms and at the
    end point; peak_grf leaves out the end point (see below).
    """
    p = dict(DEFAULTS)
    for key, value in (overrides or {}).items():
        if key == "model":
            if value != "two_segment":
                raise ValueError("reference_jump implements only the two-segment model")
            continue
        if key not in DEFAULTS:
            raise KeyError(f"unknown config key {key!r}")
        p[key] = value
    mod = _Model(p)
    alpha0 = math.radians(p["touchdown.angle_of_attack"])
    l_leg0 = 2.0 * mod.l * math.sin(mod.phi0 / 2.0)
    # No force at touch-down: MTC at reference length, tendon slack length, fibres at l_f.
    y0 = [-l_leg0 * math.cos(alpha0), l_leg0 * math.sin(alpha0),
          p["touchdown.speed"], p["touchdown.vertical_speed"], mod.l_f]

    def energy(y) -> float:
        """Kinetic plus potential energy [J] of the hip state, ground level y = 0."""
        return float(0.5 * mod.m * (y[2] ** 2 + y[3] ** 2) + mod.m * mod.g * y[1])

    # eps_SE starts at exactly 0 and rises, so a downward crossing can only follow loading.
    events = [_event(lambda t, y: mod.tendon_strain(y), -1.0),
              _event(lambda t, y: math.hypot(y[0], y[1]) - 2.0 * mod.l, 1.0),
              _event(lambda t, y: mod.leg(y)[1] - math.radians(KNEE_FLOOR_DEG), -1.0),
              _event(lambda t, y: y[1], -1.0)]
    names = ["tendon_slack", "knee_extension", "knee_floor", "hip_ground"]
    sol = solve_ivp(mod.rhs, (0.0, t_max), y0, method=method, rtol=rtol, atol=atol,
                    events=events, dense_output=True)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    fired = [i for i, te in enumerate(sol.t_events) if te.size]
    t_end, y_end = sol.t[-1], sol.y[:, -1]
    if fired:
        i = min(fired, key=lambda k: sol.t_events[k][0])  # earliest, should two share a step
        t_end, y_end = sol.t_events[i][0], sol.y_events[i][0]
        name = names[i]
    else:
        name = "no_takeoff"
    ending = name if name in ("tendon_slack", "knee_extension") else None
    status = "takeoff" if ending else name

    # Peaks: dense output on a 0.01 ms grid stopping half a step short of t_end, plus t_end.
    # F_G = r F_SE/d diverges like (2l - l_leg)^(-1/2) at a knee_extension ending (F_SE is still
    # tens of N when d -> 0); that integrable endpoint singularity is kept out of peak_grf by
    # skipping t_end.  Even so, peak_grf of such endings depends on the grid when F_SE stays large.
    ts = np.append(np.arange(0.0, t_end - 0.5 * SAMPLE_DT, SAMPLE_DT), t_end)
    ys = sol.sol(ts)
    ys[:, 0], ys[:, -1] = y0, y_end  # exact end states rather than interpolated ones
    f_se, f_g, phi, eps = (np.empty(ts.size) for _ in range(4))
    for k in range(ts.size):
        f_se[k], _, f_g[k] = mod.forces(ys[:, k])
        phi[k], eps[k] = mod.leg(ys[:, k])[1], mod.tendon_strain(ys[:, k])

    x_e, y_e, vx_e, vy_e = (float(v) for v in y_end[:4])
    flight = vx_e / mod.g * (vy_e + math.sqrt(vy_e**2 + 2.0 * mod.g * max(y_e, 0.0)))
    e0, e_end = energy(y0), energy(y_end)
    return {
        "status": status, "ending": ending, "contact_time": float(t_end),
        "distance": x_e + flight if ending else math.nan,
        "flight_distance": flight if ending else math.nan,
        "x_E": x_e, "y_E": y_e, "vx_E": vx_e, "vy_E": vy_e,
        "takeoff_angle_deg": math.degrees(math.atan2(vy_e, vx_e)),
        "energy_ratio": e_end / e0, "energy_lost": e0 - e_end,
        "peak_grf": float(f_g[:-1].max(initial=0.0)), "peak_mtc_force": float(f_se.max()),
        "min_knee_angle_deg": math.degrees(float(phi.min())),
        "max_tendon_strain": float(eps.max()),
        "max_fibre_strain": float(((ys[4] - mod.l_f) / mod.l_f).max()),
    }
