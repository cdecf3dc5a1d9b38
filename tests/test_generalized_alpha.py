"""The generalized-alpha integrator (Jansen, Whiting and Hulbert 2000) on ODEs with known
solutions, against the theory: second order, rho_inf = 1 keeps an undamped oscillator's
energy, rho_inf < 1 damps by the amplification its parameters give (little at 20 steps a
period, rho_inf at dt -> infinity), the error constant its estimator uses, a restart that
continues bit for bit."""

import math

import numpy as np
import pytest

from fsi_contact.timestepping import (
    GeneralizedAlpha,
    StepperSettings,
    generalized_alpha_parameters,
    make_stepper,
    solve_ode,
    wrms,
)

OMEGA = 2 * np.pi
A_OSC = np.array([[0.0, 1.0], [-OMEGA**2, 0.0]])


def osc(t, y):
    return A_OSC @ y


def osc_jac(t, y):
    return A_OSC


def energy(y):
    return y[:, 0] ** 2 + (y[:, 1] / OMEGA) ** 2


def fixed(dt, rho):
    return StepperSettings(False, 2, dt, scheme="generalized_alpha", rho_inf=rho)


def amplification(rho, z):
    """The theory: one step of y' = lambda y, z = lambda h, maps (y, h y') by this matrix
    (JWH 2000, eqs. 6-9, written out here apart from the integrator)."""
    alpha_m = (3 - rho) / (2 * (1 + rho))
    alpha_f = 1 / (1 + rho)
    gamma = 0.5 + alpha_m - alpha_f
    # unknowns y1, r1 (r = h y'): alpha_m r1 - z alpha_f y1 = z (1 - alpha_f) y0
    # - (1 - alpha_m) r0, and y1 - gamma r1 = y0 + (1 - gamma) r0
    lhs = np.array([[-z * alpha_f, alpha_m], [1.0, -gamma]])
    rhs = np.array([[z * (1 - alpha_f), -(1 - alpha_m)], [1.0, 1 - gamma]])
    return np.linalg.solve(lhs, rhs)


@pytest.mark.parametrize("rho", [0.0, 0.5, 1.0])
def test_second_order_on_an_oscillator(rho):
    errors = []
    for dt in (0.02, 0.01, 0.005):
        r = solve_ode(osc, osc_jac, [1.0, 0.0], 2.0, fixed(dt, rho), wrms(1e-3, 1e-6))
        exact = np.array([np.cos(OMEGA * r.t[-1]), -OMEGA * np.sin(OMEGA * r.t[-1])])
        errors.append(np.abs(r.y[-1] - exact).max())
    orders = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(1.9 < p < 2.1 for p in orders), (errors, orders)     # measured 1.95-2.00


def test_rho_inf_one_keeps_an_undamped_oscillators_energy_over_100_periods():
    r = solve_ode(osc, osc_jac, [1.0, 0.0], 100.0, fixed(1 / 20, 1.0), wrms(1e-3, 1e-6))
    e = energy(r.y)
    assert r.steps == 2001                     # 20 a period, after the tiny first step
    assert abs(e[-1] / e[1] - 1) < 1e-12, e[-1] / e[1]   # measured 5e-15


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8])
def test_rho_inf_below_one_damps_as_its_amplification_says(rho):
    """At 20 steps a period the loss per period is that of the theory's principal root (0.17
    % at rho_inf = 0.5; BDF2 there: 5 %); at omega dt -> infinity it is rho_inf per step."""
    r = solve_ode(osc, osc_jac, [1.0, 0.0], 50.0, fixed(1 / 20, rho), wrms(1e-3, 1e-6))
    e = energy(r.y)
    # over whole periods from t = 10 s (the start's other root long gone): per step
    measured = (e[-1] / e[-1 - 40 * 20]) ** (1 / (2 * 40 * 20))
    theory = max(abs(np.linalg.eigvals(amplification(rho, 1j * OMEGA / 20))))
    assert measured == pytest.approx(theory, rel=1e-9)
    if rho == 0.5:
        assert 0.998 < theory**20 < 0.999
    stiff = max(abs(np.linalg.eigvals(amplification(rho, -1e12))))
    assert stiff == pytest.approx(rho, abs=1e-5)
    # the integrator on a stiff decay, y' = lambda y with z = lambda h = -1e6: step by
    # step what the theory's amplification matrix gives from the same start
    lam, h = -1e6, 1.0
    st = GeneralizedAlpha(fixed(h, rho), 0.0, np.ones(1), [20.0], wrms(1e-3, 1e-9))
    x = None                                   # (y, y') of the theory
    while not st.done(20.0):
        tr = st.trial()
        w, before = tr.weight, tr.previous if tr.previous is not None else 0.0
        y = (lam * (1 - w) * before - tr.past) / (tr.alpha[0] - lam * w)   # linear: exact
        st.judge(tr, y)
        if x is not None:                          # the theory's step of the trial's h
            y_next, r_next = amplification(rho, lam * tr.h) @ np.array([x[0], tr.h * x[1]])
            x = (y_next, r_next / tr.h)
            assert y[0] == pytest.approx(x[0], rel=1e-9, abs=1e-300)
        else:                                        # after the projecting first step
            x = (y[0], st.rate[0])


