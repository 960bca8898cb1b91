# @package _global_
# Rod with three thin fluidic chambers (Appendix C): inputs are pressures (Pa), actuation coordinates the
# chamber volume changes (m³). Targets are given as desired pressures (their equilibria set θ_ad).
# Gains in Pa/m³: a volume coordinate of this rod is ~ E I/(d² L a²) ≈ 6e12 Pa/m³ stiff.
# `collocate run +experiment=fluidic_rod`
defaults:
  - override /system: fluidic_rod

controller:
  k_p: 1.0e13
  k_d: 1.0e10
  k_i: 1.0e13
baselines:
  pd_plus_q: {k_p: 1.0e13, k_d: 1.0e10}
targets:
  - {t: 0.0, u: [20000.0, 0.0, 0.0]}
  - {t: 1.0, u: [0.0, 20000.0, 10000.0]}
simulation:
  t_end: 2.0
plot:
  units: {theta: "m³", q: "strain coordinates", u: Pa}
gains:
  samples: 64
