"""One vocabulary for how a jump ends or fails, shared by every layer (IDAS, the batch kernel,
studies, the command line and the saved results).

:class:`Status` is a ``str``-valued Enum: a member compares equal to its name (``Status.TENDON_SLACK
== "tendon_slack"``), so saved files, JSON and string comparisons keep working, and JSON writes
the plain name. Each member carries

- ``reason``: the readable reason text, with ``{placeholders}`` filled where the numbers are known
  (:meth:`Status.explain`);
- ``takeoff``: whether the jump left the ground (an *ending* of a take-off, reported by
  ``simulate`` as ``status = "takeoff"`` with ``ending`` = the member);
- ``code``: the integer the batch kernel stores (the member's position in the enum: the one table;
  :func:`from_code` maps back). The codes of the members that existed before ``spring_release``
  and ``takeoff`` are unchanged, so saved studies keep their meaning.
"""

from __future__ import annotations

from enum import Enum


class Status(str, Enum):
    """How a jump ended (or why there is no answer). See the module docstring."""

    def __new__(cls, value: str, reason: str, takeoff: bool):
        obj = str.__new__(cls, value)
        obj._value_ = value
        obj.reason = reason
        obj.takeoff = takeoff
        obj.code = len(cls.__members__)
        return obj

    def __str__(self) -> str:  # the plain name in f-strings and prints
        return self.value

    def explain(self, **numbers) -> str:
        """The reason text with its placeholders filled from ``numbers`` (all must be given)."""
        return self.reason.format(**numbers)

    # ---- in this order: the position is the batch kernel's integer code
    IN_CONTACT = ("in_contact", "still in contact (a batch jump that has not ended yet)", False)
    TENDON_SLACK = ("tendon_slack", "take-off: the tendon returned to its slack length (F_G = 0)", True)
    KNEE_EXTENSION = ("knee_extension", "take-off: the knee reached full extension (180 deg) before the "
                      "tendon unloaded", True)
    HIP_ON_GROUND = ("hip_on_ground", "no take-off: the hip reached the ground", False)
    KNEE_COLLAPSE = ("knee_collapse", "no take-off: the knee angle fell below simulation.min_knee_angle = "
                     "{floor:g} deg", False)
    NUMERICAL_FAILURE = ("numerical_failure", "numerical failure: the batch kernel's state became "
                         "non-finite", False)
    NO_TAKEOFF = ("no_takeoff", "no take-off within simulation.t_max = {t_max:g} s", False)
    NOT_LONG_JUMP = ("not_long_jump", "not a long jump: the jumper leaves the ground backward or lands "
                     "behind the take-off foot", False)
    ECCENTRIC_LIMIT = ("eccentric_limit", "no take-off: at t = {t:.3f} ms the tendon force reached the "
                       "fibres' eccentric limit F_max (N + (N - 1)/(7.56 G)) (v_CE = {u:.3g} v_max): "
                       "beyond it the force-velocity law has no solution", False)
    INTEGRATOR_FAILURE = ("integrator_failure", "the integrator (IDAS) failed: {message}", False)
    UNRESOLVED = ("unresolved", "unresolved: the error checks failed at every step size and IDAS "
                  "failed", False)
    SPRING_RELEASE = ("spring_release", "take-off: the leg spring regained its rest length (F_G = 0)",
                      True)
    TAKEOFF = ("takeoff", "take-off", True)
    KNEE_ON_FORCE_LINE = ("knee_on_force_line", "no take-off: the knee reached the line of the ground force "
                          "(ball to hip), where the knee extensor no longer holds it: the three-segment leg "
                          "buckles into knee over-extension", False)
    ANKLE_COLLAPSE = ("ankle_collapse", "no take-off: the ankle angle fell below 30 deg (the foot folded "
                      "onto the shank)", False)
    ANKLE_EXTENSION = ("ankle_extension", "no take-off: the ankle reached full extension (foot in line with "
                       "the shank, 180 deg) while the leg was loaded", False)


#: The status of a jump that leaves the ground but is not a long jump (every layer uses it).
NOT_LONG_JUMP = Status.NOT_LONG_JUMP
#: The batch kernel's integer codes: code -> Status (derived from the enum's order).
STATUS = {s.code: s for s in Status}
#: Status name -> code.
CODE = {s.value: s.code for s in Status}
#: Codes of the take-off endings (the batch kernel's ``status`` of a jump with a distance).
TAKEOFF_CODES = tuple(s.code for s in Status if s.takeoff and s is not Status.TAKEOFF)


def from_code(code: int) -> Status:
    """The :class:`Status` of batch code ``code``; ValueError naming the allowed codes otherwise."""
    try:
        return STATUS[int(code)]
    except KeyError:
        raise ValueError(f"status code {code!r}: must be one of {sorted(STATUS)}") from None


#: Why a jump ended, by status name (the reason texts of :class:`Status`; kept for importers).
REASONS = {s.value: s.reason for s in Status}
