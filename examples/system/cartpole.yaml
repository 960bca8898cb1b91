# Cart-pole: a cart of mass m_c on a horizontal rail pushed by a force u (N), carrying a pendulum: a
# point mass m_p at the end of a massless rod of length l on a pivot. q = (x, theta): the cart
# position (m) and the pendulum angle from the hanging-down position (rad, counterclockwise).
#
# Actuation: the force acts on the cart only, A = (1, 0)ᵀ: the gradient of x, so the system is
# collocated with y = g(q) = x; underactuated (n = 2, m = 1) with θ_u = theta.
# Measured from hanging down, U = −m_p g l cos(theta): U_uu = m_p g l cos(theta) > 0 on the domain
# |theta| ≤ 1.5 rad (condition (22) of Cor. 2; the upright pendulum would violate it), and U does not
# depend on x, so α = 0: any K_P > 0 is certified.
# Bob position (x + l sin θ, −l cos θ), hence
#   T = ½ (m_c + m_p) ẋ² + m_p l cos(θ) ẋ θ̇ + ½ m_p l² θ̇².
name: cartpole
description: cart-pole, force on the cart (underactuated, collocated; y = cart position)
coordinates: [x, theta]
parameters:
  m_c: 1.0     # cart mass (kg)
  m_p: 0.2     # pendulum mass (kg), a point mass at the rod's end
  l: 0.5       # pendulum length (m)
  g: 9.81      # gravity (m/s^2)
  b_x: 0.5     # cart friction (N s/m)
  b_th: 0.05   # pivot damping (N m s/rad): light, the swing decays over a few seconds
kinetic_energy: "(m_c + m_p)/2*x_dot**2 + m_p*l*cos(theta)*x_dot*theta_dot + m_p*l**2/2*theta_dot**2"
potential_energy: "-m_p*g*l*cos(theta)"
dissipation: "(b_x*x_dot**2 + b_th*theta_dot**2)/2"
actuation_matrix: [["1"], ["0"]]
theta_u: ["theta"]           # the unactuated coordinate of Thm. 2 (eq. (11) would choose the same)
domain:
  x: [-2.0, 2.0]
  theta: [-1.5, 1.5]
reference: {x: 0.0, theta: 0.0}

# Drawn as the cart and the pendulum's bob (the point mass of the kinetic energy above):
# bob = (x + l sin θ, −l cos θ), θ = 0 hanging down.
kinematics:
  points:
    cart: ["x", 0]
    bob: ["x + l*sin(theta)", "-l*cos(theta)"]

# Moves the cart 0.3 m right, then 0.5 m left; the pendulum swings and settles (θ_a = x in m,
# θ_u = theta in rad, u in N).
experiment:
  units: {theta: m, q: {x: m, theta: rad}, u: N}
  t_end: 10.0
  targets:
    - {t: 0.0, theta_a: [0.3]}
    - {t: 5.0, theta_a: [-0.2]}
