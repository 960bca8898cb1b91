# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# Φ_u read bending-first (bend_y P0–P2, bend_z P0–P2, torsion P0; README note 10) instead of literally.
defaults:
  - override /system: soft_arm_bending_first
