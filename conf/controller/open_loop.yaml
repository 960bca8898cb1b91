# Open loop: constant inputs `u` (m values), scheduled `steps` [{t, u}], or (neither) the schedule's
# equilibrium inputs u_ff.
name: open_loop
k_d: 0.0
u: null
steps: null
u_min: null
u_max: null
respect_actuator_limits: true   # false: ignore the model's input bounds (tendons may push)
