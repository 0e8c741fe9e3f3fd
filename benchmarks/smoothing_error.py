"""The smoothing error of the distance against the smoothing widths, and what the exact check costs.

    python benchmarks/smoothing_error.py [--quick]

1. For the Fig. 2 jump and twelve corner designs: the distance on the exact piecewise laws (IDAS,
   ``smoothing.exact: true``) beside the batch kernel on the same laws at a 0.02 ms step (an
   independent integrator), then the smoothing error (IDAS on the smoothed laws - IDAS on the exact
   ones) at each strain width and each velocity width, the other at its default. ``-`` where one of
   the two runs does not take off.
2. What the exact check adds to ``simulate`` on the Fig. 2 jump: ``simulate`` against
   ``simulate_without_check``, interleaved, best and median of 20.

``--quick``: the Fig. 2 jump only. docs/numerics.md quotes the figures.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from longjump_ocp import config, load_config, simulate  # noqa: E402
from longjump_ocp.batch import run_checked  # noqa: E402
from longjump_ocp.simulate import simulate_without_check  # noqa: E402

#: The corner designs: changes to the Fig. 2 jump (the IDAS retry's design, fast, slow and steep
#: jumps, thick and thin tendons, long and short fibres, a compliant tendon, a heavy muscle,
#: activation dynamics, the force-length law).
DESIGNS = {
    "fig2": {},
    "retry design": {"muscle.density": 770, "muscle.mass": 7.13, "muscle.fibre_length_ratio": 0.044},
    "fast (12 m/s)": {"touchdown.speed": 12.0},
    "slow (3 m/s)": {"touchdown.speed": 3.0},
    "steep (75 deg)": {"touchdown.angle_of_attack": 75.0},
    "thick tendon": {"muscle.area_ratio": 20.0},
    "thin tendon": {"muscle.area_ratio": 400.0},
    "long fibres": {"muscle.fibre_length_ratio": 0.3},
    "short fibres": {"muscle.fibre_length_ratio": 0.04},
    "compliant tendon": {"muscle.tendon_compliance": 2.0},
    "heavy muscle": {"muscle.mass": 10.0},
    "activation": {"activation.dynamics": True, "activation.preactivation": 0.6},
    "force-length": {"muscle.force_length": True},
}
#: The widths measured, beyond the allowed range too (that is where the range ends and why).
WIDTHS = (1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1)


def _allow_wide_widths() -> None:
    """Let the two widths go beyond their allowed range in this process (the config refuses them
    otherwise), so that the table shows what lies beyond the range."""
    original = config._coerce

    def coerce(key, f, value):
        if key in ("smoothing.strain_width", "smoothing.velocity_width"):
            return float(value)
        return original(key, f, value)

    config._coerce = coerce


def _distance(cfg) -> float | None:
    """The IDAS distance of ``cfg`` on its own laws (None: no take-off)."""
    return simulate_without_check(cfg).summary["distance"]


def error_table(designs: dict) -> None:
    base = load_config("fig2")
    print(f"{'design':<18} {'exact [m]':>10} {'kernel - IDAS':>14}   smoothing error [m] at width "
          + "  ".join(f"{w:g}" for w in WIDTHS))
    worst = {key: [0.0] * len(WIDTHS) for key in ("strain_width", "velocity_width")}
    for name, changes in designs.items():
        cfg = base.replace(**changes)
        exact = _distance(cfg.replace(**{"smoothing.exact": True}))
        fine = cfg.replace(**{"smoothing.exact": True, "batch.step": 2e-5})
        kernel = run_checked(fine, np.asarray(fine.vector(), dtype=float)[:, None])["distance"][0]
        print(f"{name:<18} {exact:>10.5f} {kernel - exact:>+14.1e}")
        for key in worst:
            cells = []
            for j, w in enumerate(WIDTHS):
                d = _distance(cfg.replace(**{f"smoothing.{key}": w}))
                if d is None:
                    cells.append("-")
                    worst[key][j] = float("inf")
                else:
                    cells.append(f"{d - exact:+.1e}")
                    worst[key][j] = max(worst[key][j], abs(d - exact))
            print(f"  {key:<16} " + "  ".join(f"{c:>8}" for c in cells))
    for key, values in worst.items():
        print(f"largest |error| over the designs, {key}: "
              + ", ".join(f"{w:g}: {'no take-off' if v == float('inf') else f'{v:.1e} m'}"
                          for w, v in zip(WIDTHS, values, strict=True)))


def check_cost(repeats: int = 20) -> None:
    cfg = load_config("fig2")
    simulate(cfg)  # (integrators built)
    plain, checked = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        simulate_without_check(cfg)
        plain.append(time.perf_counter() - t)
        t = time.perf_counter()
        simulate(cfg)
        checked.append(time.perf_counter() - t)
    plain.sort()
    checked.sort()
    mid = repeats // 2
    best, median = checked[0] / plain[0] - 1, checked[mid] / plain[mid] - 1
    print(f"simulate fig2: {1e3 * plain[0]:.0f} ms without the exact check, {1e3 * checked[0]:.0f} ms with "
          f"it (best of {repeats}: +{best:.0%}; median +{median:.0%})")


if __name__ == "__main__":
    _allow_wide_widths()
    error_table({"fig2": {}} if "--quick" in sys.argv else DESIGNS)
    check_cost()
