"""Lab files written by the tests from a known take-off: a C3D file with force platforms (written with
ezc3d, as a lab's system writes them: each plate's analog channels in its own frame, its corners and
origin in the lab) and an OpenSim ground-reaction ``.mot`` file (written here line by line, not by the
package's writer).

The take-off is a :class:`~longjump_ocp.fit.data.Measured` in the model's frame (t from touch-down,
Fx forward and Fy up on the jumper, optionally the centre of mass x, y relative to the foot). In the
lab the jumper runs along the horizontal unit vector ``forward`` with the foot at ``foot`` (on the
take-off plate), z up; the file's time begins ``pre`` seconds before touch-down.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The plate's size [mm] and its transducer origin below the surface [mm] (an AMTI-like plate).
SIZE = (600.0, 400.0)
DEPTH = 40.0
ORIGIN_SIGN = -1.0


def lab_forces(measured, forward, pre: float, rate: float, touchdown_velocity=(8.5, -0.3)):
    """(t [s], F [N] (3, n) on the jumper in the lab frame, com offset (3, n) [m] or None) with
    ``pre`` seconds of an unloaded plate before touch-down, at the measured samples' ``rate``
    (``touchdown_velocity``: the centre of mass's (forward, vertical) velocity [m/s] at touch-down,
    that of configs/athlete_truth.yaml by default)."""
    e = np.array([forward[0], forward[1], 0.0]) / np.hypot(*forward)
    z = np.array([0.0, 0.0, 1.0])
    n_pre = int(round(pre * rate))
    t = np.r_[np.arange(n_pre) / rate, pre + measured.t]
    fx = np.r_[np.zeros(n_pre), measured.channels["Fx"]]
    fy = np.r_[np.zeros(n_pre), measured.channels["Fy"]]
    F = np.outer(e, fx) + np.outer(z, fy)
    com = None
    if "x" in measured.channels:
        x = measured.channels["x"]
        y = measured.channels["y"]
        # before touch-down the centre of mass flies in from behind: a parabola under gravity that
        # reaches the touch-down state (x0, y0, vx0, vy0) at t = 0
        vx0, vy0 = touchdown_velocity
        tb = -np.arange(n_pre, 0, -1) / rate
        xs = np.r_[x[0] + vx0 * tb, x]
        ys = np.r_[y[0] + vy0 * tb - 0.5 * 9.81 * tb**2, y]
        com = np.outer(e, xs) + np.outer(z, ys)
    return t, F, com


def plate_axes(rotated: bool) -> np.ndarray:
    """The plate's axes in the lab, as rows (x_p, y_p, z_p): z down, and x_p along +x (or -x when the
    plate is turned by 180 degrees about the vertical)."""
    s = -1.0 if rotated else 1.0
    return np.array([[s, 0.0, 0.0], [0.0, -s, 0.0], [0.0, 0.0, -1.0]])


def corners(centre, rotated: bool) -> np.ndarray:
    """The four corners [mm] (3, 4) in C3D's order for a plate centred at ``centre`` (mm): corner 1
    minus corner 2 along the plate's x axis, corner 1 minus corner 4 along its y axis."""
    a, b = SIZE[0] / 2, SIZE[1] / 2
    R = plate_axes(rotated)
    local = [(a, b), (-a, b), (-a, -b), (a, -b)]
    return np.array([np.asarray(centre) + R[0] * u + R[1] * w for u, w in local]).T


