# A 2-link planar arm in a vertical plane, driven by a force F = (F_x, F_y) applied at its tip
# (e.g. a cable robot or a hand pushing the end effector). q = (q1, q2): q1 the angle of link 1 from
# the x axis, q2 the elbow angle relative to link 1 (counterclockwise positive).
#
# Actuation through the Jacobian transpose: τ = J_tip(q)ᵀ F, so A(q) = J_tip(q)ᵀ with the tip
#   p(q) = (l1 c1 + l2 c12, l1 s1 + l2 s12).
# Column j of A is the gradient of p_j(q): the system is *collocated* (eq. (4) holds) and the
# actuation coordinates are the tip position itself, y = g(q) = p(q) (in m, the inputs in N).
# Fully actuated (n = m = 2); A is singular where det A = l1 l2 sin(q2) = 0 (the arm stretched or
# folded), so the domain keeps the elbow bent to one side, q2 ∈ [0.2, 2.9] rad.
#
# Dynamics: uniform links of masses m1, m2 and lengths l1, l2 (centre of mass at mid-link, inertia
# m l²/12), gravity g along −y, viscous joint damping b1, b2.
name: two_link_arm
description: 2-link planar arm with a tip force through J_tip(q)^T (fully actuated, collocated; y = tip position)
coordinates: [q1, q2]
parameters:
  l1: 0.5     # link 1 length (m)
  l2: 0.4     # link 2 length (m)
  m1: 1.0     # link 1 mass (kg)
  m2: 0.6     # link 2 mass (kg)
  g: 9.81     # gravity (m/s^2)
  b1: 0.1     # joint 1 viscous damping (N m s/rad)
  b2: 0.1     # joint 2 viscous damping (N m s/rad)
kinetic_energy: >-
  (m1*l1**2/3 + m2*l1**2)/2*q1_dot**2 + m2*l2**2/6*(q1_dot + q2_dot)**2
  + m2*l1*l2/2*cos(q2)*q1_dot*(q1_dot + q2_dot)
potential_energy: "m1*g*l1/2*sin(q1) + m2*g*(l1*sin(q1) + l2/2*sin(q1 + q2))"
dissipation: "(b1*q1_dot**2 + b2*q2_dot**2)/2"
actuation_matrix:            # J_tip(q)ᵀ: rows = coordinates q1, q2; columns = inputs F_x, F_y
  - ["-l1*sin(q1) - l2*sin(q1 + q2)", "l1*cos(q1) + l2*cos(q1 + q2)"]
  - ["-l2*sin(q1 + q2)", "l2*cos(q1 + q2)"]
actuation_coordinates: ["l1*cos(q1) + l2*cos(q1 + q2)", "l1*sin(q1) + l2*sin(q1 + q2)"]   # g(q) = p(q), checked
domain:
  q1: ["-pi", "pi"]
  q2: [0.2, 2.9]
reference:                   # q*: link 1 along x, the elbow at a right angle: the tip at (0.5, 0.4) m
  q1: 0.0
  q2: "pi/2"

# Drawn as a chain base → elbow → tip (Fig. 8, the tip error, the animations); the tip is the point the
# force acts on, so it must equal the actuation coordinates g(q) above (a test checks it).
kinematics:
  points:
    base: [0, 0]
    elbow: ["l1*cos(q1)", "l1*sin(q1)"]
    tip: ["l1*cos(q1) + l2*cos(q1 + q2)", "l1*sin(q1) + l2*sin(q1 + q2)"]

# The experiment of `collocate run --config-dir examples system=two_link_arm` (and of the
# experiment file examples/experiment/two_link_arm.yaml, which adds the gains): the tip moves
# between three points of the workspace, 2 s apart. θ_a = g(q) − g(q*) is the tip's displacement from
# its position at q* (the integration constant makes g(q*) = 0): the targets below put the tip at
# (0.6, 0.2), (0.4, 0.3) and (0.65, −0.05) m. Inputs in N.
experiment:
  units: {theta: [m, m], q: [rad, rad], u: [N, N]}
  t_end: 6.0
  targets:
    - {t: 0.0, theta_a: [0.10, -0.20]}
    - {t: 2.0, theta_a: [-0.10, -0.10]}
    - {t: 4.0, theta_a: [0.15, -0.45]}
