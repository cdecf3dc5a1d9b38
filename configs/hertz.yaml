# Hertz line contact in plane strain: a cylinder (R = 10 mm) pressed on a block, both
# E = 10 MPa, nu = 0.3; the flat top pushed down 0.1 mm (displacement control).
# Compared with Hertz at the measured contact force (see fsi_contact/scenes/hertz.py).
scene: hertz
contact:
  method: transient_hertz
  penalty: 1.0e12          # Pa/m: penetration p0 / C = 0.2 um, far below a
  tau: {kind: constant, value: 1000.0}
  # the law at Gauss points: the curved, non-matching faces are paired node to segment
  # from both sides, and at the nodes each side's force is its own nodes' sum: the two
  # bodies' forces then differ by 1.7 % (level 0) and 2.3 % (level 1), against 0.55 % here
  # (docs/verification.md#contact-and-hertz)
  quadrature: gauss
time: {scheme: steady, end: 1.0, dt: 0.25}      # load ramp over a pseudo-time
mesh: {refinement: 0, size_bulk: 0.004, size_interface: 0.0001, layers: 1}
output: {interval: 1.0}
