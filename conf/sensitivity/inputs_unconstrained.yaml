# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# no lower input limit on either controller (tendons may push: the paper's laws unconstrained), explicitly.
controller:
  u_min: null
baselines:
  pd_plus_q: {u_min: null}
