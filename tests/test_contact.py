"""Contact: the law, the pairing operator, Newton through contact, action = reaction."""

import numpy as np
import pytest
import ufl
from dolfinx import fem, mesh
from mpi4py import MPI
from petsc4py import PETSc

from fsi_contact import config
from fsi_contact.contact import Side, pairing_entries, project
from fsi_contact.physics.contact import hertz_pressure, hertz_pressure_np
from fsi_contact.simulation import Simulation

from .conftest import CONFIGS

TAU, C = 1.0e3, 1.0e9


def test_law_value_and_slope_are_continuous_at_zero_gap():
    eps = 1e-15                                       # tau / C = 1e-6 m: far below
    left, zero, right = hertz_pressure_np([-eps, 0.0, eps], TAU, C)
    assert left == pytest.approx(TAU) and zero == pytest.approx(TAU) and right == pytest.approx(TAU)
    h = 1e-12
    slope_left = (hertz_pressure_np(0.0, TAU, C) - hertz_pressure_np(-h, TAU, C)) / h
    slope_right = (hertz_pressure_np(h, TAU, C) - hertz_pressure_np(0.0, TAU, C)) / h
    assert slope_left == pytest.approx(-C, rel=1e-6)
    assert slope_right == pytest.approx(-C, rel=1e-3)
    assert hertz_pressure_np(1e-3, TAU, C) < 1e-10 * TAU        # open gap: no pressure
    assert np.all(hertz_pressure_np(np.linspace(-1e-5, 1e-3, 50), TAU, C) >= 0)   # never < 0


def test_ufl_law_matches_numpy():
    msh = mesh.create_unit_square(MPI.COMM_SELF, 1, 1)
    g = fem.Constant(msh, 0.0)
    form = fem.form(hertz_pressure(g, TAU, C) * ufl.dx(domain=msh))
    for value in (-2e-6, -1e-9, 0.0, 3e-7, 4e-6):
        g.value = value
        assert fem.assemble_scalar(form) == pytest.approx(hertz_pressure_np(value, TAU, C))


def _side(x, normal, start=0):
    x = np.asarray(x, float)
    dofs = np.arange(start, start + 2 * len(x)).reshape(-1, 2)
    return Side("s", x, dofs, np.tile(normal, (len(x), 1)).astype(float))


def _apply(side, other, field_of_other):
    """Interpolated opposite-side values at each paired node, and the rest gap rows."""
    rows, cols, vals, grows, gvals, paired = pairing_entries(side, other)
    vec = np.zeros(2 * (len(side.x) + len(other.x)) + 10)
    vec[other.dofs[:, 0]] = field_of_other(other.x)
    out = {}
    for r, c, v in zip(rows, cols, vals, strict=True):
        out[r] = out.get(r, 0.0) + v * vec[c]
    return rows, vals, out, dict(zip(grows, gvals, strict=True)), paired


def test_matching_nodes_pair_as_an_exact_permutation():
    y = np.linspace(0.0, 1.0, 6)
    a = _side(np.column_stack([np.zeros(6), y]), (1.0, 0.0))
    b = _side(np.column_stack([np.full(6, 0.1), y]), (-1.0, 0.0), start=12)
    rows, vals, _, gap, paired = _apply(a, b, lambda x: x[:, 1])
    assert paired.all() and np.all(vals == 1.0) and len(rows) == 12   # one entry per dof
    assert all(gap[a.dofs[i, 0]] == pytest.approx(0.1) for i in range(6))
    assert all(gap[a.dofs[i, 1]] == pytest.approx(0.0) for i in range(6))


