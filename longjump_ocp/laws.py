"""Constitutive laws of the muscle-tendon complex, each in an exact and a smoothed form.

Every law is written as a sum of *clamped branches*, e.g. the elastic law (A4)

    sigma(eps) = c1 clamp(eps, 0, eps_C)^c2 + c3 max(eps - eps_C, 0),

which equals the paper's piecewise definition exactly (the constants c1, c4 make value and slope
continuous at eps_C). The smoothed form replaces ``max(x, 0)`` by the C-infinity function
``smooth_pos(x, w) = (x + sqrt(x^2 + w^2)) / 2`` of width ``w``. Because each branch is evaluated
only on its own side of the kink (the smooth clamp never crosses it), no pole of a branch is ever
reached, the result is C-infinity for any ``w > 0``, and it stays monotone wherever the exact law
is. The deviation from the exact law is largest at the kinks and vanishes as ``w -> 0``: O(w^c2) at
the slack kink of the elastic law, O(w^2) at eps_C (the slopes already match there), and 12.5 w
(in F_max, for the defaults) at v_CE = 0, where the two force-velocity branches have different
slopes. With the default widths (1e-4) that is at most ~525 Pa of tendon stress (2e-5 of the stress at
eps_C) and 1.25e-3 F_max.

All functions accept CasADi SX/MX expressions and plain floats (CasADi's math functions accept both).
"""

from __future__ import annotations

import math

import casadi as ca

_TINY = 1e-200


def smooth_pos(x, w):
    """C-infinity approximation of max(x, 0), width ``w`` (same unit as ``x``); always > 0.

    (x + r)/2 with r = sqrt(x^2 + w^2) equals w^2 / (2 (r - x)); the second form is used for x < 0,
    where the first cancels to 0 in floating point once |x| >> w. Both branches are the same
    function, so the switch is smooth.
    """
    r = ca.sqrt(x * x + w * w)
    # the floor only acts in the branch not taken (x >> w, where r - x rounds to 0)
    return ca.if_else(x >= 0, 0.5 * (x + r), 0.5 * w * w / ca.fmax(r - x, _TINY))


def _pos(x, w):
    """max(x, 0), exact when ``w`` is None, smoothed with width ``w`` otherwise."""
    return ca.fmax(x, 0) if w is None else smooth_pos(x, w)


def elastic_constants(c2, c3, eps_c):
    """c1 [Pa] and c4 [Pa] of A4 from continuity of value and slope at eps_C."""
    c1 = c3 / (c2 * eps_c ** (c2 - 1))
    c4 = -c3 * eps_c * (c2 - 1) / c2
    return c1, c4


def elastic_stress(eps, c2, c3, eps_c, w=None):
    """Stress sigma [Pa] of an elastic element (A4) at strain ``eps`` [-].

    sigma = 0 for eps <= 0 (slack), c1 eps^c2 for 0 < eps < eps_C, c3 eps + c4 for eps >= eps_C.
    ``w`` is the smoothing width in strain (None: exact).
    """
    c1, _ = elastic_constants(c2, c3, eps_c)
    # clamp(eps, 0, eps_C) = max(eps, 0) - max(eps - eps_C, 0): strictly inside (0, eps_C) when
    # smoothed, so the power never sees a negative base.
    beyond = _pos(eps - eps_c, w)
    toe = _pos(eps, w) - beyond
    if w is None:
        # Slack (toe = 0): x^c2 has an infinite second derivative and a NaN derivative with respect
        # to a symbolic c2 (log(0) * 0) at x = 0. The floor keeps every derivative finite and the
        # switch makes the value exactly 0.
        return ca.if_else(toe > 0, c1 * ca.fmax(toe, _TINY) ** c2, 0) + c3 * beyond
    return c1 * toe ** c2 + c3 * beyond


def elastic_stress_piecewise(eps, c2, c3, eps_c):
    """A4 written literally as the paper's three cases, for tests (floats only)."""
    c1, c4 = elastic_constants(c2, c3, eps_c)
    if eps <= 0:
        return 0.0
    if eps < eps_c:
        return c1 * eps ** c2
    return c3 * eps + c4


def elastic_energy_density(eps, c2, c3, eps_c):
    """Energy per unit volume [J/m^3] stored by an elastic element (A4) at strain ``eps`` [-]:
    the integral of :func:`elastic_stress` (exact law) from 0 to ``eps``.

    c1 toe^(c2+1)/(c2+1) over the toe, then c3 (eps_C b + b^2/2) + c4 b for the part b beyond eps_C.
    """
    c1, c4 = elastic_constants(c2, c3, eps_c)
    beyond = ca.fmax(eps - eps_c, 0)
    toe = ca.fmax(eps, 0) - beyond
    toe_part = ca.if_else(toe > 0, c1 * ca.fmax(toe, 1e-200) ** (c2 + 1) / (c2 + 1), 0)
    return toe_part + c3 * (eps_c * beyond + 0.5 * beyond * beyond) + c4 * beyond


