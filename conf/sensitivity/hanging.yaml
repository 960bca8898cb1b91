# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# hanging: the base rotated by 90° about y, so the rod points along −z, along gravity (the default is
# horizontal, +x, gravity −z). Same targets.
system:
  base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 90.0, 0.0]}
