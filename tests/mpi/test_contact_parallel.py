"""Run under `mpirun -n 2`: contact runs give the serial results with the two contact
boundaries on different ranks, so that the pairing operator P couples the ranks."""

import functools

import numpy as np
import pytest
from mpi4py import MPI

from fsi_contact import config, simulation
from fsi_contact.mesh import build_mesh
from fsi_contact.simulation import Simulation
from fsi_contact.tags import FACET_TAGS

from ..conftest import CONFIGS


def split_between_the_bodies(cfg):
    """Each cell's rank: one body (with its conduit) on rank 0, the other on rank 1."""
    if cfg.scene == "hertz":                        # block below y = 0, indenter above
        return lambda c: (c[:, 1] > 0.0).astype(int)
    g = cfg.geometry
    middle = 0.5 * (g.x_contact_al + g.x_contact_pl)
    return lambda c: (c[:, 0] > middle).astype(int)


def owned_facets(sm, name):
    facets = sm.facet_tags.find(FACET_TAGS[name])
    return int(np.count_nonzero(facets < sm.mesh.topology.index_map(1).size_local))


@pytest.mark.parametrize("case, overrides", [
    ("leaflets_static", ["time.end=6.0"]),
    ("leaflets_static", ["time.end=4.0", "time.dt=1.0", "contact.method=default_augmented"]),
    ("seed_new", ["time.end=1.2", "output.interval=0.4"]),     # contact from 0.91 s
    ("hertz", []),
])
def test_contact_across_ranks_matches_serial(case, overrides, monkeypatch):
    comm = MPI.COMM_WORLD
    cfg = config.load(CONFIGS / f"{case}.yaml", overrides)
    monkeypatch.setattr(simulation, "build_mesh", functools.partial(
        build_mesh, owner=split_between_the_bodies(cfg)))
    world = Simulation(cfg, None, comm, quiet=True)
    monkeypatch.undo()
    pb = world.problem
    c = pb.contact
    first, second = c.pair
    if comm.size > 1:
        # the two contact boundaries are owned by different ranks ...
        mine = [owned_facets(world.sm, first), owned_facets(world.sm, second)]
        every = comm.allgather(mine)
        assert every[0][0] > 0 and every[0][1] == 0, every
        assert every[1][1] > 0 and every[1][0] == 0, every
        # ... and P couples them: rank 0's contact rows read rank 1's dofs and back
        lo, hi = c.P.getOwnershipRange()
        rows = [r for r in range(lo, hi) if len(c.P.getRow(r)[0])]
        foreign = [col for r in rows for col in c.P.getRow(r)[0] if not lo <= col < hi]
        assert rows and len(foreign) == sum(len(c.P.getRow(r)[0]) for r in rows)
    world.run()
    serial = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    serial.run()
    assert world.series[-1]["contact_pressure_max_Pa"] > 1e3
    for row_w, row_s in zip(world.series, serial.series, strict=True):
        for name in row_w:
            assert row_w[name] == pytest.approx(row_s[name], rel=1e-7, abs=1e-12), name
