# A collocated system whose actuation coordinate has no elementary closed form (exercises the numeric
# quadrature fallback of synthesize).
#
# Two unit masses on springs (q1, q2 in m), one input with
#   A(q) = ( exp(sin(q1)) + c q2,  c q1 )^T,
# the gradient of g(q) = ∫_0^q1 exp(sin(t)) dt + c q1 q2: integrable (dA_11/dq2 = c = dA_21/dq1), but
# ∫ exp(sin t) dt is not elementary and sympy returns it unevaluated. A never vanishes in the domain
# (exp(sin q1) >= exp(-1) = 0.37 > |c q2| <= 0.2), and with theta_u = q2 (eq. (11), row 1 pivoted at q* = 0)
# det J_h = A_11 > 0.17 on the whole domain.
name: no_closed_form
description: two masses, one input whose actuation coordinate has no elementary closed form (numeric fallback)
coordinates: [q1, q2]
parameters:
  c: 0.1      # coupling of the input to q2 (dimensionless)
  m: 1.0      # masses (kg)
  k: 2.0      # spring stiffness of both masses (N/m)
  b: 0.1      # viscous damping (N s/m)
kinetic_energy: "m/2*(q1_dot**2 + q2_dot**2)"
potential_energy: "k/2*(q1**2 + q2**2)"
dissipation: "b/2*(q1_dot**2 + q2_dot**2)"
actuation_matrix:
  - ["exp(sin(q1)) + c*q2"]
  - ["c*q1"]
domain:
  q1: [-2.0, 2.0]
  q2: [-2.0, 2.0]
reference:
  q1: 0.0
  q2: 0.0
