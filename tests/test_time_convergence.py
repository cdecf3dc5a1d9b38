"""The ALE time discretisation on the coupled system: BDF2 converges at order 2 in dt on a
short FSI run with mesh motion (so the mesh velocity w = d' is second order too), and an
adaptive run agrees with a fine fixed-step run within its tolerance.

The paper's start (100 Pa switched on at t = 0 on fluid at rest) is a step load: it rings
every mode of the undamped leaflets, and no dt in reach is in the asymptotic range. These
tests start smoothly instead: pressure and outflow ramp up as (1 - cos(pi t / 0.05)) / 2."""

import numpy as np
import pytest
from mpi4py import MPI

from fsi_contact import config
from fsi_contact.simulation import Simulation

from .conftest import CONFIGS

SMOOTH = ["contact.method=none", "time.end=0.02", "output.interval=0.02",
          "output.fields=false", "output.tables=false",
          "boundary.inlet_pressure={kind: smooth_ramp, offset: 0, amplitude: 2000, "
          "ramp_time: 0.05}",
          "boundary.outlet_velocity={kind: smooth_ramp, offset: 0, amplitude: 0.2, "
          "ramp_time: 0.05}"]
QOIS = ("ux_al_mid_m", "ux_pl_mid_m", "force_x_al_N_per_m")
DTS = (0.001, 0.0005, 0.00025)


def run(*extra, comm=MPI.COMM_SELF):
    cfg = config.load(CONFIGS / "seed_new.yaml", [*SMOOTH, *extra])
    return Simulation(cfg, None, comm, quiet=True).run()


def observed_order(values):
    return float(np.log2(abs(values[0] - values[1]) / abs(values[1] - values[2])))


def test_bdf2_converges_at_second_order_in_dt_on_the_coupled_ale_system():
    runs = [run("time.scheme=bdf2", f"time.dt={dt}") for dt in DTS]
    for name in QOIS:
        order = observed_order([r.quantities[name] for r in runs])
        assert order == pytest.approx(2.0, abs=0.35), (name, order)   # measured 2.18-2.24


@pytest.mark.parametrize("rho", [0.0, 0.5])
def test_generalized_alpha_converges_at_second_order_on_the_coupled_ale_system(rho):
    """The whole monolithic system in one generalized-alpha step: fluid, structure and the
    fluid mesh at t_{n+alpha_f}, their rates at t_{n+alpha_m}, the pressure a multiplier
    there, read at t_{n+1} as the fields are (read as the pressure at t_{n+1} itself, the
    force on a leaflet converges at order 0.93). Measured 1.67-2.20. rho_inf = 1 lets the
    leaflets' unresolved high modes ring undamped at these steps: its values agree to 1e-4
    (BDF2's to 2 %) but not in an asymptotic order."""
    runs = [run("time.scheme=generalized_alpha", f"time.rho_inf={rho}", f"time.dt={dt}")
            for dt in DTS]
    for name in QOIS:
        order = observed_order([r.quantities[name] for r in runs])
        assert order == pytest.approx(2.0, abs=0.35), (name, order)


def test_generalized_alpha_keeps_second_order_through_contact():
    """The damped paper's scene closes at about 0.95 s; at t = 2 s its contact force converges
    at order 2 in dt (measured 1.98; 1.86 with the law at Gauss points) because the contact
    law acts at t_{n+alpha_f}, as a force in the momentum balance there. With the law at
    t_{n+1} instead: order 1.00."""
    forces = []
    for dt in (0.04, 0.02, 0.01):
        cfg = config.load(CONFIGS / "seed_new_damped.yaml", [
            "time.scheme=generalized_alpha", f"time.dt={dt}", "time.adaptive=false",
            "time.end=2", "output.interval=2", "output.fields=false",
            "output.tables=false"])
        result = Simulation(cfg, None, MPI.COMM_SELF, quiet=True).run()
        forces.append(result.quantities["contact_force_N_per_m"])
    assert forces[-1] > 1.0                         # closed: the force is the contact's
    assert observed_order(forces) == pytest.approx(2.0, abs=0.35), forces


def test_bdf1_is_first_order_so_the_check_can_tell():
    runs = [run("time.scheme=bdf1", f"time.dt={dt}") for dt in DTS]
    order = observed_order([r.quantities["ux_al_mid_m"] for r in runs])
    assert 0.5 < order < 1.3, order                                 # measured 0.85


def test_an_adaptive_run_agrees_with_a_fine_fixed_run_within_its_tolerance():
    fine = run("time.scheme=bdf2", "time.dt=0.0001")
    for rtol in (1e-3, 1e-4):
        ad = run("time.adaptive=true", f"time.rtol={rtol}", "time.dt=0.0005")
        for name in QOIS:
            # the global error of a controlled run is a modest multiple of rtol
            assert ad.quantities[name] == pytest.approx(fine.quantities[name],
                                                        rel=10 * rtol), (name, rtol)


def test_newton_stopped_by_the_error_test_takes_fewer_iterations_for_the_same_accuracy():
    """An adaptive run stops Newton when the error left in the iterate is estimated within
    a third of the step's tolerance (IDA's test), not at the residual's 1e-8: measured 176
    against 361 iterations here, errors against the fine run 1.2e-3 against 2.9e-3."""
    fine = run("time.scheme=bdf2", "time.dt=0.0001")
    adaptive = ("time.adaptive=true", "time.rtol=1e-3", "time.dt=0.0005")
    by_error = run(*adaptive)
    by_residual = run(*adaptive, "solver.newton_test=residual")
    assert by_error.newton_iterations < 0.75 * by_residual.newton_iterations
    for name in QOIS:
        assert by_error.quantities[name] == pytest.approx(fine.quantities[name], rel=1e-2)
