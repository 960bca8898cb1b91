# Section VII robot of Pustina et al. 2024: tapered tendon-driven arm, n = 15, m = 8.
# Choices where the paper is silent or contradictory (documented in the README's notes on the paper):
#  - oblique tendons start 0.016 m from the centre line (printed 0.0016 m read as a misprint: 0.016 m is
#    0.8 R(0), the same fraction of the radius at which they end); they end at 0.8 R(X_end)
#    (0.0112 m at L/2, 0.0064 m at the tip), i.e. parallel to the tapered surface;
#  - short tendons (to L/2) at 0°, 120°, 240°, long ones (to the tip) at 60°, 180°, 300°;
#  - helical pitch: the printed 0.4/(2π) m is read as the reduced pitch b (angle = X/b), i.e. one turn
#    over the 0.4 m length (pitch = rise per turn = 0.4 m);
#  - orientation: base at the origin, rod axis horizontal (+x), gravity −z;
#  - Φ_u read literally: its printed rows (P0 P1 P2 0 0 0 0), (0 0 0 P0 P1 P2 0), (0 0 0 0 0 0 1) are the
#    first three strain components, which in this convention (angular part first, rod along local x,
#    ξ* = (0,0,0,1,0,0), SoRoSim's) are torsion, bend_y, bend_z: torsion P0–P2, bend_y P0–P2, bend_z P0.
#    The earlier reading (bend_y P0–P2, bend_z P0–P2, torsion P0, i.e. the matrix read with the rod along
#    z) is `system=soft_arm_bending_first`. Measured with `collocate gains` (gains.samples=16), per target
#    of eq. (26), literal vs bending-first:
#      relative equilibrium residual of the printed q_d   0.38 %, 0.18 %, 0.31 %  vs  0.47 %, 0.52 %, 0.53 %
#      holding tensions                                   all ≥ 0 (min 0.01 N)  vs  t3 −2.5 N (target 1),
#                                                                                   h1/h2 −15.6/−16.9 N (target 3)
#      tip of q_d to tip of the equilibrium with θ_ad     6.8, 7.4, 14.5 mm     vs  7.4, 10.6, 3.6 mm
#    (the literal reading is not closer at the tip: the issue's 2.7 mm could not be reproduced).
factory: gvs
name: soft_arm
description: "Sec. VII tendon-driven soft arm (8 tendons, strain basis [Σ⁻¹Φ_a(X,q*) | Φ_u], n = 15)"
material: {density: 680.0, young: 8.88e5, poisson: 0.5, viscosity: 1.0e4}
segments:
  - {length: 0.4, radius: [0.02, 0.008], gauss_points: 6}   # 6 per element; elements split at L/2
base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
gravity: [0.0, 0.0, -9.81]
strain:
  - {kind: actuation}                                        # Σ⁻¹ Φ_a(X, q*) of the 8 tendons below
  - {kind: legendre, orders: {torsion: 2, bend_y: 2, bend_z: 0}}   # Φ_u: 7 Legendre columns on [0, L], in this order
actuators:
  - {name: t1, type: tendon, span: [0.0, 0.2], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0112, angle_deg: 0}}
  - {name: t2, type: tendon, span: [0.0, 0.2], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0112, angle_deg: 120}}
  - {name: t3, type: tendon, span: [0.0, 0.2], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0112, angle_deg: 240}}
  - {name: t4, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0064, angle_deg: 60}}
  - {name: t5, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0064, angle_deg: 180}}
  - {name: t6, type: tendon, span: [0.0, 0.4], routing: {kind: oblique, distance_start: 0.016, distance_end: 0.0064, angle_deg: 300}}
  - {name: h1, type: tendon, span: [0.0, 0.4], routing: {kind: helical, radius: 0.006, pitch: 0.4, phase_deg: 0}}
  - {name: h2, type: tendon, span: [0.0, 0.4], routing: {kind: helical, radius: 0.006, pitch: 0.4, phase_deg: 180}}
actuator_points: 8
domain: {angle: 0.785, strain: 0.05}

# Sec. VII experiment: the three desired shapes of eq. (26) as steps 2 s apart (6 s in all), starting
# straight at rest. Each q_d is converted into θ_ad = y(q_d) (the paper does the same); the regulators
# in actuation coordinates converge to the equilibrium with those tendon displacements, the q-space
# PD+ (25) regulates towards q_d itself.
experiment:
  t_end: 6.0
  units: {theta: m, q: 'strain coordinates', u: N}
  paper_tip_error: {p_sati_d: 5.8e-5, pd_plus_q: 1.2e-2}   # m, mean steady-state Cartesian tip error
  # the gains of Sec. VII (N/m, N s/m, N/(m s)), this arm's own: a controller whose gains are `auto` (the
  # default of conf/controller/) takes them from here; other controllers and systems get gains derived for them
  gains:
    p_sati_d: {k_p: 2500.0, k_d: 10.0, k_i: 2000.0}
    pd_plus_q: {k_p: 2500.0, k_d: 10.0}
  targets:
    - {t: 0.0, q_d: [-8.85, -4.70, -1.39, -26.30, -23.41, -26.33, -1.74, -1.79, 0.19, -0.08, -0.09, 0.70, -0.68, -0.05, -1.55]}
    - {t: 2.0, q_d: [-13.21, -11.74, -9.91, -15.40, -14.20, -14.25, -0.26, -0.72, 0.09, -0.35, -0.11, 0.20, -2.08, -0.75, -1.75]}
    - {t: 4.0, q_d: [-12.99, -11.52, -20.49, -22.94, -19.77, -20.40, -0.86, -0.87, -0.55, -0.50, -0.43, -2.01, -1.33, 0.10, 1.51]}
