# Gradient report at the optimum of configs/optimal_technique.yaml: the angle of attack adapts to
# every parameter change (envelope theorem for the distance, KKT differentiation for alpha_opt).
touchdown:
  speed: 9.0
  vertical_speed: 0.0
  knee_angle: 170
optimize:
  decision:
    touchdown.angle_of_attack: {min: 40, max: 89, guess: 62}
  intervals: 40
  refine_check: false
sensitivity:
  at: optimum
  quantity: distance
