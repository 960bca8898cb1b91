# Linear 2-DOF spring-mass system for the gain and controller tests (known, constant Hessian).
#
# Two carts on a line inclined by beta, positions q1, q2 (m). Cart 1 is held to the wall by a
# negative-stiffness element k1 < 0 (e.g. a magnetic spring near its unstable point, linearized), cart 2
# is tied to cart 1 by a spring k2; the in-plane gravity g_s = g sin(beta) pulls both down the slope.
# A lever distributes the single input force u (N) to both carts with ratios (a1, a2), so
#   M = diag(m1, m2), U = k1/2 q1^2 + k2/2 (q2 - q1)^2 + g_s (m1 q1 + m2 q2), D = diag(c1, c2),
#   A = (a1, a2)^T (constant), hence g(q) = a1 q1 + a2 q2 (with q* = 0) and theta_u = q2 (eq. (11)).
# Constant Hessian K = [[k1 + k2, -k2], [-k2, k2]] = [[8, -10], [-10, 10]] (indefinite: open-loop unstable).
# With theta = J_h q, J_h = [[a1, a2], [0, 1]], the theta-Hessian is J_h^-T K J_h^-1 = [[8, -14], [-14, 22]]
# (a1 = 1, a2 = 1/2), so U_uu = 22 > 0 (condition (22)) and the PD+ bound of Cor. 2 is
#   alpha = U_au U_uu^-1 U_ua - U_aa = -1 / (a^T K^-1 a) = 1/1.1 = 0.90909... N/m.
name: spring_mass_2dof
description: two carts on an incline, negative-stiffness wall spring, one lever-distributed force; linear, underactuated, collocated
coordinates: [q1, q2]
parameters:
  m1: 1.0     # cart 1 mass (kg)
  m2: 0.5     # cart 2 mass (kg)
  k1: -2.0    # wall element stiffness (N/m), negative
  k2: 10.0    # coupling spring (N/m)
  gs: 2.0     # g sin(beta), in-plane gravity (m/s^2)
  c1: 0.3     # viscous friction of cart 1 (N s/m)
  c2: 0.2     # viscous friction of cart 2 (N s/m)
  a1: 1.0     # lever ratio of the input on cart 1
  a2: 0.5     # lever ratio of the input on cart 2
mass_matrix:
  - ["m1", "0"]
  - ["0", "m2"]
potential_energy: "k1/2*q1**2 + k2/2*(q2 - q1)**2 + gs*(m1*q1 + m2*q2)"
damping_matrix:
  - ["c1", "0"]
  - ["0", "c2"]
actuation_matrix:
  - ["a1"]
  - ["a2"]
domain:
  q1: [-1.0, 1.0]
  q2: [-1.0, 1.0]
reference:
  q1: 0.0
  q2: 0.0
