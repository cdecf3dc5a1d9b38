# Squeeze film (verification, analytic): a rigid cylinder (a = 1 mm) driven at U = 0.1 mm/s
# towards a flat wall through a viscous fluid (mu = 1 Pa s: Re = rho U a / mu = 1e-4), from
# a gap of 0.25 a down to 0.0105 a. The force per unit length on it against lubrication
# theory, F = 3 sqrt(2) pi mu U (a / delta)^(3/2), and the exact Stokes solution
# (fsi_contact/scenes/squeeze_film.py; docs/verification.md#squeeze-film).
scene: squeeze_film
geometry: {radius: 1.0e-3, gap_start: 2.5e-4, box_half_width: 1.0e-2, box_height: 1.0e-2}
materials:
  fluid: {density: 1000.0, viscosity: 1.0}
boundary:
  # from rest to 0.1 mm/s over 50 ms, then constant
  approach_speed: {kind: smooth_ramp, offset: 0.0, amplitude: 1.0e-4, ramp_time: 0.05}
contact: {method: none}
time: {scheme: bdf2, end: 2.42, dt: 0.01}
numerics:
  stabilisation: {kind: none}
  # the film thins 24x: cells stiffened as they are squeezed keep it even (the harmonic
  # law squeezes the cylinder's side faster and folds there at a gap of 0.024 a)
  mesh_motion: {kind: compression_stiffened, stiffening: 0.0}
mesh: {refinement: 0, size_bulk: 1.0e-3, size_interface: 2.5e-5, layers: 4}
output: {interval: 0.1, tables: false, series: true}
