"""The numbers of docs/foot.md: the leg with a foot against the paper's two-segment leg at the
Fig. 2 conditions and the touch-down postures it takes off from (IDAS, exact check on), and alpha_opt
against speed on the Fig. 5 grid (the checked batch kernel); ~3 min on 2 cores. Run:
``python docs/make_foot.py [POSTURES]`` (writes docs/foot.json and prints the tables)."""

from __future__ import annotations

import json
import sys
from collections import Counter
from multiprocessing import Pool
from pathlib import Path

import numpy as np

import longjump_ocp as lj
from longjump_ocp.config.parameters import foot_knee_angle
from longjump_ocp.model import from_code
from longjump_ocp.studies.design import load_study

ROWS = ("distance", "contact_time", "peak_mtc_force", "peak_ankle_force", "peak_grf", "y_E",
        "takeoff_angle_deg", "min_knee_angle", "min_ankle_angle", "max_achilles_strain", "work_CE",
        "work_CE_A")


def _jump(changes: dict) -> dict:
    try:
        cfg = lj.load_config(changes.pop("config")).replace(**changes)
    except lj.ConfigError as e:
        return {"status": "refused", "reason": str(e)}
    s = lj.simulate(cfg).summary
    return {"status": str(s["status"]), **{k: s.get(k) for k in ROWS}}


def _ridge(sweep) -> dict:
    """speed [m/s, 2 decimals] -> (alpha_opt [deg], its distance [m]) of a grid sweep's ridge."""
    out = {}
    for r in sweep.alpha_opt:
        out[f"{r['y']:.2f}"] = (r["alpha_opt"], r["distance"])
    return out


def main() -> None:
    foot = lj.load_config("foot_fig2")
    theta = foot_knee_angle(foot)
    cases = {"two_segment, knee 170 deg (the paper's Fig. 2)": {"config": "fig2"},
             f"two_segment, knee {foot.touchdown.knee_angle + theta:.1f} deg (the foot's thigh-to-ball "
             "angle)":
                 {"config": "fig2", "touchdown.knee_angle": foot.touchdown.knee_angle + theta},
             "with_foot, knee 155 deg, ankle 120 deg (configs/foot_fig2.yaml)": {"config": "foot_fig2"}}
    rng = np.random.default_rng(0)
    postures = [{"config": "foot_fig2", "foot.ankle_angle": float(rng.uniform(95, 170)),
                 "touchdown.knee_angle": float(rng.uniform(140, 170))} for _ in range(int(sys.argv[1]) if
                                                                             len(sys.argv) > 1 else 60)]
    with Pool(2) as pool:
        fig2 = dict(zip(cases, pool.map(_jump, [dict(c) for c in cases.values()]), strict=True))
        posture = pool.map(_jump, [dict(c) for c in postures])
    counts = Counter(p["status"] for p in posture)

    ridges = {}
    for label, over in (("two_segment", []), ("with_foot", ["model=with_foot", "touchdown.knee_angle=155"])):
        cfg, study = load_study("fig5", over)
        sweep = lj.run_study(cfg, study)
        counts_k = Counter(str(from_code(int(c))) for c in np.asarray(sweep.status).ravel())
        ridges[label] = {"endings": dict(counts_k), "alpha_opt": _ridge(sweep)}
    data = {"fig2": fig2, "theta": theta, "postures": dict(counts), "n_postures": len(postures),
            "posture_samples": [{**{k: v for k, v in p.items() if k != "config"}, "status": r["status"],
                                 "distance": r.get("distance")}
                                for p, r in zip(postures, posture, strict=True)],
            "fig5": ridges}
    Path(__file__).with_name("foot.json").write_text(json.dumps(data, indent=1, default=float) + "\n")
    for name, r in fig2.items():
        print(name, {k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
    print("postures:", dict(counts), "of", len(postures))
    for label, r in ridges.items():
        print(label, r["endings"])
        for v in ("6.00", "7.00", "8.00", "9.00", "10.00", "11.00", "12.00"):
            print("  ", v, r["alpha_opt"].get(v))


if __name__ == "__main__":
    main()
