# The paper's scene with its new, true-transient Hertzian contact method (SPEC 1, 2).
# Everything not set here takes the defaults printed by `fsi-contact validate`.
# The leaflets are undamped, as in the paper: steps of 10 ms damp their vibrations
# numerically (the log says so), which gives the paper's smooth answer. With steps below
# ~2 ms the model flutters (docs/paper-scene.md "Which answer is right");
# seed_new_damped.yaml is the same scene with tissue-like damping, whose answer is smooth
# for every dt.
scene: two_leaflets
contact:
  method: transient_hertz
  penalty: 1.0e9          # Pa/m, the paper's C
time:
  end: 10.0               # s, the paper's T
  dt: 0.01                # s, fixed (the paper's smooth answer; see below)
  scheme: bdf2
output:
  interval: 1.0           # s
