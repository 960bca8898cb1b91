# Example 3 (spring actuated mechanism, Fig. 3): planar two-link mechanism with passive revolute joints
# q = (q1, q2) (q2 relative to link 1, counterclockwise positive). A spring of stiffness k_i attached to
# the distal end of link i connects it to a cart on a linear rail pushed by u_i; the carts are massless,
# so the spring force equals u_i whatever k_i is: the springs act only through A(q) of Example 3,
#   A(q) = [[-l1 s1, l1 c1 + l2 c12], [0, l2 c12]],
# i.e. u_1 pushes link 1's tip along x and u_2 pushes link 2's tip along y (y = (l1 c1, l1 s1 + l2 s12)).
# Fully actuated and collocated; rank drops on q1 in {0, pi} and q1 + q2 = +-pi/2 (det A = -l1 l2 s1 c12).
#
# Dynamics chosen here (the paper gives none): uniform rods of masses m1, m2 and lengths l1, l2 moving in
# a vertical plane with gravity g along -y (centre of mass at mid-link, inertia m l^2/12), and viscous
# joint damping b1, b2. With phi2 = q1 + q2 the absolute angle of link 2:
#   T = 1/2 (m1 l1^2/3 + m2 l1^2) q1_dot^2 + 1/2 m2 (l2^2/3) (q1_dot + q2_dot)^2
#       + 1/2 m2 l1 l2 cos(q2) q1_dot (q1_dot + q2_dot)
#   U = m1 g l1/2 s1 + m2 g (l1 s1 + l2/2 s12)
name: spring_mechanism
description: two-link mechanism actuated through springs by two carts (Example 3); fully actuated, collocated
coordinates: [q1, q2]
parameters:
  l1: 0.5     # link 1 length (m)
  l2: 0.4     # link 2 length (m)
  m1: 1.0     # link 1 mass (kg)
  m2: 0.8     # link 2 mass (kg)
  g: 9.81     # gravity (m/s^2)
  b1: 0.05    # joint 1 viscous damping (N m s/rad)
  b2: 0.05    # joint 2 viscous damping (N m s/rad)
kinetic_energy: >-
  (m1*l1**2/3 + m2*l1**2)/2*q1_dot**2 + m2*l2**2/6*(q1_dot + q2_dot)**2
  + m2*l1*l2/2*cos(q2)*q1_dot*(q1_dot + q2_dot)
potential_energy: "m1*g*l1/2*sin(q1) + m2*g*(l1*sin(q1) + l2/2*sin(q1 + q2))"
dissipation: "(b1*q1_dot**2 + b2*q2_dot**2)/2"
actuation_matrix:
  - ["-l1*sin(q1)", "l1*cos(q1) + l2*cos(q1 + q2)"]
  - ["0", "l2*cos(q1 + q2)"]
domain:
  q1: ["-pi", "pi"]
  q2: ["-pi", "pi"]
watch_domain: false     # revolute joints: ±π is where the checks sample, not a limit (the links may turn over)
reference:              # away from the singularities: s1 = sqrt(2)/2, c12 = 1
  q1: "pi/4"
  q2: "-pi/4"

# Links in the vertical plane (x right, y up), base joint at the origin: for Fig. 8 and the animations. The
# tip of link 2 is the end effector (its y is the second actuation coordinate, the elbow's x the first).
kinematics:
  points:
    base: [0, 0]
    elbow: ["l1*cos(q1)", "l1*sin(q1)"]
    tip: ["l1*cos(q1) + l2*cos(q1 + q2)", "l1*sin(q1) + l2*sin(q1 + q2)"]

# Default experiment: two steps of the carts' positions (actuation coordinates y = g(q), in m).
experiment:
  units: {theta: m, q: rad, u: N}
  t_end: 6.0
  targets:
    - {t: 0.0, theta_a: [0.05, 0.08]}
    - {t: 3.0, theta_a: [-0.05, 0.02]}
