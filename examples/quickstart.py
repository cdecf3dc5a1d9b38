"""The Python API in one screen: load the paper's scene, change keys, run it, read the
results, extend the run. `make test` runs this file; it takes about half a minute.

    .venv/bin/python examples/quickstart.py [OUTDIR]        (default results/quickstart)
    mpirun -n 2 .venv/bin/python examples/quickstart.py      (the same, on 2 ranks)
"""

import sys
from pathlib import Path

from mpi4py import MPI

import fsi_contact as fc

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
outdir = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results/quickstart")

# A case: a YAML file (or a dict of the same shape), with keys changed as `--set` would.
cfg = fc.load_config(CONFIGS / "seed_new.yaml",
                     ["time.end=1.0", "output.interval=0.25", "output.fields=false"])
print(f"scene {cfg.scene}: leaflets {cfg.geometry.leaflet_length * 1e3:g} mm long, "
      f"E_AL = {cfg.materials.leaflet_al.young_modulus:g} Pa")

# Run it. overwrite=True replaces this script's own earlier run (never another folder).
result = fc.run(cfg, outdir, overwrite=True, quiet=True)
q = result.quantities()                       # per output time, as numpy arrays
if MPI.COMM_WORLD.rank == 0:
    print(f"{result.status} at t = {result.t_s:g} s in {result.summary['steps']} steps "
          f"({result.summary['unknowns']} unknowns)")
    for t, force, gap in zip(q["t_s"], q["contact_force_N_per_m"], q["gap_min_m"],
                             strict=True):
        print(f"  t = {t:4.2f} s: contact force {force:8.4f} N/m, smallest gap "
              f"{gap * 1e3:6.3f} mm")

# A finished run goes on to a later end from its last step.
longer = fc.resume(outdir, ["time.end=1.5"], quiet=True)
force = longer.quantities()["contact_force_N_per_m"][-1]
if MPI.COMM_WORLD.rank == 0:
    print(f"extended to t = {longer.t_s:g} s: contact force {force:.4f} N/m")
assert longer.status == "completed" and longer.t_s == 1.5 and force > 0
