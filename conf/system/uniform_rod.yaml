# Uniform straight rod with three straight tendons 120° apart (validation model; four tendons at 90° would
# leave A(q*) with rank 3: at the straight configuration opposite pairs give the same wrenches up to sign).
factory: gvs
name: uniform_rod
description: "uniform rod, 3 straight tendons at 120°, Legendre strain basis"
material: {density: 1000.0, young: 1.0e6, poisson: 0.5, viscosity: 1.0e3}
segments:
  - {length: 0.4, radius: 0.01, gauss_points: 8}
base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
gravity: [0.0, 0.0, -9.81]
strain:
  - {kind: legendre, orders: {torsion: 1, bend_y: 2, bend_z: 2, stretch: 1}}
actuators:
  - {name: t1, type: tendon, routing: {kind: straight, distance: 0.008, angle_deg: 0}}
  - {name: t2, type: tendon, routing: {kind: straight, distance: 0.008, angle_deg: 120}}
  - {name: t3, type: tendon, routing: {kind: straight, distance: 0.008, angle_deg: 240}}
domain: {angle: 0.785, strain: 0.05}
