# The optimal angle of attack against the approach speed (the muscle curve of paper Fig. 7),
# v0 = 3, 4, ..., 12 m/s, v0,y = 0; alpha_opt is refined by golden section between grid points.
touchdown:
  vertical_speed: 0.0
study:
  kind: grid
  x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 71}
  y: {key: touchdown.speed, values: [3, 4, 5, 6, 7, 8, 9, 10, 11, 12]}
