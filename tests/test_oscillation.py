"""A run's own contact-force flutter and whether its steps resolve it in time."""

import csv
import math

import numpy as np
import pytest

from fsi_contact import oscillation


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("steps", [8, 16, 64])
def test_step_resolution_is_what_bdf_does_to_an_oscillator(order, steps):
    """x'' = -w^2 x (as v' = A v) stepped by BDF1/BDF2 at `steps` a period: its measured
    period and decay per period are step_resolution's numbers."""
    w, h = 2 * np.pi, 1.0 / steps
    a = np.array([[0.0, 1.0], [-w**2, 0.0]])
    eye = np.eye(2)
    states = [np.array([1.0, 0.0])]
    if order == 2:         # an exact second start value: BDF2's own behaviour from step 1
        c, s = np.cos(w * h), np.sin(w * h)
        states.append(np.array([c, -w * s]))
    while len(states) < 20 * steps + 1:
        if order == 1:
            rhs, m = states[-1], eye - h * a
        else:
            rhs, m = (4 * states[-1] - states[-2]) / 3, eye - 2 * h / 3 * a
        states.append(np.linalg.solve(m, rhs))
    x = np.array([s[0] for s in states])
    t = h * np.arange(x.size)
    z = x + 1j * np.array([s[1] for s in states]) / w     # the rotating phasor
    phase = np.unwrap(np.angle(z))
    frequency = -np.polyfit(t, phase, 1)[0] / (2 * np.pi)
    decay = np.abs(z[-1]) / np.abs(z[-1 - steps])
    ratio, left = oscillation.step_resolution(steps, order)
    assert frequency == pytest.approx(ratio, rel=2e-3)
    assert decay == pytest.approx(left, rel=2e-3)
    if steps == 8:         # and it does not resolve 8 steps a period
        assert abs(1 - ratio) > oscillation.RESOLVED_FREQUENCY


def _flutter(dt, f=125.0, amplitude=0.2, end=4.0, onset=1.0):
    t = np.arange(dt, end + dt / 2, dt)
    ramp = np.clip(t - onset, 0.0, None) * 40.0
    force = np.where(t > onset, ramp * (1 + amplitude * np.sin(2 * np.pi * f * t)), 0.0)
    return t, force


@pytest.mark.parametrize("dt, noted", [(5e-4, True), (2.5e-4, True), (6.25e-5, False)])
def test_a_flutter_too_coarse_in_time_is_said(dt, noted):
    """The damped 2x loads' 125 Hz flutter: at 16 and 32 fixed steps a period BDF2 does not
    resolve it (the map saw those steps settle on another flutter), at 128 it does."""
    t, force = _flutter(dt)
    found = oscillation.resolution_note(t, force, np.full(t.size, dt), np.full(t.size, 2),
                                        adaptive=False)
    assert found["frequency_Hz"] == pytest.approx(125.0, rel=0.01)
    assert found["amplitude"] == pytest.approx(0.2, rel=0.1)
    assert found["steps_per_period"] == pytest.approx(1 / (125.0 * dt), rel=0.01)
    assert bool(found["note"]) == noted
    if noted:
        assert "oscillates at 125 Hz" in found["note"]
        assert "time.dt halved (or adaptive steps)" in found["note"]


def test_a_smooth_contact_force_has_no_flutter():
    t, force = _flutter(5e-4, amplitude=0.0)
    assert oscillation.resolution_note(t, force, np.full(t.size, 5e-4),
                                       np.full(t.size, 2), adaptive=False) is None
    assert oscillation.resolution_note(t, np.zeros_like(t), np.full(t.size, 5e-4),
                                       np.full(t.size, 2), adaptive=False) is None


