# Two helical tendons 180° apart (one turn over 0.4 m), radius 6 mm, base to tip.
name: helical_pair
actuators:
  - {name: h1, type: tendon, span: [0.0, 0.4], routing: {kind: helical, radius: 0.006, pitch: 0.4, phase_deg: 0}}
  - {name: h2, type: tendon, span: [0.0, 0.4], routing: {kind: helical, radius: 0.006, pitch: 0.4, phase_deg: 180}}
