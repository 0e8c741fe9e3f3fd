# The muscle curve of the paper's Fig. 7 by optimisation: alpha_opt against v0 = 12, 11, ..., 3 m/s
# (v0,y = 0), each solve warm-started from its neighbour's optimum. Below about 5.5 m/s the optimum
# ends with the knee fully extended before the tendon unloads.
touchdown:
  vertical_speed: 0.0
  speed: 12.0
optimize:
  decision:
    touchdown.angle_of_attack: {min: 20, max: 89, guess: 66}
  continuation:
    key: touchdown.speed
    values: [12, 11, 10, 9, 8, 7, 6, 5, 4, 3]
