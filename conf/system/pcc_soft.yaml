# Example 5: two PCC bodies (κ_i, φ_i, δL_i), three tendons 120° apart at distance d, real GVS dynamics.
# κ_i is the bending angle of body i (curvature × rest length), so A(q) = −A_(15)(q) exactly (u = tension).
# The robot hangs along gravity (rod axis +x, g along +x); M and A lose rank at κ_i = 0 (see collocate.soft.pcc).
factory: gvs
name: pcc_soft
description: "Ex. 5 continuum arm: 2 PCC bodies, 3 tendons at 120°"
material: {density: 1000.0, young: 1.0e6, poisson: 0.5, viscosity: 1.0e3}
segments:
  - {length: 0.2, radius: 0.01, gauss_points: 6}
  - {length: 0.2, radius: 0.01, gauss_points: 6}
base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
gravity: [9.81, 0.0, 0.0]
strain: {map: pcc}
actuators:
  - {name: t1, type: tendon, routing: {kind: straight, distance: 0.008, angle_deg: 0}}
  - {name: t2, type: tendon, routing: {kind: straight, distance: 0.008, angle_deg: 120}}
  - {name: t3, type: tendon, routing: {kind: straight, distance: 0.008, angle_deg: 240}}
domain: {angle: 1.0, strain: 0.05}    # κ_i ∈ ±1 rad, φ_i ∈ ±π, δL_i ∈ ±5 % of ℓ_i (contains the singular κ_i = 0)
# q* (kappa_1, phi_1, dL_1, kappa_2, phi_2, dL_2): bent, so that M(q*) > 0 and rank A(q*) = 3; y(q*) = 0.
reference: [0.4, 0.5, 0.0, 0.4, 0.5, 0.0]
