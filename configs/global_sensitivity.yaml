# Global sensitivity of the Fig. 2 jump (alpha0 = 60, phi0 = 170, v0 = 9, v0,y = -0.4): Sobol' indices
# of the distance and the take-off angle over +-40 % of six muscle and tendon properties and
# alpha0 in 50-75 deg, beside the gradient ranking at the Fig. 2 point. The spring-mass stiffness
# does not enter the two-segment model: its indices are zero, a check of the estimator.
gsa:
  method: sobol
  keys:
    muscle.max_stress: {factor: [0.6, 1.4]}
    muscle.area_ratio: {factor: [0.6, 1.4]}
    muscle.fibre_length_ratio: {factor: [0.6, 1.4]}
    muscle.max_strain_rate: {factor: [0.6, 1.4]}
    muscle.eccentric_enhancement: {factor: [0.6, 1.4]}
    muscle.tendon_compliance: {factor: [0.6, 1.4]}
    touchdown.angle_of_attack: {min: 50, max: 75}
    spring_mass.stiffness: {factor: [0.5, 2.0]}
  samples: 1024
  outputs: [distance, takeoff_angle_deg]
  seed: 1
  confidence: 0.95