def write_c3d(path: Path, measured, *, rate: float, forward=(0.0, -1.0), foot=(0.25, 0.10),
              rotated: bool = False, unit: str = "N", plates: int = 1, com: bool = False,
              pre: float = 0.05, noise: float = 0.0, seed: int = 0) -> Path:
    """The take-off as a C3D file: the take-off plate (centred 0.1 m from the foot) and ``plates`` - 1
    other, unloaded plates beside it (one carries an earlier step: a contact that ends before the
    take-off), analog channels at ``rate`` in ``unit`` (N or kN), the plate noise ``noise`` [N]."""
    import ezc3d

    t, F, com_off = lab_forces(measured, forward, pre, rate)
    rng = np.random.default_rng(seed)
    n = len(t)
    foot_mm = np.array([foot[0], foot[1], 0.0]) * 1e3
    centre = foot_mm + np.array([100.0, -60.0, 0.0])
    scale = 1e-3 if unit == "kN" else 1.0
    analogs, labels, units, corner_list, origins = [], [], [], [], []
    for k in range(plates):
        c = centre + np.array([0.0, 700.0 * k, 0.0])
        Fk = F if k == 0 else np.zeros_like(F)
        if k == 1:  # an earlier step on the next plate, over before the take-off step begins
            bump = np.clip(np.sin(np.pi * (t - 0.005) / 0.03), 0, None) * (t < 0.035) * 900.0
            Fk = np.outer([0.0, 0.0, 1.0], bump)
        R = plate_axes(rotated and k == 0)
        # the transducer lies DEPTH below the surface's centre: (0, 0, DEPTH) in the plate's frame (z down);
        # the force on the jumper acts at the foot: its moment about the transducer, in the plate frame
        transducer = np.array([0.0, 0.0, DEPTH])
        point = R @ ((foot_mm if k == 0 else c) - c) - transducer
        f_local = R @ Fk
        m_local = np.cross(point * 1e-3, f_local.T).T * 1e3  # [N mm]
        f_local = f_local + rng.normal(0.0, noise, f_local.shape)
        for j, name in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz")):
            values = (f_local if j < 3 else m_local)[j % 3] * scale
            analogs.append(values)
            labels.append(f"{name}{k + 1}")
            units.append(unit if name[0] == "F" else f"{unit}mm")
        corner_list.append(corners(c, rotated and k == 0))
        origins.append(ORIGIN_SIGN * transducer)
    c3d = ezc3d.c3d()
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [rate]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = labels
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = units
    c3d["data"]["analogs"] = np.array(analogs)[None, :, :]
    point_rate = rate / 5
    n_points = -(-n // 5)  # the points cover every analog sample (the analogs padded to whole frames)
    c3d["parameters"]["POINT"]["RATE"]["value"] = [point_rate]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    if com:
        tp = np.arange(n_points) / point_rate
        xyz = np.vstack([np.interp(tp, t, foot_mm[a] * 1e-3 + com_off[a]) for a in range(3)]) * 1e3
        # (past the last sample: the flight continues at the take-off velocity)
        late = tp > t[-1]
        for a in range(3):
            v_end = (com_off[a, -1] - com_off[a, -2]) / (t[-1] - t[-2])
            xyz[a, late] = (foot_mm[a] * 1e-3 + com_off[a, -1] + v_end * (tp[late] - t[-1])) * 1e3
        c3d["parameters"]["POINT"]["LABELS"]["value"] = ["CentreOfMass"]
        c3d["data"]["points"] = np.vstack([xyz, np.ones((1, n_points))])[:, None, :]
    else:
        c3d["data"]["points"] = np.zeros((4, 0, n_points))
    pad = n_points * 5 - n
    c3d["data"]["analogs"] = np.pad(c3d["data"]["analogs"], ((0, 0), (0, 0), (0, pad)))
    _int_parameter(c3d, "USED", [plates], [1])
    _int_parameter(c3d, "TYPE", [2] * plates, [plates])
    _int_parameter(c3d, "ZERO", [1, 0], [2])
    _int_parameter(c3d, "CHANNEL", np.arange(1, 6 * plates + 1).reshape(plates, 6).T, [6, plates])
    c3d.add_parameter("FORCE_PLATFORM", "CORNERS", np.stack(corner_list, axis=2))
    c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.array(origins).T)
    c3d.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", np.zeros((6, 6, plates)))
    c3d.write(str(path))
    return path


def _int_parameter(c3d, name: str, values, shape) -> None:
    """An INT parameter of FORCE_PLATFORM (ezc3d's add_parameter stores Python ints as floats)."""
    import ezc3d

    p = ezc3d.ezc3d.Parameter(name, "")
    p.set(ezc3d.ezc3d.VecInt([int(v) for v in np.asarray(values).reshape(-1, order="F")]), list(shape))
    c3d._storage["parameters"].add_parameter("FORCE_PLATFORM", p)


def write_grf_mot(path: Path, measured, *, forward=(1.0, 0.0), foot=(0.3, 0.0), pre: float = 0.05,
                  rate: float = 1000.0, second_set: bool = True) -> Path:
    """The take-off as an OpenSim ground-reaction .mot file (y up, x and z horizontal: ``forward`` is
    (x, z)), with a second, unloaded force set for the other foot."""
    t, F_xyz, _ = lab_forces(measured, forward, pre, rate)
    # the lab's (x, y=horizontal 2, z=up) of lab_forces as OpenSim's (x, y=up, z)
    F = np.vstack([F_xyz[0], F_xyz[2], F_xyz[1]])
    sets = [("ground_force", F, (foot[0], 0.0, foot[1]))]
    if second_set:
        sets.append(("1_ground_force", np.zeros_like(F), (foot[0] + 0.2, 0.0, foot[1] + 0.3)))
    labels = ["time"]
    columns = [t]
    for name, f, p in sets:
        labels += [f"{name}_v{c}" for c in "xyz"] + [f"{name}_p{c}" for c in "xyz"]
        columns += [f[0], f[1], f[2]] + [np.full(len(t), v) for v in p]
    for name in ("ground_torque", "1_ground_torque"):
        labels += [f"{name}_{c}" for c in "xyz"]
        columns += [np.zeros(len(t))] * 3
    lines = [path.name, "version=1", f"nRows={len(t)}", f"nColumns={len(labels)}", "inDegrees=yes",
             "endheader", "\t".join(labels)]
    lines += ["\t".join(f"{v:.10f}" for v in row) for row in np.column_stack(columns)]
    path.write_text("\n".join(lines) + "\n")
    return path
