"""Factorisation and back-substitution time of the frozen-mesh Jacobian's two blocks under
several sparse direct solvers, each variant in turn, three rounds, in one process (so that a
busy machine slows every variant alike). The matrix is the first Jacobian a run resumed from
a checkpoint assembles, so its values are those of a real flow state.

    .venv/bin/python -P scripts/lu_variants.py RUN_FOLDER      (a run with a checkpoint;
                                                                 the folder is not changed)
e.g. a FSI3 level-0 run stopped at t = 4.7 s (a finished run has no step left to assemble
a Jacobian for). Prints, per round and variant, each block's factorisation (ms),
back-substitution (ms, mean of 10) and relative residual of the solve.
"""

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from mpi4py import MPI
from petsc4py import PETSc

from fsi_contact import config
from fsi_contact.io import checkpoint
from fsi_contact.simulation import Simulation

VARIANTS = {
    "umfpack": {"pc_factor_mat_solver_type": "umfpack"},
    "umfpack_symmetric": {"pc_factor_mat_solver_type": "umfpack",
                          "mat_umfpack_strategy": "SYMMETRIC"},
    "umfpack_metis": {"pc_factor_mat_solver_type": "umfpack", "mat_umfpack_ordering": "METIS"},
    "mumps": {"pc_factor_mat_solver_type": "mumps"},
}


class _Assembled(Exception):
    pass


def first_jacobian(run: Path):
    """The problem with its matrix assembled at the checkpoint's state (frozen mesh)."""
    meta = checkpoint.latest(run, MPI.COMM_WORLD)
    if meta is None:
        sys.exit(f"{run}: no checkpoint")
    cfg = config.load(f"{meta.path}", ["solver.jacobian=frozen_mesh"],
                      raw=yaml.safe_load(meta.config))
    sim = Simulation(cfg, run, MPI.COMM_WORLD, quiet=True, resume=meta)
    assemble = sim.solver._jacobian

    def stop_after(x, info):
        assemble(x, info)
        raise _Assembled
    sim.solver._jacobian = stop_after
    try:
        sim.run()
    except _Assembled:
        return sim.problem
    sys.exit(f"{run}: the run assembled no Jacobian")


def time_block(M, options, prefix):
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOptionsPrefix(prefix)
    opts = PETSc.Options()
    for key, value in ({"ksp_type": "preonly", "pc_type": "lu"} | options).items():
        opts[prefix + key] = value
    ksp.setFromOptions()
    ksp.setOperators(M)
    t0 = time.perf_counter()
    ksp.setUp()
    factor = time.perf_counter() - t0
    b = M.createVecLeft()
    b.setRandom()
    x, r = b.duplicate(), b.duplicate()
    t0 = time.perf_counter()
    for _ in range(10):
        ksp.solve(b, x)
    solve = (time.perf_counter() - t0) / 10
    M.mult(x, r)
    r.axpy(-1.0, b)
    residual = r.norm() / b.norm()
    for v in (b, x, r):
        v.destroy()
    ksp.destroy()
    return factor, solve, residual


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        shutil.copytree(sys.argv[1], run)
        pb = first_jacobian(run)
        n = pb.A.getSize()[0]
        mesh = np.asarray(pb.mesh_block_dofs(), dtype=np.int32)
        flow = np.setdiff1d(np.arange(n, dtype=np.int32), mesh)
        blocks = {"flow": PETSc.IS().createGeneral(flow), "mesh": PETSc.IS().createGeneral(mesh)}
        print(f"{n} unknowns: flow block {flow.size}, mesh block {mesh.size}")
        for round_ in range(3):
            for name, options in VARIANTS.items():
                cells = []
                for block, rows in blocks.items():
                    M = pb.A.createSubMatrix(rows, rows)
                    f, s, r = time_block(M, options, f"r{round_}_{name}_{block}_")
                    M.destroy()
                    cells.append(f"{block}: factor {1e3 * f:.0f} ms, solve {1e3 * s:.1f} ms, "
                                 f"residual {r:.1e}")
                print(f"round {round_} {name:18s} " + "; ".join(cells), flush=True)


if __name__ == "__main__":
    main()
