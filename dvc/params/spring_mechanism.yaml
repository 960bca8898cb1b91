system:
  name: spring_mechanism
  description: two-link mechanism actuated through springs by two carts (Example 3);
    fully actuated, collocated
  coordinates:
  - q1
  - q2
  parameters:
    l1: 0.5
    l2: 0.4
    m1: 1.0
    m2: 0.8
    g: 9.81
    b1: 0.05
    b2: 0.05
  kinetic_energy: (m1*l1**2/3 + m2*l1**2)/2*q1_dot**2 + m2*l2**2/6*(q1_dot + q2_dot)**2
    + m2*l1*l2/2*cos(q2)*q1_dot*(q1_dot + q2_dot)
  potential_energy: m1*g*l1/2*sin(q1) + m2*g*(l1*sin(q1) + l2/2*sin(q1 + q2))
  dissipation: (b1*q1_dot**2 + b2*q2_dot**2)/2
  actuation_matrix:
  - - -l1*sin(q1)
    - l1*cos(q1) + l2*cos(q1 + q2)
  - - '0'
    - l2*cos(q1 + q2)
  domain:
    q1:
    - -pi
    - pi
    q2:
    - -pi
    - pi
  watch_domain: false
  reference:
    q1: pi/4
    q2: -pi/4
  kinematics:
    points:
      base:
      - 0
      - 0
      elbow:
      - l1*cos(q1)
      - l1*sin(q1)
      tip:
      - l1*cos(q1) + l2*cos(q1 + q2)
      - l1*sin(q1) + l2*sin(q1 + q2)
  experiment:
    units:
      theta: m
      q: rad
      u: N
    t_end: 6.0
    targets:
    - t: 0.0
      theta_a:
      - 0.05
      - 0.08
    - t: 3.0
      theta_a:
      - -0.05
      - 0.02
controller:
  name: pd_plus
  k_p: auto
  k_d: 2.0
  auto_margin: 0.5
  auto_damping_ratio: 1.0
  u_min: null
  u_max: null
  respect_actuator_limits: true
baselines:
  pd_plus_q:
    name: pd_plus_q
    k_p: 50.0
    k_d: 2.0
    k_p_q: null
    k_d_q: null
    reference: requested
    u_min: null
    u_max: null
    respect_actuator_limits: true
output_dir: null
cache: true
cache_dir: null
check:
  method: auto
  samples: 64
  seed: 0
  symbolic_timeout: 5.0
  fd_step: null
synthesize:
  method: auto
  theta_u: null
  quadrature_nodes: 24
  samples: 16
  seed: 1
  symbolic_timeout: 10.0
targets: null
gains:
  samples: 256
  seed: 0
  refine: null
  domain:
  - - 0.3
    - 1.3
  - - -1.3
    - -0.2
  strict: false
  settle_tolerance: 0.0001
simulation:
  t_end: null
  q0: null
  qdot0: null
  theta_a: auto
  compare: true
  workers: auto
  solver:
    method: CVODE
    rtol: 1.0e-06
    atol: 1.0e-08
    max_step: null
    output_dt: 0.01
    jacobian: analytic
plot:
  window_length: 1.0
  units: {}
  workers: auto
  animation:
    enabled: false
    fps: 15
    duration: null
    gif_fps: 5
    width: 960
    height: 480
    gif_scale: 0.5
    formats:
    - mp4
    - gif
