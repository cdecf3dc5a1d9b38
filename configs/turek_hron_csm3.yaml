# Turek & Hron (2006) CSM3: the flag under gravity released from rest; transient.
# Reference (FEATFLOW, dt = 0.005): u_x(A) = -14.305e-3 +- 14.305e-3 m [1.0995 Hz],
#                                    u_y(A) = -63.607e-3 +- 65.160e-3 m [1.0995 Hz].
scene: turek_hron_csm
materials:
  flag: {young_modulus: 1.4e6, poisson_ratio: 0.4, density: 1000.0}
boundary:
  gravity: {kind: constant, offset: 0.0, amplitude: 2.0}   # m/s^2, from t = 0
contact: {method: none}
# generalized-alpha, adaptive: BDF2 damps the undamped flag's swing (adaptive BDF at rtol
# 1e-3 was 3.3 % off in amplitude); docs/time-stepping.md#which-scheme
time: {scheme: generalized_alpha, rho_inf: 0.5, adaptive: true, rtol: 1.0e-3, end: 10.0,
       dt: 0.005}
mesh: {refinement: 0, size_bulk: 0.02, size_interface: 0.01, layers: 2}
output: {interval: 0.01}
