# The paper's one-at-a-time changes at the Fig. 2 jump (alpha0 = 60 deg, v0 = 9 m/s, v0,y = -0.4 m/s).
# Paper: m_MTC x0.5/x2: -24/+25 %; sigma_max x0.5/x2: -22/+35 %; N_ECC 1.4/2.2: -8/+8 %;
# v_max x0.5/x2: < 1 %; tendon compliance x0.5/x2: < 3 %.
study:
  kind: one_at_a_time
  changes:
    - {key: muscle.mass, factor: 0.5}
    - {key: muscle.mass, factor: 2}
    - {key: muscle.max_stress, factor: 0.5}
    - {key: muscle.max_stress, factor: 2}
    - {key: muscle.eccentric_enhancement, value: 1.4}
    - {key: muscle.eccentric_enhancement, value: 2.2}
    - {key: muscle.max_strain_rate, factor: 0.5}     # v_max = eps_dot_max l_f
    - {key: muscle.max_strain_rate, factor: 2}
    - {key: muscle.tendon_compliance, factor: 0.5}
    - {key: muscle.tendon_compliance, factor: 2}
