"""The physiological domain: each limit's verdict against quantities recomputed independently from
the simulated series (geometry and the laws, not the model's measure expressions), the batch
kernel's tracked extremes against IDAS (a second integrator), studies' masks and figures, and the
config's limits (off, changed, refused in one line)."""

from __future__ import annotations

import numpy as np
import pytest

import longjump_ocp as lj
from longjump_ocp import batch, plausibility
from longjump_ocp.config import PARAM_KEYS, ConfigError, load_config

WEAK = ["body.mass=90", "muscle.max_stress=2.7e5"]  # a weak muscle: its longest jump folds the leg
ALPHA = "touchdown.angle_of_attack"


@pytest.fixture(scope="module")
def flat_leg():
    return lj.simulate(load_config("optimal_technique", [*WEAK, f"{ALPHA}=20"]))


def _independent(res) -> dict:
    """The limits' quantities from the series by geometry and the config alone."""
    cfg, s = res.config, res.series
    l_leg = np.hypot(s["x"], s["y"])
    knee = np.degrees(2 * np.arcsin(np.minimum(l_leg / (2 * cfg.body.segment_length), 1.0)))
    f_max = cfg.geometry.F_max
    keep = knee <= 178.0  # (F_G is singular at full extension; see docs/model.md)
    l_f = cfg.geometry.l_f
    return {"knee_angle": knee.min(), "fibre_strain": (np.max(s["l_CE"]) - l_f) / l_f,
            "tendon_strain": np.max(s["eps_SE"]),
            "mtc_force": np.max(s["F_SE"]) / (cfg.muscle.eccentric_enhancement * f_max),
            "grf": np.max(np.asarray(s["F_G"])[keep]) / (cfg.body.mass * cfg.body.gravity),
            "contact_time": s["t"][-1]}


def test_the_flat_leg_jump_is_implausible_and_names_the_limits_it_breaks(flat_leg):
    v = flat_leg.plausibility
    assert not v["plausible"]
    broken = {k for k, e in v["limits"].items() if not e["ok"]}
    assert broken == {"knee_angle", "fibre_strain", "tendon_strain", "mtc_force"}
    truth = _independent(flat_leg)
    for name, e in v["limits"].items():
        assert e["value"] == pytest.approx(truth[name], rel=1e-6, abs=1e-9), name
        assert e["limit"] == getattr(flat_leg.config.plausibility, name)
    assert truth["knee_angle"] < 50 and truth["mtc_force"] > 2  # the regime the limits exclude
    text = plausibility.text_lines(v)[0]
    assert text.startswith("NOT PLAUSIBLE") and "smallest knee angle 48.32 < 90 deg" in text


def test_the_fig2_jump_keeps_every_limit_with_its_values_independent():
    res = lj.simulate("fig2")
    v = res.plausibility
    # (every limit but the foot's: the two-segment leg has no ankle)
    foot_only = {"ankle_angle", "achilles_strain"}
    assert v["plausible"] and set(v["limits"]) == set(plausibility.LIMITS) - foot_only
    truth = _independent(res)
    for name, e in v["limits"].items():
        assert e["value"] == pytest.approx(truth[name], rel=1e-6, abs=1e-9), name
    assert v["flags"]["record_distance"] == {"value": res.summary["distance"], "limit": 8.95, "ok": True}


def test_a_limit_can_be_changed_or_switched_off_and_a_bad_one_is_refused_in_one_line(flat_leg):
    cfg = flat_leg.config
    off = cfg.replace(**{f"plausibility.{k}": None for k in plausibility.LIMITS})
    v = plausibility.verdict(off, plausibility.simulation_values(flat_leg))
    assert v["plausible"] and v["limits"] == {}
    loose = cfg.replace(**{"plausibility.knee_angle": 40.0})
    v = plausibility.verdict(loose, plausibility.simulation_values(flat_leg))
    assert v["limits"]["knee_angle"]["ok"] and not v["plausible"]  # the other limits still hold
    for bad in ("plausibility.knee_angle=200", "plausibility.tendon_strain=0", "plausibility.grf=yes"):
        with pytest.raises(ConfigError) as exc:
            load_config("fig2", [bad])
        msg = str(exc.value)
        assert "\n" not in msg and bad.split("=")[0] in msg and "or null (off)" in msg


def test_the_spring_mass_model_is_judged_on_what_it_has():
    res = lj.simulate(load_config("fig2", ["model=spring_mass"]))
    assert set(res.plausibility["limits"]) == {"grf", "contact_time"}


