system:
  name: double_well
  description: two carts, the actuated one on a bistable spring (two stable equilibria);
    underactuated, collocated
  coordinates:
  - x1
  - x2
  parameters:
    m1: 1.0
    m2: 0.5
    k2: 4.0
    k4: 16.0
    kc: 10.0
    c1: 0.2
    c2: 0.2
  mass_matrix:
  - - m1
    - '0'
  - - '0'
    - m2
  potential_energy: k4/4*x1**4 - k2/2*x1**2 + kc/2*(x2 - x1)**2
  damping_matrix:
  - - c1
    - '0'
  - - '0'
    - c2
  actuation_matrix:
  - - '1'
  - - '0'
  domain:
    x1:
    - -1.5
    - 1.5
    x2:
    - -1.5
    - 1.5
  reference:
    x1: 0.0
    x2: 0.0
  experiment:
    units:
      theta: m
      q: m
      u: N
    t_end: 20.0
    targets:
    - t: 0.0
      theta_a:
      - 0.5
    - t: 10.0
      theta_a:
      - -0.5
controller:
  name: p_sati_d
  k_p: auto
  k_d: auto
  k_i: auto
  auto_margin: 0.5
  auto_damping_ratio: 1.0
  auto_rate_fraction: 0.1
  gamma: 1.0
  z0: null
  u_min: null
  u_max: null
  respect_actuator_limits: true
  anti_windup: none
  anti_windup_band: null
baselines:
  pd_plus_q:
    name: pd_plus_q
    k_p: auto
    k_d: auto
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
  domain: null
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
