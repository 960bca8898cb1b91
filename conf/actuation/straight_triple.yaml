# Three straight tendons 120° apart at 8 mm, base to tip.
name: straight_triple
actuators:
  - {name: t1, type: tendon, span: [0.0, 0.4], routing: {kind: straight, distance: 0.008, angle_deg: 0}}
  - {name: t2, type: tendon, span: [0.0, 0.4], routing: {kind: straight, distance: 0.008, angle_deg: 120}}
  - {name: t3, type: tendon, span: [0.0, 0.4], routing: {kind: straight, distance: 0.008, angle_deg: 240}}
