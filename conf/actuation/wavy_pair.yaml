# Two tendons on user-defined paths (whitelisted expressions of X and L), base to tip.
name: wavy_pair
actuators:
  - {name: w1, type: tendon, span: [0.0, 0.4], routing: {kind: expression, y: "0.006 + 0.002*sin(2*pi*X/L)", z: "0.002*X/L"}}
  - {name: w2, type: tendon, span: [0.0, 0.4], routing: {kind: expression, y: "-0.006 - 0.002*sin(2*pi*X/L)", z: "-0.002*X/L"}}
