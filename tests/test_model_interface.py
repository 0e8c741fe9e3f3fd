"""The model interface and the one status vocabulary: every registered model implements the
interface, no layer outside the models asks which model it has, and every status any layer can
produce is a member of :class:`longjump_ocp.model.Status`."""

from __future__ import annotations

import json
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from longjump_ocp import load_config, simulate
from longjump_ocp.batch import METHODS, STATUS, BatchEngine, run_checked
from longjump_ocp.config import PARAM_KEYS, Config
from longjump_ocp.model import (
    CODE,
    MODELS,
    TAKEOFF_CODES,
    Event,
    ModelStructure,
    Status,
    build_model,
    from_code,
)
from longjump_ocp.studies import Axis, Study, run_study

PACKAGE = Path(__file__).resolve().parents[1] / "longjump_ocp"
#: one plain config per registered model, at a jump that takes off (vertical speed 0: the
#: spring-mass comparison is made without it)
#: each model at the defaults (the leg with a foot with its knee ahead of the ball-hip line: the
#: paper's 170 deg is refused for it)
CONFIGS = {name: ["touchdown.vertical_speed=0", f"model={name}"]
           + (["touchdown.knee_angle=150"] if name == "with_foot" else []) for name in MODELS}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_model_implements_the_interface(name):
    m = build_model(ModelStructure(kind=name))
    assert m.name == name and m.structure.kind == name
    assert m.nx == len(m.state_names) == m.x.shape[0] and m.state_names[:4] == ("x", "y", "vx", "vy")
    assert m.nz == len(m.algebraic_names) == m.z.shape[0]
    assert m.p.shape[0] == len(PARAM_KEYS)
    assert m.ode.shape[0] == m.nx and m.alg.shape[0] == m.nz and m.quad.shape[0] == len(m.quad_names)
    assert set(m.dae_dict()) == {"x", "z", "p", "ode", "alg", "quad"}
    assert m.dae_dict(time_scaled=True)["p"].shape[0] == len(PARAM_KEYS) + 1
    # events: records, names, take-offs among them (the regular one first), one Function row each
    assert all(isinstance(e, Event) and isinstance(e.status, Status) and e.meaning for e in m.event_records)
    assert m.takeoff_events and set(m.takeoff_events) <= set(m.event_names)
    assert all(m.event(n).status.takeoff for n in m.takeoff_events)
    assert m.events.size1_out(0) == len(m.event_names)
    # outputs: the Function has exactly output_names, and each expression is the Function's row
    assert m.outputs.size1_out(0) == len(m.output_names) == len(set(m.output_names))
    p = np.asarray(load_config(None, CONFIGS[name]).vector(), dtype=float)
    x0, zg = (np.asarray(v, dtype=float).ravel() for v in m.initial(p))
    z0 = np.asarray(m.consistent_z(zg, x0, p), dtype=float).ravel()
    assert np.allclose(np.asarray(m.dae_function(x0, z0, p)[1]).ravel(), 0, atol=1e-10)
    y = np.asarray(m.outputs(x0, z0, p)).ravel()
    for i, n in enumerate(m.output_names):
        f = ca.Function("o", [m.x, m.z, m.p], [m.output_expression(n)])
        assert float(f(x0, z0, p)) == pytest.approx(y[i], rel=1e-14, abs=1e-14), n
    g = np.asarray(m.events(x0, z0, p)).ravel()
    for i, n in enumerate(m.event_names):
        f = ca.Function("e", [m.x, m.z, m.p], [m.event_expression(n)])
        assert float(f(x0, z0, p)) == pytest.approx(g[i], abs=1e-14), n
    assert len(m.event_floors(Config().simulation)) == len(m.event_names)
    # the consistent-z Function is public and agrees with consistent_z
    zf = np.asarray(m.consistent_z_function(zg, np.r_[x0, p]), dtype=float).ravel()
    assert np.allclose(zf, z0)
    # energies for checkers: the touch-down leg is unloaded
    # (within 1e-6 J: the foot's moment balance, smoothed, strains its tendons by ~1e-5 at touch-down)
    assert float(m.elastic_energy(x0, z0, p)) == pytest.approx(0.0, abs=1e-6)
    assert m.geometry_function.n_in() == 1
    with pytest.raises(ValueError, match="output 'nope'"):
        m.output_expression("nope")
    with pytest.raises(ValueError, match="event 'nope'"):
        m.event_expression("nope")


