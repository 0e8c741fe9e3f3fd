# One muscle for every speed: R_A and R_l shared by v0 = 6, 8, 10, 12 m/s, alpha0 per speed, tendon strain <= 8 %.
# The muscle design problem of optimal_design.yaml posed over four touch-down speeds at once (v0,y = 0,
# m_MTC = 4 kg): the area ratio R_A and the fibre length ratio R_l take one value for all four, the angle
# of attack alpha0 is chosen anew at each speed, and the objective is the equally weighted mean of the
# four distances. Each speed has its own contact phase, ending and tendon-strain limit.
touchdown:
  speed: 9.0
  vertical_speed: 0.0
optimize:
  decision:
    touchdown.angle_of_attack: {min: 40, max: 89, guess: 60}
    muscle.area_ratio: {min: 20, max: 1000, guess: 100}             # R_A
    muscle.fibre_length_ratio: {min: 0.05, max: 0.5, guess: 0.16}   # R_l
  max_tendon_strain: 0.08
  intervals: 40
  sweep_guess: 7        # start from the best point of a batch-kernel grid (7 per decision, per speed)
scenarios:
  shared: [muscle.area_ratio, muscle.fibre_length_ratio]
  cases:
    - {name: "6 m/s", set: {touchdown.speed: 6}}
    - {name: "8 m/s", set: {touchdown.speed: 8}}
    - {name: "10 m/s", set: {touchdown.speed: 10}}
    - {name: "12 m/s", set: {touchdown.speed: 12}}
