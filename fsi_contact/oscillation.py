"""The contact force's oscillation, and whether the time step resolves it.

contact_history measures chattering and the dominant oscillation of a contact force
history F(t) (the stress map's numbers, and a run's own check at its end). step_resolution
says what BDF does to a linear oscillation at a given number of steps per period, so a run
can tell its user when its own flutter is too coarse in time to trust (BDF2 at 16 steps a
period: 4.3 % low in frequency, 93 % of the amplitude left a period).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .io.tables import read_table
from .timestepping import generalized_alpha_root

HF_WINDOW_S = 0.05        # the contact force's "smooth part": a running mean over 50 ms,
                          # so "high frequency" is above ~20 Hz (the flutter is 100-120 Hz)
OSCILLATION_S = 2.0       # the dominant oscillation: over the last 2 s of contact
MIN_CONTACT_S = 0.5       # a younger contact is still forming: its force grows by orders of
                          # magnitude (the damped scene at 0.1x loads: doubling every 8 ms
                          # from 1e-10 N/m, closed at 9.78 s), which is not an oscillation


def contact_history(t: np.ndarray, force: np.ndarray) -> dict[str, float]:
    """Chattering and oscillation of the contact force F(t) (N/m, at every step):
    - open_fraction: steps after the first contact with F = 0 (bouncing);
    - hf: rms of F minus its 50-ms running mean, over the mean of F, after the first contact;
    - reversals_per_s: sign changes of dF/dt per second of contact (a ramp: ~0);
    - f_dom_Hz, amplitude: the largest spectral peak of F (trend removed) over the last 2 s
      of contact, and its amplitude over the mean of F there;
    - contact_s: how long the contact has lasted.
    NaN where the contact never closes or the sampling cannot tell; hf, reversals, f_dom
    and amplitude also NaN on a contact younger than MIN_CONTACT_S."""
    out = dict(onset_s=math.nan, contact_s=math.nan, open_fraction=math.nan, hf=math.nan,
               reversals_per_s=math.nan, f_dom_Hz=math.nan, amplitude=math.nan)
    on = force > 0
    if t.size < 3 or not on.any():
        return out
    i0 = int(np.argmax(on))
    t, force = t[i0:], force[i0:]
    out["onset_s"] = float(t[0])
    out["open_fraction"] = float(np.mean(force <= 0))
    duration = out["contact_s"] = float(t[-1] - t[0])
    if duration < MIN_CONTACT_S or t.size < 5:
        return out
    slope = np.sign(np.diff(force))
    slope = slope[slope != 0]
    out["reversals_per_s"] = float(np.count_nonzero(np.diff(slope)) / duration)
    dt = min(float(np.median(np.diff(t))), HF_WINDOW_S / 5)
    tu = np.arange(t[0], t[-1], dt)
    fu = np.interp(tu, t, force)
    mean = float(np.mean(fu))
    width = max(int(round(HF_WINDOW_S / dt)), 1)
    if fu.size > 2 * width and mean > 0:
        smooth = np.convolve(fu, np.ones(width) / width, mode="valid")
        lead = (width - 1) // 2
        rest = fu[lead:lead + smooth.size] - smooth
        out["hf"] = float(np.sqrt(np.mean(rest**2)) / mean)
    last = tu >= tu[-1] - min(OSCILLATION_S, duration / 2)
    tl, fl = tu[last], fu[last]
    if tl.size >= 16 and np.mean(fl) > 0:
        trend = np.polyval(np.polyfit(tl - tl[0], fl, 2), tl - tl[0])
        window = np.hanning(tl.size)
        padded = 8 * tl.size              # zero-padded: a peak between bins loses < 1 %
        spectrum = np.abs(np.fft.rfft((fl - trend) * window, padded))
        freq = np.fft.rfftfreq(padded, dt)
        band = freq >= 2.0 / (tl[-1] - tl[0])          # at least two periods in the window
        if band.any():
            k = int(np.argmax(np.where(band, spectrum, -1.0)))
            out["f_dom_Hz"] = float(freq[k])
            out["amplitude"] = float(2 * spectrum[k] / window.sum() / np.mean(fl))
    return out


def step_resolution(steps_per_period: float, order: int,
                    rho_inf: float | None = None) -> tuple[float, float]:
    """BDF1/BDF2 (or generalized-alpha with rho_inf) on v' = i w v at w h = 2 pi /
    steps_per_period: the numerical frequency over the exact one, and the amplitude left
    after one period (the principal root)."""
    theta = 2 * math.pi / steps_per_period
    z = 1j * theta
    if rho_inf is not None:
        root = generalized_alpha_root(rho_inf, z)
    else:
        coefficients = [1 - z, -1] if order == 1 else [3 - 2 * z, -4, 1]
        roots = np.roots(coefficients)
        root = roots[np.argmin(np.abs(roots - np.exp(z)))]
    return float(np.angle(root) / theta), float(abs(root) ** steps_per_period)


RESOLVED_FREQUENCY = 0.005   # a step resolves an oscillation when BDF shifts its frequency
                             # by less than this: BDF2 at >= 51 steps a period
OSCILLATING = 0.01           # an oscillation worth a note: amplitude over the mean force


def resolution_note(t: np.ndarray, force: np.ndarray, dt: np.ndarray, orders: np.ndarray,
                    adaptive: bool, rho_inf: float | None = None) -> dict | None:
    """The run's own contact-force oscillation (its last 2 s of contact), if it has one
    (amplitude over OSCILLATING of the mean force), with the steps a period the run gave
    it (median step and order over that window, per accepted step in t, dt, orders) and
    what the time scheme (BDF of that order, or generalized-alpha with rho_inf) does there.
    `note` says it when the step does not resolve it (RESOLVED_FREQUENCY)."""
    recent = t >= t[-1] - 2 * OSCILLATION_S  # sampled at its own steps (adaptive: coarse
    found = contact_history(t[recent], force[recent])      # early steps would alias it)
    f, amplitude = found["f_dom_Hz"], found["amplitude"]
    if not (math.isfinite(f) and math.isfinite(amplitude) and amplitude > OSCILLATING):
        return None
    window = t >= t[-1] - min(OSCILLATION_S, (t[-1] - found["onset_s"]) / 2)
    h = float(np.median(dt[window]))
    order = int(round(float(np.median(orders[window]))))
    steps = 1.0 / (f * h)
    ratio, left = step_resolution(steps, order, rho_inf) if steps >= 2 \
        else (math.nan, math.nan)
    scheme = f"BDF{order}" if rho_inf is None else f"generalized-alpha (rho_inf {rho_inf:g})"
    out = {"frequency_Hz": f, "amplitude": amplitude, "steps_per_period": steps, "order": order,
           "scheme": scheme, "frequency_ratio": ratio, "amplitude_per_period": left,
           "note": ""}
    if steps < 2:
        out["note"] = (
            f"note: the contact force oscillates at about {f:.4g} Hz with {steps:.2g} steps a "
            f"period (median step {h:.3g} s), fewer than 2: the steps cannot resolve it, and "
            "its frequency is not to be trusted; run it again with shorter steps")
    elif abs(1 - ratio) > RESOLVED_FREQUENCY:
        ask = "a tighter time.rtol" if adaptive else "time.dt halved (or adaptive steps)"
        out["note"] = (
            f"note: the contact force oscillates at {f:.4g} Hz ({100 * amplitude:.3g} % of "
            f"its mean, last {OSCILLATION_S:g} s of contact) with {steps:.3g} steps a period "
            f"(median step {h:.3g} s): {scheme} there gives a linear oscillation "
            f"{100 * (1 - ratio):.2g} % too low a frequency and damps it to "
            f"{100 * left:.3g} % a period, so this flutter is not resolved in time; run it "
            f"again with {ask} and compare")
    return out


def run_flutter(solver_csv: Path, adaptive: bool, log,
                rho_inf: float | None = None) -> dict | None:
    """At the end of a transient run with contact (rank 0): the contact force's own
    oscillation from solver.csv (every accepted step, also before a restart), and a note
    in the log when the steps do not resolve it in time (resolution_note). A file that
    cannot be read gives a warning, never an error: the run has finished."""
    try:
        rows = read_table(solver_csv)
        if "contact_force_N_per_m" not in rows:     # a run resumed from an older version
            return None
        ok = (rows["accepted"] == 1) & np.isfinite(rows["contact_force_N_per_m"])
        found = resolution_note(rows["t_s"][ok], rows["contact_force_N_per_m"][ok],
                                rows["dt_s"][ok], rows["order"][ok], adaptive, rho_inf)
    except (OSError, ValueError, TypeError, KeyError) as e:
        log(f"warning: the contact-flutter check could not read {solver_csv.name}: {e}")
        return None
    if found and found["note"]:
        log(found["note"])
    return found
