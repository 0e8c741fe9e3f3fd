"""A lab's take-off files, read into the model's frame: force platforms in C3D (Vicon, Qualisys,
Kistler and AMTI plates, through ezc3d) and ground reactions in OpenSim ``.mot``/``.sto`` files.

What each reader assumes, and what it finds itself:

- **C3D** (:func:`read_c3d`): the platforms of ``FORCE_PLATFORM`` (types 1-4 and the others ezc3d
  knows), their analog channels scaled, offset and calibrated, their forces and centres of pressure
  rotated and moved into the lab frame by ezc3d from each plate's ``CORNERS`` and ``ORIGIN``; the
  units from the file (``ANALOG:UNITS`` of the force channels: N or kN; ``POINT:UNITS``: mm, cm or
  m). The lab's vertical is its +z axis (the C3D convention), and a plate's force is the ground's
  reaction on the jumper (what Vicon and Qualisys export: upward while the foot loads the plate);
  the force unit is that of the plate's force channels in ``ANALOG:UNITS``;
  a file whose vertical force is negative during the contact holds the force on the plate and is
  read with ``force="on_plate"``.
- **OpenSim** (:func:`read_grf_storage`): the force sets ``<name>_vx, _vy, _vz, _px, _py, _pz`` of the
  file (N and m: OpenSim's units), the vertical its +y axis (OpenSim's ground frame), the force on
  the body.

Then, for either: the **take-off step** is the last contact of any plate (force set) in the file:
the last run of samples whose vertical force exceeds ``threshold`` [N] (:data:`THRESHOLD`) for at
least :data:`MIN_CONTACT` (shorter runs are the plate's noise; the contact must end inside the
data); its **touch-down instant**, the model's t = 0, is where the rise of the vertical force
between the last sample below the threshold and the first above it, extended back, reaches zero
(the threshold crossing itself would lag the onset by the threshold over the rate of rise). On
measured data the onset is uncertain by a fraction of a sample: fit it too
(``fit.time_offset: {min, max}``, a few ms). The **running
direction** is the horizontal direction of the centre of mass's velocity at touch-down when the
file has a centre-of-mass trajectory (a C3D point labelled one of :data:`COM_LABELS`), else that
of the braking impulse reversed (a long-jump take-off brakes far more than it pushes forward, so
its net horizontal impulse points backwards), or the one given (``forward="+x"``, ``"-y"``, ...).
The model's Fx is the horizontal force along it, Fy the vertical force; the sideways force is left
out (the model is planar). The contact point of the model's foot is the centre of pressure
averaged over the contact, weighted by the vertical force, and a centre-of-mass trajectory gives
the ``x``, ``y`` channels relative to it and the touch-down state (:func:`touchdown_state`).

Every problem is one :class:`~longjump_ocp.fit.data.DataError` line naming the file and what is
expected; nothing here guesses a convention silently: each reading is written into the
:class:`~longjump_ocp.fit.data.Measured`'s comments.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import arguments as check_
from ..arguments import checked
from ..config import Bounds
from ..opensim_files import StorageError, force_sets, parse_storage
from .data import DataError, Measured, _where, read_bytes, read_measured

#: [N] a plate is loaded where its vertical force exceeds this (plates and labs use 10-50 N).
THRESHOLD = 20.0
#: The labels of a C3D point that is the centre of mass (Vicon Plug-in Gait, Visual3D, Qualisys).
COM_LABELS = ("CentreOfMass", "CenterOfMass", "COM", "CoM", "com", "CentreOfMassFloor")
#: Force units of a C3D's force channels, to N; length units of its points, to m.
FORCE_UNITS = {"N": 1.0, "kN": 1e3, "daN": 10.0}
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
#: [s] a run above the threshold shorter than this is noise, not a foot's contact (a take-off
#: lasts ~0.1-0.2 s; a plate's noise can cross the threshold for a few samples).
MIN_CONTACT = 0.03
#: Samples kept after the contact's end (the fit needs the unloaded samples after take-off).
AFTER_SAMPLES = 20
#: The net horizontal impulse must be at least this fraction of the vertical one for the running
#: direction to be read from it (a long-jump take-off: ~0.1-0.3).
MIN_BRAKING = 0.02
#: Directions a running direction may be given as.
DIRECTIONS = ("auto", "+x", "-x", "+y", "-y", "+z", "-z")
FORCES = ("on_jumper", "on_plate")


@dataclass(frozen=True)
class Plates:
    """Force platforms in one lab frame: ``t`` [s] (n,), per plate its ``label``, force ``F`` [N]
    (3, n) and centre of pressure ``cop`` [m] (3, n) in the lab frame, and the lab's ``vertical``
    axis (0, 1, 2) and the two horizontal ones; ``com``: a centre-of-mass trajectory [m] (3, n) at
    the same times, or None."""

    t: np.ndarray
    labels: tuple[str, ...]
    F: tuple[np.ndarray, ...]
    cop: tuple[np.ndarray, ...]
    vertical: int
    com: np.ndarray | None = None
    notes: tuple[str, ...] = ()


def _axis(direction: str, vertical: int, where: str) -> np.ndarray:
    """The unit vector of a given running direction ("+x", "-y", ...): horizontal in the lab."""
    axis = "xyz".index(direction[1])
    if axis == vertical:
        raise DataError(f"{where}: forward = {direction!r} is the lab's vertical axis; the running "
                        f"direction is horizontal (one of "
                        f"{', '.join(d for d in DIRECTIONS[1:] if 'xyz'.index(d[1]) != vertical)})")
    e = np.zeros(3)
    e[axis] = 1.0 if direction[0] == "+" else -1.0
    return e


def _contacts(fv: np.ndarray, threshold: float) -> list[tuple[int, int]]:
    """The runs [start, end) of samples with the vertical force above ``threshold``."""
    above = np.concatenate([[False], fv > threshold, [False]])
    edges = np.flatnonzero(np.diff(above.astype(np.int8)))
    return list(zip(edges[::2], edges[1::2], strict=True))


def _lasts(t: np.ndarray, start: int, end: int) -> bool:
    """Whether the run of samples [start, end) lasts at least :data:`MIN_CONTACT`."""
    return float(t[min(end, len(t) - 1)] - t[start]) >= MIN_CONTACT


def to_measured(plates: Plates, where: str, *, forward: str = "auto", threshold: float = THRESHOLD,
                force: str = "on_jumper") -> Measured:
    """The take-off of ``plates`` in the model's frame (see the module docstring): t from touch-down,
    Fx along the running direction, Fy up, and x, y of the centre of mass if the file has one."""
    if forward not in DIRECTIONS:
        raise DataError(f"{where}: forward = {forward!r}: one of {', '.join(DIRECTIONS)}")
    if force not in FORCES:
        raise DataError(f"{where}: force = {force!r}: one of {', '.join(FORCES)}")
    if not (isinstance(threshold, int | float) and math.isfinite(threshold) and threshold > 0):
        raise DataError(f"{where}: threshold = {threshold!r}: must be a force > 0 [N]")
    sign = 1.0 if force == "on_jumper" else -1.0
    t, v = plates.t, plates.vertical
    steps = [(a, b, i) for i, F in enumerate(plates.F) for a, b in _contacts(sign * F[v], threshold)
             if _lasts(t, a, b)]  # (start, end, plate)
    if not steps:
        upside = any(_lasts(t, a, b) for F in plates.F for a, b in _contacts(-sign * F[v], threshold))
        if upside:
            other = "on_plate" if force == "on_jumper" else "on_jumper"
            held = "on the plate" if force == "on_jumper" else "on the jumper"
            raise DataError(f"{where}: the vertical force is below -{threshold:g} N during the contact: the "
                            f"file holds the force {held}; read it with force: {other} (the fit section's "
                            f"lab.force)")
        raise DataError(f"{where}: no plate's vertical force exceeds {threshold:g} N; expected a take-off "
                        f"on a force plate (or a lower lab.threshold)")
    start, end, i = max(steps, key=lambda s: (s[0], s[1]))
    label = plates.labels[i]
    if start == 0:
        raise DataError(f"{where}: plate {label}: the data begin during the contact (the vertical force "
                        f"exceeds {threshold:g} N at the first sample); the touch-down is not recorded")
    if end >= len(t):
        raise DataError(f"{where}: plate {label}: the data end during the contact (the vertical force "
                        f"still exceeds {threshold:g} N at the last sample, t = {t[-1]:g} s); expected "
                        f"samples until after take-off")
    F = sign * plates.F[i]
    # the touch-down: where the force's rise between the last sample below the threshold and the
    # first above it, extended back, reaches zero (the threshold itself would lag the onset by
    # threshold / rate of rise)
    fv0, fv1 = F[v, start - 1], F[v, start]
    t_td = float(t[start - 1] - fv0 / (fv1 - fv0) * (t[start] - t[start - 1]))
    contact = slice(start, end)
    weights = np.clip(F[v, contact], 0.0, None)
    foot = (plates.cop[i][:, contact] * weights).sum(axis=1) / weights.sum()
    horizontal = [a for a in range(3) if a != v]
    how = f"given (forward: {forward})"
    if forward != "auto":
        e = _axis(forward, v, where)
    elif plates.com is not None:
        # the centre of mass's horizontal velocity at touch-down (a central difference around it)
        k = int(np.clip(np.searchsorted(t, t_td), 1, len(t) - 2))
        vel = (plates.com[:, k + 1] - plates.com[:, k - 1]) / (t[k + 1] - t[k - 1])
        e = np.zeros(3)
        e[horizontal] = vel[horizontal]
        if not np.linalg.norm(e) > 0:
            raise DataError(f"{where}: the centre of mass does not move horizontally at touch-down; give "
                            f"the running direction (lab.forward)")
        e /= np.linalg.norm(e)
        how = "the centre of mass's velocity at touch-down"
    else:
        Fc, tc = F[:, contact], t[contact]
        impulse = np.sum(0.5 * (Fc[:, 1:] + Fc[:, :-1]) * np.diff(tc), axis=1)  # (trapezoidal) [N s]
        braking = np.zeros(3)
        braking[horizontal] = impulse[horizontal]
        size = float(np.linalg.norm(braking))
        if not size >= MIN_BRAKING * abs(float(impulse[v])):
            raise DataError(f"{where}: plate {label}: the net horizontal impulse ({size:.3g} N s) is too "
                            f"small against the vertical one ({impulse[v]:.3g} N s) to tell the running "
                            f"direction from the braking; give it (lab.forward: one of "
                            f"{', '.join(DIRECTIONS[1:])})")
        e = -braking / size
        how = "the braking impulse, reversed"
    keep = slice(start, min(len(t), end + AFTER_SAMPLES))
    channels = {"Fx": e @ F[:, keep], "Fy": F[v, keep]}
    state = None
    if plates.com is not None:
        rel = plates.com[:, keep] - foot[:, None]
        channels["x"], channels["y"] = e @ rel, rel[v]
        state = _flight_state(t, plates.com - foot[:, None], e, v, t_td, start)
    direction = ", ".join(f"{'xyz'[a]} {e[a]:+.3f}" for a in horizontal)
    comments = (*plates.notes,
                f"take-off step: plate {label} ({len(plates.F)} in the file), the last contact above "
                f"{threshold:g} N; touch-down at t = {t_td:.6g} s in the file's time (the model's t = 0: "
                f"the force's rise extended back to zero)",
                f"running direction ({direction}) from {how}; the force is the ground's reaction on the "
                f"jumper{' (the file holds the force on the plate, negated)' if force == 'on_plate' else ''}",
                f"the foot's contact point: the centre of pressure averaged over the contact, "
                f"({', '.join(f'{x:.4g}' for x in foot)}) m in the lab")
    if state is not None:
        comments = (*comments, "touch-down state of the centre of mass's flight: " +
                    ", ".join(f"{k.partition('.')[2]} {x:.6g}" for k, x in state.items()))
    return Measured(path=where, t=t[keep] - t_td, channels=channels, comments=comments, touchdown=state)


#: [s] the flight before touch-down that gives the touch-down velocity (a parabola fitted to it).
FLIGHT = 0.04


def _flight_state(t: np.ndarray, com: np.ndarray, e: np.ndarray, v: int, t_td: float,
                  start: int) -> dict | None:
    """The touch-down state from the centre of mass ``com`` (relative to the foot, lab frame) in the
    :data:`FLIGHT` before touch-down: a parabola fitted to each component (ballistic flight: no
    force but gravity), its velocity and position at ``t_td``; None with too short a flight."""
    before = (t >= t_td - FLIGHT) & (np.arange(len(t)) < start)
    if before.sum() < 5:
        return None
    tau = t[before] - t_td
    fwd = np.polyfit(tau, e @ com[:, before], 2)
    up = np.polyfit(tau, com[v, before], 2)
    x0, y0 = float(fwd[2]), float(up[2])
    return {"touchdown.speed": float(fwd[1]), "touchdown.vertical_speed": float(up[1]),
            "touchdown.angle_of_attack": math.degrees(math.atan2(y0, -x0))}


# --------------------------------------------------------------------------- C3D


def _c3d_text(param, default=""):
    value = param.get("value", default) if isinstance(param, dict) else default
    if isinstance(value, list | tuple):
        return [str(v).strip() for v in value]
    return value


def _resampled(t: np.ndarray, tp: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A point's coordinate at the analog times ``t``: the cubic spline through its frames ``tp``
    (a centre of mass moves smoothly; linear pieces would turn its velocity into steps), and past
    its last frame (the analog samples of that frame) along the spline's last slope."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(tp, values)
    out = spline(np.clip(t, tp[0], tp[-1]))
    late = t > tp[-1]
    out[late] = values[-1] + float(spline(tp[-1], 1)) * (t[late] - tp[-1])
    return out


def read_c3d_plates(path: str | Path) -> Plates:
    """The force platforms (and a centre-of-mass point, if any) of a C3D file, in the lab frame, in
    N and m, at the analog rate (see the module docstring)."""
    where = _where(str(path))
    raw = read_bytes(path)  # a regular file, bounded (what ezc3d then parses is this copy)
    try:
        import ezc3d
    except ImportError:  # pragma: no cover - a dependency of the package
        raise DataError(f"{where}: reading C3D files needs ezc3d (pip install ezc3d)") from None
    fd, tmp = tempfile.mkstemp(suffix=".c3d")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        try:
            c3d = ezc3d.c3d(tmp, extract_forceplat_data=True)
        except Exception as exc:  # noqa: BLE001 - ezc3d raises RuntimeError, ValueError, IOError alike
            text = " ".join(str(exc).split())[:120]
            raise DataError(f"{where}: not a C3D file ezc3d can read with its force platforms "
                            f"({text})") from None
    finally:
        Path(tmp).unlink(missing_ok=True)
    params = c3d["parameters"]
    platforms = c3d["data"]["platform"]
    if not platforms:
        raise DataError(f"{where}: no force platforms (FORCE_PLATFORM:USED = 0); expected the take-off "
                        f"plate's channels")
    rate = float(np.ravel(params["ANALOG"]["RATE"]["value"])[0])
    n = platforms[0]["force"].shape[1]
    t = np.arange(n) / rate
    labels, forces, cops, notes = [], [], [], []
    names = _c3d_text(params.get("FORCE_PLATFORM", {}).get("LABELS", {}))
    analog_units = _c3d_text(params["ANALOG"].get("UNITS", {}), [])
    channel = params.get("FORCE_PLATFORM", {}).get("CHANNEL", {}).get("value")
    for i, p in enumerate(platforms):
        fu, lu = str(p["unit_force"]).strip(), str(p["unit_position"]).strip()
        # the unit of the force channels as the file writes it (ANALOG:UNITS; ezc3d reports N)
        if channel is not None and isinstance(analog_units, list):
            rows = np.asarray(channel).reshape(-1, len(platforms), order="F")[:3, i] - 1
            given = {analog_units[k] for k in rows if 0 <= k < len(analog_units) and analog_units[k]}
            if len(given) > 1:
                raise DataError(f"{where}: plate {i + 1}: its force channels have the units "
                                f"{', '.join(sorted(given))}; one unit is expected")
            fu = given.pop() if given else fu
        if fu not in FORCE_UNITS:
            raise DataError(f"{where}: plate {i + 1}: force unit {fu!r}; one of {', '.join(FORCE_UNITS)} "
                            f"is read")
        if lu not in LENGTH_UNITS:
            raise DataError(f"{where}: plate {i + 1}: length unit {lu!r}; one of {', '.join(LENGTH_UNITS)} "
                            f"is read")
        F = np.asarray(p["force"], dtype=float) * FORCE_UNITS[fu]
        cop = np.asarray(p["center_of_pressure"], dtype=float) * LENGTH_UNITS[lu]
        if not (np.all(np.isfinite(F))):
            raise DataError(f"{where}: plate {i + 1}: forces that are not finite numbers")
        labels.append(names[i] if i < len(names) and names[i] else str(i + 1))
        forces.append(F)
        cops.append(np.nan_to_num(cop))  # (no centre of pressure while unloaded)
        notes.append(f"plate {labels[-1]}: forces in {fu}, positions in {lu} (from the file)")
    com = None
    point_labels = _c3d_text(params.get("POINT", {}).get("LABELS", {}), [])
    found = [lab for lab in COM_LABELS if lab in point_labels]
    if found:
        units = _c3d_text(params["POINT"].get("UNITS", {}), ["mm"])
        unit = (units[0] if isinstance(units, list) and units else str(units or "mm")).strip()
        scale = LENGTH_UNITS.get(unit)
        if scale is None:
            raise DataError(f"{where}: POINT:UNITS = {unit!r}; one of {', '.join(LENGTH_UNITS)} is read")
        xyz = np.asarray(c3d["data"]["points"][:3, point_labels.index(found[0]), :], dtype=float) * scale
        point_rate = float(np.ravel(params["POINT"]["RATE"]["value"])[0])
        tp = np.arange(xyz.shape[1]) / point_rate
        ok = np.all(np.isfinite(xyz), axis=0)
        if ok.sum() >= 4:
            com = np.vstack([_resampled(t, tp[ok], xyz[a, ok]) for a in range(3)])
            notes.append(f"centre of mass: point {found[0]} (at {point_rate:g} Hz, a cubic spline at the "
                         f"analog rate {rate:g} Hz)")
    return Plates(t=t, labels=tuple(labels), F=tuple(forces), cop=tuple(cops), vertical=2, com=com,
                  notes=(f"read from C3D by ezc3d: {len(platforms)} plate(s) at {rate:g} Hz, lab z up",
                         *notes))


def read_c3d(path: str | Path, **options) -> Measured:
    """A take-off from a C3D file (:func:`read_c3d_plates`, then :func:`to_measured` with
    ``options``: ``forward``, ``threshold``, ``force``)."""
    return to_measured(read_c3d_plates(path), _where(str(path)), **options)


# --------------------------------------------------------------------------- OpenSim


def read_grf_plates(path: str | Path) -> Plates:
    """The ground-reaction force sets of an OpenSim ``.mot``/``.sto`` file as plates (y up)."""
    where = _where(str(path))
    try:
        storage = parse_storage(read_bytes(path), where)
    except StorageError as exc:
        raise DataError(str(exc)) from None
    sets = force_sets(storage.labels)
    if not sets:
        raise DataError(f"{where}: no ground-reaction force set (columns <name>_vx, _vy, _vz, _px, _py, "
                        f"_pz); expected OpenSim's external-loads layout")
    t = storage.column(storage.labels[0])
    forces = tuple(np.vstack([storage.column(f"{p}_v{c}") for c in "xyz"]) for p in sets)
    cops = tuple(np.vstack([storage.column(f"{p}_p{c}") for c in "xyz"]) for p in sets)
    return Plates(t=t, labels=tuple(sets), F=forces, cop=cops, vertical=1,
                  notes=(f"read from an OpenSim storage file: force set(s) {', '.join(sets)}, N and m, "
                         f"lab y up",))


def read_grf_storage(path: str | Path, **options) -> Measured:
    """A take-off from an OpenSim ground-reaction ``.mot``/``.sto`` file (:func:`read_grf_plates`,
    then :func:`to_measured` with ``options``)."""
    return to_measured(read_grf_plates(path), _where(str(path)), **options)


#: The lab readers by file suffix (lower case).
READERS = {".c3d": read_c3d, ".mot": read_grf_storage, ".sto": read_grf_storage}


#: The lab settings' defaults (the readers' keyword arguments).
LAB_DEFAULTS = {"forward": "auto", "threshold": THRESHOLD, "force": "on_jumper"}


@checked(path=check_.path, body_weight=check_.optional(check_.number(Bounds(0.0, 1e7, lo_open=True), "[N]")),
         check=check_.flag, forward=check_.choice(*DIRECTIONS),
         threshold=check_.number(Bounds(0.0, 1000.0, lo_open=True), "[N]"), force=check_.choice(*FORCES))
def read_take_off(path: str | Path, body_weight: float | None = None, *, check: bool = True,
                  forward: str = "auto", threshold: float = THRESHOLD, force: str = "on_jumper") -> Measured:
    """Any take-off file by its suffix: a C3D file (:func:`read_c3d`), an OpenSim ``.mot``/``.sto``
    (:func:`read_grf_storage`) read with the lab settings ``forward``, ``threshold`` [N] and
    ``force`` (see the module docstring), or the toolkit's CSV
    (:func:`~longjump_ocp.fit.data.read_measured`; the lab settings are then refused); with
    ``check``, checked as one whole take-off (with ``body_weight`` = m g [N], its peak force
    plausible in newtons)."""
    options = {"forward": forward, "threshold": threshold, "force": force}
    reader = READERS.get(Path(path).suffix.lower())
    if reader is None:
        given = sorted(k for k, v in options.items() if v != LAB_DEFAULTS[k])
        if given:
            raise DataError(f"{_where(str(path))}: lab settings ({', '.join(given)}) are read for C3D and "
                            f"OpenSim files ({', '.join(READERS)}), not for a CSV file")
        return read_measured(path, body_weight, check=check)
    measured = reader(path, **options)
    return measured.check(body_weight) if check else measured


def read_fit_data(cfg, spec):
    """(config, take-off) of a fit: ``spec``'s data file read with its lab settings and checked
    against ``cfg``'s body weight; with ``lab.touchdown``, ``cfg`` with the touch-down state of the
    data's centre of mass (:func:`touchdown_state`), each value checked as a config value."""
    measured = read_take_off(spec.data_path, cfg.body.mass * cfg.body.gravity, **spec.reader_options)
    if spec.touchdown_from_data:
        cfg = cfg.replace(**touchdown_state(measured))
    return cfg, measured


