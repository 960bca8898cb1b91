# @package _global_
# Sensitivity study of Sec. VII (issue 8, deliverable 7), one factor changed from the default `collocate run`;
# all variants: `collocate run -m '+sensitivity=glob(*)'`, then `collocate sweep-report outputs/multirun`.
# constant offset instead of parallel to the taper: straight tendons at the printed 0.0016 m (a constant
# 0.016 m would leave the rod where R(X) < 0.016 m, X > 0.133 m).
system:
  actuators:   # the whole list (hydra replaces lists); only the values named above differ from soft_arm.yaml
    - {name: t1, type: tendon, span: [0.0, 0.2], routing: {kind: oblique, distance_start: 0.0016, distance_end: 0.0016, angle_deg: 0}}
    - {name: t2, type: tendon, span: [0.0, 0.2], routing: {kind: oblique, distance_start: 0.0016, distance_end: 0.0016, angle_deg: 120}}
    - {name: t3, type: tendon, span: [0.0, 0.2], routing: {kind: oblique, distance_start: 0.0016, distance_end: 0.0016, angle_deg: 240}}
    - {name: t4, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.0016, distance_end: 0.0016, angle_deg: 60}}
    - {name: t5, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.0016, distance_end: 0.0016, angle_deg: 180}}
    - {name: t6, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.0016, distance_end: 0.0016, angle_deg: 300}}
    - {name: h1, type: tendon, span: [0.0, 0.4], routing: {kind: helical, radius: 0.006, pitch: 0.4, phase_deg: 0}}
    - {name: h2, type: tendon, span: [0.0, 0.4], routing: {kind: helical, radius: 0.006, pitch: 0.4, phase_deg: 180}}
