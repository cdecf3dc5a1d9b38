"""Variable-step, variable-order BDF and its controller on ODEs with known solutions."""

import numpy as np
import pytest

from fsi_contact.timestepping import (
    MAX_RATIO,
    History,
    StepFailure,
    Stepper,
    StepperSettings,
    bdf_coefficients,
    extrapolation_weights,
    output_times,
    solve_ode,
    wrms,
)

LAM = -2.0


def decay(t, y):
    return LAM * y


def decay_jac(t, y):
    return np.array([[LAM]])


OMEGA = 2 * np.pi            # an undamped oscillator: y'' = -omega^2 y as a first-order system
A_OSC = np.array([[0.0, 1.0], [-OMEGA**2, 0.0]])


def osc(t, y):
    return A_OSC @ y


def osc_jac(t, y):
    return A_OSC


def osc_exact(t):
    return np.array([np.cos(OMEGA * t), -OMEGA * np.sin(OMEGA * t)])


def adaptive(rtol, order=4, dt=1e-3):
    return StepperSettings(adaptive=True, order=order, dt=dt)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_coefficients_differentiate_polynomials_of_degree_k_exactly(k):
    rng = np.random.default_rng(k)
    times = np.cumsum(rng.uniform(0.5, 1.5, k + 1))[::-1]      # uneven steps, newest first
    for degree in range(k + 1):
        y = times**degree
        exact = degree * times[0] ** (degree - 1) if degree else 0.0
        assert bdf_coefficients(times) @ y == pytest.approx(exact, rel=1e-10, abs=1e-10)


def test_constant_step_coefficients_are_the_textbook_ones():
    t = -np.arange(5.0)   # dt = 1
    np.testing.assert_allclose(bdf_coefficients(t[:2]), [1, -1])
    np.testing.assert_allclose(bdf_coefficients(t[:3]), [1.5, -2, 0.5])
    np.testing.assert_allclose(bdf_coefficients(t[:5]), [25 / 12, -4, 3, -4 / 3, 1 / 4])


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_fixed_step_bdf_k_converges_at_order_k(k):
    exact = np.exp(LAM)
    errors = [abs(solve_ode(decay, decay_jac, 1.0, 1.0, StepperSettings(False, k, dt),
                            wrms(1e-3, 1e-6), exact=lambda t: np.exp(LAM * t)).y[-1, 0]
                  - exact) for dt in (0.02, 0.01, 0.005)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - k) < 0.15), (k, rates)


def test_variable_steps_keep_the_order():
    """BDF2 on y' = -y with steps alternating dt and dt/2 (ratio 2): still second order."""
    def solve(dt):
        times, ys = [0.0], [1.0]
        steps = np.tile([dt, 0.5 * dt], int(np.ceil(1.0 / (1.5 * dt))))
        for i, h in enumerate(steps):
            t_new = times[0] + h
            if i == 0:
                y = np.exp(-t_new)
            else:
                a = bdf_coefficients([t_new, *times[:2]])
                y = -(a[1] * ys[0] + a[2] * ys[1]) / (a[0] + 1.0)
            times.insert(0, t_new)
            ys.insert(0, y)
        return abs(ys[0] - np.exp(-times[0]))
    e1, e2 = solve(0.02), solve(0.01)
    assert np.log2(e1 / e2) == pytest.approx(2.0, abs=0.2)


def test_predictor_extrapolates_polynomials():
    past = [1.0, 0.7, 0.2]
    beta = extrapolation_weights(past, 1.4)
    assert beta @ np.array(past) ** 2 == pytest.approx(1.4**2)


def test_history_keeps_states_and_times_together_newest_first():
    h = History(0.0, np.array([0.0]))
    for i in range(1, 9):
        h.push(0.1 * i, np.array([float(i)]))
    assert len(h) == History.KEEP
    np.testing.assert_allclose(h.times, [0.8, 0.7, 0.6, 0.5, 0.4])
    np.testing.assert_allclose([s[0] for s in h.states], [8, 7, 6, 5, 4])
    with pytest.raises(ValueError):
        h.push(0.8, np.array([0.0]))          # a time that is not after the newest


@pytest.mark.parametrize("q", [1, 2, 3, 4])
def test_error_estimate_is_the_true_local_error_of_bdf_q(q):
    """One BDF-q step of y' = f(t) from exact past values of a polynomial of degree q + 1
    misses it by exactly what the estimate says (uneven steps)."""
    rng = np.random.default_rng(q)
    times = np.cumsum(rng.uniform(0.5, 1.5, q + 2))[::-1]       # t_new first
    coef = rng.normal(size=q + 2)
    y = np.polynomial.Polynomial(coef)
    hist = History(times[-1], np.array([y(times[-1])]))
    for t in times[-2:0:-1]:
        hist.push(t, np.array([y(t)]))
    alpha = bdf_coefficients(times[: q + 1])
    y_new = (y.deriv()(times[0]) - hist.past_sum(alpha)) / alpha[0]     # the BDF-q step
    true_error = y_new - y(times[0])
    estimate = hist.error_estimates(times[0], np.array([y(times[0])]), [q])[q]
    assert estimate[0] == pytest.approx(true_error[0], rel=1e-8)


