# q-space PD+ of [44], eq. (25): u = A⁺(q_d) ∇U(q_d) + Aᵀ(q) [k_P (q_d − q) − k_D q̇] (the baseline).
name: pd_plus_q
k_p: auto         # "auto": the system's experiment.gains.pd_plus_q, else the selected controller's K_P
k_d: auto         # (the paper uses the same numbers as (24)); k_P = k_p_q defaults to λ_min(K_P)
k_p_q: null
k_d_q: null
reference: requested   # q_d of (25): "requested" (the configuration asked for) or "equilibrium"
u_min: null
u_max: null
respect_actuator_limits: true   # false: ignore the model's input bounds (tendons may push)
