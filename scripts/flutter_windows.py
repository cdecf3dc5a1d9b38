"""The contact flutter of runs side by side, in half-second windows: the largest spectral
peak above 80 Hz of the peak contact pressure, its amplitude over the window's mean, and
that mean. A run folder's series.csv is read if it has one, else its solver.csv (the
accepted rows carry the peak contact pressure too).

    .venv/bin/python scripts/flutter_windows.py RUN_DIR [RUN_DIR ...] [--from 6.5] [--to 10]

Made for the damped scene at 2x loads (docs/results/stress/damped_load2_branches.md), whose
flutter's frequency rises with the load, so one spectrum over the last 2 s mixes them."""

import argparse
from pathlib import Path

import numpy as np

from fsi_contact.io.tables import read_table

WINDOW_S = 0.5
LOWEST_HZ = 80.0
COLUMN = "contact_pressure_max_Pa"


def peak_pressure_history(run: Path) -> tuple[np.ndarray, np.ndarray]:
    series = run / "series.csv"
    path = series if series.is_file() else run / "solver.csv"
    table = read_table(path)
    ok = table["accepted"] == 1 if "accepted" in table else slice(None)
    return table["t_s"][ok], table[COLUMN][ok]


def window(t: np.ndarray, p: np.ndarray, start: float) -> str:
    inside = (t >= start) & (t < start + WINDOW_S)
    if inside.sum() < 200:                  # steps too long there to see a 100 Hz motion
        return f"{'-':>24}"
    tw, pw = t[inside], p[inside]
    dt = float(np.median(np.diff(tw)))
    tu = np.arange(tw[0], tw[-1], dt)
    pu = np.interp(tu, tw, pw)
    trend = np.polyval(np.polyfit(tu - tu[0], pu, 2), tu - tu[0])
    hann = np.hanning(tu.size)
    spectrum = np.abs(np.fft.rfft((pu - trend) * hann, 16 * tu.size))
    freq = np.fft.rfftfreq(16 * tu.size, dt)
    spectrum[freq < LOWEST_HZ] = 0.0
    k = int(np.argmax(spectrum))
    amplitude = 2 * spectrum[k] / hann.sum() / pu.mean()
    return f"{freq[k]:6.1f} Hz {100 * amplitude:3.0f} % {1e-3 * pu.mean():5.1f} kPa"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--from", dest="start", type=float, default=6.5)
    ap.add_argument("--to", dest="end", type=float, default=10.0)
    args = ap.parse_args()
    histories = [peak_pressure_history(r) for r in args.runs]
    for i, r in enumerate(args.runs):
        print(f"run {i}: {r}")
    print("t (s)  " + "  ".join(f"{'run ' + str(i):>24}" for i in range(len(args.runs))))
    for start in np.arange(args.start, args.end - 1e-9, WINDOW_S):
        print(f"{start:4.1f}   " + "  ".join(window(t, p, start) for t, p in histories))


if __name__ == "__main__":
    main()
