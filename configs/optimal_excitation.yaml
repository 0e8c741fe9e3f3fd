# Is full activation optimal, as the paper assumes? alpha0 and the excitation u(t) (one value per
# collocation interval, in [0, 1]) free, with first-order activation dynamics and 60 % preactivation
# (the level the paper discusses), v0 = 9 m/s, v0,y = 0. The excitation starts from 0.8.
touchdown:
  speed: 9.0
  vertical_speed: 0.0
activation:
  dynamics: true
  preactivation: 0.6
  excitation: 0.8        # the starting guess of the control
optimize:
  decision:
    touchdown.angle_of_attack: {min: 20, max: 89, guess: 66}
  controls:
    activation.excitation: {min: 0, max: 1}
  max_iter: 300
