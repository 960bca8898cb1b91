# @package _global_
# Ex. 5 closed loop: the two-body PCC robot with real (GVS) dynamics, three tendons, underactuated
# (n = 6, m = 3). Targets as tendon tensions (N); P-satI-D (24) in tendon coordinates against (25).
# PCC coordinates are singular at the straight configuration, so the run starts bent (q*). The gains stage
# reports that (22) fails on parts of the domain (the hanging rod's unactuated stiffness is not positive
# everywhere), so the certificate does not hold there; the linearization at the target is stable but slow.
# `collocate run +experiment=pcc` (slow: the nonlinear strain map has no compiled kernel)
defaults:
  - override /system: pcc_soft

controller:
  k_p: 200.0
  k_d: 2.0
  k_i: 200.0
baselines:
  pd_plus_q: {k_p: 200.0, k_d: 2.0}
targets:   # a bent shape (bending angles 0.6 rad in the direction 0.5 rad); θ_ad = y(q_d)
  - {t: 0.0, q_d: [0.6, 0.5, 0.0, 0.6, 0.5, 0.0]}
simulation:
  t_end: 1.0
plot:
  units: {theta: m, q: "rad, rad, m", u: N}
gains:
  samples: 64