@pytest.mark.parametrize("rho", [0.0, 0.5, 1.0])
def test_the_estimators_error_constant_is_the_methods(rho):
    """The adaptive estimate uses C = 1/12 + (gamma - 1/2)^2 for the per-step error C z^3
    of y' = lambda y: the global error after N fixed steps is N C z^3 (relative)."""
    lam, dt = -1.0, 0.01
    r = solve_ode(lambda t, y: lam * y, lambda t, y: np.array([[lam]]), [1.0], 5.0,
                  fixed(dt, rho), wrms(1e-3, 1e-9))
    z = lam * (r.t[-1] - r.t[-2])
    principal = r.y[-1, 0] / r.y[-2, 0]           # the other root long gone: the principal
    measured = (principal - np.exp(z)) / z**3
    st = GeneralizedAlpha(fixed(dt, rho), 0.0, np.ones(1), [1.0], wrms(1e-3, 1e-9))
    assert measured == pytest.approx(st.error_constant, rel=0.02), measured
    _, _, gamma = generalized_alpha_parameters(rho)
    assert st.error_constant == pytest.approx(1 / 12 + (gamma - 0.5) ** 2)


def test_adaptive_steps_follow_the_tolerance():
    """Two periods of the oscillator: a tighter rtol, a smaller error and more steps, the
    error as rtol^(2/3) (a second-order method, its local error per step held to rtol)."""
    errors, steps = [], []
    for rtol in (1e-3, 1e-4, 1e-5):
        s = StepperSettings(True, 2, 1e-3, scheme="generalized_alpha", rho_inf=0.5)
        r = solve_ode(osc, osc_jac, [1.0, 0.0], 2.0, s, wrms(rtol, 1e-3 * rtol))
        exact = np.array([np.cos(OMEGA * r.t[-1]), -OMEGA * np.sin(OMEGA * r.t[-1])])
        errors.append(np.abs(r.y[-1] - exact).max())
        steps.append(r.steps)
        assert r.rejected <= 0.15 * r.steps + 3
    slopes = [math.log10(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(0.55 < p < 0.8 for p in slopes), (errors, slopes)   # measured 0.65, 0.65
    assert np.all(np.diff(steps) > 0), steps


def test_a_restored_integrator_continues_bit_for_bit():
    s = StepperSettings(True, 2, 1e-3, scheme="generalized_alpha", rho_inf=0.5)

    def advance(st, n):
        out = []
        for _ in range(n):
            tr = st.trial()
            before = tr.previous if tr.previous is not None else np.zeros(2)
            y = np.linalg.solve(tr.alpha[0] * np.eye(2) - tr.weight * A_OSC,
                                A_OSC @ ((1 - tr.weight) * before) - tr.past)
            st.judge(tr, y)
            out.append((st.t, y.copy(), st.h, tr.guess.copy()))   # Newton starts there
        return out

    a = make_stepper(s, 0.0, np.array([1.0, 0.0]), [2.0], wrms(1e-4, 1e-7))
    advance(a, 30)
    b = make_stepper(s, 0.0, np.array([1.0, 0.0]), [2.0], wrms(1e-4, 1e-7))
    b.set_state(a.state())
    for (ta, ya, ha, ga), (tb, yb, hb, gb) in zip(advance(a, 20), advance(b, 20),
                                                  strict=True):
        assert ta == tb and ha == hb and np.array_equal(ya, yb) and np.array_equal(ga, gb)


def test_algebraic_entries_carry_no_rate():
    st = GeneralizedAlpha(fixed(0.01, 0.5), 0.0, np.zeros(2), [1.0], wrms(1e-3, 1e-6),
                          algebraic=np.array([1]))
    st.judge(st.trial(), np.array([1e-8, 5.0]))       # the projecting step: a pressure jump
    assert st.rate[1] == 0.0 and st.history.states[0][1] == 0.0
    tr = st.trial()
    assert tr.weight == pytest.approx(2 / 3) and tr.t_eval == pytest.approx(1e-8 + tr.h / 1.5)


def test_the_pressure_is_read_at_the_new_time_as_the_fields_are():
    """The multiplier solved at t_{n+alpha_f} balances fields interpolated alpha_f of the
    way, and is read the same way: a pressure that is exactly that interpolant of p(t) is
    read back as p(t_{n+1}) at every step (to round-off), after the start (a BDF1 step,
    solved at the new time). Read along a line through the last two solved (the former
    reading) it is 3.7e-5 off here at dt 0.02."""
    dt, rho = 0.02, 0.5
    st = GeneralizedAlpha(fixed(dt, rho), 0.0, np.zeros(2), [1.0], wrms(1e-3, 1e-6),
                          algebraic=np.array([1]))
    p = np.sin
    worst = 0.0
    while st.t < 1.0 - 1e-12:
        t_n, tr = st.t, st.trial()
        solved = p(tr.t) if tr.t_eval is None else \
            p(t_n) + tr.weight * (p(tr.t) - p(t_n))
        y = np.array([0.0, solved])
        st.judge(tr, y)
        worst = max(worst, abs(st.at_new_time(y)[1] - p(st.t)))
    assert worst < 1e-13, worst


def test_an_error_in_the_pressure_read_fades_by_rho_inf_a_step():
    """A pressure off by e at t_n is off by -rho_inf e at t_{n+1} (the reading's own
    amplification): gone at rho_inf 0, halved each step at 0.5."""
    for rho in (0.0, 0.5):
        st = GeneralizedAlpha(fixed(0.01, rho), 0.0, np.zeros(2), [1.0], wrms(1e-3, 1e-6),
                              algebraic=np.array([1]))
        st.judge(st.trial(), np.array([0.0, 1.0]))        # the start: p = 1 (e = 1)
        errors = []
        for _ in range(4):
            st.judge(st.trial(), np.array([0.0, 0.0]))    # the true pressure: 0
            errors.append(float(st.at_new_time(np.zeros(2))[1]))
        assert errors == pytest.approx([(-rho) ** k for k in range(1, 5)], abs=1e-15), rho
