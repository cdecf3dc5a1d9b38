# Turek & Hron (2006) FSI3: periodic FSI, Re = 200, stiff light flag.
# rho_s = 1e3, mu_s = 2e6 (E = 5.6e6), nu_s = 0.4; rho_f = 1e3, nu_f = 1e-3; U_mean = 2,
# smooth start over 2 s.
# Reference (2006): u_x(A) = -2.69e-3 +- 2.53e-3 [10.9 Hz], u_y(A) = 1.48e-3 +- 34.38e-3 [5.3 Hz],
# drag 457.3 +- 22.66, lift 2.22 +- 149.78 (N/m); refined (Turek et al. 2010, FEATFLOW level 4,
# dt 0.25 ms): -2.88e-3 +- 2.72e-3 [10.93], 1.47e-3 +- 34.99e-3 [5.46], 460.5 +- 27.74,
# 2.50 +- 153.91. `fsi-contact bench turek --cases fsi3` analyses the last 3 s (series.csv).
scene: turek_hron_fsi
materials:
  fluid: {density: 1000.0, viscosity: 1.0}
  flag: {young_modulus: 5.6e6, poisson_ratio: 0.4, density: 1000.0}
boundary:
  inflow_mean_velocity: {kind: smooth_ramp, offset: 0.0, amplitude: 2.0, ramp_time: 2.0}
contact: {method: none}
# generalized-alpha at 5 ms: over [5, 6] s within 0.63 % (amplitudes) and 0.22 % (frequencies)
# of a 0.5 ms run, as BDF2 at 2 ms is (0.65 %, 0.12 %), with 40 % of the steps; BDF2 at 4 ms
# is 1.8 % off (docs/work-precision.md#fsi3-window-time-error-only). The time error is a
# fraction of the space error left at level 0 (0.9-3.3 % against 2010; docs/verification.md)
time: {scheme: generalized_alpha, rho_inf: 0.5, end: 10.0, dt: 0.005}
numerics:
  stabilisation: {kind: supg}   # consistent; CFD1 with SUPG: drag 0.13 %, lift 0.01 % (coarse)
  # stiffening 1 folds the fluid cells at the flag's tip corner at t = 3.93 s (u_y(A) 45 mm in
  # the first large swings); with 2 the small cells there move almost rigidly (measured)
  mesh_motion: {kind: harmonic, stiffening: 2.0}
  # degree 4 instead of 6: the whole run's values within 0.03 % (frequencies equal), residuals
  # 1.7x and Jacobians 1.5x cheaper (docs/verification.md, Turek-Hron)
  quadrature_degree: 4
# Newton to 1e-6 of the predictor's residual (the default 1e-8 is far below the time error):
# the whole 10 s run at level 0 gives the same means, amplitudes and frequencies as with 1e-8
# to every quoted digit; from the t = 4 s checkpoint, 200 steps side by side: 6.76 against
# 7.99 Newton iterations and 36 against 51 Jacobians (docs/verification.md, Turek-Hron)
# frozen_mesh: the same answer (the same residual test), cheaper LUs (docs/time-stepping.md)
solver: {rtol: 1.0e-6, jacobian: frozen_mesh}
mesh: {refinement: 0, size_bulk: 0.04, size_interface: 0.008, layers: 2}
output: {interval: 0.05, series: true, tables: false}   # series: every step, for the periodic analysis
