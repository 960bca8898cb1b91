# PD+ with feedforward in actuation coordinates, eq. (23): u = ∂U_θ/∂θ_a(θ_d) + K_P θ̃_a − K_D θ̇_a.
name: pd_plus
k_p: auto         # "auto": (α + margin) I from Cor. 2's certificate; or a number / list / matrix
k_d: 10.0
auto_margin: 0.5
u_min: null
u_max: null
respect_actuator_limits: true   # false: ignore the model's input bounds (tendons may push)
