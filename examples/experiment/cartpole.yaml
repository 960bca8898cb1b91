# @package _global_
# The cart-pole's experiment with its own gains: `collocate run --config-dir examples +experiment=cartpole`.
# PD+ (23) on the cart position (the actuation coordinate, m), against the q-space PD+ (25).
defaults:
  - override /system: cartpole
  - override /controller: pd_plus

# Chosen with `collocate gains --config-dir examples +experiment=cartpole controller.k_p=auto`: α = 0
# (U does not depend on x) and (22) holds (min U_uu = m_p g l cos 1.5 > 0), so any K_P > 0 is certified;
# the numbers come from the physics instead. k_p = 10 N/m on the 1.2 kg the cart carries gives
# ≈ 2.9 rad/s, below the pendulum's √(g/l) ≈ 4.4 rad/s, so the cart does not shake the pendulum
# into large swings (a 0.3-m step starts with 3 N, ≈ 2.5 m/s², a swing of ≈ 0.25 rad), and
# k_d = 6 N s/m damps the cart (ζ ≈ 0.9). The soft arm's k_p = 2500 N/m would push 750 N at the first
# step and spin the pendulum out of its domain.
controller:
  k_p: 10.0
  k_d: 6.0
baselines:
  pd_plus_q: {k_p: 10.0, k_d: 6.0}   # Aᵀ = (1, 0): (25) acts on x alone with the same gains
