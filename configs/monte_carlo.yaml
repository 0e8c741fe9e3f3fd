# Monte Carlo study: the distance over a population of muscle designs and approach speeds (512 jumps).
# Each key is drawn from its distribution truncated to the key's allowed range (by inverse CDF, no
# resampling); log-normal mean and sd are those of the value itself.
study:
  kind: monte_carlo
  distributions:
    muscle.mass: {lognormal: {mean: 4, sd: 1}}               # m_MTC [kg]
    muscle.max_stress: {normal: {mean: 3.0e5, sd: 5.0e4}}    # sigma_max [N m^-2]
    touchdown.speed: {normal: {mean: 9, sd: 0.5}}            # v0 [m/s]
    touchdown.angle_of_attack: {uniform: {min: 58, max: 66}} # alpha0 [deg]
  samples: 512
  seed: 2000
  chunk: 128
