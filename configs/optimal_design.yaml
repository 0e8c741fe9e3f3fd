# Muscle design and technique: alpha0, R_A and R_l free at fixed m_MTC = 4 kg, tendon strain <= 8 %,
# v0 = 9 m/s, v0,y = 0. R_l is kept >= 0.05: shorter fibres are the regime the paper calls
# unrealistic (they need large pennation angles, which the model leaves out), and the optimum
# otherwise runs to the bound.
touchdown:
  speed: 9.0
  vertical_speed: 0.0
optimize:
  decision:
    touchdown.angle_of_attack: {min: 40, max: 89, guess: 65}
    muscle.area_ratio: {min: 20, max: 1000, guess: 100}             # R_A
    muscle.fibre_length_ratio: {min: 0.05, max: 0.5, guess: 0.16}   # R_l
  max_tendon_strain: 0.08
  intervals: 40
  sweep_guess: 7        # start from the best of a 7 x 7 x 7 batch-engine grid within the strain limit
  # IPOPT's exact Hessian of the Lagrangian is indefinite along the flat alpha0-R_A ridge of this
  # problem: its inertia correction climbs to 1e17 and the steps collapse (rounds end in
  # Error_In_Step_Computation or Restoration_Failed). The quasi-Newton (L-BFGS) Hessian is positive
  # definite by construction and reaches the same optimum in a fraction of the iterations
  # (benchmarks/bench_optimize.py counts them).
  hessian: limited-memory