def test_the_batch_kernel_tracks_the_extremes_that_idas_finds():
    """Second integrator: the kernel's extremes at its step ends against IDAS's on its series."""
    cfg = load_config("optimal_technique", WEAK)
    designs = [{ALPHA: 20.0}, {ALPHA: 45.0}, {ALPHA: 68.7}, {ALPHA: 85.0},
               {ALPHA: 62.0, "touchdown.speed": 11.0, "muscle.area_ratio": 200.0}]
    P = np.tile(np.asarray(cfg.vector(), dtype=float)[:, None], (1, len(designs)))
    for j, d in enumerate(designs):
        for k, v in d.items():
            P[PARAM_KEYS.index(k), j] = v
    out = batch.run_checked(cfg, P)
    # (the ground reaction force of a knee-extension ending peaks where the measure stops, at 178
    # deg: there both integrators resolve it only to their sampling, a few per cent)
    tol = {"knee_angle": 0.05, "fibre_strain": 2e-3, "tendon_strain": 2e-4, "mtc_force": 5e-3}
    for j, d in enumerate(designs):
        values = plausibility.simulation_values(lj.simulate(cfg.replace(**d)))
        for name, t in tol.items():
            assert out["extreme_" + name][j] == pytest.approx(values[name], abs=t), (d, name)
        assert out["extreme_grf"][j] == pytest.approx(values["grf"], rel=0.08), d
    mask = plausibility.jump_mask(cfg, out)
    assert mask.tolist() == [0, 0, 1, 1, 1]


def test_a_sweep_marks_shades_and_avoids_the_implausible_cells(tmp_path):
    from longjump_ocp.plotting.study import contour
    from longjump_ocp.studies import Axis, Study, run_study

    cfg = load_config("optimal_technique", WEAK)
    study = Study("grid", Axis(ALPHA, tuple(np.linspace(20, 88, 18))),
                  Axis("touchdown.speed", (8.0, 9.0, 10.0)))
    res = run_study(cfg, study)
    took = np.isfinite(res.results["distance"])
    assert res.plausible.shape == res.results["distance"].shape
    # each cell's mask is the verdict of its IDAS jump at a few cells on both sides of the boundary
    for i, j in ((1, 0), (1, 5), (1, 10), (1, 17)):
        jump = lj.simulate(cfg.replace(**{ALPHA: study.x.values[j], "touchdown.speed": study.y.values[i]}))
        assert bool(res.plausible[i, j]) == jump.plausibility["plausible"], (i, j)
    assert np.any(took & (res.plausible == 0)) and np.any(res.plausible == 1)
    # the ridge runs through plausible cells, also where a longer implausible jump exists (10 m/s)
    assert all(entry["alpha_opt"] > 50 for entry in res.alpha_opt)
    assert res.alpha_opt[2]["distance"] < np.nanmax(res.results["distance"][2])
    fig = contour(res)
    assert any(getattr(c, "get_gid", lambda: None)() == "implausible" for c in fig.axes[0].get_children())
    res.save(tmp_path / "s")
    again = lj.StudyResult.load(tmp_path / "s")
    assert np.array_equal(again.plausible, res.plausible)
    assert "plausible" in res.to_xarray()


def test_a_design_dataset_carries_the_plausible_mask():
    from longjump_ocp.studies import load_study, run_design, summary

    cfg, study = load_study("factorial_4d")
    ds = run_design(cfg, study)
    took = np.isfinite(ds.distance.values)
    assert set(np.unique(ds.plausible.values)) <= {0, 1}
    assert not np.any((ds.plausible.values == 1) & ~took)
    doc = summary(ds)
    assert doc["plausible"] == int((ds.plausible.values == 1).sum())
    best = doc["distance_max_plausible"]
    assert best == pytest.approx(float(np.max(ds.distance.values[ds.plausible.values == 1])))



def test_a_distance_beyond_the_human_record_is_flagged_but_not_a_broken_limit():
    """The all-round design at 12 m/s jumps 14.3 m: the model has left what humans do."""
    res = lj.simulate(load_config("fig2", ["touchdown.speed=12", "touchdown.vertical_speed=0",
                                           "muscle.area_ratio=191", "muscle.fibre_length_ratio=0.05",
                                           f"{ALPHA}=50.87"]))
    v = res.plausibility
    flag = v["flags"]["record_distance"]
    assert flag["value"] == res.summary["distance"] > 14 and not flag["ok"]
    assert "flag: distance, against the human record" in "\n".join(plausibility.text_lines(v))
