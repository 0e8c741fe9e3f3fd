# The paper's knee-angle study: the Fig. 2 jump with the touch-down knee angle phi0 = 150, 160, 170 deg
# (paper: -38 / -19 cm, take-off angle -4 / -2 deg, energy ratio +3.2 / +1.7 % against 170 deg).
study:
  kind: grid
  x: {key: touchdown.knee_angle, values: [150, 155, 160, 165, 170, 175]}   # phi0 [deg]
