# P-satI-D in actuation coordinates, eq. (24): u = K_P θ̃_a − K_D θ̇_a + (K_I/γ) ∫ tanh(θ̃_a) dt.
# Gains of Sec. VII (N/m, N s/m, N/(m s)); a scalar is a multiple of the identity, a list a diagonal.
name: p_sati_d
k_p: 2500.0
k_d: 10.0
k_i: 2000.0
gamma: 1.0
z0: null          # initial integral state: null (zero), a list of m values, or "feedforward"
u_min: null       # input limits applied by every controller (e.g. 0 for tendons that only pull)
u_max: null
