# Optimal angle of attack by direct collocation: alpha0 free, phi0 = 170 deg, v0 = 9 m/s, v0,y = 0.
touchdown:
  speed: 9.0
  vertical_speed: 0.0
  knee_angle: 170
optimize:
  decision:
    touchdown.angle_of_attack: {min: 20, max: 89, guess: 62}   # alpha0 [deg]; low enough for the spring-mass optimum
  ending: auto          # the ending of the guess's simulation; the other is tried if that fails
  intervals: 40         # Radau collocation, degree 3, intervals graded finer near touch-down
  fast_start: true      # one free IPOPT solve from the guess first (fewer iterations here); trust region as fallback
  multistart:
    - {touchdown.angle_of_attack: 72}
