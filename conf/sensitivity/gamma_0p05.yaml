# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# γ = 0.05 in (24) (default 1; γ̄ ≈ 0.02 at the targets): integral rates ×20.
controller:
  gamma: 0.05
