# Paper Fig. 6C: distance over the angle of attack and R_l = l_f / l_MTC at v0 = 9 m/s, v0,y = 0.
touchdown:
  speed: 9.0
  vertical_speed: 0.0
study:
  kind: grid
  x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 71}
  y: {key: muscle.fibre_length_ratio, values: [0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.125, 0.15, 0.2, 0.25, 0.3]}