def test_non_matching_nodes_interpolate_linearly_along_the_opposite_boundary():
    a = _side(np.column_stack([np.zeros(7), np.linspace(0, 1, 7)]), (1.0, 0.0))
    yb = np.array([0.0, 0.13, 0.4, 0.55, 0.81, 1.0])
    b = _side(np.column_stack([0.1 + 0.05 * yb, yb]), (-1.0, 0.0), start=20)   # slanted
    rows, vals, mirrored, gap, paired = _apply(a, b, lambda x: 3.0 * x[:, 1] - 1.0)
    assert paired.all()
    for i, (_, y) in enumerate(a.x):
        assert mirrored[a.dofs[i, 0]] == pytest.approx(3.0 * y - 1.0)   # linear: exact
        assert gap[a.dofs[i, 0]] == pytest.approx(0.1 + 0.05 * y)       # along the normal


def test_projection_onto_a_curve_and_beyond_its_end():
    theta = np.linspace(np.pi, 2 * np.pi, 41)
    arc = np.column_stack([np.cos(theta), 1.2 + np.sin(theta)])       # lower half circle
    k, xi, s = project(np.array([0.3, 0.0]), np.array([0.0, 1.0]), arc)
    hit = arc[k] + xi * (arc[k + 1] - arc[k])
    assert hit[0] == pytest.approx(0.3) and s == pytest.approx(1.2 - np.sqrt(1 - 0.09), abs=1e-3)
    assert project(np.array([3.0, 0.0]), np.array([0.0, 1.0]), arc) is None


@pytest.fixture(scope="module")
def static_contact():
    cfg = config.load(CONFIGS / "leaflets_static.yaml",
                      ["time.end=6.0", "solver.reuse_jacobian=false"])   # full Newton
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    return cfg, sim


def test_newton_converges_quadratically_through_contact(static_contact):
    cfg, sim = static_contact
    assert sim.last_quantities["contact_pressure_max_Pa"] > 1e3        # in contact
    sim.problem.set_time(7.0)                                          # one more load step
    info = sim.solver.solve()
    history = np.array(info.residual_history)
    assert history[-1] < 1e-10                      # converged to the round-off floor
    r = history[history > 1e-10]                    # orders above the floor (~1e-13) only
    assert len(r) >= 3, history
    orders = np.log(r[2:] / r[1:-1]) / np.log(r[1:-1] / r[:-2])
    assert orders[-1] > 1.8, (history, orders)      # an inexact Jacobian gives ~1


def test_contact_forces_are_equal_and_opposite(static_contact):
    _, sim = static_contact
    c = sim.problem.contact
    f_al, f_pl = c.force_on(0), c.force_on(1)
    assert f_al[0] > 1.0                                               # pushes AL back (+x)
    np.testing.assert_allclose(f_al + f_pl, 0.0, atol=1e-10 * abs(f_al[0]))


def test_contact_quantities_are_reported(static_contact):
    _, sim = static_contact
    q = sim.last_quantities
    assert q["contact_length_m"] > 0 and q["gap_min_m"] < 0 < q["contact_force_N_per_m"]
    assert q["contact_pressure_min_Pa"] == 0.0                 # far nodes: below 1e-10 Pa


def test_default_method_converges_to_no_penetration():
    cfg = config.load(CONFIGS / "leaflets_static.yaml",
                      ["contact.method=default_augmented", "time.end=4.0", "time.dt=1.0"])
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    q = sim.last_quantities
    assert q["contact_pressure_max_Pa"] > 1e3
    assert abs(q["gap_min_m"]) < 1e-7          # the multiplier closes the penetration


def _penetration(problem, a, b):
    """How deep the deformed nodes of side a lie inside side b, measured on the deformed
    geometry (nearest segment of b's deformed polyline, its normal pointing out of b):
    independent of the pairing operator and of the law's own gap (serial)."""
    w = problem.w.x.array
    xa, xb = a.x + w[a.dofs], b.x + w[b.dofs]
    worst = -np.inf
    for point in xa:
        seg = xb[1:] - xb[:-1]
        length2 = np.sum(seg**2, axis=1)
        xi = np.clip(np.sum((point - xb[:-1]) * seg, axis=1) / length2, 0.0, 1.0)
        foot = xb[:-1] + xi[:, None] * seg
        k = int(np.argmin(np.linalg.norm(point - foot, axis=1)))
        normal = np.array([seg[k, 1], -seg[k, 0]]) / np.sqrt(length2[k])
        if normal @ (b.normals[k] + b.normals[k + 1]) < 0:
            normal = -normal
        worst = max(worst, -float((point - foot[k]) @ normal))
    return worst


