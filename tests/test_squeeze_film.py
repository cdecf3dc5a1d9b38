"""The squeeze film (configs/squeeze_film.yaml): a rigid cylinder on a prescribed path
towards a wall through a viscous fluid. The force on it against the exact Stokes solution
(bipolar coordinates) and lubrication theory, at the shipped coarsest mesh, as the film
thins 24x; the mesh stays valid as it thins; a path into the wall is refused."""

import math

import numpy as np
import pytest
from mpi4py import MPI

from fsi_contact import config
from fsi_contact.config_fields import TimeFunction
from fsi_contact.errors import ConfigError, GeometryError
from fsi_contact.io.tables import read_table
from fsi_contact.scenes.squeeze_film import lubrication_force, stokes_force
from fsi_contact.simulation import Simulation

from .conftest import CONFIGS

QUIET = ["output.fields=false", "output.interval=0.5"]


@pytest.fixture(scope="module")
def closing(tmp_path_factory):
    cfg = config.load(CONFIGS / "squeeze_film.yaml", QUIET)
    folder = tmp_path_factory.mktemp("squeeze") / "run"
    sim = Simulation(cfg, folder, MPI.COMM_SELF, quiet=True)
    sim.run()
    return cfg, sim, folder


def test_the_force_follows_the_stokes_solution_as_the_film_thins_24_times(closing):
    """Measured at level 0: within 0.06 % of the Stokes force at gap / a = 0.2, 0.13 % at
    0.0105 (docs/verification.md#squeeze-film), and lubrication theory's ratio falls to
    1.01 as the gap closes. With the fluid not carried by the moving cylinder (its no-slip
    velocity zero) the force is off by orders of magnitude."""
    cfg, sim, _ = closing
    a = cfg.geometry.radius
    rows = sim.step_series
    gaps = np.array([r["gap_m"] for r in rows]) / a
    assert gaps[0] > 0.24 and gaps[-1] < 0.011          # the whole path was run
    for wanted in (0.2, 0.05, 0.0105):
        r = rows[int(np.argmin(np.abs(gaps - wanted)))]
        assert r["fluid_force_N_per_m"] == pytest.approx(r["stokes_force_N_per_m"],
                                                         rel=3e-3), wanted
    last = rows[-1]
    assert last["fluid_force_N_per_m"] / last["lubrication_force_N_per_m"] \
        == pytest.approx(1.0, abs=0.02)


def test_the_mesh_thins_with_the_film_and_stays_valid(closing):
    """The film's cells are squeezed to the gap's ratio (24x) and no further: det F stays
    at least 0.8 of gap_end / gap_start (measured 1.1 of it). The harmonic law squeezes
    the cells on the cylinder's side 8 % faster than the gap and stops on a fold at
    gap / a = 0.024 (0.098 with its default volume stiffening)."""
    cfg, sim, folder = closing
    ratio = sim.step_series[-1]["gap_m"] / cfg.geometry.gap_start
    attempts = read_table(folder / "solver.csv")
    jacobians = attempts["mesh_jacobian_min"][attempts["accepted"] == 1]
    assert jacobians.size == sim.steps
    assert jacobians.min() >= 0.8 * ratio, (jacobians.min(), ratio)


def test_the_references_agree_where_lubrication_holds():
    mu, u, a = 1.0, 1e-4, 1e-3
    assert stokes_force(mu, u, a, 1e-4 * a) == pytest.approx(
        lubrication_force(mu, u, a, 1e-4 * a), rel=1e-3)
    assert stokes_force(mu, u, a, 0.2 * a) > 1.2 * lubrication_force(mu, u, a, 0.2 * a)


def test_a_path_into_the_wall_is_refused_by_name():
    with pytest.raises(GeometryError, match="reach the wall before time.end"):
        config.load(CONFIGS / "squeeze_film.yaml", ["time.end=3"])
    with pytest.raises(ConfigError, match="time.scheme: the squeeze film is a motion"):
        config.load(CONFIGS / "squeeze_film.yaml", ["time.scheme=steady"])


@pytest.mark.parametrize("kind", ["constant", "ramp", "smooth_ramp"])
def test_a_time_functions_rate_and_integral_are_its_derivative_and_integral(kind):
    f = TimeFunction(kind=kind, offset=0.3, amplitude=2.0, ramp_time=0.7)
    for t in (0.2, 0.5, 1.5):
        h = 1e-6
        assert f.rate(t) == pytest.approx((f(t + h) - f(t - h)) / (2 * h), rel=1e-6,
                                          abs=1e-9)
        n = 20000
        s = np.linspace(0.0, t, n + 1)
        trapezoid = float(np.sum(0.5 * (np.vectorize(f)(s[1:]) + np.vectorize(f)(s[:-1]))
                                 * np.diff(s)))
        assert f.integral(t) == pytest.approx(trapezoid, rel=1e-7), (kind, t)
    assert math.isfinite(f.integral(0.0)) and f.integral(0.0) == 0.0
