# PD+ with feedforward in actuation coordinates, eq. (23): u = ∂U_θ/∂θ_a(θ_d) + K_P θ̃_a − K_D θ̇_a.
name: pd_plus
k_p: auto         # "auto": the system's experiment.gains.pd_plus, else (α + margin) I from Cor. 2's certificate; or a number / list / matrix
k_d: auto         # "auto": the system's experiment.gains.pd_plus, else a damping ratio of the actuated loop
auto_margin: 0.5
auto_damping_ratio: 1.0
u_min: null
u_max: null
respect_actuator_limits: true   # false: ignore the model's input bounds (tendons may push)
