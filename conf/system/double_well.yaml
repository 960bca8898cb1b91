# A small collocated underactuated system with two stable equilibria (for gain and regulation tests).
#
# Two carts on a line, positions x1, x2 (m). Cart 1 is pushed by the force u (m = 1) and is held by a
# bistable (double-well) spring to the wall, U_1 = k4/4 x1^4 - k2/2 x1^2; cart 2 is unactuated and is tied
# to cart 1 by a linear spring k_c. Viscous friction c1, c2 on each cart. Hence
#   M = diag(m1, m2), U = k4/4 x1^4 - k2/2 x1^2 + k_c/2 (x2 - x1)^2, D = diag(c1, c2), A = (1, 0)^T,
# collocated with y = x1 - x1* and theta_u = x2 (eq. (11)).
# Equilibria with u = 0: x1 = x2 in {0, +sqrt(k2/k4), -sqrt(k2/k4)} = {0, +0.5, -0.5}: two stable wells
# at +-0.5 m and a saddle at the origin. The unactuated block U_uu = k_c > 0 everywhere (condition (22)),
# and the Schur bound of the PD+ gain is alpha = sup (U_au U_uu^-1 U_ua - U_aa) = sup (k2 - 3 k4 x1^2) = k2
# = 4 N/m (at x1 = 0): K_P > 4 N/m makes every regulated equilibrium unique.
name: double_well
description: two carts, the actuated one on a bistable spring (two stable equilibria); underactuated, collocated
coordinates: [x1, x2]
parameters:
  m1: 1.0     # cart 1 mass (kg)
  m2: 0.5     # cart 2 mass (kg)
  k2: 4.0     # negative quadratic stiffness of the bistable spring (N/m)
  k4: 16.0    # quartic stiffness of the bistable spring (N/m^3): wells at +-sqrt(k2/k4) = +-0.5 m
  kc: 10.0    # coupling spring between the carts (N/m)
  c1: 0.2     # viscous friction of cart 1 (N s/m)
  c2: 0.2     # viscous friction of cart 2 (N s/m)
mass_matrix:
  - ["m1", "0"]
  - ["0", "m2"]
potential_energy: "k4/4*x1**4 - k2/2*x1**2 + kc/2*(x2 - x1)**2"
damping_matrix:
  - ["c1", "0"]
  - ["0", "c2"]
actuation_matrix:
  - ["1"]
  - ["0"]
domain:
  x1: [-1.5, 1.5]
  x2: [-1.5, 1.5]
reference:        # the saddle between the wells: y = x1 - 0 = x1
  x1: 0.0
  x2: 0.0

# Default experiment: from the saddle into the right well, then across to the left one.
experiment:
  units: {theta: m, q: m, u: N}
  t_end: 20.0
  targets:
    - {t: 0.0, theta_a: [0.5]}
    - {t: 10.0, theta_a: [-0.5]}
