"""Can the data be a take-off of this jumper? Checks of a measured take-off against physics, before
anything is fitted, that name the likely cause of data that cannot be one: a unit (a factor 1000),
swapped axes, a flipped sign.

With m the body mass, g gravity, v0 = (v0,x, v0,y) the touch-down velocity of the config, the contact
from where the resultant force first reaches the data's contact threshold to where it ends
(:meth:`~.data.Measured.contact_end`), T_c long, and the impulses I = integral of F dt over all
samples (the trapezoidal rule; the force is ~0 outside the contact):

- **vertical**: the mean vertical force over the contact, I_y / (m g T_c) = 1 + (v_y,TO - v0,y) / (g T_c),
  is ~2-5 body weights in a take-off (the leg carries the body and lifts it). Outside
  :data:`MEAN_VERTICAL` (0.5-20) the data cannot be a take-off (exit 2); the take-off's vertical speed
  v_y,TO = v0,y + I_y / m - g T_c outside :data:`TAKEOFF_VY` is only suspicious (a warning).
- **horizontal**: at touch-down the foot is ahead of the hip (alpha0 < 90 deg), and the ground pushes
  along the leg, backward: the force brakes until the hip passes over the foot, about
  l0 cos(alpha0) / v0,x later (l0 = 2 l sin(phi0 / 2), the leg's length at touch-down). A mean Fx
  over that early stretch that is forward by more than :data:`SIGNIFICANT` standard errors cannot
  be a long-jump take-off in the model's frame (x forward). A positive horizontal impulse over the
  whole contact (the jumper leaves faster than he arrived) is only suspicious.
- **positions** (x, y when present): the hip's distance from the foot during the contact, set
  against l0, must lie in :data:`LEG_RATIO` (it is ~0.8-1 in metres; 1000 in millimetres), and the hip
  is above the foot (y > 0.3 l0). A distance outside :data:`LEG_RATIO_USUAL` is only suspicious.

When a check fails, the same check is made on the data transformed as the usual mistakes would
undo (forces x 1000 or / 1000, Fx and Fy exchanged, a sign changed; positions / 1000 or / 100, x and y
exchanged, y's sign changed), and the first transformation that makes the data pass is named.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import Config
from .data import DataError, Measured, second_difference_noise

#: the mean vertical force over the contact [body weights] a take-off can have
MEAN_VERTICAL = (0.5, 20.0)
#: the take-off's vertical speed [m/s] beyond which the data are suspicious (a long jump leaves
#: upward, at 2-4 m/s)
TAKEOFF_VY = (0.0, 6.0)
#: a mean early force forward by more than this many standard errors is not braking
SIGNIFICANT = 4.0
#: the hip's median distance from the foot in the contact against the touch-down leg length l0
LEG_RATIO = (0.3, 3.0)
LEG_RATIO_USUAL = (0.6, 1.2)
#: the hip is at least this fraction of l0 above the foot (median over the contact)
MIN_HEIGHT = 0.3
#: fewest samples in the early stretch for the braking check
MIN_EARLY = 5

#: what undoes each usual mistake of the forces: (cause, transformation of (Fx, Fy))
FORCE_CAUSES = (
    ("the forces look like kN, not N (a factor 1000 too small)", lambda fx, fy: (1e3 * fx, 1e3 * fy)),
    ("the forces look a factor 1000 too large (mN, not N?)", lambda fx, fy: (1e-3 * fx, 1e-3 * fy)),
    ("Fx and Fy look swapped", lambda fx, fy: (fy, fx)),
    ("the sign of Fy looks flipped (up is positive)", lambda fx, fy: (fx, -fy)),
    ("the sign of Fx looks flipped (forward is positive; the force brakes first)", lambda fx, fy: (-fx, fy)),
    ("Fx and Fy look swapped, and a sign flipped", lambda fx, fy: (fy, -fx)),
    ("Fx and Fy look swapped, and a sign flipped", lambda fx, fy: (-fy, fx)),
    ("the signs of Fx and Fy look flipped", lambda fx, fy: (-fx, -fy)),
)
#: what undoes each usual mistake of the positions: (cause, transformation of (x, y))
POSITION_CAUSES = (
    ("the positions look like mm, not m (a factor 1000 too large)", lambda x, y: (1e-3 * x, 1e-3 * y)),
    ("the positions look like cm, not m (a factor 100 too large)", lambda x, y: (1e-2 * x, 1e-2 * y)),
    ("x and y look swapped", lambda x, y: (y, x)),
    ("the sign of y looks flipped (up is positive)", lambda x, y: (x, -y)),
    ("the positions look a factor 1000 too small (km, not m?)", lambda x, y: (1e3 * x, 1e3 * y)),
)


class _Jump:
    """What the checks need of the config and the data's contact."""

    def __init__(self, measured: Measured, cfg: Config):
        self.m, self.g = cfg.body.mass, cfg.body.gravity
        td = cfg.touchdown
        self.v0x, self.v0y = td.speed, td.vertical_speed
        self.l0 = 2.0 * cfg.body.segment_length * math.sin(math.radians(td.knee_angle) / 2.0)
        self.early = self.l0 * math.cos(math.radians(td.angle_of_attack)) / td.speed / 2.0
        self.t = measured.t
        r = measured.resultant
        self.end = measured.contact_end_index()
        peak = int(np.argmax(r))
        above = np.flatnonzero(r[:peak + 1] >= measured.threshold)
        self.start = int(above[0]) if len(above) else 0
        self.duration = max(float(self.t[self.end] - self.t[self.start]), float(np.min(np.diff(self.t))))

    def impulse(self, f: np.ndarray) -> float:
        """The integral of ``f`` over the samples [N s] (the trapezoidal rule)."""
        f = np.asarray(f, dtype=float)
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(self.t)))

    def mean_vertical(self, fy) -> float:
        """The mean vertical force over the contact [body weights]."""
        return self.impulse(fy) / (self.m * self.g * self.duration)

    def takeoff_vy(self, fy) -> float:
        return self.v0y + self.impulse(fy) / self.m - self.g * self.duration

    def braking(self, fx) -> tuple[float, float] | None:
        """The mean Fx [N] in the stretch after touch-down while the hip is behind the foot, and its
        standard error; None when the stretch has too few samples."""
        t = self.t
        window = (t >= t[self.start]) & (t <= t[self.start] + self.early)
        if window.sum() < MIN_EARLY:
            return None
        sigma = max(second_difference_noise(fx), 1e-12)
        return float(np.mean(fx[window])), sigma / math.sqrt(float(window.sum()))

    def contact(self, v: np.ndarray) -> np.ndarray:
        return v[self.start:self.end + 1]


