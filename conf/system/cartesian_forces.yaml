# Example 1 (Cartesian forces on a robot): planar three-link arm (n = 3, relative joint angles q1..q3)
# moving in a vertical plane, with m = 2 forces of constant world-frame direction d_i and magnitude u_i
# applied at points p_i(q) of the links: A_i(q) = J_{p_i}(q)^T d_i and g_i(q) = d_i^T p_i(q).
# Dynamics (factory `cartesian_forces`, pipeline/collocate/models/builtin.py): uniform rods, gravity along -y.
name: cartesian_forces
factory: cartesian_forces
description: planar 3-link arm, horizontal force at the elbow-2 tip and vertical force at the end effector (Example 1); underactuated
parameters:
  l1: 0.5     # link lengths (m)
  l2: 0.4
  l3: 0.3
  m1: 2.0     # link masses (kg), uniform rods
  m2: 1.5
  m3: 1.0
  g: 9.81     # gravity (m/s^2) along -y
forces:       # link (1..3), at = fraction of that link's length from its proximal joint, direction (rad)
  - {link: 2, at: 1.0, direction: 0.0}        # f_1 horizontal at the tip of link 2
  - {link: 3, at: 1.0, direction: "pi/2"}     # f_2 vertical at the end effector
domain:
  q1: ["-pi", "pi"]
  q2: ["-pi", "pi"]
  q3: ["-pi", "pi"]
reference:    # A has rank 2 here (sigma_min well away from 0)
  q1: "pi/6"
  q2: "pi/3"
  q3: "pi/4"
# Joints and tip of the arm (relative angles, x right, y up, base at the origin): for Fig. 8 and the
# animations; the end effector is the tip of link 3, where f_2 acts.
kinematics:
  points:
    base: [0, 0]
    joint2: ["l1*cos(q1)", "l1*sin(q1)"]
    joint3: ["l1*cos(q1) + l2*cos(q1 + q2)", "l1*sin(q1) + l2*sin(q1 + q2)"]
    tip: ["l1*cos(q1) + l2*cos(q1 + q2) + l3*cos(q1 + q2 + q3)", "l1*sin(q1) + l2*sin(q1 + q2) + l3*sin(q1 + q2 + q3)"]
