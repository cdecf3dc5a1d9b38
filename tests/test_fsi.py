"""The monolithic problem on real scenes: exact interface, pinned pressure, conservation,
retries, and the Turek-Hron benchmarks on coarse meshes against the published values."""

import numpy as np
import pytest
import ufl
from dolfinx import fem, mesh
from dolfinx.fem.petsc import NonlinearProblem
from dolfinx.nls.petsc import NewtonSolver as DolfinxNewton
from mpi4py import MPI
from petsc4py import PETSc

from fsi_contact import config
from fsi_contact.bench import TUREK_HRON
from fsi_contact.mesh import build_mesh
from fsi_contact.physics import fluid
from fsi_contact.problem import Problem
from fsi_contact.simulation import Simulation, SimulationStopped
from fsi_contact.solver import NewtonSolver
from fsi_contact.timestepping import Stepper, StepperSettings, bdf_coefficients

from .conftest import CONFIGS

SEED_FSI = ["contact.method=none", "time.dt=0.02"]


@pytest.fixture(scope="module")
def seed_problem():
    cfg = config.load(CONFIGS / "seed_new.yaml", SEED_FSI)
    sm = build_mesh(cfg, MPI.COMM_SELF)
    return cfg, Problem(cfg, sm)


def _interface_kinematics_error(cfg, pb):
    """Four BDF2 steps, then max |d' - v| / max |v| at the FSI interface nodes."""
    solver = NewtonSolver(pb, cfg.solver)
    pb.w.x.array[:] = 0.0
    stepper = Stepper(StepperSettings(False, 2, cfg.time.dt), 0.0, pb.w.x.array, [1.0],
                      lambda *a: (0.0, ""))
    for _ in range(4):
        trial = stepper.trial()
        pb.set_time(trial.t)
        pb.set_step(trial.alpha[0], trial.past, trial.h, trial.guess)
        solver.solve()
        stepper.judge(trial, pb.w.x.array)
    states, times = stepper.history.states, stepper.history.times
    # BDF2 derivative of d from the stored states, against v, at the interface nodes
    alpha = bdf_coefficients(times[:3])
    # pair v and d at the same node and component through their (identical) collapsed spaces
    map_v, map_d = (np.asarray(pb.collapsed[n][1]) for n in ("v", "d"))
    on_interface = np.isin(map_d, pb.interface_dofs("d"))
    d_dofs, v_dofs = map_d[on_interface], map_v[on_interface]
    assert d_dofs.size == pb.interface_dofs("d").size
    dddt = sum(a * s[d_dofs] for a, s in zip(alpha, states, strict=False))
    v = states[0][v_dofs]
    assert np.abs(v).max() > 1e-4                       # the leaflets do move
    return np.abs(dddt - v).max() / np.abs(v).max()


def test_interface_kinematics_hold_to_solver_tolerance(seed_problem):
    """d' = v on the FSI facets: the mesh-motion equation must not act on those rows."""
    cfg, pb = seed_problem
    assert _interface_kinematics_error(cfg, pb) < 1e-8


def test_the_kinematics_check_detects_mesh_motion_leaking_into_interface_rows():
    cfg = config.load(CONFIGS / "seed_new.yaml", SEED_FSI)
    pb = Problem(cfg, build_mesh(cfg, MPI.COMM_SELF))
    pb.mask_off.set(1.0)                                # switch the masking off
    pb._assemble_mesh_jacobian()                        # (the harmonic matrix is kept)
    assert _interface_kinematics_error(cfg, pb) > 1e-3


def test_pressure_is_pinned_off_the_fluid_only(seed_problem):
    cfg, pb = seed_problem
    counts = pb.sm.counts()
    assert pb.pinned_pressure_dofs.size == counts.pinned_pressure > 0
    interface_p = pb.interface_dofs("p")
    assert interface_p.size > 0
    assert np.intersect1d(pb.pinned_pressure_dofs, interface_p).size == 0


