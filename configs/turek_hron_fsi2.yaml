# Turek & Hron (2006) FSI2: periodic FSI, Re = 100, heavy flag.
# rho_s = 1e4, mu_s = 0.5e6 (E = 1.4e6), nu_s = 0.4; rho_f = 1e3, nu_f = 1e-3; U_mean = 1,
# smooth start (1 - cos(pi t / 2)) / 2 over 2 s.
# Reference (2006): u_x(A) = -14.58e-3 +- 12.44e-3 [3.8 Hz], u_y(A) = 1.23e-3 +- 80.6e-3 [2.0 Hz],
# drag 208.83 +- 73.75, lift 0.88 +- 234.2 (N/m). `fsi-contact bench turek --cases fsi2` analyses
# the last 3 s (series.csv).
scene: turek_hron_fsi
materials:
  fluid: {density: 1000.0, viscosity: 1.0}
  flag: {young_modulus: 1.4e6, poisson_ratio: 0.4, density: 10000.0}
boundary:
  inflow_mean_velocity: {kind: smooth_ramp, offset: 0.0, amplitude: 1.0, ramp_time: 2.0}
contact: {method: none}
time: {scheme: bdf2, end: 15.0, dt: 0.002}
numerics:
  stabilisation: {kind: supg}   # consistent; CFD1 with SUPG: drag 0.13 %, lift 0.01 % (coarse)
  # the flag swings 8 cm: the harmonic extension folds cells at the flag's tip (stiffening 2,
  # t = 7.87 s) or at the top wall (stiffening 3, 8.06 s); Winslow smoothing runs through
  mesh_motion: {kind: winslow}
mesh: {refinement: 0, size_bulk: 0.04, size_interface: 0.008, layers: 2}
output: {interval: 0.05, series: true, tables: false}   # series: every step, for the periodic analysis
