# The paper's Fig. 2 jump (Seyfarth, Blickhan & Van Leeuwen 2000): every value is the default,
# written out here so the case reads like the figure caption. Units SI, angles in degrees.
model: two_segment
body:
  mass: 80.0            # m [kg]
  segment_length: 0.6   # l [m]
muscle:
  mass: 4.0             # m_MTC [kg]
  length: 0.5           # l_MTC [m]
  max_stress: 3.0e5     # sigma_max [Pa]
  area_ratio: 100       # R_A = A_f / A_t
  fibre_length_ratio: 0.16   # R_l = l_f / l_MTC  (l_f = 0.08 m)
touchdown:
  speed: 9.0            # v0,x [m/s]
  vertical_speed: -0.4  # v0,y [m/s]
  angle_of_attack: 60   # alpha0 [deg]
  knee_angle: 170       # phi0 [deg]
