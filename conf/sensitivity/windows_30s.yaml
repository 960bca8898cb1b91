# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# 30-s windows instead of 2 s: the same three q_d of eq. (26) at t = 0, 30, 60 s, 90 s in all (the
# whole list, since hydra replaces lists; set on the experiment so that the gains stage sees the horizon).
system:
  experiment:
    t_end: 90.0
    targets:
      - {t: 0.0, q_d: [-8.85, -4.70, -1.39, -26.30, -23.41, -26.33, -1.74, -1.79, 0.19, -0.08, -0.09, 0.70, -0.68, -0.05, -1.55]}
      - {t: 30.0, q_d: [-13.21, -11.74, -9.91, -15.40, -14.20, -14.25, -0.26, -0.72, 0.09, -0.35, -0.11, 0.20, -2.08, -0.75, -1.75]}
      - {t: 60.0, q_d: [-12.99, -11.52, -20.49, -22.94, -19.77, -20.40, -0.86, -0.87, -0.55, -0.50, -0.43, -2.01, -1.33, 0.10, 1.51]}
