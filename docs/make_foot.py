"""The numbers of docs/foot.md: the leg with a foot against the paper's two-segment leg at the
Fig. 2 conditions, the touch-down postures it takes off from, and alpha_opt against speed (IDAS,
exact check on; ~3 min on 2 cores). Run: ``python docs/make_foot.py`` (writes docs/foot.json and
prints the tables)."""

from __future__ import annotations

import json
import math
import sys
from collections import Counter
from multiprocessing import Pool
from pathlib import Path

import numpy as np

import longjump_ocp as lj

ROWS = ("distance", "contact_time", "peak_mtc_force", "peak_ankle_force", "peak_grf", "y_E", "takeoff_angle_deg",
        "min_knee_angle", "min_ankle_angle", "max_achilles_strain", "work_CE", "work_CE_A")


def _theta(cfg) -> float:
    """The angle [deg] at the knee between shank and ball of the with_foot leg at touch-down."""
    b = math.radians(cfg.foot.ankle_angle)
    l, l_f = cfg.body.segment_length, cfg.foot.length
    return math.degrees(math.atan2(l_f * math.sin(b), l - l_f * math.cos(b)))


def _jump(changes: dict) -> dict:
    try:
        cfg = lj.load_config(changes.pop("config")).replace(**changes)
    except lj.ConfigError as e:
        return {"status": "refused", "reason": str(e)}
    s = lj.simulate(cfg).summary
    return {"status": str(s["status"]), **{k: s.get(k) for k in ROWS}}


def main() -> None:
    foot = lj.load_config("foot_fig2")
    theta = _theta(foot)
    cases = {"two_segment, knee 170 deg (the paper's Fig. 2)": {"config": "fig2"},
             f"two_segment, knee {foot.touchdown.knee_angle + theta:.1f} deg (the foot's thigh-to-ball angle)":
                 {"config": "fig2", "touchdown.knee_angle": foot.touchdown.knee_angle + theta},
             "with_foot, knee 155 deg, ankle 120 deg (configs/foot_fig2.yaml)": {"config": "foot_fig2"}}
    rng = np.random.default_rng(0)
    postures = [{"config": "foot_fig2", "foot.ankle_angle": float(rng.uniform(95, 170)),
                 "touchdown.knee_angle": float(rng.uniform(140, 170))} for _ in range(int(sys.argv[1]) if
                                                                             len(sys.argv) > 1 else 60)]
    alphas = np.arange(40.0, 82.5, 2.5)
    speeds = (6.0, 9.0, 12.0)
    scan = [{"config": "foot_fig2", "touchdown.speed": v, "touchdown.angle_of_attack": float(a)}
            for v in speeds for a in alphas]
    scan2 = [{"config": "fig2", "touchdown.speed": v, "touchdown.angle_of_attack": float(a)}
             for v in speeds for a in alphas]
    with Pool(2) as pool:
        fig2 = dict(zip(cases, pool.map(_jump, [dict(c) for c in cases.values()]), strict=True))
        posture = pool.map(_jump, [dict(c) for c in postures])
        alpha = pool.map(_jump, [dict(c) for c in scan])
        alpha2 = pool.map(_jump, [dict(c) for c in scan2])
    counts = Counter(p["status"] for p in posture)

    def optimum(runs):
        out = {}
        for i, v in enumerate(speeds):
            d = np.array([r["distance"] if r.get("distance") else np.nan for r in runs[i * len(alphas):(i + 1) * len(alphas)]])
            k = int(np.nanargmax(d)) if np.isfinite(d).any() else None
            out[str(v)] = None if k is None else {"alpha_opt": float(alphas[k]), "distance": float(d[k]),
                                                  "takes_off": int(np.isfinite(d).sum())}
        return out

    data = {"fig2": fig2, "theta": theta, "postures": dict(counts), "n_postures": len(postures),
            "posture_samples": [{**{k: v for k, v in p.items() if k != "config"}, "status": r["status"],
                                 "distance": r.get("distance")} for p, r in zip(postures, posture, strict=True)],
            "alpha_step": 2.5, "alpha_opt_with_foot": optimum(alpha), "alpha_opt_two_segment": optimum(alpha2)}
    Path(__file__).with_name("foot.json").write_text(json.dumps(data, indent=1, default=float) + "\n")
    for name, r in fig2.items():
        print(name, {k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
    print("postures:", dict(counts), "of", len(postures))
    print("alpha_opt with_foot:", data["alpha_opt_with_foot"])
    print("alpha_opt two_segment:", data["alpha_opt_two_segment"])


if __name__ == "__main__":
    main()
