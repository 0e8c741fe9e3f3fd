# Gradient report at the paper's Fig. 2 jump (fixed technique: alpha0 = 60, phi0 = 170, v0 = 9,
# v0,y = -0.4), with the paper's one-at-a-time changes beside the linear predictions.
sensitivity:
  at: fixed_technique
  quantity: distance
