system:
  factory: gvs
  name: soft_arm
  description: Sec. VII tendon-driven soft arm (8 tendons, strain basis [Σ⁻¹Φ_a(X,q*)
    | Φ_u], n = 15)
  material:
    density: 680.0
    young: 888000.0
    poisson: 0.5
    viscosity: 10000.0
  segments:
  - length: 0.4
    radius:
    - 0.02
    - 0.008
    gauss_points: 6
  base:
    position:
    - 0.0
    - 0.0
    - 0.0
    rpy_deg:
    - 0.0
    - 0.0
    - 0.0
  gravity:
  - 0.0
  - 0.0
  - -9.81
  strain:
  - kind: actuation
  - kind: legendre
    orders:
      torsion: 2
      bend_y: 2
      bend_z: 0
  actuators:
  - name: t1
    type: tendon
    span:
    - 0.0
    - 0.2
    routing:
      kind: oblique
      distance_start: 0.016
      distance_end: 0.0112
      angle_deg: 0
  - name: t2
    type: tendon
    span:
    - 0.0
    - 0.2
    routing:
      kind: oblique
      distance_start: 0.016
      distance_end: 0.0112
      angle_deg: 120
  - name: t3
    type: tendon
    span:
    - 0.0
    - 0.2
    routing:
      kind: oblique
      distance_start: 0.016
      distance_end: 0.0112
      angle_deg: 240
  - name: t4
    type: tendon
    span:
    - 0.0
    - 0.4
    routing:
      kind: oblique
      distance_start: 0.016
      distance_end: 0.0064
      angle_deg: 60
  - name: t5
    type: tendon
    span:
    - 0.0
    - 0.4
    routing:
      kind: oblique
      distance_start: 0.016
      distance_end: 0.0064
      angle_deg: 180
  - name: t6
    type: tendon
    span:
    - 0.0
    - 0.4
    routing:
      kind: oblique
      distance_start: 0.016
      distance_end: 0.0064
      angle_deg: 300
  - name: h1
    type: tendon
    span:
    - 0.0
    - 0.4
    routing:
      kind: helical
      radius: 0.006
      pitch: 0.4
      phase_deg: 0
  - name: h2
    type: tendon
    span:
    - 0.0
    - 0.4
    routing:
      kind: helical
      radius: 0.006
      pitch: 0.4
      phase_deg: 180
  actuator_points: 8
  domain:
    angle: 0.785
    strain: 0.05
  experiment:
    t_end: 6.0
    units:
      theta: m
      q: strain coordinates
      u: N
    paper_tip_error:
      p_sati_d: 5.8e-05
      pd_plus_q: 0.012
    gains:
      p_sati_d:
        k_p: 2500.0
        k_d: 10.0
        k_i: 2000.0
      pd_plus_q:
        k_p: 2500.0
        k_d: 10.0
    targets:
    - t: 0.0
      q_d:
      - -8.85
      - -4.7
      - -1.39
      - -26.3
      - -23.41
      - -26.33
      - -1.74
      - -1.79
      - 0.19
      - -0.08
      - -0.09
      - 0.7
      - -0.68
      - -0.05
      - -1.55
    - t: 2.0
      q_d:
      - -13.21
      - -11.74
      - -9.91
      - -15.4
      - -14.2
      - -14.25
      - -0.26
      - -0.72
      - 0.09
      - -0.35
      - -0.11
      - 0.2
      - -2.08
      - -0.75
      - -1.75
    - t: 4.0
      q_d:
      - -12.99
      - -11.52
      - -20.49
      - -22.94
      - -19.77
      - -20.4
      - -0.86
      - -0.87
      - -0.55
      - -0.5
      - -0.43
      - -2.01
      - -1.33
      - 0.1
      - 1.51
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
