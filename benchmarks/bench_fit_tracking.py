"""The fit two ways on the same data, in one process: the toolkit's least squares on IDAS with exact
sensitivities against a tracking formulation in the collocation layer (as OpenSim Moco's MocoTrack:
the measured channels interpolated onto the free-time mesh, one IPOPT solve over the parameters, the
contact time and the whole trajectory).

    python benchmarks/bench_fit_tracking.py

Tracking problem: the collocation NLP of the optimisation layer (Radau, N = 40, d = 3, the same
transcription, bounds and ending constraint) with the fitted parameters as its decisions and the
objective

    rate * [ sum_k sum_j B_j h_k sum_c ((y_c(t_kj) - d_c(t_kj)) / sigma_c)^2
             + sum_c integral_T^end d_c(t)^2 / sigma_c^2 dt ]

where y_c are the model's forces at the collocation points (m times the collocation derivative of
the hip velocity, plus m g for Fy), d_c the data interpolated linearly at t_kj = T tau_kj, and the
second term the measured force left after the model's take-off (rate: samples per second, so the
sum has the scale of the sample-wise chi^2). Three synthetic take-offs (3 % noise) at
different parameters; both start from the same guess, and the tracking problem once more from the
IDAS estimate (what it costs near the answer, and how far its discretised objective moves it).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import casadi as ca
import numpy as np

from longjump_ocp import simulate
from longjump_ocp.config import load_config
from longjump_ocp.fit import estimate, synthesize
from longjump_ocp.fit.section import parse_fit
from longjump_ocp.model import ModelStructure
from longjump_ocp.ocp.problem import Decision, Problem
from longjump_ocp.ocp.solver import nlp_bounds
from longjump_ocp.ocp.transcription import Mesh, Transcription

#: the package code these figures measure (benchmarks/record.py keeps its digest in the record)
MEASURES = (
    "longjump_ocp/fit",
    "longjump_ocp/ocp",
    "longjump_ocp/simulate.py",
    "longjump_ocp/model",
    "longjump_ocp/laws.py",
)

KEYS = ("muscle.max_stress", "muscle.area_ratio")
RANGES = ((1e5, 6e5), (20.0, 300.0))
GUESS = (3e5, 100.0)
CASES = ((2.6e5, 140.0), (3.5e5, 70.0), (2.0e5, 200.0))


def tracking_fit(cfg, data, sigma, guess=GUESS):
    """(estimate, seconds, IPOPT status, iterations) of the tracking problem."""
    t0 = time.perf_counter()
    structure = dataclasses.replace(ModelStructure.from_config(cfg), algebraic="force")
    mesh = Mesh(40, 3, 4.0, 1.0)
    tr = Transcription(structure, KEYS, "tendon_slack", mesh, RANGES, expand=True)
    lay = tr.layout
    W = tr.w
    T = W[lay.w["T"]]
    tau = ca.collocation_points(3, "radau")
    C, _, B = ca.collocation_coeff(tau)
    m, g = cfg.body.mass, cfg.body.gravity
    t = data.t
    rate = 1.0 / float(np.median(np.diff(t)))
    interp = {c: ca.interpolant(c, "linear", [t], data.channels[c]) for c in ("Fx", "Fy")}
    # the measured force after t: the cumulative integral of d^2 from the end backwards
    tail = {}
    for c in ("Fx", "Fy"):
        sq = data.channels[c] ** 2
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (sq[1:] + sq[:-1]) * np.diff(t))])
        tail[c] = ca.interpolant(c + "_tail", "linear", [t], cum[-1] - cum)
    cost = 0
    starts = np.concatenate([[0.0], np.cumsum(tr.fractions)])
    for k in range(mesh.intervals):
        h = tr.fractions[k] * T
        Xs = [W[lay.w["X"][k]]] + [W[lay.w["Xc"][k, j]] for j in range(3)]
        for j in range(3):
            dX = sum(C[i, j] * Xs[i] for i in range(4)) / h  # state derivative at Radau point j
            tk = T * (starts[k] + tr.fractions[k] * float(tau[j]))
            fx, fy = m * dX[2], m * (dX[3] + g)
            cost += float(B[j]) * h * (((fx - interp["Fx"](tk)) / sigma["Fx"]) ** 2
                                       + ((fy - interp["Fy"](tk)) / sigma["Fy"]) ** 2)
    cost += tail["Fx"](T) / sigma["Fx"] ** 2 + tail["Fy"](T) / sigma["Fy"] ** 2
    nlp = {"x": W, "f": rate * cost, "g": tr.g, "p": tr.p_nlp}
    solver = ca.nlpsol("track", "ipopt", nlp, {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8,
                                                         "max_iter": 500}, "print_time": False})
    problem = Problem(decisions=tuple(Decision(k, lo, hi, gu) for k, (lo, hi), gu
                                      in zip(KEYS, RANGES, guess, strict=True)), ending="tendon_slack")
    lbw, ubw, lbg, ubg = nlp_bounds(tr, cfg, problem)
    sim = simulate(cfg.replace(**dict(zip(KEYS, guess, strict=True))))
    w0 = tr.guess_from(np.array(guess), sim.summary["contact_time"], sim.series,
                       tr.model.algebraic_series(sim.series, cfg))
    built = time.perf_counter() - t0
    out = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, p=np.asarray(cfg.vector()))
    st = solver.stats()
    theta = tr.unscaled(np.asarray(out["x"]).ravel()[lay.w["theta"]])
    return theta, time.perf_counter() - t0, built, st["return_status"], st["iter_count"]


def main() -> None:
    cfg = load_config(None)
    print("two parameters (sigma_max, R_A) from Fx, Fy at 1 kHz, 3 % noise given; start (3e5, 100)")
    for n, truth in enumerate(CASES):
        data = synthesize(cfg.replace(**dict(zip(KEYS, truth, strict=True))), noise=0.03, seed=n)
        peak = float(np.max(np.hypot(data.channels["Fx"], data.channels["Fy"])))
        sigma = {"Fx": 0.03 * peak, "Fy": 0.03 * peak}
        ranges = {k: {"min": lo, "max": hi, "guess": gu}
                  for k, (lo, hi), gu in zip(KEYS, RANGES, GUESS, strict=True)}
        spec = parse_fit({"data": "x.csv", "starts": 1, "noise": sigma, "parameters": ranges}, cfg, Path("."))
        t0 = time.perf_counter()
        f = estimate.fit_channels(cfg, spec, data.t, {c: data.channels[c] for c in ("Fx", "Fy")})
        t_idas = time.perf_counter() - t0
        se = estimate.uncertainty(f, spec).std_error
        theta, t_track, t_build, status, iters = tracking_fit(cfg, data, sigma)
        print(f"truth ({truth[0]:.4g}, {truth[1]:.4g}):")
        print(f"  IDAS least squares: ({f.theta[0]:.5g}, {f.theta[1]:.5g}) ± ({se[0]:.3g}, {se[1]:.3g}), "
              f"{t_idas:.2f} s, {f.evaluations} evaluations")
        print(f"  collocation tracking: ({theta[0]:.5g}, {theta[1]:.5g}), {t_track:.2f} s (of which "
              f"building {t_build:.2f} s), IPOPT {status} in {iters} iterations; off the IDAS estimate by "
              f"({(theta[0] - f.theta[0]) / se[0]:+.2f}, {(theta[1] - f.theta[1]) / se[1]:+.2f}) "
              f"standard errors")
        theta, t_track, t_build, status, iters = tracking_fit(cfg, data, sigma, tuple(f.theta))
        print(f"  collocation tracking started at the IDAS estimate: ({theta[0]:.5g}, {theta[1]:.5g}), "
              f"{t_track:.2f} s (of which building {t_build:.2f} s), IPOPT {status} in {iters} iterations; "
              f"off the IDAS estimate by ({(theta[0] - f.theta[0]) / se[0]:+.2f}, "
              f"{(theta[1] - f.theta[1]) / se[1]:+.2f}) standard errors")


if __name__ == "__main__":
    main()
