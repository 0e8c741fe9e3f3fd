# Paper Fig. 6B: distance over the angle of attack and R_A = A_f / A_t at v0 = 9 m/s, v0,y = 0.
touchdown:
  speed: 9.0
  vertical_speed: 0.0
study:
  kind: grid
  x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 71}
  y: {key: muscle.area_ratio, values: [10, 20, 30, 40, 50, 60, 80, 100, 120, 140, 160, 180, 200]}
