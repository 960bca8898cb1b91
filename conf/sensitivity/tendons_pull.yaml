# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# u ≥ 0 on every input of both controllers (tendons only pull), explicitly.
controller:
  u_min: 0.0
baselines:
  pd_plus_q: {u_min: 0.0}
