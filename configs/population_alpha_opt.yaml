# Population study: alpha_opt and the longest jump over 128 muscle designs drawn from distributions.
# For every design, the angle of attack alpha_opt in [50, 75] deg of its longest jump is searched on
# the batch engine (an 11-angle grid, 9 angles between the best one's neighbours, a fitted maximum:
# about 44 jumps' worth per design); the design's own jump runs at the config's angle (65 deg).
# Outputs: alpha_opt [deg], distance_opt [m], alpha_opt_at_edge, besides the usual ones. A few weak designs jump further
# at flat angles (below 45 deg) than near 60: their alpha_opt sits at the bracket's end and is
# flagged by alpha_opt_at_edge (the count is printed).
touchdown:
  speed: 9.0               # v0 [m/s]
  vertical_speed: 0.0      # v0,y [m/s]
  angle_of_attack: 65.0    # alpha0 [deg] of each design's own jump
study:
  kind: monte_carlo
  distributions:
    muscle.mass: {lognormal: {mean: 4, sd: 1}}                 # m_MTC [kg]
    muscle.max_stress: {normal: {mean: 3.0e5, sd: 5.0e4}}      # sigma_max [N m^-2]
    muscle.area_ratio: {lognormal: {mean: 100, sd: 25}}        # R_A [-]
    muscle.fibre_length_ratio: {uniform: {min: 0.05, max: 0.15}}  # R_l [-]
  samples: 128
  seed: 2001
  chunk: 32
  alpha_opt: [50, 75]
