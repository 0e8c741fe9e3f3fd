"""The answer of configs/design_across_speeds.yaml for the docs: the best all-round muscle design
over v0 = 6, 8, 10, 12 m/s against the best design at each speed alone.

    python benchmarks/design_across_speeds.py

1. The four-scenario problem (R_A and R_l shared, alpha0 per speed, tendon strain <= 8 %), timed
   (the NLP build, the starts, the IDAS re-simulations and the 2N refinement included).
2. Each speed's own design optimum (alpha0, R_A and R_l free at that speed alone).
3. Each speed's own design used at every speed, alpha0 re-optimised there (technique only).

Writes docs/design_across_speeds.json (every number the page states), the table of
docs/design_across_speeds.md (between its markers) and docs/img/design_across_speeds.png.
tests/test_scenarios.py checks the page against the JSON and the JSON against IDAS.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from longjump_ocp.ocp import optimize  # noqa: E402
from longjump_ocp.ocp.scenarios import (  # noqa: E402
    answer_table,
    load_scenarios,
    optimize_scenarios,
    per_scenario_optima,
)

DOCS = ROOT / "docs"
#: the package code the page's figures measure (its digest is kept in the JSON, checked by the tests)
MEASURES = (
    "longjump_ocp/ocp",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)
ALPHA = "touchdown.angle_of_attack"


def main() -> None:
    cfg, design = load_scenarios(ROOT / "configs" / "design_across_speeds.yaml")
    t0 = time.perf_counter()
    res = optimize_scenarios(cfg, design)
    elapsed = time.perf_counter() - t0
    if not res.ok:
        raise SystemExit(f"the four-scenario problem failed: {res.summary['reason']}")
    # each speed alone, all three decisions free: the same solve path with one scenario and nothing
    # shared (tests/test_scenarios.py holds one scenario equal to the single problem)
    singles = per_scenario_optima(cfg, design)
    per_speed = []
    for i, s in enumerate(singles):
        if s.ok:
            per_speed.append({"decision": s.decision, "distance": s.distance, "method": "collocation",
                              "resimulated": s.summary["resimulated_distance"]})
        else:  # (seen at 6 m/s: the own optimum ends by full knee extension, where IPOPT fails)
            per_speed.append(idas_search(cfg, design, i, s.summary["reason"]))
    speeds = [dict(sc.values)["touchdown.speed"] for sc in design.scenarios]
    # each speed's own design at every speed, alpha0 re-optimised (technique only)
    cross = []
    for single in per_speed:
        design_values = {k: single["decision"][k] for k in design.shared}
        row = []
        for i in range(len(speeds)):
            prob = design.problem_of(i)
            alpha = next(d for d in prob.decisions if d.key == ALPHA)
            guess = res.decisions[i][ALPHA]
            prob = dataclasses.replace(prob, decisions=(dataclasses.replace(alpha, guess=guess),))
            c = design.config_of(cfg, i).replace(**design_values)
            r = optimize(c, prob.with_settings(refine_check=False))
            row.append(r.summary["resimulated_distance"] if r.ok else
                       alpha_scan(c, alpha, prob.max_tendon_strain))
        cross.append(row)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from record import digest

    data = {
        "code": {"measures": list(MEASURES), "sha256": digest(MEASURES)},
        "speeds": speeds,
        "weights": [float(w) for w in design.weights],
        "all_round": {
            "shared": res.summary["shared"],
            "alpha": [r["decision"][ALPHA] for r in res.summary["scenarios"]],
            "distance": [r["distance"] for r in res.summary["scenarios"]],
            "resimulated": [r["resimulated_distance"] for r in res.summary["scenarios"]],
            "max_tendon_strain": [r["max_tendon_strain"] for r in res.summary["scenarios"]],
            "objective": res.summary["objective"],
            "resimulated_objective": res.summary["resimulated_objective"],
            "refinement_change": res.summary.get("refinement_change"),
            "iterations": res.summary["iterations"],
            "seconds": elapsed,
        },
        "per_speed": per_speed,
        "cross": cross,
    }
    (DOCS / "design_across_speeds.json").write_text(json.dumps(data, indent=2) + "\n")
    page = DOCS / "design_across_speeds.md"
    text = page.read_text(encoding="utf-8")
    head, rest = text.split("<!-- table -->", 1)
    _, tail = rest.split("<!-- /table -->", 1)
    page.write_text(f"{head}<!-- table -->\n{answer_table(data)}\n<!-- /table -->{tail}", encoding="utf-8")
    figure(data, DOCS / "img" / "design_across_speeds.png")
    print(answer_table(data))
    print(f"four-scenario problem: {elapsed:.1f} s in this process, "
          f"{data['all_round']['iterations']} iterations")


def alpha_scan(c, alpha, limit: float) -> float | None:
    """The best IDAS distance over alpha0 within the tendon-strain limit, where the technique-only
    collocation did not converge: a 0.5 deg scan of alpha0's range, then 0.02 deg around its best."""
    import numpy as np

    from longjump_ocp import simulate

    def best(values):
        out = []
        for a in values:
            r = simulate(c.replace(**{ALPHA: float(a)}))
            ok = r.ok and r.summary["max_tendon_strain"] <= limit
            out.append((r.summary["distance"] if ok else -np.inf, float(a)))
        return max(out)

    d, a = best(np.arange(alpha.lower, alpha.upper + 1e-9, 0.5))
    if not np.isfinite(d):
        return None
    d, _ = best(np.arange(max(alpha.lower, a - 0.5), min(alpha.upper, a + 0.5) + 1e-9, 0.02))
    return float(d)


