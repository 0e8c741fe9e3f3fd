# Paper Fig. 6A: distance over the angle of attack and the muscle-tendon mass m_MTC, at the Fig. 2
# muscle design and v0 = 9 m/s (vertical touch-down velocity zero, as in all the paper's studies).
touchdown:
  speed: 9.0
  vertical_speed: 0.0
study:
  kind: grid
  x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 71}   # alpha0 [deg], 0.5 deg
  y: {key: muscle.mass, start: 1, stop: 10, num: 19}                  # m_MTC [kg]