def test_a_moving_mesh_with_no_flow_keeps_zero_velocity():
    """Geometric conservation: a deforming, translating mesh under fluid at rest."""
    msh = mesh.create_unit_square(MPI.COMM_SELF, 8, 8)
    cell = msh.ufl_cell()
    W = fem.FunctionSpace(msh, ufl.MixedElement([ufl.VectorElement("Lagrange", cell, 2),
                                                ufl.FiniteElement("Lagrange", cell, 1)]))
    Vd = fem.VectorFunctionSpace(msh, ("Lagrange", 2))
    d_now, d_old, d_older = fem.Function(Vd), fem.Function(Vd), fem.Function(Vd)
    w, w_old, w_older = fem.Function(W), fem.Function(W), fem.Function(W)
    alpha = [fem.Constant(msh, 0.0) for _ in range(3)]
    v, p = ufl.split(w)
    psi, q = ufl.TestFunctions(W)
    mesh_velocity = alpha[0] * d_now + alpha[1] * d_old + alpha[2] * d_older
    dvdt = alpha[0] * v + alpha[1] * ufl.split(w_old)[0] + alpha[2] * ufl.split(w_older)[0]
    dx = ufl.dx(metadata={"quadrature_degree": 6})
    F = fluid.momentum(v, p, d_now, mesh_velocity, dvdt, psi, 1.0, 0.01, dx)
    F += fluid.continuity(v, d_now, q, dx)
    V, _ = W.sub(0).collapse()
    facets = mesh.locate_entities_boundary(msh, 1, lambda x: np.full(x.shape[1], True))
    bc = fem.dirichletbc(fem.Function(V), fem.locate_dofs_topological((W.sub(0), V), 1, facets),
                         W.sub(0))
    Q, _ = W.sub(1).collapse()
    corner = fem.locate_dofs_geometrical((W.sub(1), Q),
                                         lambda x: np.isclose(x[0], 0) & np.isclose(x[1], 0))
    problem = NonlinearProblem(F, w, bcs=[bc, fem.dirichletbc(PETSc.ScalarType(0), corner[0],
                                                               W.sub(1))])
    newton = DolfinxNewton(MPI.COMM_SELF, problem)
    newton.atol, newton.rtol = 1e-13, 1e-12
    dt, times = 0.05, [0.0]

    def motion(t):
        def f(x):
            bump = np.sin(np.pi * x[0]) * np.sin(np.pi * x[1])
            return np.vstack([0.1 * np.sin(3 * t) * bump + 0.05 * t, 0.08 * np.sin(2 * t) * bump])
        return f

    for step in range(1, 9):
        t = step * dt
        d_older.x.array[:], d_old.x.array[:] = d_old.x.array, d_now.x.array
        w_older.x.array[:], w_old.x.array[:] = w_old.x.array, w.x.array
        d_now.interpolate(motion(t))
        coeffs = bdf_coefficients([t, *times[:2]])
        for c, a in zip(alpha, list(coeffs) + [0.0] * (3 - coeffs.size), strict=False):
            c.value = a
        newton.solve(w)
        times.insert(0, t)
    speed = np.abs(w.sub(0).collapse().x.array).max()
    assert speed < 1e-10, speed


def test_failed_steps_are_retried_smaller_and_never_written(tmp_path):
    cfg = config.load(CONFIGS / "seed_new.yaml",
                      ["contact.method=none", "time.end=0.02", "output.interval=0.01",
                       "solver.max_iterations=2", "solver.fallback_line_search=none"])
    Simulation(cfg, tmp_path, MPI.COMM_SELF, quiet=True).run()
    rows = np.genfromtxt(tmp_path / "solver.csv", delimiter=",", names=True, dtype=None,
                         encoding=None)
    failed = rows[rows["accepted"] == 0]
    assert failed.size >= 1 and all(r.startswith("newton") for r in failed["reason"])
    accepted = rows[rows["accepted"] == 1]
    assert accepted["dt_s"].min() < cfg.time.dt
    assert np.all(np.diff(accepted["t_s"]) > 0)        # each accepted step once, in order
    q = np.genfromtxt(tmp_path / "quantities.csv", delimiter=",", names=True)
    np.testing.assert_allclose(q["t_s"], [0.0, 0.01, 0.02], atol=1e-12)


def test_a_run_that_cannot_converge_stops_and_says_where(tmp_path):
    cfg = config.load(CONFIGS / "seed_new.yaml",
                      ["contact.method=none", "time.end=0.04", "output.interval=0.01",
                       "solver.max_iterations=1", "solver.fallback_line_search=none",
                       "solver.max_retries=1"])
    with pytest.raises(SimulationStopped, match=r"stopped at t = 0 s .*outputs up to then"):
        Simulation(cfg, tmp_path, MPI.COMM_SELF, quiet=True).run()
    assert "stopped at t = 0 s" in (tmp_path / "log.txt").read_text()
    assert len((tmp_path / "quantities.csv").read_text().splitlines()) == 2   # header, t = 0


# Published values: bench.TUREK_HRON (Turek & Hron 2006 / FEATFLOW). Tolerances are stated
# for these coarse meshes (refinement 0); `make bench-turek` shows the values converge under
# refinement.
TOLERANCES = {
    "turek_hron_cfd1": {"drag_N_per_m": 0.005, "lift_N_per_m": 0.02},
    "turek_hron_csm1": {"ux_A_m": 0.02, "uy_A_m": 0.01},
    "turek_hron_fsi1": {"ux_A_m": 0.02, "uy_A_m": 0.01, "drag_N_per_m": 0.005,
                        "lift_N_per_m": 0.02},
}
BENCHMARKS = {case: {n: (TUREK_HRON[case.removeprefix("turek_hron_")].values[n].value, tol)
                     for n, tol in tols.items()} for case, tols in TOLERANCES.items()}


