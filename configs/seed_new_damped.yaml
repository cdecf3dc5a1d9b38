# The paper's scene and new contact method, with Kelvin-Voigt damping in the leaflets.
# The paper's leaflets are undamped: with steps below ~2 ms their vibrations (rung by the
# 100 Pa switched on at t = 0) bounce at first contact and grow into a 40-60 Hz flutter,
# faster the smaller dt; the smooth answer of 10 ms steps is BDF2's numerical damping
# (docs/time-stepping.md, docs/paper-scene.md "Which answer is right"). With a retardation time
# beta = 1 ms (loss tangent beta omega = 0.35 at 55 Hz, within soft tissue's 0.1-0.4) the
# vibrations decay physically: dt = 10, 2 and 0.5 ms then agree to 1e-8 from t = 2 s, and
# with the undamped 10 ms run to 1e-5.
# The inlet's P is a total pressure: the ventricle is a reservoir where the blood is at rest,
# so P pays for the kinetic energy that flows in. With the paper's static-pressure inlet
# (traction -P n) that energy comes in unpaid and feeds a flutter at 2x loads and folds at
# 5x and without stabilisation (docs/paper-scene.md "What feeds the flutter"); with this
# one every load, stabilisation and step of the stress map is smooth. It gives 15 % less
# contact force than the paper's inlet (108.5 against 127.3 N/m at t = 10 s): for the
# paper's numbers use seed_new.yaml, or this file with --set numerics.pressure_inlet=static.
# This is the well-posed version of the paper's scene.
scene: two_leaflets
materials:
  leaflet_al: {damping: 1.0e-3}     # s
  leaflet_pl: {damping: 1.0e-3}     # s
contact:
  method: transient_hertz
  penalty: 1.0e9          # Pa/m, the paper's C
time:
  end: 10.0               # s
  adaptive: true          # error-controlled step and order (rtol 1e-3)
  dt: 0.001               # s, the first step
numerics:
  pressure_inlet: total   # P is the total pressure (see above); the paper's: static
output:
  interval: 1.0           # s
