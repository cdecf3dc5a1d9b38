"""Finite-difference check of Newton's matrix on the damped paper's scene (fixed 2 ms steps,
fresh Jacobians): run to END seconds, show the next step's Newton residuals, then compare
J dx with (F(x + eps dx) - F(x)) / eps for a random dx in v, p and d alone. An exact J
gives a difference that falls as eps (the forward difference's own error) down to
round-off; an inexact one stalls at a fixed size.

    .venv/bin/python scripts/jacobian_check.py END [--set KEY=VALUE ...]

(docs/stress-maps.md: with `--set numerics.stabilisation.kind=supg` at END = 0.8 and 2.0.)
"""

import argparse
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fsi_contact import config
from fsi_contact.simulation import Simulation

CASE = Path(__file__).resolve().parent.parent / "configs" / "seed_new_damped.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("end", type=float)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    cfg = config.load(CASE, ["time.adaptive=false", "time.dt=0.002", f"time.end={args.end}",
                             f"output.interval={args.end}", "output.fields=false",
                             "solver.reuse_jacobian=false", *args.overrides])
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    pb, solver = sim.problem, sim.solver
    print(f"t = {sim.t:g} s, {sim.steps} steps, {sim.newton} Newton iterations, peak contact "
          f"pressure {sim.last_quantities['contact_pressure_max_Pa']:.4g} Pa")
    trial = sim.stepper.trial()
    pb.set_time(trial.t)
    pb.set_step(trial.alpha[0], trial.past, trial.h, trial.guess)
    info = solver.solve()
    print("the next step's residuals:", " ".join(f"{r:.2e}" for r in info.residual_history))

    x = pb.w.vector.copy()
    pb.jacobian(None, x, pb.A, pb.A)
    f0 = pb.b.duplicate()
    pb.residual(None, x, f0)
    fixed = np.concatenate([bc.dof_indices()[0] for bc in pb.bcs])
    rng = np.random.default_rng(0)
    for name in ("v", "p", "d"):
        dofs = np.asarray(pb.collapsed[name][1])
        dx = x.duplicate()
        dx.set(0.0)
        dx.array[dofs] = 1e-3 * (np.abs(x.array[dofs]).max() or 1.0) \
            * rng.standard_normal(dofs.size)
        dx.array[fixed] = 0.0
        j_dx = x.duplicate()
        pb.A.mult(dx, j_dx)
        for eps in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
            xe = x.copy()
            xe.axpy(eps, dx)
            fe = pb.b.duplicate()
            pb.residual(None, xe, fe)
            gap = (fe.array - f0.array) / eps - j_dx.array
            gap[fixed] = 0.0
            print(f"{name}: eps {eps:g}: |FD - J dx| {np.linalg.norm(gap):.3e}, "
                  f"|J dx| {np.linalg.norm(j_dx.array):.3e}")


if __name__ == "__main__":
    main()