def touchdown_state(measured: Measured) -> dict[str, float]:
    """The touch-down state of a lab file's centre of mass: ``touchdown.speed`` and
    ``touchdown.vertical_speed`` [m/s] (its forward and upward velocity at touch-down) and
    ``touchdown.angle_of_attack`` [deg] (the leg's angle to the ground behind the foot, atan2(y, -x)
    at touch-down), from the parabola fitted to its flight in the :data:`FLIGHT` before touch-down
    (in flight only gravity acts). The contact's own samples do not give it: the force acts from
    the first of them, so no low-order fit over them recovers the velocity at touch-down (seen: a
    quadratic over ten samples of the shipped athlete gave v0,y = +0.83 m/s, not -0.3).
    :class:`DataError` without such a flight."""
    if measured.touchdown is None:
        raise DataError(f"{_where(measured.path)}: no centre-of-mass flight before touch-down in the "
                        f"file (a C3D point {COM_LABELS[0]} or {COM_LABELS[2]} over the {1e3 * FLIGHT:g} ms "
                        f"before it): the touch-down state must be given in the config's touchdown section")
    return dict(measured.touchdown)


__all__ = ["AFTER_SAMPLES", "COM_LABELS", "DIRECTIONS", "FORCES", "Plates", "READERS", "THRESHOLD",
           "read_c3d", "read_c3d_plates", "read_fit_data", "read_grf_plates", "read_grf_storage",
           "read_take_off",
           "to_measured", "touchdown_state"]
