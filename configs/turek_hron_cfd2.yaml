# Turek & Hron (2006) CFD2: steady flow past the cylinder and the rigid flag, Re = 100.
# Reference (FEATFLOW): drag 136.7 N/m, lift 10.53 N/m (cylinder + flag).
scene: turek_hron_cfd
materials:
  fluid: {density: 1000.0, viscosity: 1.0}        # rho_f = 1e3 kg/m^3, nu_f = 1e-3 m^2/s
boundary:
  # steady: the inflow is ramped over a pseudo-time 0..1 (continuation); t = 1 is CFD2
  inflow_mean_velocity: {kind: ramp, offset: 0.0, amplitude: 1.0, ramp_time: 1.0}   # U_mean, m/s
contact: {method: none}
time: {scheme: steady, end: 1.0, dt: 0.5}
numerics:
  stabilisation: {kind: supg}   # consistent; CFD1 with SUPG: drag 0.13 %, lift 0.01 % (coarse)
mesh: {refinement: 0, size_bulk: 0.04, size_interface: 0.008, layers: 2}
output: {interval: 1.0}
