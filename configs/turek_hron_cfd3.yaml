# Turek & Hron (2006) CFD3: periodic flow past the cylinder and the rigid flag, Re = 200, from
# fluid at rest with the smooth start (1 - cos(pi t / 2)) / 2 over 2 s, then held: the wake
# starts shedding vortices (4.4 Hz). Reference (2006): drag 439.45 +- 5.6183,
# lift -11.893 +- 437.81 N/m [4.3956 Hz]. `fsi-contact bench turek --cases cfd3` analyses
# the last 3 s. The shedding starts at about 5 s and settles by about 9 s (to 10 s the drag
# amplitude still drifted 13 % over the last 3 s: measured), hence 16 s.
scene: turek_hron_cfd
materials:
  fluid: {density: 1000.0, viscosity: 1.0}        # rho_f = 1e3 kg/m^3, nu_f = 1e-3 m^2/s
boundary:
  inflow_mean_velocity: {kind: smooth_ramp, offset: 0.0, amplitude: 2.0, ramp_time: 2.0}
contact: {method: none}
time: {scheme: bdf2, end: 16.0, dt: 0.005}
numerics:
  stabilisation: {kind: supg}   # consistent; CFD1 with SUPG: drag 0.13 %, lift 0.01 % (coarse)
mesh: {refinement: 0, size_bulk: 0.04, size_interface: 0.008, layers: 2}
output: {interval: 0.05, series: true, tables: false}   # series: every step, for the periodic analysis
