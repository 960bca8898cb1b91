# Rod with three thin fluidic chambers (Appendix C): inputs are pressures (Pa), y = V − V* (m³).
factory: gvs
name: fluidic_rod
description: "rod with 3 thin fluidic chambers at 120°, pressure inputs"
material: {density: 1100.0, young: 2.0e5, poisson: 0.5, viscosity: 5.0e2}
segments:
  - {length: 0.2, radius: 0.012, gauss_points: 8}
base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
gravity: [0.0, 0.0, -9.81]
strain:
  - {kind: legendre, orders: {bend_y: 1, bend_z: 1, stretch: 1, torsion: 0}}
actuators:
  - {name: c1, type: chamber, area: 2.0e-5, routing: {kind: straight, distance: 0.006, angle_deg: 0}}
  - {name: c2, type: chamber, area: 2.0e-5, routing: {kind: straight, distance: 0.006, angle_deg: 120}}
  - {name: c3, type: chamber, area: 2.0e-5, routing: {kind: straight, distance: 0.006, angle_deg: 240}}
domain: {angle: 0.785, strain: 0.05}
