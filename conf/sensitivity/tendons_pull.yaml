# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# u ≥ 0 on every input of both controllers (tendons only pull), set explicitly: the model's input bounds
# (System.input_bounds, [0, ∞) N for a tendon) applied and u_min = 0 on top. Since tendons only pull by
# default this must equal the baseline (a check of the study itself).
controller:
  respect_actuator_limits: true
  u_min: 0.0
baselines:
  pd_plus_q: {respect_actuator_limits: true, u_min: 0.0}
