# @package _global_
# Fully actuated closed loop (Ex. 3): PD+ (23) in actuation coordinates (the carts' positions) with
# K_P from the certificate, against the q-space PD+ (25). `collocate run +experiment=spring_mechanism`
defaults:
  - override /system: spring_mechanism
  - override /controller: pd_plus

controller:
  k_p: auto
  k_d: 2.0
gains:
  # the model's domain contains the singularities of J_h (q1 ∈ {0, π}, q1 + q2 = ±π/2), where the θ-Hessian
  # (hence α) is unbounded: certify on a box around the targets instead
  domain: [[0.3, 1.3], [-1.3, -0.2]]
baselines:
  pd_plus_q: {k_p: 50.0, k_d: 2.0}