def test_the_spring_mass_model_has_only_its_own_states_events_and_outputs():
    m = build_model(ModelStructure(kind="spring_mass"))
    assert m.state_names == ("x", "y", "vx", "vy") and m.nz == 0
    assert m.event_names == ("spring_release", "hip_on_ground")
    assert m.takeoff_events == ("spring_release",)
    assert not {"F_MTC", "F_CE", "eps_SE", "eps_CE", "knee_angle", "l_CE", "activation"} & set(m.output_names)
    two = build_model(ModelStructure())
    assert two.takeoff_events == ("tendon_slack", "knee_extension")


@pytest.mark.parametrize("name", sorted(MODELS))
def test_each_model_simulated_by_idas_and_the_batch_kernel_agrees(name):
    """Status and distance of the same jumps from IDAS and from the batch kernel (run_checked)."""
    base = load_config(None, CONFIGS[name] + ["smoothing.exact=true"])
    # (the leg with a foot takes off over a narrower band of angles: flatter legs buckle, steeper
    # ones put the knee on the force line)
    angles = (55.0, 60.0, 65.0) if name == "with_foot" else (45.0, 60.0, 70.0)
    cfgs = [base.replace(**{"touchdown.angle_of_attack": a}) for a in angles]
    P = np.array([c.vector() for c in cfgs]).T
    out = run_checked(base, P)
    for j, c in enumerate(cfgs):
        ref = simulate(c).summary
        assert ref["status"] == "takeoff", ref["reason"]
        assert STATUS[int(out["status"][j])] == ref["ending"]
        assert out["distance"][j] == pytest.approx(ref["distance"], rel=1e-3)


def test_the_batch_kernel_labels_a_spring_mass_take_off_spring_release():
    """On the old kernel the spring-mass take-off came back as tendon_slack (code 1)."""
    cfg = load_config(None, CONFIGS["spring_mass"])
    ref = simulate(cfg).summary
    out = BatchEngine.for_config(cfg).run(np.array([cfg.vector()]).T, 0.5, 30.0)
    assert ref["ending"] == "spring_release"
    assert STATUS[int(out["status"][0])] == "spring_release" == ref["ending"]
    assert int(out["status"][0]) in TAKEOFF_CODES


def test_batch_codes_round_trip_through_the_enum():
    assert sorted(STATUS) == list(range(len(Status)))
    for s in Status:
        assert from_code(s.code) is s and CODE[s.value] == s.code and STATUS[s.code] is s
        assert Status(s.value) is s and s == s.value and json.loads(json.dumps(s)) == s.value
    # the codes saved studies hold keep their meaning
    assert [STATUS[c] for c in range(11)] == [
        "in_contact", "tendon_slack", "knee_extension", "hip_on_ground", "knee_collapse",
        "numerical_failure", "no_takeoff", "not_long_jump", "eccentric_limit", "integrator_failure",
        "unresolved"]
    assert set(TAKEOFF_CODES) == {s.code for s in Status if s.takeoff and s is not Status.TAKEOFF}
    with pytest.raises(ValueError, match="status code 99"):
        from_code(99)


# jumps that end in every way simulate and the kernel know (the knee collapses at a steep knee floor,
# the hip reaches the ground at a flat angle, the time runs out, a backward take-off)
_ENDINGS = [[], ["touchdown.angle_of_attack=85"], ["simulation.min_knee_angle=160"],
            ["touchdown.angle_of_attack=20", "touchdown.speed=2"], ["simulation.t_max=0.01"],
            ["touchdown.angle_of_attack=10", "touchdown.speed=3", "touchdown.vertical_speed=-2",
             "simulation.min_knee_angle=1"]]
_PRODUCED = set()