def test_new_method_keeps_penetration_within_its_penalty_bound_on_the_seed():
    """With tau constant, B(g) = tau - C g in penetration: the deepest overlap is
    (p_max - tau) / C. Measured here on the deformed geometry, not from the law's gap; it
    must be there (contact) and not beyond the bound (1 % slack for node-to-segment vs the
    pairing's node-to-node normal gap); and it stays below 1 % of the leaflet thickness."""
    cfg = config.load(CONFIGS / "seed_new.yaml", ["time.end=1.2", "output.interval=0.1"])
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    c = sim.problem.contact
    p_max = max(p.max() for _, p in c.nodal_gap_and_pressure())
    assert p_max > 2 * cfg.contact.tau.value                 # well in contact
    bound = (p_max - cfg.contact.tau.value) / cfg.contact.penalty
    for a, b in ((0, 1), (1, 0)):
        depth = _penetration(sim.problem, c.sides[a], c.sides[b])
        assert 0.5 * bound < depth <= 1.01 * bound, (depth, bound)
    assert bound < 0.01 * cfg.geometry.leaflet_thickness


def test_the_reported_nodal_pressures_are_the_ones_that_act():
    """A stiff penalty (C = 1e11) and a soft posterior leaflet: with the law at Gauss
    points between the nodes the whole load sat there while every node read an open gap and
    zero pressure (contact.quadrature: gauss: force 6.8 N/m at 1 s, peak 0 Pa, this test
    fails). With the law at the nodes (the default), Simpson's rule over the reported
    nodal pressures is the contact force, and the peak over the contact length bounds the
    mean pressure."""
    cfg = config.load(CONFIGS / "seed_new_damped.yaml", [
        "contact.penalty=1e11", "materials.leaflet_pl.young_modulus=5e5", "time.end=1",
        "output.interval=1", "output.fields=false", "output.tables=false"])
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    c = sim.problem.contact
    (_, p), _ = c.nodal_gap_and_pressure()
    x = c.sides[0].x                                    # sorted along the side (serial)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    assert len(p) % 2 == 1                              # P2: vertex, middle, vertex, ...
    simpson = sum((s[k + 2] - s[k]) / 6 * (p[k] + 4 * p[k + 1] + p[k + 2])
                  for k in range(0, len(p) - 2, 2))
    force = c.force()
    assert force > 1.0                                  # closed
    assert simpson == pytest.approx(force, rel=1e-9)
    assert p.max() * c.quantities()["contact_length_m"] >= force


@pytest.fixture(scope="module")
def hertz():
    cfg = config.load(CONFIGS / "hertz.yaml")
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    return cfg, sim


def test_hertz_line_contact_on_a_coarse_mesh(hertz):
    """Half-width and peak pressure against Hertz at the measured load (non-matching meshes).
    Measured at refinement 0: a -0.9 %, p0 -2.6 %; stated tolerance 5 %."""
    from fsi_contact.scenes.hertz import reference

    cfg, sim = hertz
    q = sim.last_quantities
    load = 2 * q["contact_force_N_per_m"]                  # half model -> whole cylinder
    ref = reference(cfg, load)
    assert q["contact_length_m"] == pytest.approx(ref["half_width_m"], rel=0.05)
    assert q["contact_pressure_max_Pa"] == pytest.approx(ref["peak_pressure_Pa"], rel=0.05)
    # Each side pushes along its own normal: on non-matching, curved boundaries the
    # normal forces balance to 0.5 % (measured), not exactly (matching meshes: exact, above).
    f_block, f_indenter = sim.problem.contact.force_on(0), sim.problem.contact.force_on(1)
    assert abs(f_block[1] + f_indenter[1]) < 0.01 * abs(f_block[1])


