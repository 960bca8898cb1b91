# @package _global_
# The 2-link arm's experiment with its own gains: `collocate run --config-dir examples +experiment=two_link_arm`.
# Fully actuated, so the PD+ (23) in actuation coordinates (the tip position, m) with feedforward,
# against the q-space PD+ (25).
defaults:
  - override /system: two_link_arm
  - override /controller: pd_plus

# Chosen with `collocate gains --config-dir examples +experiment=two_link_arm controller.k_p=auto`:
# on the box below α = 24.5 N/m (gravity seen in tip coordinates), so Cor. 2 needs K_P > 24.5 I.
# k_p = 200 N/m is ≈ 8 α, and with the tip's effective mass of ≈ 0.5–1 kg it gives a natural frequency
# of ≈ 15 rad/s; k_d = 20 N s/m makes that about critically damped (ζ ≈ 0.8), so each 2-s window
# settles well inside its length, and a 0.22-m step asks for at most ≈ 45 N beside the ≈ 10 N of
# gravity holding. (The soft arm's k_p = 2500 N/m, k_d = 10 N s/m would ring at ≈ 60 rad/s, underdamped.)
controller:
  k_p: 200.0
  k_d: 20.0
gains:
  # the whole domain reaches q2 = 0.2 rad, near the singularity sin(q2) = 0 of J_h where the θ-Hessian
  # (hence α) grows without bound (4.4e3 N/m): certify on a box around the targets instead
  domain: [[-1.2, 0.4], [1.2, 2.3]]
baselines:
  # the same numbers for (25): A Aᵀ ≈ 0.3–0.8 m² turns them into joint gains ≈ 60–160 N m/rad, 6–16 N m s/rad
  pd_plus_q: {k_p: 200.0, k_d: 20.0}
