"""Mean, amplitude and frequency of known signals; a growing one is not called periodic."""

import numpy as np
import pytest

from fsi_contact.studies.periodic import fundamental, periodic_stats, upward_crossings


def test_a_sine_with_offset_and_a_harmonic_gives_its_mean_amplitude_and_frequency():
    t = np.linspace(0.0, 6.0, 6001)
    f = 1.0995                                      # CSM3's frequency
    y = -14.3e-3 + 14.3e-3 * np.cos(2 * np.pi * f * t)   # the u_x(A) shape: min at -28.6e-3
    s = periodic_stats(t, y, periods=3)
    assert s.periodic and s.periods == 3
    assert s.mean == pytest.approx(-14.3e-3, rel=1e-5)
    assert s.amplitude == pytest.approx(14.3e-3, rel=1e-5)
    assert s.frequency == pytest.approx(f, rel=1e-5)
    assert s.frequency_resolution < 1e-3 * f
    # a second harmonic changes the extremes but not the period
    y2 = np.sin(2 * np.pi * 5.3 * t) + 0.3 * np.sin(4 * np.pi * 5.3 * t + 0.4)
    s2 = periodic_stats(t, y2, periods=5)
    assert s2.frequency == pytest.approx(5.3, rel=1e-4)
    assert s2.mean == pytest.approx(0.5 * (y2.max() + y2.min()), abs=1e-3)


def test_a_slowly_growing_oscillation_is_reported_as_not_yet_periodic():
    t = np.linspace(0.0, 10.0, 20001)
    y = np.exp(0.05 * t) * np.sin(2 * np.pi * 2.0 * t)      # 5 % growth per second
    s = periodic_stats(t, y, periods=4)
    assert not s.periodic
    assert s.growth_per_s == pytest.approx(0.05, rel=0.05)
    assert s.frequency == pytest.approx(2.0, rel=1e-3)
    # the same oscillation without growth passes
    assert periodic_stats(t, np.sin(2 * np.pi * 2.0 * t), periods=4).periodic


def test_too_short_a_signal_is_not_periodic():
    t = np.linspace(0.0, 1.0, 101)
    s = periodic_stats(t, np.sin(2 * np.pi * 1.5 * t), periods=3)
    assert not s.periodic and np.isnan(s.frequency)


def _adaptive_times(end, period, per_period=20, seed=1):
    """Uneven steps of 0.5 - 1.5 times period / per_period, as an adaptive run takes."""
    rng = np.random.default_rng(seed)
    h = period / per_period * rng.uniform(0.5, 1.5, int(3 * end / period * per_period))
    return np.concatenate([[0.0], np.cumsum(h)])[: np.searchsorted(np.cumsum(h), end) + 1]


def test_a_signal_at_uneven_coarse_steps_gives_its_peaks_and_frequency_within_the_bound():
    f = 5.3                                           # FSI3's u_y(A)
    t = _adaptive_times(3.0, 1 / f)
    y = 1.48e-3 + 34.38e-3 * np.sin(2 * np.pi * f * t + 0.3)
    s = periodic_stats(t, y, periods=None)
    assert s.periodic and s.periods >= 14
    # the raw samples miss the peaks by up to 1 - cos(pi / 20 * 1.5) = 2.8 %, differently in
    # each period: their per-period amplitudes scatter by more than the 1 % periodicity test
    edges = upward_crossings(t, y, 1.48e-3, band=3e-3)
    raw = [0.5 * np.ptp(y[(t >= a) & (t <= b)])
           for a, b in zip(edges[:-1], edges[1:], strict=True)]
    assert np.ptp(raw) > 0.01 * 34.38e-3
    # the parabola through the extreme sample and its neighbours does not miss them
    assert s.drift < 2e-3
    assert s.amplitude == pytest.approx(34.38e-3, rel=2e-3)
    assert s.mean == pytest.approx(1.48e-3, abs=1e-4 * 34.38e-3)
    assert abs(s.frequency - f) <= s.frequency_resolution < 0.01 * f   # a bound: 0.65 % here


def test_a_ripple_at_the_mid_level_is_not_taken_for_new_periods():
    t = np.linspace(0.0, 4.0, 40001)
    w = 2 * np.pi * 2.0
    y = np.sin(w * t) - 0.03 * np.sin(37 * w * t)    # a fast ripple steeper than the signal
    level = 0.0
    assert upward_crossings(t, y, level).size > 8 + 2    # without hysteresis: extra periods
    s = periodic_stats(t, y, periods=None)
    assert s.periodic and s.frequency == pytest.approx(2.0, rel=1e-3)


def test_alternating_sub_peaks_are_periodic_at_the_crossing_frequency_and_growth_is_not():
    """u_x(A) and the drag swing twice per cycle of u_y(A), with unequal sub-peaks."""
    t = np.linspace(0.0, 3.0, 30001)
    w = 2 * np.pi * 5.3
    y = -2.69e-3 + 2.53e-3 * (np.cos(2 * w * t) + 0.05 * np.cos(w * t)) / 1.05
    s = periodic_stats(t, y, periods=None)
    assert s.periodic and s.frequency == pytest.approx(10.6, rel=1e-3)
    assert s.mean == pytest.approx(0.5 * (y.max() + y.min()), rel=1e-4)
    assert s.amplitude == pytest.approx(0.5 * np.ptp(y), rel=1e-4)
    grown = y * np.exp(0.05 * t)
    g = periodic_stats(t, grown, periods=None)
    assert not g.periodic and "drifts" in g.reason


def test_all_periods_are_used_when_asked_and_three_are_needed():
    t = np.linspace(0.0, 1.0, 2001)
    s = periodic_stats(t, np.sin(2 * np.pi * 5.0 * t), periods=None)
    assert s.periodic and s.periods == 3            # crossings at 0.2, 0.4, 0.6, 0.8 s
    short = periodic_stats(t[t < 0.65], np.sin(2 * np.pi * 5.0 * t[t < 0.65]), periods=None)
    assert not short.periodic and short.reason == "only 2 full periods"


def test_the_frequency_bound_covers_a_long_step_across_an_end_crossing():
    """Linear interpolation across a long step misplaces a crossing where the signal is
    curved; the stated resolution (the two end steps over the duration) must cover it,
    however fine the other steps are."""
    f = 5.3
    t = np.arange(0.0, 4.5 / f, 1e-4)
    t = t[(t < 3.85 / f) | (t > 4.05 / f)]          # one step of 0.2 periods at the last one
    y = np.sin(2 * np.pi * f * t) + 0.4 * np.sin(4 * np.pi * f * t)
    s = periodic_stats(t, y, periods=3)
    assert abs(s.frequency - f) > 0.002 * f          # measured 0.43 %: not a trivial case
    assert abs(s.frequency - f) <= s.frequency_resolution
def test_the_fundamental_ignores_fast_modes_and_uneven_samples():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, 8.0, 4000))                # uneven, as adaptive steps
    f = 1.0995
    slow = -0.064 + 0.065 * np.cos(2 * np.pi * f * t + 0.3)
    y = slow + 0.004 * np.sin(2 * np.pi * 6.6 * t) + 0.002 * np.sin(2 * np.pi * 18.0 * t)
    s = fundamental(t, y, 1.05)
    assert s.frequency == pytest.approx(f, rel=1e-4)
    assert s.amplitude == pytest.approx(0.065, rel=1e-3)
    assert s.mean == pytest.approx(-0.064, rel=1e-3)
    # the peaks of the same signal carry the fast modes
    assert abs(periodic_stats(t, y).amplitude - 0.065) > 1e-3
