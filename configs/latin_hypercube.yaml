# Latin-hypercube study of four muscle properties at the Fig. 2 technique (512 jumps).
# Each key's range is cut into 512 equal strata and every stratum is sampled exactly once
# (scipy.stats.qmc.LatinHypercube, seeded: the same seed, the same samples).
study:
  kind: latin_hypercube
  ranges:
    muscle.mass: {min: 2, max: 8}                        # m_MTC [kg]
    muscle.max_stress: {min: 1.5e5, max: 6.0e5}          # sigma_max [N m^-2]
    muscle.eccentric_enhancement: {min: 1.4, max: 2.2}   # N_ECC [-]
    muscle.tendon_compliance: {min: 0.5, max: 2}         # tendon compliance factor [-]
  samples: 512
  seed: 2000
  chunk: 128
