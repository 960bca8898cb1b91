# Example 5 (continuum soft robot): piecewise-constant-curvature robot of `bodies` bodies, each with
# curvature kappa_i, bending direction phi_i and elongation delta_L_i (n = 3 bodies), three tendons at
# distance d from the backbone, 120 degrees apart (m = 3). A(q) is eq. (15), repeated body by body.
# Only A(q) is modelled here (check and synthesize need nothing else); the mass matrix and the potential
# of the soft robot are left to the soft-robot engine.
# eq. (15) loses rank only when every kappa_i = 0 and the phi_i are equal modulo pi (stretched arm, an
# artifact of the coordinates): the domain contains such points on purpose, the check reports them.
name: pcc
factory: pcc
description: PCC soft robot with three tendons, A(q) of eq. (15) only (Example 5); underactuated
bodies: 2
parameters:
  d: 0.01     # tendon distance from the backbone (m)
domain:       # shared by every body
  kappa: [-10.0, 10.0]     # curvature (1/m)
  phi: ["-pi", "pi"]       # bending direction (rad)
  delta_L: [-0.02, 0.02]   # elongation (m)
reference:    # a value for all bodies, or a list with one value per body; kappa != 0 gives rank 3
  kappa: 2.0
  phi: 0.5
  delta_L: 0.0
