# Angle of attack and touch-down knee angle both free (phi0 within [150, 175] deg), v0 = 9 m/s.
touchdown:
  speed: 9.0
  vertical_speed: 0.0
optimize:
  decision:
    touchdown.angle_of_attack: {min: 40, max: 89, guess: 64}
    touchdown.knee_angle: {min: 150, max: 175, guess: 165}
  intervals: 40
  fast_start: true      # one free IPOPT solve from the guess first (fewer iterations here); trust region as fallback