def test_step_ratio_caps_keep_each_order_zero_stable():
    """On a geometric grid with ratio w the BDF-k recursion has constant coefficients; its
    extraneous roots must stay inside the unit circle at the cap (and leave it beyond the
    known limits: 1 + sqrt(2) for BDF2, so the check itself can fail)."""
    def extraneous(k, w):
        t = [0.0]
        for j in range(k):
            t.append(t[-1] - w ** (-j))
        roots = sorted(np.roots(bdf_coefficients(t)), key=lambda z: abs(z - 1))
        return max(abs(z) for z in roots[1:])
    for k in (2, 3, 4):
        assert extraneous(k, MAX_RATIO[k]) < 0.81
    assert extraneous(2, 2.40) < 1 < extraneous(2, 2.43)
    assert extraneous(3, 1.61) < 1 < extraneous(3, 1.63)
    assert extraneous(4, 1.27) < 1 < extraneous(4, 1.29)


def test_adaptive_error_is_proportional_to_the_tolerance():
    """Five periods of an undamped oscillator: the global error follows rtol over three
    decades (a fixed multiple of it), and a tighter rtol costs more steps."""
    ratios, steps = [], []
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6):
        r = solve_ode(osc, osc_jac, [1.0, 0.0], 5.0, adaptive(rtol), wrms(rtol, 1e-2 * rtol))
        error = np.max(np.abs(r.y[:, 0] - np.array([osc_exact(t)[0] for t in r.t])))
        ratios.append(error / rtol)
        steps.append(r.steps)
        assert r.rejected <= 0.05 * r.steps + 3
    assert max(ratios) / min(ratios) < 10, ratios
    assert np.all(np.diff(steps) > 0), steps
    assert 3 <= min(ratios) and max(ratios) < 100, ratios    # measured 24-89


def test_adaptive_uses_the_high_orders_on_a_smooth_problem():
    r = solve_ode(osc, osc_jac, [1.0, 0.0], 5.0, adaptive(1e-6), wrms(1e-6, 1e-8))
    assert np.mean(r.orders[1:] == 4) > 0.8
    r2 = solve_ode(osc, osc_jac, [1.0, 0.0], 5.0, adaptive(1e-6, order=2), wrms(1e-6, 1e-8))
    assert r2.orders.max() == 2 and r2.steps > 3 * r.steps     # order 4 pays off


def test_step_ratios_never_exceed_the_zero_stability_limit_of_the_order():
    for rtol in (1e-3, 1e-6):
        r = solve_ode(osc, osc_jac, [1.0, 0.0], 5.0, adaptive(rtol), wrms(rtol, 1e-2 * rtol),
                      targets=np.arange(0.37, 5.0, 0.37))
        h = np.diff(r.t)[1:]            # after the tiny projecting first step (a restart)
        assert np.diff(r.t)[0] < 1e-6
        ratio = h[1:] / h[:-1]
        caps = np.array([MAX_RATIO[k] for k in r.orders[3:]])
        assert np.all(ratio <= caps * (1 + 1e-9)), (ratio / caps).max()


def test_output_times_are_hit_exactly_without_sliver_steps():
    targets = np.arange(0.37, 5.0, 0.37)
    r = solve_ode(osc, osc_jac, [1.0, 0.0], 5.0, adaptive(1e-4), wrms(1e-4, 1e-6),
                  targets=targets)
    for t in [*targets, 5.0]:
        assert np.min(np.abs(r.t - t)) < 1e-12, t
    h = np.diff(r.t)[1:]                          # after the projecting first step
    assert np.min(h[1:] / h[:-1]) > 0.5           # never a step far below its neighbour
    # fixed steps that do not divide the output interval: equal steps, no slivers
    f = solve_ode(decay, decay_jac, 1.0, 0.05, StepperSettings(False, 2, 0.002),
                  wrms(1e-3, 1e-6), targets=output_times(0.05, 0.005))
    hf = np.diff(f.t)
    assert hf.max() <= 0.002 + 1e-15 and hf.min() >= 0.005 / 3 - 1e-15
    for t in output_times(0.05, 0.005):
        assert np.min(np.abs(f.t - t)) < 1e-14


K_CONTACT = 1e4


def contact(t, y):
    """y falls at unit speed until it meets a stiff penalty wall at y = 0 (a kink in y)."""
    return np.array([-1.0 - K_CONTACT * min(y[0], 0.0)])


def contact_jac(t, y):
    return np.array([[-K_CONTACT if y[0] < 0 else 0.0]])


@pytest.mark.parametrize("rtol", [1e-3, 1e-5])
def test_a_kink_is_passed_without_chattering(rtol):
    r = solve_ode(contact, contact_jac, [1.0], 3.0, adaptive(rtol), wrms(rtol, 1e-6),
                  targets=[0.5, 1.5, 2.0, 2.5])
    assert r.y[-1, 0] == pytest.approx(-1.0 / K_CONTACT, rel=1e-3)
    assert r.rejected <= 12
    h = np.diff(r.t)
    i = np.searchsorted(r.t, 1.0)
    assert h[i - 1 : i + 5].min() < 1e-3          # the controller saw the kink ...
    ratio = h[i + 1:] / h[i:-1]
    assert np.sum(ratio < 1 / 1.5) <= 2, ratio    # ... and grows back without see-saw:
    assert np.median(ratio) > 1.2, ratio          # no big cut after the kink, steady growth
    assert h[-1] > 0.1                            # back to large steps on the flat part


