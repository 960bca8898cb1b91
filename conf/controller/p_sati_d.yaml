# P-satI-D in actuation coordinates, eq. (24): u = K_P θ̃_a − K_D θ̇_a + (K_I/γ) ∫ tanh(θ̃_a) dt.
# Gains of Sec. VII (N/m, N s/m, N/(m s)); a scalar is a multiple of the identity, a list a diagonal.
name: p_sati_d
k_p: 2500.0
k_d: 10.0
k_i: 2000.0
gamma: 1.0
z0: null          # initial integral state: null (zero), a list of m values, or "feedforward"
u_min: null       # input limits of the controller, intersected with the model's (a tendon only pulls: u ≥ 0)
u_max: null
respect_actuator_limits: true   # false: ignore the model's input bounds (the unconstrained run, tendons may push)
anti_windup: none # none (the paper's law) | clamp (conditional integration while an input is saturated)
anti_windup_band: null   # clamp: band beyond a limit over which integration fades out (units of u; null: 1e-3 max(1, |limit|))
