# P-satI-D in actuation coordinates, eq. (24): u = K_P θ̃_a − K_D θ̇_a + (K_I/γ) ∫ tanh(θ̃_a) dt.
# Gains (N/m, N s/m, N/(m s) for tendons): a scalar is a multiple of the identity, a list a diagonal; `auto`
# (default) takes the system's own experiment.gains.p_sati_d (the soft arm's: Sec. VII's 2500, 10, 2000),
# else derives them for the system (K_P from the certificate, K_D for a damping ratio of the actuated loop,
# K_I from the rate bound; see collocate.control.auto_gains).
name: p_sati_d
k_p: auto
k_d: auto
k_i: auto
auto_margin: 0.5          # k_p auto: (alpha + margin * scale) I
auto_damping_ratio: 1.0   # k_d auto: damping ratio of the actuated loop
auto_rate_fraction: 0.1   # k_i auto: rate bound k_I/(gamma k_P) = this fraction of the actuated loop's frequency
gamma: 1.0
z0: null          # initial integral state: null (zero), a list of m values, or "feedforward"
u_min: null       # input limits of the controller, intersected with the model's (a tendon only pulls: u ≥ 0)
u_max: null
respect_actuator_limits: true   # false: ignore the model's input bounds (the unconstrained run, tendons may push)
anti_windup: none # none (the paper's law) | clamp (conditional integration while an input is saturated)
anti_windup_band: null   # clamp: band beyond a limit over which integration fades out (units of u; null: 1e-3 max(1, |limit|))
