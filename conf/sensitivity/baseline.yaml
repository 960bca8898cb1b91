# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# none: the default (literal Φ_u, oblique start 0.016 m parallel to the taper, one helical turn, horizontal,
# γ = 1, z0 = 0, the controllers' default input limits, 2-s windows).
