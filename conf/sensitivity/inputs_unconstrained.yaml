# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# no input limit on either controller: the model's input bounds ignored and no u_min/u_max (tendons may
# push, the paper's laws (24) and (25) unconstrained).
controller:
  respect_actuator_limits: false
  u_min: null
  u_max: null
baselines:
  pd_plus_q: {respect_actuator_limits: false, u_min: null, u_max: null}
