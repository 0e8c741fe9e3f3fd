# The truth behind the synthetic sample data configs/athlete.csv: a made-up athlete, lighter and
# slower than the paper's standard jumper, with a weaker, bulkier-fibred knee extensor. The CSV is
# this jump simulated and given noise (longjump-ocp synth), so a fit to it can be checked against
# these values. Units SI, angles in degrees; every key not written here is the default.
model: two_segment
body:
  mass: 72.0            # m [kg]
muscle:
  max_stress: 2.6e5     # sigma_max [Pa]
  area_ratio: 140       # R_A = A_f / A_t
touchdown:
  speed: 8.5            # v0,x [m/s]
  vertical_speed: -0.3  # v0,y [m/s]
  angle_of_attack: 62   # alpha0 [deg]
  knee_angle: 168       # phi0 [deg]
