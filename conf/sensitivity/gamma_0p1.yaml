# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# γ = 0.1 in (24) (default 1; γ̄ ≈ 0.02 at the targets, see `collocate gains`): integral rates ×10.
controller:
  gamma: 0.1