@pytest.mark.parametrize("changes", _ENDINGS)
def test_every_status_simulate_and_run_checked_produce_is_an_enum_member_with_its_reason(changes):
    cfg = load_config(None, changes)
    s = simulate(cfg).summary
    status = s["status"]
    assert isinstance(status, Status)
    if status == Status.TAKEOFF:
        assert isinstance(s["ending"], Status) and s["ending"].takeoff
        assert s["reason"] == s["ending"].reason
    elif status in (Status.KNEE_COLLAPSE, Status.NO_TAKEOFF, Status.HIP_ON_GROUND):
        assert s["reason"] == status.explain(floor=cfg.simulation.min_knee_angle, t_max=cfg.simulation.t_max)
    out = run_checked(cfg, np.array([cfg.vector()]).T)
    kernel = from_code(out["status"][0])
    assert kernel == (s["ending"] if status == Status.TAKEOFF else status)
    if METHODS[int(out["method"][0])] != "idas":  # the kernel's reason is the enum's text
        sim = cfg.simulation
        assert out["reason"][0].startswith(kernel.explain(floor=sim.min_knee_angle, t_max=sim.t_max) + " (")
    _PRODUCED.add(status if status != Status.TAKEOFF else s["ending"])


def test_the_endings_above_cover_every_way_a_two_segment_contact_ends():
    if len(_PRODUCED) < len(_ENDINGS):
        pytest.skip("run with the parametrised test above")
    assert _PRODUCED == {Status.TENDON_SLACK, Status.KNEE_EXTENSION, Status.KNEE_COLLAPSE,
                         Status.NOT_LONG_JUMP, Status.NO_TAKEOFF, Status.HIP_ON_GROUND}


def test_studies_produce_enum_codes_only():
    cfg = load_config(None, ["touchdown.vertical_speed=0"])
    res = run_study(cfg, Study("grid", Axis("touchdown.angle_of_attack", (20.0, 60.0, 89.0)),
                               Axis("touchdown.speed", (2.0, 9.0))))
    assert all(isinstance(from_code(c), Status) for c in np.ravel(res.status))
    assert all(isinstance(k, Status) for k in res.reason_counts())


def test_no_layer_outside_the_models_branches_on_the_model_kind():
    """The model kind is looked at only by the model registry (model/) and the config schema."""
    # (a study's kind, ``study.kind``, is something else)
    kinds = "(spring_mass|two_segment)"
    pattern = re.compile(rf"""[=!]=\s*["']{kinds}["']|["']{kinds}["']\s*[=!]=|"""
                         r"""(structure|model)\.kind\b|\bcfg\.model\s*(==|!=|in\b)|\.model\]|"""
                         r"""RELEASE\[|isinstance\([^)]*(SpringMass|TwoSegment)Model""")
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith(("model/", "config/")):
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{rel}:{i}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def test_the_spring_mass_summary_has_no_tendon_knee_or_fibre_rows(capsys):
    from longjump_ocp.cli import main

    res = simulate(load_config(None, CONFIGS["spring_mass"]))
    keys = res.summary_keys()
    assert not {"max_tendon_strain", "min_knee_angle", "peak_mtc_force", "max_fibre_strain",
                "fibre_shortening_until", "work_CE"} & set(keys)
    assert {"distance", "peak_grf", "contact_time", "energy_ratio"} <= set(keys)
    for k in set(res.summary) - set(keys) - {"status", "ending", "reason", "smoothing_check"}:
        assert res.summary[k] is None, k
    fig2 = str(PACKAGE.parent / "configs" / "fig2.yaml")
    assert main(["simulate", fig2, "--set", "model=spring_mass", "--set", "touchdown.vertical_speed=0"]) == 0
    text = capsys.readouterr().out
    for row in ("max_tendon_strain", "min_knee_angle", "peak_mtc_force", "max_fibre_strain"):
        assert row not in text
    assert "distance" in text and "peak_grf" in text
    # the two-segment summary keeps every row
    assert main(["simulate", fig2]) == 0
    assert "max_tendon_strain" in capsys.readouterr().out