def idas_search(cfg, design, i: int, why: str) -> dict:
    """Speed i's own best design where the collocation did not converge: Nelder-Mead on IDAS
    simulations over the decisions (scaled to [0, 1]), the tendon-strain limit and the bounds as
    rejections, from the best point of the batch-kernel grid of every decision at that speed."""
    import numpy as np
    from scipy.optimize import minimize

    from longjump_ocp import simulate
    from longjump_ocp.ocp.solver import sweep_start

    alone = design.alone(i)
    c = design.config_of(cfg, i)
    dec = {d.key: d for d in alone.problem.decisions}
    keys = alone.keys
    lo = np.array([dec[k].lower for k in keys])
    span = np.array([dec[k].upper - dec[k].lower for k in keys])
    limit = alone.problem_of(0).max_tendon_strain

    def distance(s):
        if np.any(s < 0) or np.any(s > 1):
            return np.inf
        r = simulate(c.replace(**dict(zip(keys, map(float, lo + span * s), strict=True))))
        if not r.ok or r.summary["max_tendon_strain"] > limit:
            return np.inf
        return -r.summary["distance"]

    start = sweep_start(c, alone.problem_of(0), design.settings.sweep_guess or 7)
    s0 = (np.array([start[k] for k in keys]) - lo) / span
    best = minimize(distance, s0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6, "maxfev": 600})
    theta = dict(zip(keys, map(float, lo + span * best.x), strict=True))
    return {"decision": theta, "distance": -float(best.fun), "resimulated": -float(best.fun),
            "method": f"Nelder-Mead on IDAS ({best.nfev} simulations); the collocation: {why}"}


def figure(data: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = data["speeds"]
    own = [p["resimulated"] for p in data["per_speed"]]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    a.plot(v, own, "ko", ms=7, label="each speed's own best design")
    a.plot(v, data["all_round"]["resimulated"], "C3s-", label="all-round design (R_A, R_l shared)")
    for j, row in enumerate(data["cross"]):
        a.plot(v, row, "--", color=f"C{j}", lw=0.8, alpha=0.8, label=f"design best at {v[j]:g} m/s")
    a.set_xlabel("touch-down speed v0 [m/s]")
    a.set_ylabel("distance [m]")
    a.legend(fontsize=7)
    a.set_title("distance (alpha0 optimal at each speed)", fontsize=9)
    b.axhline(0, color="k", lw=0.8)
    b.plot(v, [100 * (x - o) for x, o in zip(data["all_round"]["resimulated"], own, strict=True)], "C3s-",
           label="all-round design")
    for j, row in enumerate(data["cross"]):
        b.plot(v, [100 * (x - o) if x is not None else float("nan") for x, o in zip(row, own, strict=True)],
               "--", color=f"C{j}", lw=0.8, label=f"design best at {v[j]:g} m/s")
    b.set_xlabel("touch-down speed v0 [m/s]")
    b.set_ylabel("against that speed's own best design [cm]")
    b.set_yscale("symlog", linthresh=1.0)  # the all-round losses are cm, a slow design's at 12 m/s m
    b.set_title("what each speed gives up (symmetric log scale)", fontsize=9)
    b.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