def _force_problem(jump: _Jump, fx, fy) -> str | None:
    """What makes (Fx, Fy) impossible as a take-off (a phrase), or None."""
    lo, hi = MEAN_VERTICAL
    mean = jump.mean_vertical(fy)
    if not lo <= mean <= hi:
        return (f"the vertical impulse over the contact is a mean force of {mean:.3g} body weights (m g = "
                f"{jump.m * jump.g:.4g} N over {1e3 * jump.duration:.3g} ms); a take-off carries and lifts "
                f"the body, {lo:g}-{hi:g} is possible")
    early = jump.braking(fx)
    if early is not None and early[0] > SIGNIFICANT * early[1]:
        return (f"Fx is forward (mean {early[0]:.4g} N) in the first {1e3 * jump.early:.3g} ms of the "
                "contact, while the foot is ahead of the hip and the leg's push can only brake")
    return None


def _position_problem(jump: _Jump, x, y) -> str | None:
    """What makes (x, y) impossible as the hip's position relative to the foot (a phrase), or None."""
    ratio = float(np.median(np.hypot(jump.contact(x), jump.contact(y)))) / jump.l0
    lo, hi = LEG_RATIO
    if not (math.isfinite(ratio) and lo <= ratio <= hi):
        return (f"the hip's distance from the foot in the contact is {ratio:.3g} leg lengths (l0 = "
                f"{jump.l0:.3g} m at touch-down); {lo:g}-{hi:g} is possible")
    height = float(np.median(jump.contact(y))) / jump.l0
    if height < MIN_HEIGHT:
        return (f"the hip is {height:.3g} leg lengths above the foot in the contact (median y); it must be "
                f"above it (at least {MIN_HEIGHT:g} l0)")
    return None


def _cause(problem, causes, a, b) -> str:
    """The first usual mistake whose undoing makes the data pass ``problem``."""
    for cause, undo in causes:
        if problem(*undo(a, b)) is None:
            return cause
    return "no usual mistake (unit, swapped axes, flipped sign) explains it"


def check_takeoff(measured: Measured, cfg: Config, names=("Fx", "Fy")) -> list[str]:
    """Check ``measured`` against physics (module docstring): a :class:`~.data.DataError` (one line
    naming the file, what is impossible and the likely cause) when the data cannot be a take-off of
    the jumper of ``cfg``, otherwise the warnings (one line each) of what is only suspicious. The
    positions are refused only when they enter the fit (``names``); otherwise they are warned about."""
    where = measured.path or "measured data"
    jump = _Jump(measured, cfg)
    fx, fy = measured.channels["Fx"], measured.channels["Fy"]
    problem = _force_problem(jump, fx, fy)
    if problem:
        cause = _cause(lambda a, b: _force_problem(jump, a, b), FORCE_CAUSES, fx, fy)
        raise DataError(f"{where}: columns Fx, Fy: {problem}: {cause}; expected the ground reaction force "
                        "on the jumper in N, x forward, y up")
    notes = []
    vy = jump.takeoff_vy(fy)
    if not TAKEOFF_VY[0] <= vy <= TAKEOFF_VY[1]:
        notes.append(f"{where}: columns Fx, Fy: the vertical impulse gives a take-off vertical speed of "
                     f"{vy:.3g} m/s (from v0,y = {jump.v0y:g} m/s); a long jump leaves upward at "
                     f"{TAKEOFF_VY[0]:g}-{TAKEOFF_VY[1]:g} m/s: is the body mass or the unit right?")
    dvx = jump.impulse(fx) / jump.m
    if dvx > 0:
        notes.append(f"{where}: column Fx: the horizontal impulse is forward (+{dvx:.3g} m/s); a long-jump "
                     "take-off brakes (the horizontal impulse is backward): is the sign of Fx flipped?")
    if "x" in measured.channels and "y" in measured.channels:
        x, y = measured.channels["x"], measured.channels["y"]
        problem = _position_problem(jump, x, y)
        if problem:
            line = (f"{where}: columns x, y: {problem}: "
                    f"{_cause(lambda a, b: _position_problem(jump, a, b), POSITION_CAUSES, x, y)}; expected "
                    "the hip relative to the foot in m, x forward, y up")
            if {"x", "y"} & set(names):
                raise DataError(line)
            notes.append(line + " (x, y do not enter this fit)")
        else:
            ratio = float(np.median(np.hypot(jump.contact(x), jump.contact(y)))) / jump.l0
            if not LEG_RATIO_USUAL[0] <= ratio <= LEG_RATIO_USUAL[1]:
                notes.append(f"{where}: columns x, y: the hip's distance from the foot in the contact is "
                             f"{ratio:.3g} leg lengths (l0 = {jump.l0:.3g} m): unusual for a leg of two "
                             f"{cfg.body.segment_length:g} m segments")
    return notes


__all__ = ["check_takeoff"]
