# Fit one athlete: muscle strength and fibre-to-tendon area ratio from a force-plate take-off, then his optimal technique.
# The data (athlete.csv) are synthetic, made from configs/athlete_truth.yaml with 2 % noise, so the
# fit can be checked against the truth. The model sections hold what was measured: body mass and the
# touch-down conditions; every muscle property not fitted stays at its default.
body:
  mass: 72.0            # m [kg], weighed
touchdown:              # from the video at touch-down
  speed: 8.5            # v0,x [m/s]
  vertical_speed: -0.3  # v0,y [m/s]
  angle_of_attack: 62   # alpha0 [deg]
  knee_angle: 168       # phi0 [deg]
fit:
  data: athlete.csv     # relative to this file
  parameters:           # config units, with bounds and a start
    muscle.max_stress: {min: 1.0e5, max: 6.0e5, guess: 3.0e5}   # sigma_max [Pa]
    muscle.area_ratio: {min: 20, max: 300, guess: 100}          # R_A [-]
  channels: [Fx, Fy]    # the force plate; the file also has the hip position x, y
  # noise: {Fx: 70, Fy: 70}   # [N]; without it each channel's noise is estimated from the residuals
  starts: 3
