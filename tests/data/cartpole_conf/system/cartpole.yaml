# Issue 10's cart-pole, written from the README as a new user would: a 1 kg cart on a line pushed by a
# force u, a 0.2 kg point mass on a 0.5 m massless rod hanging below it (theta = 0: hanging down), light
# viscous friction on both coordinates (so that condition (21), D > 0, holds). The pendulum's model is
# valid only while it swings below the cart: domain theta in [-1.5, 1.5] rad. Collocated (A = (1, 0)^T,
# y = x); the gains are not given here, so `auto` derives them for this system.
name: cartpole
description: "cart-pole (1 kg cart, 0.2 kg / 0.5 m pendulum hanging), force on the cart"
coordinates: [x, theta]
parameters:
  mc: 1.0     # cart mass (kg)
  mp: 0.2     # pendulum mass (kg)
  l: 0.5      # pendulum length (m)
  g: 9.81     # m/s^2
  bx: 0.1     # cart friction (N s/m)
  bt: 0.005   # pivot friction (N m s/rad)
kinetic_energy: "(mc + mp)/2*x_dot**2 + mp*l*cos(theta)*x_dot*theta_dot + mp*l**2/2*theta_dot**2"
potential_energy: "-mp*g*l*cos(theta)"
dissipation: "bx/2*x_dot**2 + bt/2*theta_dot**2"
actuation_matrix:
  - ["1"]
  - ["0"]
domain:
  x: [-5.0, 5.0]
  theta: [-1.5, 1.5]
reference: {x: 0.0, theta: 0.0}
experiment:
  units: {theta: m, q: "m, rad", u: N}
  t_end: 5.0
  targets:
    - {t: 0.0, theta_a: [0.5]}
