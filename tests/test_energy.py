"""The per-step energy balance in solver.csv closes: the change of kinetic + strain energy
equals the work of the loads, the prescribed outflow and the contact minus what viscosity
and stabilisation dissipate (fsi_contact/energy.py)."""

import numpy as np
import pytest
from mpi4py import MPI

from fsi_contact import config
from fsi_contact.simulation import Simulation

from .conftest import CONFIGS


def _balance(folder, since=0.0):
    s = np.genfromtxt(folder / "solver.csv", delimiter=",", names=True, dtype=None,
                      encoding=None)
    s = s[(s["accepted"] == 1) & (s["t_s"] >= since - 1e-9)]
    t, E, P = s["t_s"], s["energy_J_per_m"], s["power_W_per_m"]
    work = 0.5 * np.diff(t) * (P[1:] + P[:-1])
    cumulative = (E[-1] - E[0] - work.sum()) / np.abs(work).sum()
    return cumulative, np.abs(s["energy_error"]), E


def test_the_energy_balance_of_a_contact_free_run_closes(tmp_path):
    """The paper's scene without contact, 0.1 s at dt = 1 ms (BDF2): each step within 1 %
    of the energy that flowed in it, the whole run within 0.3 % (measured: 0.67 % and
    0.16 %; the viscous dissipation alone is 0.6 % of the flow, the outflow's work 40 %)."""
    cfg = config.load(CONFIGS / "seed_new.yaml", [
        "contact.method=none", "time.end=0.1", "time.dt=0.001", "output.interval=0.05",
        "output.fields=false"])
    sim = Simulation(cfg, tmp_path, MPI.COMM_SELF, quiet=True)
    sim.run()
    cumulative, steps, E = _balance(tmp_path)
    assert E[-1] > 10 * E[0] > 0                      # energy flowed in
    assert np.all(steps[1:] < 0.01)
    assert abs(cumulative) < 0.003
    terms = sim.energy.last_terms
    assert terms["loads"] > 0 > terms["viscous"]       # the inlet feeds, viscosity takes
    assert terms["reactions"] < 0                      # the prescribed outflow takes energy out


def test_the_energy_balance_closes_through_the_contact(tmp_path):
    """The paper's scene to 1.2 s (contact from 0.92 s) at its dt = 10 ms: the contact's
    work is in the balance."""
    cfg = config.load(CONFIGS / "seed_new.yaml", ["time.end=1.2", "output.interval=0.4",
                                                  "output.fields=false"])
    sim = Simulation(cfg, tmp_path, MPI.COMM_SELF, quiet=True)
    sim.run()
    assert sim.energy.last_terms["contact"] < 0        # the contact stores energy
    cumulative, _, _ = _balance(tmp_path)
    assert abs(cumulative) < 0.003                   # measured 0.12 %, most in the first
    during_contact, steps, _ = _balance(tmp_path, since=0.9)   # 50 ms (dt too long there)
    assert abs(during_contact) < 1e-4                # measured 2.9e-5
    assert np.all(steps < 1e-3)


@pytest.mark.parametrize("inlet", ["static", "total"])
def test_a_static_pressure_inlet_feeds_a_jet_that_a_total_pressure_inlet_does_not(inlet):
    """10 mm conduits on 7 mm cells (the calibration's): with the paper's static-pressure
    inlet the flow runs away after t = 8 s (10 m/s for a 2 m/s outflow), fed by the
    kinetic energy flowing in through the inlet, which the traction -P n does not pay
    for (752 W/m at t = 9 s against 435 W/m of pressure work). A total-pressure inlet pays
    for it and the flow stays bounded (2.3 m/s)."""
    cfg = config.load(CONFIGS / "seed_new.yaml", [
        "geometry.conduit_width=0.01", "mesh.size_bulk=0.007", "mesh.size_interface=0.003",
        f"numerics.pressure_inlet={inlet}", "time.end=9.0", "output.interval=1.0"])
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    sim.run()
    speed = sim.last_tables["table4"]["speed_m_per_s"][0]
    terms = sim.energy.last_terms
    if inlet == "static":
        assert speed > 3 * 2.0 * 0.9                  # the outflow is 1.8 m/s at t = 9 s
        assert terms["kinetic_flux"] > terms["loads"] > 0
    else:
        assert speed < 1.5 * 2.0
        assert terms["kinetic_flux"] < 0.1 * terms["loads"]


@pytest.mark.parametrize("inlet", ["static", "total"])
def test_the_kinetic_energy_a_static_inlet_does_not_pay_for_is_measured(inlet):
    """A uniform velocity V along +y (into the fluid at the two 8 mm inlets, y = 0): the
    static-pressure inlet lets in rho V^3 / 2 per unit inlet length unpaid (1.06 W/m at
    V = 0.5 m/s over 16 mm), nothing when the flow leaves through it; a total-pressure inlet
    pays for it (the column is NaN)."""
    cfg = config.load(CONFIGS / "seed_new.yaml", [
        "contact.method=none", f"numerics.pressure_inlet={inlet}", "output.fields=false"])
    sim = Simulation(cfg, None, MPI.COMM_SELF, quiet=True)
    pb, energy = sim.problem, sim.energy
    rho = cfg.materials.fluid.density
    V, dofs = pb.collapsed["v"]
    along_y = np.asarray(dofs)[1::2]                  # the blocked space's y components
    for speed, unpaid in ((0.5, 0.5 * rho * 0.5**3 * 0.016), (-0.5, 0.0)):
        pb.w.x.array[:] = 0.0
        pb.w.x.array[along_y] = speed
        energy.start()
        row = energy.after_step(1e-3)
        if inlet == "total":
            assert np.isnan(row["inlet_unpaid_kinetic_W_per_m"])
        else:
            assert row["inlet_unpaid_kinetic_W_per_m"] == pytest.approx(unpaid, abs=1e-12,
                                                                        rel=1e-9)


def test_a_static_inlet_feeding_the_flow_is_said_once():
    """The unpaid inflow at 13 % of the pressure's work (the paper's scene at 1x loads by
    t = 10 s) is not said; at 75 % (2x loads from t = 7 s, where the flutter starts) it is,
    once, with the numbers; a single step's spike (2x: up to 3.6x) does not count alone."""
    from fsi_contact.energy import UnpaidInflowWatch

    quiet, loud, spike, late = (UnpaidInflowWatch() for _ in range(4))
    said, later = [], []
    for i in range(1, 400):
        t = 1e-3 * i
        assert quiet.update(t, 1e-3, 375.0, 0.13 * 375.0) is None
        if note := loud.update(t, 1e-3, 1000.0, 750.0):
            said.append((t, note))
        assert spike.update(t, 1e-3, 100.0, 360.0 if i == 200 else 10.0) is None
        if late.update(t, 1e-3, 1000.0, 750.0 if t > 0.2 else 0.0):
            later.append(t)
    assert later and later[0] < 0.25       # the last 0.1 s, not the run so far (0.3 s)
    (t, note), = said
    assert t == pytest.approx(0.05) and "750 W/m" in note and "75 % of the" in note
    assert "numerics.pressure_inlet: total" in note
    assert quiet.update(0.5, 1e-3, 375.0, float("nan")) is None    # no static inlet: NaN
