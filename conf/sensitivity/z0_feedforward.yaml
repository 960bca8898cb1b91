# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# the integral of (24) starts at the first target's holding input (K_I z0/γ = u_ff) instead of 0.
controller:
  z0: feedforward
