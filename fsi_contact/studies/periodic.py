"""Mean, amplitude and frequency of a periodic signal, the way the Turek-Hron benchmark
reports them, and a check that the signal is periodic at all. Pure numpy.

Method (the samples may be unevenly spaced, as adaptive steps are):
- Periods: the signal's upward crossings of its mid-level (max + min) / 2 over the later
  half of the samples, located by linear interpolation between samples, cut it into
  periods. A crossing counts only once the signal has been below the mid-level by more
  than a tenth of the half-range since the last one counted (hysteresis), so a ripple or
  noise near the mid-level is not taken for a new period.
- Peaks: in each full period, the largest and smallest sample, refined by the parabola
  through that sample and its two neighbours (exact for a quadratic, so a peak that falls
  between coarse steps is not cut off: with 20 samples per period the raw samples miss a
  sine's peak by up to 1.2 %).
- Over the last `periods` full periods (all of them with periods=None):
  mean = (max + min) / 2 and amplitude = (max - min) / 2 (Turek & Hron 2006), frequency =
  number of periods over their duration. `frequency_resolution` bounds the frequency's
  error: each end crossing is known to within the step that contains it, so the duration
  to within the sum of those two steps: resolution = frequency (h_first + h_last) / duration.
- Periodic or not: the per-period amplitudes and means may change by at most `tolerance`
  (relative to the amplitude) over the periods used. A signal whose alternate periods
  differ but every second period repeats (two unequal sub-peaks per cycle of the motion,
  as u_x(A) and the drag have per cycle of u_y(A)) is periodic too; its frequency is that
  of the crossings, as the benchmark reports it. Otherwise the signal is reported as not
  periodic, with its drift and growth rate, so a transient is never quoted as a limit
  cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HYSTERESIS = 0.1          # of the half-range: how far below the mid-level re-arms a crossing
MIN_PERIODS = 3           # full periods needed before anything is called periodic


@dataclass(frozen=True)
class PeriodicStats:
    mean: float
    amplitude: float
    frequency: float                 # Hz
    frequency_resolution: float      # Hz, a bound on the error of `frequency`
    periods: int                     # full periods used
    periodic: bool
    growth_per_s: float              # d ln(amplitude) / dt over the periods used
    drift: float                     # largest relative change of amplitude or mean
    reason: str = ""                 # why not periodic ("" when periodic)

    def describe(self, unit: str = "") -> str:
        state = "periodic" if self.periodic else f"NOT periodic ({self.reason})"
        return (f"{self.mean:.6g} +- {self.amplitude:.6g} {unit} at {self.frequency:.5g} Hz "
                f"(+- {self.frequency_resolution:.2g} Hz), {self.periods} periods, {state}")


def _crossings(t: np.ndarray, y: np.ndarray, level: float, band: float = 0.0):
    """Upward crossings of `level` (times by linear interpolation) and the widths of the
    sample intervals that contain them; with band > 0 a crossing counts only after y has
    been below level - band since the last counted one."""
    s = y - level
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    low = np.flatnonzero(s < -band)
    keep, armed_after = [], -1            # the last low sample must lie after this index
    for i in up:
        j = np.searchsorted(low, i, side="right") - 1     # the last low sample at or before i
        if j >= 0 and low[j] > armed_after:
            keep.append(i)
            armed_after = i
    i = np.asarray(keep, dtype=int)
    times = t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i])
    return times, t[i + 1] - t[i]


def upward_crossings(t: np.ndarray, y: np.ndarray, level: float, band: float = 0.0):
    """Times where y crosses `level` going up (linear interpolation between samples),
    with hysteresis `band` (see _crossings)."""
    return _crossings(np.asarray(t, float), np.asarray(y, float), level, band)[0]


def _peak(t: np.ndarray, y: np.ndarray, window: np.ndarray, sign: float) -> float:
    """The largest (sign +1) or smallest (-1) value of y over the samples in `window`,
    refined by the parabola through the extreme sample and its neighbours."""
    idx = np.flatnonzero(window)
    i = idx[np.argmax(sign * y[idx])]
    if i == 0 or i == y.size - 1:
        return float(y[i])
    x = t[i - 1:i + 2] - t[i]
    p2, p1, p0 = np.polyfit(x, y[i - 1:i + 2], 2)
    if sign * p2 >= 0:
        return float(y[i])
    vertex = -p1 / (2 * p2)
    if not x[0] <= vertex <= x[2]:
        return float(y[i])
    return float(p0 - p1**2 / (4 * p2))


def _not_periodic(y, periods, reason):
    return PeriodicStats(float(0.5 * (y.max() + y.min())), 0.5 * float(np.ptp(y)),
                         float("nan"), float("nan"), periods, False, float("nan"),
                         float("inf"), reason)


def periodic_stats(t, y, periods: int | None = 3, tolerance: float = 0.01) -> PeriodicStats:
    """Statistics of the last `periods` full periods of y(t) (all of them if None);
    t increasing, not necessarily evenly spaced."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.size < 8:
        raise ValueError("too few samples for a periodic analysis")
    tail = t >= t[0] + 0.5 * (t[-1] - t[0])          # the mid-level from the later half
    level = 0.5 * (y[tail].max() + y[tail].min())
    band = HYSTERESIS * 0.5 * (y[tail].max() - y[tail].min())
    crossings, widths = _crossings(t, y, level, band)
    found = max(crossings.size - 1, 0)
    wanted = found if periods is None else periods
    if found < max(wanted, MIN_PERIODS if periods is None else 1):
        return _not_periodic(y, found, f"only {found} full period{'s' * (found != 1)}")
    edges, widths = crossings[-(wanted + 1):], widths[-(wanted + 1):]
    windows = [(t >= a) & (t <= b) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    highs = np.array([_peak(t, y, w, +1.0) for w in windows])
    lows = np.array([_peak(t, y, w, -1.0) for w in windows])
    amps, means = 0.5 * (highs - lows), 0.5 * (highs + lows)
    amplitude = 0.5 * float(highs.max() - lows.min())
    mean = 0.5 * float(highs.max() + lows.min())
    duration = float(edges[-1] - edges[0])
    frequency = wanted / duration
    scale = max(abs(amplitude), 1e-300)

    def spread(a, m):
        return float(max(np.ptp(a), np.ptp(m)) / scale)

    drift = spread(amps, means)
    if wanted >= 4:                    # every second period repeating is periodic too
        drift = min(drift, max(spread(amps[0::2], means[0::2]),
                               spread(amps[1::2], means[1::2])))
    centres = 0.5 * (edges[:-1] + edges[1:])
    growth = float(np.polyfit(centres, np.log(np.maximum(amps, 1e-300)), 1)[0]) \
        if wanted >= 2 else 0.0
    periodic = drift <= tolerance
    reason = "" if periodic else \
        f"amplitude or mean drifts {drift:.1%} over {wanted} periods, growth {growth:+.3g}/s"
    return PeriodicStats(mean, amplitude, frequency,
                         frequency * float(widths[0] + widths[-1]) / duration, wanted,
                         periodic, growth, drift, reason)


@dataclass(frozen=True)
class Fundamental:
    mean: float                      # the average over whole periods
    amplitude: float                 # of the fundamental harmonic
    frequency: float                 # Hz, where the fitted amplitude peaks
    periods: int


def fundamental(t, y, frequency_guess: float, periods: int | None = None) -> Fundamental:
    """Least-squares fit y ~ m + a cos(2 pi f t) + b sin(2 pi f t) over the last whole
    periods, with f refined to where the fit is best.
    Unlike the peaks of the signal, these do not move with the phase of faster, undamped
    modes riding on it (the Turek-Hron flag released from rest rings at 6.6, 18, 29 Hz on
    top of its 1.1 Hz swing), so they converge in dt. Samples may be uneven (adaptive
    steps): each is weighted by its share of the time span."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)

    def fit(f, keep):
        """(coefficients, weighted residual) of the fit at frequency f."""
        tt, yy = t[keep], y[keep]
        w = np.sqrt(np.gradient(tt))
        basis = np.column_stack([np.ones_like(tt), np.cos(2 * np.pi * f * tt),
                                 np.sin(2 * np.pi * f * tt)])
        c = np.linalg.lstsq(basis * w[:, None], yy * w, rcond=None)[0]
        return c, float(np.sum(((basis @ c - yy) * w) ** 2))

    f = frequency_guess
    golden = 0.5 * (np.sqrt(5) - 1)
    for _ in range(2):          # the window from the frequency found, then f again in it
        n = periods or int((t[-1] - t[0]) * f)
        keep = t >= t[-1] - n / f
        lo, hi = 0.9 * f, 1.1 * f
        for _ in range(60):                   # golden-section search for the best fit
            a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
            if fit(a, keep)[1] < fit(b, keep)[1]:
                hi = b
            else:
                lo = a
        f = 0.5 * (lo + hi)
    n = periods or int((t[-1] - t[0]) * f)
    c = fit(f, t >= t[-1] - n / f)[0]
    return Fundamental(float(c[0]), float(np.hypot(c[1], c[2])), float(f), n)
