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
from ..simulate import simulate

#: the rows of the channels function, in order
CHANNEL_ORDER = ("Fx", "Fy", "x", "y")
#: IDAS tolerances of the sensitivity integration: measured noise is ~1e1 N; 1e-7 relative gives
#: channels within ~0.05 N of a 1e-10 integration (at 4 kN peak force), far below any noise, at
#: three quarters of the cost of 1e-8.
RTOL, ATOL = 1e-7, 1e-9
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


@lru_cache(maxsize=8)
def _grid_function(structure: ModelStructure, keys: tuple[str, ...], grid: tuple[float, ...],
                   ending: int, derivatives: bool = True, tightened: int = 0) -> ca.Function:
    """(theta, p0, T) -> (channels at the grid [4 x n], d/dtheta [4n x k], take-off state x(T), its
    d/dtheta at fixed T, its rate x'(T), event g at T, dg/dtheta at fixed T, dg/dt there, channels
    at touch-down, their d/dtheta); without ``derivatives`` only the channels, x(T) and those at
    touch-down (one plain integration: the search's trial points need no Jacobian).

    ``grid`` holds the sample times inside the contact, so the function depends only on how many
    samples the contact spans (it is built again only when T crosses a sample); the stretch from
    the last sample to T is a time-scaled integration whose duration T - t_n is an input."""
    model, TH, P0, P, x0, z0, channels, rates = _parts(structure, keys)
    T = ca.MX.sym("T")
    opts = {"abstol": ATOL / 10 ** tightened, "reltol": RTOL / 10 ** tightened, "suppress_algebraic": True,
            "calc_ic": True,
            "max_num_steps": 100000}
    integ = ca.integrator("fit_grid", "idas", model.dae_dict(), 0.0, list(grid), opts)
    out = integ(x0=x0, z0=z0, p=P)
    X, Z = out["xf"], out["zf"]
    tail = ca.integrator("fit_tail", "idas", model.dae_dict(time_scaled=True), 0.0, 1.0, opts)
    end = tail(x0=X[:, -1], z0=Z[:, -1], p=ca.vertcat(P, T - grid[-1]))
    xe, ze = end["xf"], end["zf"]
    n = len(grid)
    Y = channels.map(n)(X, Z, ca.repmat(P, 1, n))
    y0 = channels(x0, z0, P)
    if not derivatives:
        return ca.Function("fit_grid_values", [TH, P0, T], [Y, xe, y0])
    ge = model.events(xe, ze, P)[ending]
    ge_dot = rates(xe, ze, P)[ending]
    xdot = model.dae_function(xe, ze, P)[0]
    Yv = ca.vec(Y.T)  # channel-major: all samples of Fx, then Fy, x, y
    k = len(keys)
    # one forward sweep for every output: separate Jacobians would integrate the sensitivities again
    # for each of them
    allv = ca.vertcat(Yv, xe, ge, y0)
    D = _forward(allv, TH, k)
    a, b, c = Yv.shape[0], Yv.shape[0] + xe.shape[0], Yv.shape[0] + xe.shape[0] + 1
    return ca.Function("fit_grid", [TH, P0, T], [Y, D[:a, :], xe, D[a:b, :], xdot, ge, D[b:c, :], ge_dot,
                                                 y0, D[c:, :]])