def test_hertz_pressure_profile_follows_the_analytic_distribution(hertz):
    """p(x) = p0 sqrt(1 - x^2 / a^2) node by node on both bodies, a and p0 from the measured
    load. Measured: RMS error 3.4 % / 3.6 % of p0 over |x| < 1.2 a, worst node 8.6 % / 10 %
    (the edge of the zone, where the penalty smooths the square-root drop). A flat or a
    parabolic profile of the same load misses by 10-25 % RMS."""
    from fsi_contact.scenes.hertz import reference

    cfg, sim = hertz
    ref = reference(cfg, 2 * sim.last_quantities["contact_force_N_per_m"])
    a, p0 = ref["half_width_m"], ref["peak_pressure_Pa"]
    c = sim.problem.contact
    for side, (_, pressure) in zip(c.sides, c.nodal_gap_and_pressure(), strict=True):
        s = np.abs(side.x[:, 0]) / a
        near = s < 1.2
        assert near.sum() >= 10                          # the zone is resolved
        error = pressure[near] - p0 * np.sqrt(np.clip(1 - s[near] ** 2, 0, None))
        assert np.sqrt(np.mean(error**2)) < 0.05 * p0, side.name
        assert np.abs(error).max() < 0.12 * p0, side.name
        assert np.all(pressure[s > 1.3] < 1e-6 * p0), side.name     # nothing beyond


def _support_reaction(problem, facet_names, component):
    """The force the supports (Dirichlet rows) take, from the unconstrained residual of the
    momentum rows at the converged state: sum of F_i over the supported dofs, unscaled."""
    from dolfinx.fem import petsc as fem_petsc

    from fsi_contact.tags import FACET_TAGS

    pb = problem
    b = fem_petsc.assemble_vector(pb.L_main)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    facets = np.sort(np.concatenate([pb.sm.facet_tags.find(FACET_TAGS[n])
                                     for n in facet_names]))
    dofs = fem.locate_dofs_topological(pb.sub[pb.momentum_field].sub(component), pb.fdim,
                                       facets)
    sc = pb.scene.scales(pb.cfg)
    return float(b.array[dofs].sum()) * sc.stress * sc.length   # undo the row scaling


def test_hertz_force_balance(hertz):
    """Each body in equilibrium: the force its support takes (the block's fixed bottom, the
    indenter's pushed top) equals the contact force the law puts on it, as the solver
    assembled it (1e-6: Newton's tolerance); and the two supports balance each other to
    the non-matching contact's 0.5 % (each side pushes along its own normal)."""
    _, sim = hertz
    c = sim.problem.contact
    bottom = _support_reaction(sim.problem, ["fixed_block"], 1)
    top = _support_reaction(sim.problem, ["load"], 1)
    f_block, f_indenter = c.force_on(0)[1], c.force_on(1)[1]
    assert abs(f_block) > 1.0
    assert bottom == pytest.approx(f_block, rel=1e-6)
    assert top == pytest.approx(f_indenter, rel=1e-6)
    assert abs(bottom + top) < 0.01 * abs(bottom)


@pytest.mark.parametrize("penalty, warned", [(1e6, True), (1e9, False)])
def test_a_penalty_too_soft_for_the_loads_is_said(tmp_path, penalty, warned):
    """C = 1e6 Pa/m lets the leaflets sink 2.6 mm into each other by t = 10 s (through the
    2 mm gap), 0.2 mm by t = 1.73 s; the paper's C = 1e9 keeps it at 0.03 mm."""
    cfg = config.load(CONFIGS / "seed_new.yaml", [
        f"contact.penalty={penalty}", "time.end=2.0", "output.interval=1.0",
        "output.fields=false"])
    Simulation(cfg, tmp_path, MPI.COMM_SELF, quiet=True).run()
    log = (tmp_path / "log.txt").read_text()
    assert ("Pa/m is too soft for these loads" in log) == warned
    assert ("overlap by 0.2" in log) == warned              # 0.202 mm at t = 1.73 s
