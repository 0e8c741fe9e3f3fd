"""Take-off measures from the hip's state at take-off, shared by every model and layer (the first
four states of every model are the hip's x, y, vx, vy relative to the foot)."""

from __future__ import annotations

import math

import casadi as ca

from ..config import PARAM_KEYS


def takeoff_quantities(xe, p) -> dict:
    """Distance and take-off measures from the take-off state ``xe`` and parameters ``p``.

    Works on floats/NumPy and CasADi symbols. x_JD = x_E + (v_Ex/g)(v_Ey + sqrt(v_Ey^2 + 2 g y_E))
    [m]: the flight part (the paper's A10) plus x_E, the hip's lead over the foot at take-off.
    """
    g, m = p[PARAM_KEYS.index("body.gravity")], p[PARAM_KEYS.index("body.mass")]
    x_e, y_e, vx_e, vy_e = xe[0], xe[1], xe[2], xe[3]
    flight = vx_e / g * (vy_e + ca.sqrt(vy_e * vy_e + 2 * g * y_e))
    return {"distance": x_e + flight, "flight_distance": flight, "x_E": x_e, "takeoff_vx": vx_e,
            "takeoff_angle_deg": ca.atan2(vy_e, vx_e) * 180 / math.pi,
            "energy": 0.5 * m * (vx_e * vx_e + vy_e * vy_e) + m * g * y_e}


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
