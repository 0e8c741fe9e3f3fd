# Paper Fig. 5: jumping distance, energy ratio and take-off angle over the angle of attack alpha0 and
# the approach speed v0 (vertical touch-down velocity zero, as in all the paper's studies).
touchdown:
  vertical_speed: 0.0
study:
  kind: grid
  x: {key: touchdown.angle_of_attack, start: 50, stop: 85, num: 100}   # alpha0 [deg]
  y: {key: touchdown.speed, start: 3, stop: 12, num: 100}              # v0 [m/s]