def force_velocity(u, G, N, w=None):
    """F_CE / F_max at fibre lengthening velocity ``u = v_CE / v_max`` [-] (A1, A2).

    Shortening (u <= 0): (1 + u) / (1 - G u). Lengthening (u >= 0):
    N + (N - 1)(u - 1) / (7.56 G u + 1), which tends to N + (N - 1)/(7.56 G) as u -> inf.
    ``w`` is the smoothing width in units of v_max (None: exact).
    """
    u_short = -_pos(-u, w)  # <= 0: the concentric branch's pole at u = 1/G is never reached
    u_long = _pos(u, w)  # >= 0: the eccentric branch's pole at u = -1/(7.56 G) is never reached
    concentric = (1 + u_short) / (1 - G * u_short)
    eccentric = N + (N - 1) * (u_long - 1) / (7.56 * G * u_long + 1)
    return concentric + eccentric - 1  # each branch is 1 at u = 0


def eccentric_ceiling(G, N):
    """The supremum of F_CE / F_max over all lengthening velocities (A2 as u -> inf):
    N + (N - 1) / (7.56 G) [-]."""
    return N + (N - 1) / (7.56 * G)


def force_velocity_piecewise(u, G, N):
    """A1/A2 literally, for tests (floats only)."""
    if u <= 0:
        return (1 + u) / (1 - G * u)
    return N + (N - 1) * (u - 1) / (7.56 * G * u + 1)


def force_velocity_inverse(f, G, N):
    """u = v_CE / v_max at which the exact law gives F_CE / F_max = ``f`` [-].

    Both branches are Moebius maps and invert in closed form: u = (f - 1)/(1 + G f) for
    -1/G < f <= 1, u = (f - 1)/((N - 1) + (N - f) 7.56 G) for 1 <= f < N + (N - 1)/(7.56 G).
    Used to parametrise the fibre velocity by the force it produces, where the force is bounded.
    """
    concentric = (f - 1) / (1 + G * f)
    eccentric = (f - 1) / ((N - 1) + (N - f) * 7.56 * G)
    return ca.if_else(f <= 1, concentric, eccentric)


def force_velocity_inverse_smooth(f, G, N, w):
    """C-infinity counterpart of :func:`force_velocity_inverse`: the two Moebius inverses, each
    evaluated on its own side of f = 1 through the smooth clamp of width ``w`` (in F_max), summed.

    Increasing in f; the concentric branch tends to -infinity as f -> -1/G and the eccentric one to
    +infinity as f -> N + (N - 1)/(7.56 G). Used where the fibre force, not its velocity, is the
    unknown (collocation): f is bounded and well conditioned where v_CE is not (near the eccentric
    plateau dF/dv -> 0).
    """
    f_short = 1 - smooth_pos(1 - f, w)
    f_long = 1 + smooth_pos(f - 1, w)
    concentric = (f_short - 1) / (1 + G * f_short)
    eccentric = (f_long - 1) / ((N - 1) + (N - f_long) * 7.56 * G)
    return concentric + eccentric


def concentric_limit(G):
    """Least F_CE / F_max the concentric branch approaches as v_CE -> -infinity [-]: -1/G."""
    return -1 / G


def eccentric_limit(G, N):
    """Largest F_CE / F_max the eccentric branch approaches as v_CE -> infinity [-]."""
    return N + (N - 1) / (7.56 * G)


LN_005 = math.log(0.05)


def force_length(l_ce, l_opt, width, w=None):
    """Force-length factor f_L = exp(ln(0.05) |(l_CE - l_opt) / (width l_opt)|^3) [-].

    ``width`` is the law's width w (in units of l_opt); ``w`` is the smoothing width of |x| in the
    normalised length x = (l_CE - l_opt)/(width l_opt) (None: exact; |x|^3 is already C2, the
    smoothed form is C-infinity; the model passes ``smoothing.strain_width``).
    """
    x = (l_ce - l_opt) / (width * l_opt)
    a3 = ca.fabs(x) ** 3 if w is None else (x * x + w * w) ** 1.5 - w ** 3
    return ca.exp(LN_005 * a3)


def force_length_factor(l_ce, l_opt, width):
    """The exact :func:`force_length` of numeric fibre lengths ``l_ce`` (an array) [-], as an array."""
    import numpy as np

    l_ce = np.asarray(l_ce, dtype=float)
    return np.asarray(force_length(ca.DM(l_ce.ravel()), l_opt, width)).reshape(l_ce.shape)
