# Turek & Hron (2006) CSM2: the stiffer flag alone, clamped at the cylinder, bent by gravity;
# steady. mu_s = 2e6 Pa, nu_s = 0.4 -> E = 2 mu_s (1 + nu_s) = 5.6e6 Pa; rho_s = 1000; g = 2 m/s^2.
# Reference (FEATFLOW): u_x(A) = -0.469e-3 m, u_y(A) = -16.97e-3 m.
scene: turek_hron_csm
materials:
  flag: {young_modulus: 5.6e6, poisson_ratio: 0.4, density: 1000.0}
boundary:
  # steady: the load is ramped over a pseudo-time 0..1 (continuation); t = 1 is CSM2
  gravity: {kind: ramp, offset: 0.0, amplitude: 2.0, ramp_time: 1.0}
contact: {method: none}
time: {scheme: steady, end: 1.0, dt: 0.25}
mesh: {refinement: 0, size_bulk: 0.02, size_interface: 0.01, layers: 2}
output: {interval: 1.0}