@pytest.mark.parametrize("case, overrides", [(c, []) for c in sorted(BENCHMARKS)] + [
    ("turek_hron_cfd1", ["numerics.stabilisation.kind=supg"])])   # measured 0.13 %, 0.01 %
def test_turek_hron_on_a_coarse_mesh_matches_the_published_values(case, overrides):
    cfg = config.load(CONFIGS / f"{case}.yaml", overrides)
    summary = Simulation(cfg, None, MPI.COMM_SELF, quiet=True).run()
    for name, (reference, rtol) in BENCHMARKS[case].items():
        assert summary.quantities[name] == pytest.approx(reference, rel=rtol), name


@pytest.mark.parametrize("option", ["numerics.mesh_motion.kind=winslow",
                                    "solver.reuse_jacobian=false"])
def test_options_change_cost_not_answers(option):
    """Winslow smoothing moves the fluid mesh differently (the answer may differ by the
    discretisation error only); the kept Jacobian (the default) converges to the same
    solution as a fresh one at every iteration, with fewer assemblies."""
    base = ["contact.method=none", "time.end=0.1", "output.interval=0.1",
            "solver.reuse_jacobian=true"]
    runs = [Simulation(config.load(CONFIGS / "seed_new.yaml", base + extra), None,
                       MPI.COMM_SELF, quiet=True).run() for extra in ([], [option])]
    tol = 1e-2 if "winslow" in option else 1e-6
    for name in ("ux_al_mid_m", "ux_pl_mid_m", "force_x_al_N_per_m"):
        assert runs[1].quantities[name] == pytest.approx(runs[0].quantities[name], rel=tol)


# A short FSI3 start on a coarse mesh (12,076 unknowns), the smooth ramp squeezed into 0.1 s so
# that ten steps of 10 ms reach the full inflow (Re 200): the fluid (SUPG), the flag and the
# mesh motion all act. Drag and lift at every step as computed by this code (the physics of
# commit b397c99, serial) with
#   fsi-contact run configs/turek_hron_fsi3.yaml -o OUT --set mesh.size_bulk=0.08 \
#     --set mesh.size_interface=0.016 --set time.dt=0.01 --set time.end=0.1 \
#     --set output.interval=0.1 --set output.series=true \
#     --set boundary.inflow_mean_velocity.ramp_time=0.1          (OUT/series.csv)
# Measured spread: fresh Jacobian every iteration against the kept one 8e-9 (lift), 2e-10
# (drag); 2 ranks against 1: 4e-12. Tolerance 1e-6 relative, 100x the largest spread.
FSI3_START_OVERRIDES = ["mesh.size_bulk=0.08", "mesh.size_interface=0.016", "time.dt=0.01",
                        "time.end=0.1", "output.interval=0.1", "output.series=true",
                        "output.fields=false", "output.tables=false",
                        "boundary.inflow_mean_velocity.ramp_time=0.1"]
FSI3_START = [  # t (s), drag (N/m), lift (N/m)
    (0.01, 144.7766704, -0.1882260617),
    (0.02, 557.9095038, -0.7150161208),
    (0.03, 803.7937503, -1.411764893),
    (0.04, 990.6524305, -2.078945516),
    (0.05, 1109.344754, -2.560498694),
    (0.06, 1140.53449, -3.104008824),
    (0.07, 1084.218778, -3.658693367),
    (0.08, 951.3458306, -4.246143327),
    (0.09, 752.9867146, -4.87567821),
    (0.10, 502.9152459, -5.271241739),
]


def test_a_short_fsi3_start_gives_the_stored_drag_and_lift():
    cfg = config.load(CONFIGS / "turek_hron_fsi3.yaml", FSI3_START_OVERRIDES)
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    assert sim.problem.W.dofmap.index_map.size_global == 12076
    got = [(r["t_s"], r["drag_N_per_m"], r["lift_N_per_m"]) for r in sim.step_series]
    assert len(got) == len(FSI3_START)
    for (t, drag, lift), (t_ref, drag_ref, lift_ref) in zip(got, FSI3_START, strict=True):
        assert t == pytest.approx(t_ref, abs=1e-12)
        assert drag == pytest.approx(drag_ref, rel=1e-6), t
        assert lift == pytest.approx(lift_ref, rel=1e-6), t
