# @package _global_
# Ex. 5 closed loop: the two-body PCC robot with real (GVS) dynamics, three tendons, underactuated
# (n = 6, m = 3). Targets as tendon tensions (N); P-satI-D (24) in tendon coordinates against (25).
# PCC coordinates are singular at the straight configuration, so the run starts bent (q*).
# `collocate run +experiment=pcc` (slow: the nonlinear strain map has no compiled kernel)
defaults:
  - override /system: pcc_soft

controller:
  k_p: 200.0
  k_d: 2.0
  k_i: 200.0
baselines:
  pd_plus_q: {k_p: 200.0, k_d: 2.0}
targets:
  - {t: 0.0, u: [1.0, 0.2, 0.2]}
simulation:
  t_end: 1.0
plot:
  units: {theta: m, q: "rad, rad, m", u: N}
gains:
  samples: 64
