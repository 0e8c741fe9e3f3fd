# The Fig. 2 take-off with a foot: the with_foot model, the leg's thigh and shank as the paper's two
# segments, a foot on its ball, the ankle extended by the triceps surae. The paper's touch-down knee
# angle would put the knee almost on the line from the ball to the hip, where the knee extensor takes
# no load; the knee angle below keeps it ahead of that line.
model: with_foot
body:
  mass: 80.0            # m [kg]
  segment_length: 0.6   # l: thigh and shank [m]
muscle:
  mass: 4.0             # m_MTC [kg]
  length: 0.5           # l_MTC [m]
  max_stress: 3.0e5     # sigma_max [Pa]
  area_ratio: 100       # R_A = A_f / A_t
  fibre_length_ratio: 0.16   # R_l = l_f / l_MTC
touchdown:
  speed: 9.0            # v0,x [m/s]
  vertical_speed: -0.4  # v0,y [m/s]
  angle_of_attack: 60   # alpha0: ball of the foot to hip [deg]
  knee_angle: 155       # phi0: thigh to shank [deg]
foot:
  length: 0.12          # l_F: ankle to ball [m]
  ankle_angle: 120      # beta0: shank to the ankle-ball line [deg]
