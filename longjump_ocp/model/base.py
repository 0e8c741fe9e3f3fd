"""The model interface: what every take-off model provides, so that no layer (IDAS, the batch
kernel, collocation, sensitivities, results) needs to know which model it has.

A model is a semi-explicit DAE in CasADi SX symbols, time t [s] from touch-down::

    x' = ode(x, z, p),   0 = alg(x, z, p),   q' = quad(x, z, p)

A model (a subclass of :class:`Model`) provides

- ``name``: its config ``model`` value; ``structure``: the :class:`ModelStructure` it was built for;
- ``state_names`` / ``nx`` and ``algebraic_names`` / ``nz`` (``nz`` may be 0); the first four states
  are always the hip's position and velocity (x, y, vx, vy) [m, m/s] relative to the foot, which
  is what :func:`takeoff_quantities` reads;
- the symbols ``x``, ``z``, ``p`` (``p``: every numeric config key, in the order of
  :data:`longjump_ocp.config.PARAM_KEYS`, config units) and the expressions ``ode``, ``alg``,
  ``quad`` (named ``quad_names``, work [J]), with :attr:`Model.dae_function` and
  :meth:`Model.dae_dict`;
- named events (``event_names``, one :class:`Event` record each in ``event_records``): functions
  positive during a regular contact whose zero crossing ends it; :attr:`Model.takeoff_events` names the
  take-off events, the regular one first (it is armed only once it has been positive); a take-off
  event is named by the :class:`~longjump_ocp.model.status.Status` it gives (a jump's ``ending``
  is that status, and every layer finds the event by it), so a new take-off adds its member to
  ``Status``; an event that is ``singular`` (the model is singular at its crossing) is approached,
  not reached, by the fixed-step kernel and the collocation;
  :meth:`Model.event_expression` gives each one's SX expression, :attr:`Model.events` all of them as one
  Function, :meth:`Model.event_floors` what the simulation settings subtract from them;
- outputs: ``output_names`` (only the outputs the model really has; SI units, angles in degrees),
  :meth:`Model.output_expression` and the Function :attr:`Model.outputs`;
- ``initial`` (p -> touch-down x0 and a z0 guess), :meth:`Model.consistent_z` and the Function
  :attr:`Model.consistent_z_function` (Newton on ``alg``), ``geometry_function`` (p -> derived constants);
- for checkers: :meth:`Model.elastic_energy` (energy stored in the leg [J]), ``source_power`` (the
  output that is the power of the model's actuator, or None) and
  :meth:`Model.equilibrium_mismatch` (relative residual of ``alg``, 0 without algebraic unknowns), and
  :meth:`Model.diagnose_failure` (why an integrator fails at a state, where the model knows);
- for the batch kernel's IMEX step: ``stiff`` (a :class:`StiffPart`, or None for a model
  integrated explicitly; its state is never one of the first four).

A new model subclasses :class:`Model`, sets the class attributes (``name``, the names, the
``event_records``), implements ``_build`` and ``elastic_energy``, and is added to
``longjump_ocp.model.MODELS``; every layer then takes it as it is (``tests/test_model_interface.py``
checks the interface for every registered model).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType

import casadi as ca

from ..config import PARAM_KEYS, Config
from .status import Status

#: The units of the series every model has: time and the body's state.
BODY_UNITS: Mapping[str, str] = MappingProxyType({"t": "s", "x": "m", "y": "m", "vx": "m/s", "vy": "m/s"})


@dataclass(frozen=True)
class ModelStructure:
    """The structural (non-numeric) choices a model is built for; numeric values go through ``p``."""

    kind: str = "two_segment"
    exact: bool = False
    strain_width: float = 1e-4
    velocity_width: float = 1e-4
    force_length: bool = False
    #: the algebraic unknown: "velocity" (v_CE, the paper's form) or "force" (f = F_CE/(F_max f_L),
    #: with v_CE from the inverse force-velocity law: bounded and well conditioned near the
    #: eccentric plateau, where v_CE is not; used by the collocation layer)
    algebraic: str = "velocity"
    #: first-order activation dynamics: a sixth differential state a (config section ``activation``)
    activation: bool = False

    @classmethod
    def from_config(cls, cfg: Config) -> ModelStructure:
        s = cfg.smoothing
        return cls(kind=cfg.model, exact=s.exact, strain_width=s.strain_width,
                   velocity_width=s.velocity_width, force_length=cfg.muscle.force_length,
                   activation=cfg.activation.dynamics)


@dataclass(frozen=True)
class Event:
    """One named event of a model: its function is positive during a regular contact.

    ``status``: what its crossing means (a take-off ending, or why there is no take-off);
    ``floor``: the ``simulation`` setting subtracted from the function (times ``floor_scale``,
    the setting's unit in the function's), or None; ``singular``: the model is singular at the
    crossing, so a fixed-step integrator closes in on it instead of stepping across.
    """

    name: str
    meaning: str
    status: Status
    floor: str | None = None
    floor_scale: float = 1.0
    singular: bool = False

    @property
    def takeoff(self) -> bool:
        """Whether the crossing is a take-off."""
        return self.status.takeoff


@dataclass(frozen=True)
class Measure:
    """A quantity along the contact whose extreme a plausibility limit bounds."""

    sense: int  #: +1: its largest value counts; -1: its smallest
    doc: str  #: what it is, with its unit


#: Every path measure a model may have (``Model.measure_expr`` gives a model's own): the extremes
#: over the contact that the plausibility limits bound, the same expressions in IDAS, the batch
#: kernel and the collocation.
MEASURES = {
    "knee_angle": Measure(-1, "smallest knee angle phi [deg]"),
    "fibre_strain": Measure(1, "largest fibre strain eps_CE = (l_CE - l_f) / l_f [-]"),
    "tendon_strain": Measure(1, "largest tendon strain eps_SE [-]"),
    "mtc_force": Measure(1, "largest muscle-tendon force over the fibres' maximal eccentric "
                               "force, F_MTC / (N_ECC F_max) [-]"),
    "grf": Measure(1, "largest ground reaction force in body weights, F_G / (m g) [-]"),
    "ankle_angle": Measure(-1, "smallest ankle angle beta [deg]"),
    "achilles_strain": Measure(1, "largest Achilles tendon strain eps_SE,A [-]"),
}


@dataclass(frozen=True)
class StiffPart:
    """The stiff part of a model for an IMEX step: the differential state ``state`` whose
    derivative is the (single) algebraic unknown z, and a bounded monotone variable for the
    safeguarded Newton iteration on the algebraic equation: ``to_bounded(z, p)`` increases with
    z, ``from_bounded(f, p)`` is its inverse, and ``bounds(p)`` the open interval (lo, hi) of f."""

    state: str | tuple[str, ...]  #: one state, or several contiguous ones (one per fibre)
    to_bounded: Callable
    from_bounded: Callable
    bounds: Callable

    @property
    def states(self) -> tuple[str, ...]:
        """The stiff states as a tuple."""
        return (self.state,) if isinstance(self.state, str) else tuple(self.state)


class Model:
    """Shared machinery of every model; a subclass fills in its symbols and expressions in
    ``_build`` (see the module docstring for the interface)."""

    name: str = ""
    state_names: tuple[str, ...] = ()
    algebraic_names: tuple[str, ...] = ()
    quad_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    event_records: tuple[Event, ...] = ()
    #: the output that is the actuator's power [W] (its work is checked against the energy), or None
    source_power: str | None = None
    stiff: StiffPart | None = None
    #: its laws have kinks that the ``smoothing`` section smooths (``ModelStructure.exact`` matters)
    smoothed: bool = False
    #: measures whose limit is a row of its own in the collocation although a path row could carry
    #: it (the foot's take-off row is the sum of two tendon strains, not the knee's tendon strain)
    own_limit_rows: frozenset = frozenset()
    #: the exact check's detection grid step [s] for this model, or None for the default
    #: (``simulate.EXACT_CHECK_STEP``): a model whose endings can be crossed and left within a
    #: fraction of a millisecond needs a finer one
    exact_check_step: float | None = None
    #: the unit of each of its series: time, every state, algebraic unknown, quadrature and output
    #: that any structure of the model has (SI, angles in degrees, ``-`` for a ratio)
    units: Mapping[str, str] = BODY_UNITS

    def __init__(self, structure: ModelStructure):
        self.structure = structure
        self.state_names = self._state_names()
        self.nx = len(self.state_names)
        self.nz = len(self.algebraic_names)
        self.x = ca.SX.sym("x", self.nx)
        self.z = ca.SX.sym("z", self.nz)
        self.p = ca.SX.sym("p", len(PARAM_KEYS))
        self.measure_expr = {}
        self._build()
        unitless = [n for n in ("t", *self.state_names, *self.algebraic_names, *self.quad_names,
                                *self.output_names) if n not in self.units]
        if unitless:
            raise TypeError(f"{type(self).__name__}: no unit in its units for {', '.join(unitless)}")
        missing = set(self.output_names) ^ set(self.named)
        if missing:
            raise TypeError(f"{type(self).__name__}: outputs and output_names differ in {sorted(missing)}")
        for e in self.event_records:  # a jump's ``ending`` is the status: it must name its event
            if e.takeoff and e.name != e.status.value:
                raise TypeError(f"{type(self).__name__}: take-off event {e.name!r} gives status "
                                f"{e.status.value!r}; a take-off event is named by its status")

    # ------------------------------------------------------------------ what a model fills in
    def _state_names(self) -> tuple[str, ...]:
        return self.state_names

    def _build(self) -> None:
        """Set ``ode``, ``alg``, ``quad``, ``named`` (output name -> SX), ``event_expr`` (one row
        per event), ``x0_expr``, ``z0_guess_expr``, ``geometry`` (an object of SX constants) and
        ``measure_expr`` (the :data:`MEASURES` the model has: name -> SX)."""
        raise NotImplementedError

    def elastic_energy(self, x, z, p):
        """Elastic energy stored in the leg at (x, z) [J] (zero when unloaded)."""
        raise NotImplementedError

    def equilibrium_mismatch(self, x, z, p):
        """Relative residual of the algebraic equations at (x, z) [-]; 0 without any."""
        return 0 * x[0]

    def diagnose_failure(self, t: float, x, z, p) -> tuple[Status, str] | None:
        """(status, reason) when an integrator fails at time ``t`` [s] in state (x, z) (numbers)
        for a reason the model knows (e.g. its algebraic equation losing its solution), else None."""
        return None

    # ------------------------------------------------------------------ for the collocation layer
    def algebraic_range(self, cfg: Config) -> tuple[float, float] | None:
        """Bounds (lower, upper) of every algebraic unknown in an NLP for ``cfg``'s values, or None
        (free)."""
        return None

    def algebraic_series(self, series: dict, cfg: Config):
        """The algebraic unknowns (nz, len(t)) along a simulated trajectory ``series`` (the
        :class:`~longjump_ocp.results.SimulationResult` series) in this structure's formulation."""
        return [series[name] for name in self.algebraic_names]

    # ------------------------------------------------------------------ plausibility measures
    @property
    def measure_names(self) -> tuple[str, ...]:
        """The :data:`MEASURES` this model has, in that order."""
        return tuple(k for k in MEASURES if k in self.measure_expr)

    @cached_property
    def measures(self) -> ca.Function:
        """(x, z, p) -> the model's :attr:`measure_names` at one instant (each signed so that the
        largest value along the contact is the extreme: a minimum enters negated)."""
        signed = [MEASURES[k].sense * self.measure_expr[k] for k in self.measure_names]
        return ca.Function("measures", [self.x, self.z, self.p], [ca.vertcat(*signed)])

    def limit_row(self, name: str, limit: float):
        """An SX expression of (x, z, p) that is <= 0 exactly where measure ``name`` keeps ``limit``,
        for the collocation's path constraints: the signed difference, unless the model has a
        smoother equivalent (the NLP's Hessian sees its curvature at every collocation point)."""
        return MEASURES[name].sense * (self.measure_expr[name] - limit)

    def limit_implied(self, name: str, cfg: Config, free: tuple[str, ...]) -> bool:
        """Whether ``cfg``'s other plausibility constraints already keep measure ``name`` within its
        limit whatever the keys ``free`` (the decisions) are, so that its row would only burden
        the NLP. None is, unless the model knows better."""
        return False

    # ------------------------------------------------------------------ derived, shared
    #: The position of a config key in ``p`` (:data:`~longjump_ocp.config.PARAM_KEYS`).
    param_index = staticmethod(PARAM_KEYS.index)

    def par(self, key: str):
        """The symbol of config key ``key`` inside ``p``."""
        return self.p[PARAM_KEYS.index(key)]

    @property
    def event_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.event_records)

    @property
    def takeoff_events(self) -> tuple[str, ...]:
        """Names of the take-off events, the regular one first."""
        return tuple(e.name for e in self.event_records if e.takeoff)

    @cached_property
    def used_keys(self) -> tuple[int, ...]:
        """The rows of ``p`` (:data:`~longjump_ocp.config.PARAM_KEYS`) that the model's DAE, touch-down
        state, events or outputs depend on: derivatives with respect to the others are zero (the
        sections of other models), so a sensitivity needs no direction along them."""
        exprs = ca.vertcat(self.ode, self.alg, self.quad, self.x0_expr, self.z0_guess_expr, self.event_expr,
                           *[ca.SX(v) for v in self.named.values()])
        return tuple(i for i in range(self.p.numel()) if ca.depends_on(exprs, self.p[i])
                     or PARAM_KEYS[i] in ("body.mass", "body.gravity"))

    def event(self, name: str) -> Event:
        """The :class:`Event` record ``name``; ValueError naming the model's events otherwise."""
        for e in self.event_records:
            if e.name == name:
                return e
        raise ValueError(f"event {name!r}: the {self.name} model has {', '.join(self.event_names)}")

    def event_expression(self, name: str):
        """The SX expression (of ``x``, ``z``, ``p``) of event ``name``, before any floor."""
        self.event(name)
        return self.event_expr[self.event_names.index(name)]

    def output_expression(self, name: str):
        """The SX expression (of ``x``, ``z``, ``p``) of output ``name``."""
        if name not in self.named:
            raise ValueError(f"output {name!r}: the {self.name} model has {', '.join(self.output_names)}")
        return self.named[name]

    def event_floors(self, sim) -> list[float]:
        """What the simulation settings ``sim`` subtract from each event function (event order)."""
        return [getattr(sim, e.floor) * e.floor_scale if e.floor else 0.0 for e in self.event_records]

    @cached_property
    def dae_function(self) -> ca.Function:
        """(x, z, p) -> (ode, alg)."""
        return ca.Function("dae", [self.x, self.z, self.p], [self.ode, self.alg],
                           ["x", "z", "p"], ["ode", "alg"])

    @cached_property
    def outputs(self) -> ca.Function:
        """(x, z, p) -> column of ``output_names``."""
        return ca.Function("outputs", [self.x, self.z, self.p],
                           [ca.vertcat(*[self.named[n] for n in self.output_names])], ["x", "z", "p"], ["y"])

    def outputs_of(self, names) -> ca.Function:
        """(x, z, p) -> the outputs ``names`` (a subset of ``output_names``), in that order."""
        return ca.Function("outputs_of", [self.x, self.z, self.p],
                           [ca.vertcat(*[self.output_expression(n) for n in names])], ["x", "z", "p"], ["y"])

    @cached_property
    def events(self) -> ca.Function:
        """(x, z, p) -> the event functions, one row per ``event_names`` entry."""
        return ca.Function("events", [self.x, self.z, self.p], [self.event_expr], ["x", "z", "p"], ["g"])

    @cached_property
    def geometry_function(self) -> ca.Function:
        """p -> derived constants of the model (e.g. A_t, ..., F_max, v_max), named outputs."""
        names = list(vars(self.geometry))
        return ca.Function("geometry", [self.p], [getattr(self.geometry, n) for n in names], ["p"], names)

    def geometry_value(self, name: str, p):
        """Derived constant ``name`` of :attr:`geometry_function` at ``p`` (symbolic or numeric)."""
        return self.geometry_function(p)[list(vars(self.geometry)).index(name)]

    @cached_property
    def initial(self) -> ca.Function:
        """p -> (x0, z0 guess): the touch-down state."""
        return ca.Function("initial", [self.p], [self.x0_expr, self.z0_guess_expr], ["p"], ["x0", "z0"])

    @cached_property
    def consistent_z_function(self) -> ca.Function:
        """(z guess, [x; p]) -> z solving ``alg`` at (x, p) (CasADi rootfinder, Newton, abstol
        1e-13; differentiable). Without algebraic unknowns, the empty z."""
        if not self.nz:
            zg, xp = ca.SX.sym("z", 0), ca.SX.sym("xp", self.nx + len(PARAM_KEYS))
            return ca.Function("alg_solve", [zg, xp], [zg])
        g = ca.Function("alg", [self.z, ca.vertcat(self.x, self.p)], [self.alg])
        return ca.rootfinder("alg_solve", "newton", g, {"abstol": 1e-13})

    def consistent_z(self, z_guess, x, p):
        """z solving the algebraic equation at (x, p) by Newton from ``z_guess``."""
        return self.consistent_z_function(z_guess, ca.vertcat(x, p))

    def dae_dict(self, time_scaled: bool = False) -> dict:
        """The DAE as CasADi's integrator dict; ``time_scaled`` appends the duration T to ``p``
        and integrates over tau in [0, 1] (t = T tau), so one integrator serves any duration."""
        if not time_scaled:
            return {"x": self.x, "z": self.z, "p": self.p, "ode": self.ode, "alg": self.alg,
                    "quad": self.quad}
        T = ca.SX.sym("T")
        return {"x": self.x, "z": self.z, "p": ca.vertcat(self.p, T), "ode": T * self.ode,
                "alg": self.alg, "quad": T * self.quad}
