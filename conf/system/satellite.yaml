# Example 2 (geostationary satellite): planar point mass in polar coordinates q = (r, phi), driven by a
# normal (radial) thrust u_1 and a tangential thrust u_2. tau_q = A(q) u with A = [[1, 0], [0, r]]:
# column 1 is integrable (y_1 = r), column 2 is not (dA_12/dphi = 0 != 1 = dA_22/dr), so the system is
# NOT collocated.
name: satellite
description: planar satellite with normal and tangential thrust (Example 2); not collocated
coordinates: [r, phi]
parameters:
  m: 100.0          # satellite mass (kg)
  mu: 3.986004418e14  # Earth's standard gravitational parameter GM (m^3/s^2)
kinetic_energy: "m/2*(r_dot**2 + r**2*phi_dot**2)"
potential_energy: "-mu*m/r"     # Newtonian gravity (J)
dissipation: "0"                # no drag
actuation_matrix:               # n = 2 rows (r, phi) by m = 2 columns (u_1 normal, u_2 tangential)
  - ["1", "0"]
  - ["0", "r"]
domain:
  r: [6.6e6, 5.0e7]             # from just above the Earth's surface (6.371e6 m) to beyond GEO (m)
  phi: ["-pi", "pi"]            # rad
reference:
  r: 4.2164e7                   # geostationary radius (m)
  phi: 0.0