def test_spring_mass_figures_skip_the_muscle_panels(tmp_path):
    from longjump_ocp.plotting import jump as plots

    res = simulate(load_config(None, CONFIGS["spring_mass"]))
    assert plots.available_figures(res) == ("fig3b",)
    paths = plots.save_figures(res, tmp_path)
    assert [p.name for p in paths] == ["fig3b.png"]
    fig = plots.figure_panel(res)
    gids = {t.get_gid() for ax in fig.axes for t in ax.texts}
    assert {"fig2a_unavailable", "fig2b_unavailable", "fig4_unavailable", "fig3a_unavailable"} <= gids


def test_a_take_off_event_must_be_named_by_its_status():
    """Was (found by adding a model): a take-off event named unlike its status made optimize and the
    sensitivities look the event up by the status and fail with a raw ValueError."""
    from longjump_ocp.model import Event, SpringMassModel, Status

    class Renamed(SpringMassModel):
        event_records = (Event("my_release", "leg compression", Status.SPRING_RELEASE),
                         SpringMassModel.event_records[1])

    with pytest.raises(TypeError, match="named by its status"):
        Renamed(ModelStructure(kind="spring_mass"))


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_each_model_declares_the_unit_of_every_series_a_simulation_writes(kind, tmp_path):
    """The model says the units (its class attribute ``units``); the CSV header of a jump's folder
    carries them, for every series of every structure (the force form and activation included)."""
    from longjump_ocp.model import UNITS

    structures = [ModelStructure(kind=kind)]
    if kind == "two_segment":
        structures += [ModelStructure(kind=kind, algebraic="force"),
                       ModelStructure(kind=kind, activation=True)]
    for structure in structures:
        model = build_model(structure)
        for name in ("t", *model.state_names, *model.algebraic_names, *model.quad_names, *model.output_names):
            assert model.units[name] == UNITS[name], (kind, name)
    res = simulate(load_config(None, CONFIGS[kind]))
    header = (res.save(tmp_path / "r") / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == [f"{n} [{UNITS[n]}]" for n in res.series], header
    assert UNITS["F_G"] == "N" and UNITS["knee_angle"] == "deg" and UNITS["W_CE"] == "J"


def test_a_model_without_a_unit_for_an_output_is_refused():
    from longjump_ocp.model import SpringMassModel

    class Unitless(SpringMassModel):
        units = {k: v for k, v in SpringMassModel.units.items() if k != "P_leg"}

    with pytest.raises(TypeError, match="no unit in its units for P_leg"):
        Unitless(ModelStructure(kind="spring_mass"))


def test_an_ending_the_model_does_not_have_is_refused_in_one_line():
    from longjump_ocp.config import ConfigError, load_config
    from longjump_ocp.ocp import parse_problem

    cfg = load_config(None, ["model=spring_mass"])
    with pytest.raises(ConfigError, match="optimize.ending.*knee_extension"):
        parse_problem({"decision": {"touchdown.angle_of_attack": {"min": 20, "max": 80}},
                       "ending": "knee_extension"}, cfg)
    assert parse_problem({"decision": {"touchdown.angle_of_attack": {"min": 20, "max": 80}},
                          "ending": "spring_release"}, cfg).ending == "spring_release"


def _damped_spring():
    """A test-only model: the spring-mass leg with a damper, F_G = k (l0 - l) - c l', its damping
    c = 50 N s/m per unit of ``muscle.hill_constant`` (a key the spring-mass model does not use,
    borrowed so that no config key has to be added). Dissipative: its damper is the model's
    ``source_power``, the work the energy check accounts for."""
    from longjump_ocp.model import SpringMassModel

    class DampedSpring(SpringMassModel):
        name = "damped_spring_test"
        output_names = (*SpringMassModel.output_names, "P_damper")
        units = {**SpringMassModel.units, "P_damper": "W"}
        source_power = "P_damper"

        def _build(self):
            super()._build()
            px, py, vx, vy = (self.x[i] for i in range(4))
            m, g = self.par("body.mass"), self.par("body.gravity")
            c = 50.0 * self.par("muscle.hill_constant")
            l_leg = ca.sqrt(px * px + py * py)
            l_dot = (px * vx + py * vy) / l_leg
            f_g = self.named["F_G"] - c * l_dot
            self.ode = ca.vertcat(vx, vy, f_g * px / (m * l_leg), f_g * py / (m * l_leg) - g)
            self.named["F_G"] = f_g
            self.named["P_leg"] = self.quad = f_g * l_dot
            self.named["P_damper"] = -c * l_dot * l_dot

    return DampedSpring


def test_a_dissipative_explicit_model_passes_the_batch_energy_check(monkeypatch):
    """Was (found by adding a damped model): an explicit model with a ``source_power`` crashed the
    batch kernel (IndexError); without one every jump failed the energy check and fell back to IDAS."""
    from longjump_ocp import config, model

    cls = _damped_spring()
    monkeypatch.setitem(model.MODELS, cls.name, cls)
    monkeypatch.setattr(config.parameters, "MODELS", (*config.MODELS, cls.name))
    cfg = load_config(None, [f"model={cls.name}", "touchdown.vertical_speed=0"])
    alphas = np.array([45.0, 55.0, 65.0])
    P = np.tile(np.asarray(cfg.vector())[:, None], (1, len(alphas)))
    P[PARAM_KEYS.index("touchdown.angle_of_attack")] = alphas
    out = run_checked(cfg, P)
    assert [METHODS[int(i)] for i in out["method"]] == ["batch"] * 3  # settled by the kernel itself
    for j, a in enumerate(alphas):
        ref = simulate(cfg.replace(**{"touchdown.angle_of_attack": float(a)}))
        assert ref.ok and ref.ending == "spring_release"
        assert out["distance"][j] == pytest.approx(ref.summary["distance"], rel=1e-3)
        # the damper took energy out, and IDAS's balance shows the same loss as the kernel's
        assert ref.summary["energy_ratio"] < 0.99


def test_a_path_limit_on_a_quantity_the_model_lacks_is_refused():
    """Was: ``optimize.max_tendon_strain`` with the spring-mass model silently bounded the spring's
    compression instead."""
    from longjump_ocp.config import ConfigError
    from longjump_ocp.ocp import parse_problem

    cfg = load_config(None, ["model=spring_mass"])
    section = {"decision": {"touchdown.angle_of_attack": {"min": 20, "max": 80}}, "max_tendon_strain": 0.05}
    with pytest.raises(ConfigError, match="optimize.max_tendon_strain = 0.05: the spring_mass model has no"):
        parse_problem(section, cfg)
    assert parse_problem(section, load_config(None)).max_tendon_strain == 0.05


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_every_model_is_twice_differentiable_at_touch_down(kind):
    """The collocation's IPOPT needs the Hessian of the DAE at touch-down, where the leg is unloaded
    (found by adding a model with F ~ compression^1.5: IDAS and the sweeps ran, the optimisation
    stopped at once with Invalid_Number_Detected)."""
    model = build_model(ModelStructure(kind=kind, algebraic="force"))
    p = np.asarray(load_config(None, CONFIGS[kind]).vector())
    x0, z0 = (np.asarray(v, dtype=float).ravel() for v in model.initial(p))
    xz = ca.vertcat(model.x, model.z)
    f = ca.sum1(ca.vertcat(model.ode, model.alg))
    hess = ca.Function("h", [model.x, model.z, model.p], [ca.hessian(f, xz)[0]])
    assert np.all(np.isfinite(np.asarray(hess(x0, z0, p))))


def test_activation_dynamics_with_the_spring_mass_model_is_refused(capsys):
    """Was: ``--set model=spring_mass --set activation.dynamics=true`` ran without the activation."""
    from longjump_ocp.cli import main

    assert main(["simulate", "fig2", "--set", "model=spring_mass", "--set", "activation.dynamics=true"]) == 2
    assert "the spring_mass model has no muscle to activate" in capsys.readouterr().err


def test_the_two_model_registries_agree():
    """config.MODELS (what the ``model`` key accepts) and model.MODELS (what builds them)."""
    from longjump_ocp import config

    assert set(config.MODELS) == set(MODELS)
