"""Synthetic take-off data: a simulated jump sampled like a force plate (and motion capture), with
Gaussian noise, in the layout of :mod:`longjump_ocp.fit.data` and marked synthetic in its comments.

The jump is simulated by :func:`longjump_ocp.simulate.simulate` (IDAS, take-off located by its
event) with ``simulation.output_step`` = 1 / rate, so that its stored samples are the instants
t_k = k / rate (the simulation's last sample, the take-off instant itself, is not one of them).
At each t_k up to the take-off time T plus ``after`` seconds:

- in contact (t_k < T): the ground reaction force on the jumper acts along the leg, from the foot to
  the hip: Fx = F_G x / l_leg, Fy = F_G y / l_leg [N] (the paper's A6: the hip accelerates by
  F_G x / (m l_leg) forward and F_G y / (m l_leg) - g up), x, y [m] the hip's position;
- after take-off (t_k >= T): Fx = Fy = 0, and the hip flies ballistically from its take-off state
  (x_E, y_E, v_Ex, v_Ey): x = x_E + v_Ex s, y = y_E + v_Ey s - g s^2 / 2, s = t_k - T.

Noise: independent Gaussian samples from ``numpy.random.default_rng(seed)``, drawn channel by channel
in the order Fx, Fy, x, y (the channels asked for): standard deviation ``noise`` x the jump's peak
ground reaction force (the summary's ``peak_grf``) for Fx and Fy, ``position_noise`` [m] for x and y.
The values are then rounded to 1 mN and 0.1 um, far below any noise, so that a file made from the
same arguments is the same on every machine.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import arguments as check
from ..arguments import checked
from ..config import Config, ConfigError, short
from ..simulate import simulate
from ..versions import package_version
from .data import CHANNELS, Measured

#: Decimals the synthetic values are rounded to: forces [N] to 1 mN, positions [m] to 0.1 um.
DECIMALS = {"Fx": 3, "Fy": 3, "x": 7, "y": 7}
#: Sampling rates [Hz] accepted: simulation.output_step = 1 / rate must lie in its bounds.
RATE_RANGE = (20.0, 1e5)
MAX_AFTER = 1.0  #: longest time [s] sampled after take-off


class NoTakeoff(ValueError):
    """The jump of the config does not take off, so there are no take-off data to make. One line."""


def _flat(cfg: Config) -> dict:
    """Every config key (``model``, ``section.key``) and its value."""
    out = {}
    for name, values in cfg.to_dict().items():
        if isinstance(values, dict):
            out.update({f"{name}.{k}": v for k, v in values.items()})
        else:
            out[name] = values
    return out


def _changed_keys(cfg: Config) -> list[str]:
    """``key=value`` for every config key (model and settings) that differs from the defaults, except
    ``simulation.output_step`` (set from the rate)."""
    default = _flat(Config())
    return [f"{key}={value:.10g}" if isinstance(value, float) else f"{key}={value}"
            for key, value in _flat(cfg).items()
            if key != "simulation.output_step" and value != default.get(key)]


def _check_arguments(rate, noise, position_noise, channels, after, seed) -> tuple[str, ...]:
    def number(name, value, lo, hi, unit=""):
        try:
            if isinstance(value, bool | np.bool_):  # float() reads them, but true is not a number
                raise TypeError
            v = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"synthetic data: {name} = {short(value)}: must be a number") from None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ConfigError(f"synthetic data: {name} = {value!r}: must be in [{lo:g}, {hi:g}]{unit}")
        return v

    number("rate", rate, *RATE_RANGE, " Hz")
    number("noise", noise, 0.0, 1.0, " (a fraction of the peak force)")
    number("position_noise", position_noise, 0.0, 1.0, " m")
    number("after", after, 0.0, MAX_AFTER, " s")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"synthetic data: seed = {seed!r}: must be a whole number >= 0")
    if isinstance(channels, str):
        channels = [c.strip() for c in channels.split(",")]
    channels = tuple(channels)
    for c in channels:
        if c not in CHANNELS:
            raise ConfigError(f"synthetic data: channel {c!r}: not a data channel; allowed: "
                              f"{', '.join(CHANNELS)}")
    if len(set(channels)) != len(channels):
        raise ConfigError(f"synthetic data: channels {','.join(channels)}: a channel is named twice")
    if not {"Fx", "Fy"} <= set(channels):
        raise ConfigError(f"synthetic data: channels {','.join(channels)}: Fx and Fy are required "
                          f"(the force plate's channels); x and y are optional")
    return tuple(c for c in CHANNELS if c in channels)


@checked(cfg=check.config)
def synthesize(cfg: Config, *, rate: float = 1000.0, noise: float = 0.03, position_noise: float = 0.002,
               channels=("Fx", "Fy"), after: float = 0.02, seed: int = 0) -> Measured:
    """The jump of ``cfg`` sampled at ``rate`` [Hz] from touch-down to ``after`` [s] past take-off,
    with Gaussian noise (``noise``: a fraction of the peak force, for Fx and Fy; ``position_noise``
    [m] for x and y), as :class:`~longjump_ocp.fit.data.Measured` data whose comments say that they
    are synthetic and how they were made (see the module docstring).

    Raises :class:`~longjump_ocp.config.ConfigError` for an argument out of range and
    :class:`NoTakeoff` (with the simulation's status and reason) if the jump does not take off.
    """
    names = _check_arguments(rate, noise, position_noise, channels, after, seed)
    rate, noise, position_noise, after = float(rate), float(noise), float(position_noise), float(after)
    sim_cfg = cfg.with_settings(simulation=dataclasses.replace(cfg.simulation, output_step=1.0 / rate))
    res = simulate(sim_cfg)
    if not res.ok:
        raise NoTakeoff(f"the jump does not take off, so there are no take-off data: {res.status} "
                        f"({res.reason})")
    s = res.series
    T = float(s["t"][-1])  # the take-off instant (the last row of the series)
    n_contact = len(s["t"]) - 1  # the rows before it are the samples k / rate, k = 0 ... n_contact - 1
    k = np.arange(n_contact)
    if not np.allclose(s["t"][:-1], k / rate, rtol=0, atol=1e-9):
        raise RuntimeError("synthesize: the simulation's samples are not at k / rate")  # a bug
    n_total = int(math.floor((T + after) * rate * (1 + 1e-12))) + 1
    t = np.arange(max(n_total, n_contact)) / rate
    clean = {}
    f_g, leg = s["F_G"][:-1], s["leg_length"][:-1]
    tau = t[n_contact:] - T
    g = cfg.body.gravity
    x_e, y_e, vx_e, vy_e = (float(s[n][-1]) for n in ("x", "y", "vx", "vy"))
    clean["Fx"] = np.r_[f_g * s["x"][:-1] / leg, np.zeros(len(tau))]
    clean["Fy"] = np.r_[f_g * s["y"][:-1] / leg, np.zeros(len(tau))]
    clean["x"] = np.r_[s["x"][:-1], x_e + vx_e * tau]
    clean["y"] = np.r_[s["y"][:-1], y_e + vy_e * tau - 0.5 * g * tau * tau]
    peak = float(res.summary["peak_grf"])
    sigma = {"Fx": noise * peak, "Fy": noise * peak, "x": position_noise, "y": position_noise}
    rng = np.random.default_rng(seed)
    data = {}
    for name in names:
        values = clean[name] + sigma[name] * rng.standard_normal(len(t)) if sigma[name] > 0 else clean[name]
        data[name] = np.round(values, DECIMALS[name]) + 0.0  # + 0.0: no -0.0 in the file
    maker = package_version()
    changed = _changed_keys(cfg)
    td = cfg.touchdown
    sigmas = ", ".join(f"{n} {sigma[n]:.6g} {'N' if n.startswith('F') else 'm'}" for n in names)
    comments = (
        "SYNTHETIC take-off data (simulated, not measured)",
        f"made by longjump-ocp {maker} (fit.synthetic.synthesize): the {cfg.model} model simulated "
        f"with IDAS, sampled and given Gaussian noise",
        "parameters that differ from the defaults: " + (" ".join(changed) if changed else "none"),
        f"touch-down: speed {td.speed:g} m/s, vertical speed {td.vertical_speed:g} m/s, angle of attack "
        f"{td.angle_of_attack:g} deg, knee angle {td.knee_angle:g} deg",
        f"take-off at t = {T:.6f} s ({res.ending}); samples t = k / {rate:g} Hz up to {after:g} s after "
        f"take-off, {len(t)} in all",
        f"noise (standard deviation): {sigmas} (force: {noise:g} x the peak force {peak:.6g} N); seed {seed}",
        f"values rounded to {10.0 ** -DECIMALS['Fx']:g} N and {10.0 ** -DECIMALS['x']:g} m",
    )
    return Measured(path="", t=t, channels=data, comments=comments)