def test_a_step_size_collapse_is_reported_not_looped():
    settings = StepperSettings(adaptive=True, order=2, dt=1e-3, dt_min=1e-4)

    def never(e, y, y_ref, first):
        return 10.0, "y"                          # every error test fails

    st = Stepper(settings, 0.0, np.zeros(1), [1.0], never)
    with pytest.raises(StepFailure, match="dt_min"):
        for _ in range(100):
            st.judge(st.trial(), np.zeros(1))


def test_fixed_steps_halve_after_a_failed_solve_and_come_back():
    st = Stepper(StepperSettings(False, 2, 0.01, max_retries=3), 0.0, np.zeros(1), [1.0],
                 wrms(1e-3, 1e-6))
    st.solve_failed(st.trial(), "test")
    assert st.trial().h == pytest.approx(0.005)
    st.judge(st.trial(), np.zeros(1))
    assert st.trial().h == pytest.approx(0.005)   # the step that worked, once
    st.judge(st.trial(), np.zeros(1))
    assert st.trial().h == pytest.approx(0.01)    # then back to dt
    for _ in range(3):
        st.solve_failed(st.trial(), "test")
    with pytest.raises(StepFailure, match="halvings"):
        st.solve_failed(st.trial(), "test")


def _run_fixed_steps(st: Stepper, solves, end: float, attempts: int) -> int:
    """Drive a fixed-step stepper with a solve that works when solves(t_new, h) says so."""
    for n in range(attempts):
        if st.done(end):
            return n
        trial = st.trial()
        if solves(trial.t, trial.h):
            st.judge(trial, np.zeros(1))
        else:
            st.solve_failed(trial, "test")
    return attempts


def test_fixed_steps_that_keep_failing_far_below_dt_are_said_once_per_dt():
    """A run whose solves work only below dt/300 (each success doubles the step into the
    next failure) creeps on at ~dt/400 for as long as it is let: once 200 attempts have
    not advanced one dt it is said, once for that dt. An impact that needs dt/64 for a
    while is not."""
    dt = 0.01
    st = Stepper(StepperSettings(False, 2, dt, max_retries=6), 0.0, np.zeros(1), [1.0],
                 wrms(1e-3, 1e-6))
    notes = []

    def impact(t, h):
        notes.append(st.creep_note())
        return not (0.1 < t < 0.13) or h <= dt / 64
    _run_fixed_steps(st, impact, 1.0, 10_000)
    assert st.done(1.0) and not any(notes)                   # ~100 attempts a dt there
    st = Stepper(StepperSettings(False, 2, dt, max_retries=10), 0.0, np.zeros(1), [1.0],
                 wrms(1e-3, 1e-6))
    _run_fixed_steps(st, lambda t, h: h <= dt / 300, 1.0, 201)
    note = st.creep_note()
    assert note.startswith("note: 201 attempts since t = 0 s have advanced")
    assert st.creep_note() is None                           # once
    again = Stepper(StepperSettings(False, 2, dt, max_retries=10), 0.0, np.zeros(1), [1.0],
                    wrms(1e-3, 1e-6))
    again.set_state(st.state())                               # a checkpoint keeps the count
    assert (again.creep_mark, again.creep_attempts, again.creep_noted) \
        == (st.creep_mark, st.creep_attempts, True)


@pytest.mark.parametrize("adaptive_steps", [False, True])
def test_a_restart_takes_one_bdf1_step_from_the_newest_state_then_a_fresh_history(
        adaptive_steps):
    """Stepper.restart (the mesh motion's fallback): the next step is BDF1 from the newest
    state alone, with the step asked for, accepted whatever its error; its failed tries do
    not count against the steps after it; then the history starts from its result."""
    def never(e, y, y_ref, first):
        return 10.0, "y"                                      # every error test fails

    st = Stepper(StepperSettings(adaptive_steps, 2, 0.01, max_retries=3), 0.0, np.zeros(1),
                 [1.0], never if adaptive_steps else wrms(1e-3, 1e-6))
    if adaptive_steps:
        st.judge(st.trial(), np.zeros(1))                     # the projecting first step
    for k in range(1, 3):
        st.history.push(0.01 * k, np.full(1, float(k)))       # two states of history
    st.restart(0.004)
    st.solve_failed(st.trial(), "test")                       # one failed try of it
    trial = st.trial()
    assert trial.order == 1 and trial.t - 0.02 == pytest.approx(trial.h)
    assert trial.guess == pytest.approx(2.0)                  # from the newest state alone
    assert st.judge(trial, np.full(1, 5.0)).accepted          # no error test
    assert st.failures == 0
    assert len(st.history) == 1 and st.history.states[0] == pytest.approx(5.0)
