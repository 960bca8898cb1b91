# @package _global_
# Sec. VII with long windows: the same three shapes of eq. (26) (read from the system's own experiment, so a
# variant of the arm keeps its targets), held 30 s each, 90 s in all. The P-satI-D's integral mode decays at
# about k_I/(γ(k_P + κ)) ≤ k_I/(γ k_P) = 0.8 s⁻¹, too slow for the paper's 2-s windows; over 30 s it
# settles, and P-satI-D's tip error falls below PD+ in q's (the crossing time is in metrics.json).
# `collocate run +experiment=soft_arm_long`
targets:
  - {t: 0.0, q_d: "${system.experiment.targets[0].q_d}"}
  - {t: 30.0, q_d: "${system.experiment.targets[1].q_d}"}
  - {t: 60.0, q_d: "${system.experiment.targets[2].q_d}"}
simulation:
  t_end: 90.0
# The gains stage takes the schedule's end from the experiment (simulation.* is no input of it), so the
# last window's settling-time check needs the horizon there too (without it: "window -54 s").
system:
  experiment:
    t_end: 90.0