def test_a_run_checks_its_flutter_from_its_own_solver_csv(tmp_path):
    """oscillation.run_flutter (what a run does at its end) reads every accepted step of
    solver.csv (rejected attempts left out), says the note in the log and returns it for
    summary.json; an adaptive run is told to tighten time.rtol; a solver.csv it cannot read
    is a warning, not a stop after a finished run (rank 0 alone reads it)."""
    t, force = _flutter(5e-4)
    path = tmp_path / "solver.csv"
    with open(path, "w", newline="") as out:
        w = csv.writer(out)
        w.writerow(["step", "t_s", "dt_s", "order", "accepted", "contact_force_N_per_m"])
        for i, (a, b) in enumerate(zip(t, force, strict=True)):
            if i % 50 == 7:      # a rejected attempt of a larger step, a force off the line
                w.writerow([i + 1, a + 5e-4, 1e-3, 2, 0, 1e6])
            w.writerow([i + 1, a, 5e-4, 2, 1, b])
    said = []
    found = oscillation.run_flutter(path, True, said.append)
    assert found["steps_per_period"] == pytest.approx(16.0, rel=0.01)
    assert said == [found["note"]] and "a tighter time.rtol" in said[0]
    assert math.isclose(found["frequency_ratio"],
                        oscillation.step_resolution(found["steps_per_period"], 2)[0])
    assert found["amplitude"] == pytest.approx(0.2, rel=0.1)   # no 1e6 of a rejected row
    path.write_text("step,t_s,dt_s,order,contact_force_N_per_m\n1,0.1,0.1,2,3\n")  # no
    #                                                                 accepted column
    said.clear()
    assert oscillation.run_flutter(path, True, said.append) is None
    assert said and said[0].startswith("warning: the contact-flutter check could not read")


def test_an_oscillation_faster_than_half_the_steps_is_not_measured_as_resolved():
    """An adaptive run whose steps were coarse before its flutter is measured at the
    flutter's steps (40 a period at 125 Hz), and an oscillation with fewer than 2 steps a
    period gets no BDF numbers, only the warning."""
    t_fine, f_fine = _flutter(2e-4)
    coarse = np.arange(0.01, 1.0, 0.01)                           # 10 ms steps before 1 s
    t = np.concatenate([coarse, t_fine[t_fine > 1.0]])
    force = np.concatenate([np.zeros(coarse.size), f_fine[t_fine > 1.0]])
    dt = np.diff(t, prepend=0.0)
    found = oscillation.resolution_note(t, force, dt, np.full(t.size, 2), adaptive=True)
    assert found["frequency_Hz"] == pytest.approx(125.0, rel=0.01)
    assert "with 40 steps a period" in found["note"]               # BDF2 0.8 % low
    t, force = _flutter(1e-3, f=30.0)
    found = oscillation.resolution_note(t, force, np.full(t.size, 0.02), np.full(t.size, 2),
                                        adaptive=False)            # 20 ms steps on 30 Hz
    assert found["steps_per_period"] < 2 and math.isnan(found["frequency_ratio"])
    assert "fewer than 2" in found["note"]


def test_coarse_steps_long_before_a_flutter_do_not_alias_it():
    """An adaptive run's history: 15,000 steps of 1 ms with a smooth contact force, then
    10,000 of 0.2 ms with a 700 Hz flutter. Over the whole history the median step is 1 ms,
    whose grid aliases 700 Hz to 300 Hz; the check reads the last 4 s at their own steps."""
    coarse = np.arange(1e-3, 15.0 + 1e-9, 1e-3)
    fine = 15.0 + np.arange(1, 10001) * 2e-4
    t = np.concatenate([coarse, fine])
    force = np.where(t > 1.0, 10.0 + t, 0.0) + np.where(t > 15.0, np.sin(2 * np.pi * 700 * t), 0)
    found = oscillation.resolution_note(t, force, np.diff(t, prepend=0.0),
                                        np.full(t.size, 2), adaptive=True)
    assert found["frequency_Hz"] == pytest.approx(700.0, rel=0.01)
    assert found["steps_per_period"] == pytest.approx(1 / (700 * 2e-4), rel=0.01)


def test_the_report_says_the_flutter_and_whether_it_is_resolved():
    from fsi_contact.studies.report import flutter_section

    t, force = _flutter(5e-4)
    coarse = oscillation.resolution_note(t, force, np.full(t.size, 5e-4), np.full(t.size, 2),
                                         adaptive=False)
    t, force = _flutter(6.25e-5)
    fine = oscillation.resolution_note(t, force, np.full(t.size, 6.25e-5), np.full(t.size, 2),
                                       adaptive=False)
    text = "\n".join(flutter_section({"flutter": coarse}))
    assert "## Contact flutter" in text and "oscillates at 125 Hz" in text
    assert "16 steps a period" in text and "Not resolved in time" in text
    assert "Resolved in time" in "\n".join(flutter_section({"flutter": fine}))
    assert flutter_section({}) == []
