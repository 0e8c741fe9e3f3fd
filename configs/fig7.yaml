# Paper Fig. 7: alpha_opt against v0 for the spring-mass model (k = 16 kN/m, the default
# spring_mass.stiffness), the muscle model, and the muscle model with force-length (l_opt = 1.4 l_f),
# from optimisation with continuation over v0, checked against the batch-engine sweeps.
touchdown:
  vertical_speed: 0.0
  speed: 12.0
optimize:
  decision:
    touchdown.angle_of_attack: {min: 20, max: 89, guess: 50}
  continuation:
    key: touchdown.speed
    values: [12, 11, 10, 9, 8, 7, 6, 5, 4, 3]
fig7:
  variants:
    spring_mass: {model: spring_mass, alpha_range: [20, 89]}
    # the paper's alpha0 range for the muscle models: below ~30 deg (deep knee flexion) the
    # two-segment model has a second maximum outside everything the paper studies
    muscle: {alpha_range: [50, 89]}
    force_length: {muscle.force_length: true, alpha_range: [50, 89]}
