# Example 4 (tendon driven joint, Fig. 4): one revolute joint q (n = 1) driven by two cables (m = 2,
# overactuated): u collects the cable tensions and tau_q = A(q) u with, on the q > 0 branch,
#   A(q) = ( sqrt(a^2 + b^2) sin(atan(a/b) + q/2),  -R ).
# a, b locate the tendon routing point of the first cable (Fig. 4) and R is the radius of the pulley of the
# second one. Column 1 vanishes at q = -2 atan(a/b) < 0, outside this (q > 0) domain. Both columns are
# integrable: y = (-2 sqrt(a^2+b^2) cos(atan(a/b) + q/2), -R q) up to constants (Cor. 1).
#
# Dynamics chosen here: a finger phalanx of inertia J about the joint, a torsional return spring k and
# viscous joint damping c (the paper gives none).
name: tendon_finger
description: tendon-driven finger joint, two cables on one joint (Example 4, q > 0 branch); overactuated
coordinates: [q]
parameters:
  a: 0.01     # tendon routing offset (m)
  b: 0.008    # tendon routing offset (m)
  R: 0.012    # pulley radius of the second cable (m)
  J: 4.0e-5   # phalanx inertia about the joint (kg m^2): 0.05 kg, 0.05 m rod, m l^2/3
  k: 0.05     # torsional return spring (N m/rad)
  c: 1.0e-3   # joint viscous damping (N m s/rad)
kinetic_energy: "J/2*q_dot**2"
potential_energy: "k/2*q**2"
dissipation: "c/2*q_dot**2"
actuation_matrix:
  - ["sqrt(a**2 + b**2)*sin(atan(a/b) + q/2)", "-R"]
domain:
  q: [0.05, 1.5]      # inside the q > 0 branch (rad)
reference:
  q: 0.5
# The phalanx as drawn (Fig. 4): the joint at the origin, a 0.05-m link at angle q (the rod of J above),
# its tip the end effector; for Fig. 8 and the animations.
kinematics:
  points:
    joint: [0, 0]
    fingertip: ["0.05*cos(q)", "0.05*sin(q)"]
