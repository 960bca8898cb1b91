# Three oblique tendons 120° apart converging from 16 mm at the base to 6.4 mm at the tip.
name: oblique_triple
actuators:
  - {name: o1, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0064, angle_deg: 0}}
  - {name: o2, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0064, angle_deg: 120}}
  - {name: o3, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0064, angle_deg: 240}}
