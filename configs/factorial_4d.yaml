# Four-axis factorial study: distance over alpha0 x v0 x muscle mass x maximal stress (480 jumps).
# Every combination of the axes is one jump (the first axis varies slowest); the result is an xarray
# Dataset with one dimension per key. Write it chunk by chunk with --store DIR.zarr.
touchdown:
  vertical_speed: 0.0
study:
  kind: factorial
  axes:
    - {key: touchdown.angle_of_attack, start: 55, stop: 75, num: 6}   # alpha0 [deg]
    - {key: touchdown.speed, values: [7, 8, 9, 10, 11]}               # v0 [m/s]
    - {key: muscle.mass, values: [2, 4, 8, 12]}                       # m_MTC [kg]
    - {key: muscle.max_stress, values: [2.0e5, 3.0e5, 4.0e5, 6.0e5]}  # sigma_max [N m^-2]
  chunk: 128
