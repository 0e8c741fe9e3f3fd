"""The simulated channels at the measured sample times, and their exact derivatives with respect to
the fitted parameters.

For parameters theta (the fitted config keys; every other key stays at the config's value):

1. the jump is simulated with IDAS and its take-off events (:func:`longjump_ocp.simulate.simulate`):
   the contact time T(theta) and the ending;
2. one IDAS integration from the touch-down state x0(theta) (with its consistent algebraic unknown,
   itself differentiable) with outputs at every sample time t_i < T and at T, and forward
   sensitivities along every fitted parameter: d x(t_i)/d theta, exactly (CasADi differentiates the
   integrator; nothing is a finite difference);
3. the channels from the states: Fx = m vx', Fy = m (vy' + g) (the ground reaction force is what
   accelerates the point mass, for any model), x and y the hip position relative to the foot;
4. the take-off moves with theta: the ending's event g(x(T), theta) = 0 defines T(theta), so by the
   implicit function theorem dT/dtheta = -(dg/dtheta at fixed T) / (dg/dt);
5. after take-off the forces are zero and the positions ballistic from the take-off state, whose
   derivative carries dT/dtheta.

Samples after T have a zero force whatever theta is: the data's own contact end enters the fit
through them (a model contact that is too short leaves measured force unexplained), the contact time
is not imposed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from ..config import PARAM_KEYS, Config
from ..console import quietly
from ..model import ModelStructure, build_model
from ..simulate import simulate_without_check

#: the rows of the channels function, in order
CHANNEL_ORDER = ("Fx", "Fy", "x", "y")
#: IDAS tolerances of the sensitivity integration: measured noise is ~1e1 N; 1e-7 relative gives
#: channels within ~0.05 N of a 1e-10 integration (at 4 kN peak force), far below any noise, at
#: three quarters of the cost of 1e-8.
RTOL, ATOL = 1e-7, 1e-9
#: the pseudo-key of the touch-down instant t0 [s] in the data's time, when it is fitted (the last
#: parameter): the model's time is t - t0
OFFSET_KEY = "fit.time_offset"
#: the integrations tried in turn where IDAS fails: (tolerances tightened by 10^n, the consistent
#: initial condition recomputed at the first sample in contact)
ATTEMPTS = ((0, True), (0, False), (1, True), (1, False), (2, False))
#: a sample within this [s] of the touch-down is at it
TOUCH = 1e-12
#: the take-off simulation only locates T and the ending: its output grid does not change where the
#: events are (IDAS steps to each event on its own), so a coarse one saves the dense series
EVENT_OUTPUT_STEP = 0.01


class NoTakeoff(RuntimeError):
    """The model does not take off at these parameters (the message gives the status's reason)."""


@dataclass(frozen=True)
class Evaluation:
    """The channels of the model at the sample times, at one theta."""

    theta: np.ndarray  #: the fitted parameters [config units]
    values: dict[str, np.ndarray]  #: channel -> simulated value at each sample time
    jacobian: dict[str, np.ndarray] | None  #: channel -> d value / d theta (samples x parameters)
    contact_time: float  #: T [s]
    dT: np.ndarray | None  #: d T / d theta
    ending: str
    in_contact: int  #: samples with t_i < T


@lru_cache(maxsize=8)
def _parts(structure: ModelStructure, keys: tuple[str, ...]):
    """CasADi pieces that do not depend on the sample grid: p(theta, p0), x0, z0, channel and event
    functions."""
    model = build_model(structure)
    TH, P0 = ca.MX.sym("theta", len(keys)), ca.MX.sym("p0", len(PARAM_KEYS))
    idx = {k: i for i, k in enumerate(keys)}
    P = ca.vertcat(*[TH[idx[k]] if k in idx else P0[j] for j, k in enumerate(PARAM_KEYS)])
    x0, zg = model.initial(P)
    z0 = model.consistent_z_function(zg, ca.vertcat(x0, P))
    x, z, p = model.x, model.z, model.p
    m, g = model.par("body.mass"), model.par("body.gravity")
    ch = ca.vertcat(m * model.ode[2], m * (model.ode[3] + g), x[0], x[1])
    channels = ca.Function("channels", [x, z, p], [ch])
    # the rate of an event along the trajectory, dg/dt = g_x x' + g_z z' with z' from the
    # algebraic equation (index 1): 0 = alg_x x' + alg_z z'
    zdot = -ca.solve(ca.jacobian(model.alg, z), ca.jacobian(model.alg, x) @ model.ode) if model.nz else z
    rates = ca.Function("event_rates", [x, z, p], [
        ca.jacobian(model.event_expr, x) @ model.ode
        + (ca.jacobian(model.event_expr, z) @ zdot if model.nz else 0)])
    return model, TH, P0, P, x0, z0, channels, rates


def _forward(y, theta, k: int):
    """d y / d theta by forward directional derivatives, one per parameter. Forward mode on purpose:
    CasADi may pick adjoints for a Jacobian this shape, and IDAS's backward problem fails on the stiff
    start of the contact (corrector failures at h ~ 1e-10)."""
    return ca.jtimes(y, theta, ca.DM.eye(k))


@lru_cache(maxsize=16)
def _grid_function(structure: ModelStructure, keys: tuple[str, ...], grid: tuple[float, ...],
                   ending: int, derivatives: bool = True, tightened: int = 0,
                   offset: bool = False, recompute: bool = True) -> ca.Function:
    """(theta, p0, T, d0) -> (channels at the samples in contact [4 x n], d/dq [4n x k'], take-off
    state x(T), its d/dq at fixed T, its rate x'(T), event g at T, dg/dq at fixed T, dg/dt there,
    channels at touch-down, their d/dq, the touch-down state x0, its d/dq); without ``derivatives``
    only the channels, x(T), those at touch-down and x0 (one plain integration: the search's trial
    points need no Jacobian). q is theta, and with ``offset`` also d0 (k' = k + 1).

    The first sample in contact lies d0 after touch-down (a time-scaled integration whose duration is
    an input, so that the touch-down instant can move between the samples); ``grid`` holds the later
    samples in contact relative to that first one. So the function depends only on how many samples
    the contact spans (it is built again only when T or the touch-down crosses a sample); the stretch
    from the last sample to T is a time-scaled integration too, of duration T - d0 - grid[-1]."""
    model, TH, P0, P, x0, z0, channels, rates = _parts(structure, keys)
    T, D0 = ca.MX.sym("T"), ca.MX.sym("d0")
    opts = {"abstol": ATOL / 10 ** tightened, "reltol": RTOL / 10 ** tightened, "suppress_algebraic": True,
            "calc_ic": True,
            "max_num_steps": 100000}
    scaled = model.dae_dict(time_scaled=True)
    head = ca.integrator("fit_head", "idas", scaled, 0.0, 1.0, opts)(x0=x0, z0=z0, p=ca.vertcat(P, D0))
    X, Z = head["xf"], head["zf"]
    if grid:
        # it starts from the head's end, whose algebraic state is consistent already; IDAS's own
        # consistent-initial-condition search there, a millisecond into the stiff contact, can fail
        # (then ``recompute`` is off) or be what lets tight tolerances start (then it is on)
        integ = ca.integrator("fit_grid", "idas", model.dae_dict(), 0.0, list(grid),
                              {**opts, "calc_ic": recompute})
        out = integ(x0=X, z0=Z, p=P)
        X, Z = ca.horzcat(X, out["xf"]), ca.horzcat(Z, out["zf"])
    tail = ca.integrator("fit_tail", "idas", scaled, 0.0, 1.0, opts)
    end = tail(x0=X[:, -1], z0=Z[:, -1], p=ca.vertcat(P, T - D0 - (grid[-1] if grid else 0.0)))
    xe, ze = end["xf"], end["zf"]
    n = len(grid) + 1
    Y = channels.map(n)(X, Z, ca.repmat(P, 1, n))
    y0 = channels(x0, z0, P)
    inputs = [TH, P0, T, D0]
    if not derivatives:
        return ca.Function("fit_grid_values", inputs, [Y, xe, y0, x0])
    ge = model.events(xe, ze, P)[ending]
    ge_dot = rates(xe, ze, P)[ending]
    xdot = model.dae_function(xe, ze, P)[0]
    Yv = ca.vec(Y.T)  # channel-major: all samples of Fx, then Fy, x, y
    k = len(keys) + offset
    # one forward sweep for every output: separate Jacobians would integrate the sensitivities again
    # for each of them
    allv = ca.vertcat(Yv, xe, ge, y0, x0)
    D = _forward(allv, ca.vertcat(TH, D0) if offset else TH, k)
    a, b, c = Yv.shape[0], Yv.shape[0] + xe.shape[0], Yv.shape[0] + xe.shape[0] + 1
    d = c + y0.shape[0]
    return ca.Function("fit_grid", inputs, [Y, D[:a, :], xe, D[a:b, :], xdot, ge, D[b:c, :], ge_dot,
                                            y0, D[c:d, :], x0, D[d:, :]])


class Channels:
    """The model's channels at the samples ``t`` of a measured take-off, as functions of the fitted
    parameters ``keys`` (the rest of ``cfg`` fixed). A last key :data:`OFFSET_KEY` makes the
    touch-down instant t0 [s] in the data's time a fitted parameter too (the model's time is t - t0);
    otherwise it is ``offset``."""

    def __init__(self, cfg: Config, keys: tuple[str, ...], t: np.ndarray, offset: float = 0.0):
        self.cfg, self.keys = cfg, tuple(k for k in keys if k != OFFSET_KEY)
        self.fits_offset = OFFSET_KEY in keys
        if self.fits_offset and tuple(keys)[-1] != OFFSET_KEY:
            raise ValueError(f"Channels: {OFFSET_KEY} must be the last key")  # a bug
        self.offset = float(offset)
        self.t = np.asarray(t, dtype=float)
        self.structure = ModelStructure.from_config(cfg)
        self.model = build_model(self.structure)
        self.p0 = np.asarray(cfg.vector(), dtype=float)
        self._sim = replace(cfg.simulation, output_step=max(cfg.simulation.output_step, EVENT_OUTPUT_STEP))
        self._last_takeoff = None

    def split(self, theta) -> tuple[np.ndarray, float]:
        """(the model parameters, the touch-down instant t0 [s]) of ``theta``."""
        theta = np.asarray(theta, dtype=float)
        if self.fits_offset:
            return theta[:-1], float(theta[-1])
        return theta, self.offset

    def config(self, theta) -> Config:
        """``cfg`` with the fitted keys at ``theta`` (validated: a value outside a key's range raises)."""
        th, _ = self.split(theta)
        return self.cfg.replace(**{k: float(v) for k, v in zip(self.keys, th, strict=True)})

    def takeoff(self, theta) -> tuple[float, str]:
        """(T, ending) of the jump at ``theta``; :class:`NoTakeoff` if it does not take off. The last
        answer is kept: a search asks for the residuals at a point, then for its Jacobian."""
        key = self.split(theta)[0].tobytes()
        if self._last_takeoff is not None and self._last_takeoff[0] == key:
            return self._last_takeoff[1]
        cfg = self.config(theta)
        # (without the exact check: the fit's own residuals and goodness of fit judge its answer)
        res = simulate_without_check(cfg.with_settings(simulation=self._sim))
        if not res.ok:
            raise NoTakeoff(f"the model does not take off at {self.describe(theta)}: {res.reason}")
        self._last_takeoff = (key, (float(res.summary["contact_time"]), str(res.ending)))
        return self._last_takeoff[1]

    def describe(self, theta) -> str:
        keys = (*self.keys, OFFSET_KEY) if self.fits_offset else self.keys
        return ", ".join(f"{k} = {v:.6g}" for k, v in zip(keys, theta, strict=True))

    def _blocks(self, theta):
        """The model time tau = t - t0 of every sample, and how many samples lie before touch-down,
        at it, in the contact (before T) and after take-off."""
        th, t0 = self.split(theta)
        T, ending = self.takeoff(theta)
        tau = self.t - t0
        before = int(np.sum(tau < -TOUCH))
        at = int(np.sum(np.abs(tau) <= TOUCH))
        inside = int(np.sum((tau > TOUCH) & (tau < T - 1e-9)))  # strictly before T: the grid ends at T
        if not inside:
            raise NoTakeoff(f"no sample inside the model's contact (T = {T:.6g} s) at {self.describe(theta)}")
        first = before + at
        grid = tuple(float(v) for v in self.t[first + 1:first + inside] - self.t[first])
        return th, tau, T, ending, (before, at, inside), float(tau[first]), grid

    def evaluate(self, theta, jacobian: bool = True) -> Evaluation:
        """The channels at every sample time (and their derivatives) at ``theta``."""
        theta = np.asarray(theta, dtype=float)
        th, tau, T, ending, (nb, na, ni), d0, grid = self._blocks(theta)
        which = self.model.event_names.index(ending)
        g = self._gravity(th)
        if not jacobian:
            Y, xe, y0, x0 = self._call(grid, which, False, th, T, d0)
            values = self._assemble(Y, y0, x0.ravel(), xe.ravel(), tau, (nb, na, ni), T, g)
            return Evaluation(theta=theta, values=values, jacobian=None, contact_time=T, dT=None,
                              ending=ending, in_contact=na + ni)
        Y, J, xe, dxe, xdot, ge, dge, gdot, y0, j0, x0, dx0 = self._call(grid, which, True, th, T, d0)
        if self.fits_offset:  # d0 = t_first - t0: d/dt0 = -d/dd0
            for D in (J, dxe, dge, j0, dx0):
                D[:, -1] *= -1.0
        k = J.shape[1]
        J = J.reshape(4, ni, k)  # channel-major rows
        dT = -dge.ravel() / float(gdot.ravel()[0])
        xe, x0 = xe.ravel(), x0.ravel()
        dxe_total = dxe + np.outer(xdot.ravel(), dT)  # the take-off state moves with T
        values = self._assemble(Y, y0, x0, xe, tau, (nb, na, ni), T, g)
        # before touch-down: x0 + v0 tau (tau moves with t0); after take-off: the take-off state and
        # s = tau - T both move (with theta through T, with t0 through tau)
        pre, s = tau[:nb], tau[nb + na + ni:] - T
        dtau = np.zeros(k)
        if self.fits_offset:
            dtau[-1] = -1.0
        ds = dtau - dT
        zeros = {"pre": np.zeros((nb, k)), "post": np.zeros((len(s), k))}
        before = {"Fx": zeros["pre"], "Fy": zeros["pre"],
                  "x": dx0[0] + np.outer(pre, dx0[2]) + np.outer(np.full_like(pre, x0[2]), dtau),
                  "y": dx0[1] + np.outer(pre, dx0[3]) + np.outer(x0[3] - g * pre, dtau)}
        after = {"Fx": zeros["post"], "Fy": zeros["post"],
                 "x": dxe_total[0] + np.outer(s, dxe_total[2]) + np.outer(np.full_like(s, xe[2]), ds),
                 "y": dxe_total[1] + np.outer(s, dxe_total[3]) + np.outer(xe[3] - g * s, ds)}
        # at touch-down (a sample exactly there): the touch-down channels; t0 moves them one-sidedly
        at = j0.reshape(4, 1, k)[:, :na, :]
        if self.fits_offset:
            at = at.copy()
            at[:, :, -1] = 0.0
        jac = {name: np.vstack([before[name], at[c], J[c], after[name]])
               for c, name in enumerate(CHANNEL_ORDER)}
        return Evaluation(theta=theta, values=values, jacobian=jac, contact_time=T, dT=dT, ending=ending,
                          in_contact=na + ni)

    def _gravity(self, theta) -> float:
        """g [m s^-2] at the model parameters ``theta`` (a fitted key or the config's)."""
        key = "body.gravity"
        if key in self.keys:
            return float(theta[self.keys.index(key)])
        return float(self.p0[PARAM_KEYS.index(key)])

    @staticmethod
    def _assemble(Y, y0, x0, xe, tau, blocks, T: float, g: float) -> dict[str, np.ndarray]:
        """Each channel: before touch-down (model time ``tau`` < 0) no force and the flight to the
        touch-down state ``x0``; at touch-down the channels ``y0``; in contact the rows of ``Y``; after
        take-off no force and the flight from the take-off state ``xe``, a time tau - T past T."""
        nb, na, ni = blocks
        pre, s = tau[:nb], tau[nb + na + ni:] - T
        y0 = np.asarray(y0).ravel()
        before = {"Fx": np.zeros(nb), "Fy": np.zeros(nb), "x": x0[0] + x0[2] * pre,
                  "y": x0[1] + x0[3] * pre - 0.5 * g * pre ** 2}
        after = {"Fx": np.zeros(len(s)), "Fy": np.zeros(len(s)), "x": xe[0] + xe[2] * s,
                 "y": xe[1] + xe[3] * s - 0.5 * g * s ** 2}
        return {name: np.concatenate([before[name], y0[c:c + 1][:na], Y[c, :ni], after[name]])
                for c, name in enumerate(CHANNEL_ORDER)}

    def _call(self, grid, which, derivatives, theta, T, d0) -> list[np.ndarray]:
        """The grid function's outputs; IDAS's corrector can fail at isolated parameter values (seen:
        with 4 sensitivities, at t = 90 ms), and so can its initial-condition search at the first
        sample: the attempts of :data:`ATTEMPTS` take other steps. A failure at all of them raises
        (the search then treats the point as failed)."""
        for i, (tightened, recompute) in enumerate(ATTEMPTS):
            f = _grid_function(self.structure, self.keys, grid, which, derivatives, tightened,
                               self.fits_offset and derivatives, recompute)
            try:
                return [np.array(a) for a in quietly(f, theta, self.p0, T, d0)]
            except RuntimeError:
                if i == len(ATTEMPTS) - 1:
                    raise