class Channels:
    """The model's channels at the samples ``t`` of a measured take-off, as functions of the fitted
    parameters ``keys`` (the rest of ``cfg`` fixed)."""

    def __init__(self, cfg: Config, keys: tuple[str, ...], t: np.ndarray):
        self.cfg, self.keys = cfg, tuple(keys)
        self.t = np.asarray(t, dtype=float)
        self.structure = ModelStructure.from_config(cfg)
        self.model = build_model(self.structure)
        self.p0 = np.asarray(cfg.vector(), dtype=float)
        self._sim = replace(cfg.simulation, output_step=max(cfg.simulation.output_step, EVENT_OUTPUT_STEP))
        self._last_takeoff = None

    def config(self, theta) -> Config:
        """``cfg`` with the fitted keys at ``theta`` (validated: a value outside a key's range raises)."""
        return self.cfg.replace(**{k: float(v) for k, v in zip(self.keys, theta, strict=True)})

    def takeoff(self, theta) -> tuple[float, str]:
        """(T, ending) of the jump at ``theta``; :class:`NoTakeoff` if it does not take off. The last
        answer is kept: a search asks for the residuals at a point, then for its Jacobian."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last_takeoff is not None and self._last_takeoff[0] == key:
            return self._last_takeoff[1]
        cfg = self.config(theta)
        res = simulate(replace(cfg, simulation=self._sim))
        if not res.ok:
            raise NoTakeoff(f"the model does not take off at {self.describe(theta)}: {res.reason}")
        self._last_takeoff = (key, (float(res.summary["contact_time"]), str(res.ending)))
        return self._last_takeoff[1]

    def describe(self, theta) -> str:
        return ", ".join(f"{k} = {v:.6g}" for k, v in zip(self.keys, theta, strict=True))

    def evaluate(self, theta, jacobian: bool = True) -> Evaluation:
        """The channels at every sample time (and their derivatives) at ``theta``."""
        theta = np.asarray(theta, dtype=float)
        T, ending = self.takeoff(theta)
        inside = self.t < T - 1e-9  # strictly before T: the grid ends at T itself
        n = int(inside.sum())
        grid = tuple(float(v) for v in self.t[inside] if v > 0.0)  # t = 0 is the touch-down state
        if not grid:
            raise NoTakeoff(f"no sample inside the model's contact (T = {T:.6g} s) at {self.describe(theta)}")
        which = self.model.event_names.index(ending)
        if not jacobian:
            return self._values(theta, T, ending, n, grid, which)
        Y, J, xe, dxe, xdot, ge, dge, gdot, y0, j0 = self._call(grid, which, True, theta, T)
        k = len(self.keys)
        J = J.reshape(4, len(grid), k)  # channel-major rows
        if len(grid) < n:  # the touch-down sample was dropped: put it back from x0
            Y, J = np.hstack([y0, Y]), np.concatenate([j0[:, None, :], J], axis=1)
        dT = -dge.ravel() / float(gdot.ravel()[0])
        xe = xe.ravel()
        dxe_total = dxe + np.outer(xdot.ravel(), dT)  # the take-off state moves with T
        after = self.t[n:] - T
        g = self._gravity(theta)
        values = self._assemble(Y, n, xe, after, g)
        # the derivative of the flight after take-off: the take-off state and T both move with theta
        zeros = np.zeros((len(after), k))
        tail = {"Fx": zeros, "Fy": zeros,
                "x": dxe_total[0] + np.outer(after, dxe_total[2]) - np.outer(np.full_like(after, xe[2]), dT),
                "y": dxe_total[1] + np.outer(after, dxe_total[3]) - np.outer(xe[3] - g * after, dT)}
        jac = {name: np.vstack([J[c, :n, :], tail[name]]) for c, name in enumerate(CHANNEL_ORDER)}
        return Evaluation(theta=theta, values=values, jacobian=jac, contact_time=T, dT=dT, ending=ending,
                          in_contact=n)

    def _values(self, theta, T, ending, n, grid, which) -> Evaluation:
        Y, xe, y0 = self._call(grid, which, False, theta, T)
        if len(grid) < n:
            Y = np.hstack([y0, Y])
        values = self._assemble(Y, n, xe.ravel(), self.t[n:] - T, self._gravity(theta))
        return Evaluation(theta=theta, values=values, jacobian=None, contact_time=T, dT=None,
                          ending=ending, in_contact=n)

    def _gravity(self, theta) -> float:
        """g [m s^-2] at ``theta`` (a fitted key or the config's)."""
        key = "body.gravity"
        if key in self.keys:
            return float(theta[self.keys.index(key)])
        return float(self.p0[PARAM_KEYS.index(key)])

    @staticmethod
    def _assemble(Y, n: int, xe, after, g: float) -> dict[str, np.ndarray]:
        """Each channel: its n values in contact (rows of ``Y``), then the flight after take-off from
        the take-off state ``xe`` at the times ``after`` past T: no force, ballistic positions."""
        tail = {"Fx": np.zeros(len(after)), "Fy": np.zeros(len(after)), "x": xe[0] + xe[2] * after,
                "y": xe[1] + xe[3] * after - 0.5 * g * after ** 2}
        return {name: np.concatenate([Y[c, :n], tail[name]]) for c, name in enumerate(CHANNEL_ORDER)}

    def _call(self, grid, which, derivatives, theta, T) -> list[np.ndarray]:
        """The grid function's outputs; IDAS's corrector can fail at isolated parameter values (seen:
        with 4 sensitivities, at t = 90 ms): ten and a hundred times tighter tolerances take other
        steps. A failure at all three raises (the search then treats the point as failed)."""
        for tightened in (0, 1, 2):
            f = _grid_function(self.structure, self.keys, grid, which, derivatives, tightened)
            try:
                return [np.asarray(a) for a in quietly(f, theta, self.p0, T)]
            except RuntimeError:
                if tightened == 2:
                    raise
