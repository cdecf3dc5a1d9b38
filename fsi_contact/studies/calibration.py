"""Calibrate the paper's unknown geometry (its lengths are not given): a grid search.

Only geometry varies; numerics (stabilisation, penalty, time step) stay as configured.
Objective: the new method's t = 10 s values against the paper's Table 3-4 ("new" rows),
  sum over targets of log(ours / paper)^2,
plus 1 if contact has not started by t = 1 s (the paper's new method touches before 1 s).
The default method is run too, because it must be able to reach t = 10 s at that geometry.
"""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
from mpi4py import MPI

from .. import api
from ..io import atomic
from ..io.run_folder import CALIBRATION, claim

TARGETS = {  # paper, new method, t = 10 s, max row (seed/paper_table3.csv, paper_table4.csv)
    ("table3", "von_mises_Pa"): 6.50e5,
    ("table3", "contact_pressure_Pa"): 2.90e4,
    ("table4", "speed_m_per_s"): 2.06,
    ("table4", "cell_reynolds"): 2.16e3,
    ("table4", "lambda5_Pa"): 1.62e4,
    ("table4", "lambda6_Pa"): 5.80e3,
}

# A first pass over widths 8, 12, 16 mm, lengths 12, 15, 20 mm and gaps 0.5, 1 mm showed:
# the steady default method only reaches 10 s in narrow conduits (Re), 20 mm leaflets
# destabilise the flow, and the stresses are low unless the leaflets bend more (larger gap,
# thinner leaflets). This is the second, narrower pass.
GRID = {
    "geometry.conduit_width": [0.008, 0.010],
    "geometry.leaflet_length": [0.015],
    "geometry.leaflet_thickness": [0.0006, 0.0008, 0.001],
    "geometry.gap": [0.001, 0.0015, 0.002],
}


def _run(case: Path, overrides: list[str], folder: Path) -> api.Result:
    """One run of the grid, in its own folder: read if an earlier calibration ran it to its
    end (or to where it stopped by itself), else run (again)."""
    if (folder / "summary.json").is_file():
        done = api.open_run(folder)
        if done.status in ("completed", "stopped"):
            return done
    try:
        return api.run(case, folder, overrides=[*overrides, "output.fields=false"],
                       overwrite=True, quiet=True, comm=MPI.COMM_SELF)
    except api.SimulationStopped:                 # it stopped: what it reached
        return api.open_run(folder)


def objective(result: api.Result) -> tuple[float, dict[str, float], float]:
    values = {}
    for table, name in TARGETS:
        t = result.table(table)
        at_end = (np.abs(t["t_s"] - 10.0) < 1e-9) & (t["stat"] == "max")
        values[name] = float(t[name][at_end][0]) if at_end.any() else math.nan
    score = sum(math.log(max(values[name], 1e-300) / ref) ** 2
                for (_, name), ref in TARGETS.items())
    q = result.quantities()
    touching = q["t_s"][q["contact_pressure_max_Pa"] > 0]
    onset = float(touching[0]) if touching.size else math.inf
    return score + (1.0 if onset > 1.0 else 0.0), values, onset


def calibrate(configs: Path, out: Path, say=print) -> list[dict]:
    """The grid, each combination run with both methods in OUT/runs/ (a calibration run
    again goes on where it stopped: runs already done are read); OUT/calibration.csv,
    rewritten whole after each combination."""
    claim(out, CALIBRATION)
    keys = list(GRID)
    rows = []
    columns = [k.split(".")[1] for k in keys] + ["objective", "onset_s",
                                                 *[n for _, n in TARGETS], "default_reaches_s",
                                                 "wall_s"]
    for k, combo in enumerate(itertools.product(*GRID.values())):
        overrides = [f"{key}={v}" for key, v in zip(keys, combo, strict=True)]
        row = {key.split(".")[1]: v for key, v in zip(keys, combo, strict=True)}
        new = _run(configs / "seed_new.yaml", overrides, out / "runs" / f"{k:03d}_new")
        if new.status == "completed":
            score, values, onset = objective(new)
            row |= {"objective": score, "onset_s": onset, **values}
        else:
            row |= {"objective": math.inf, "onset_s": math.nan}
            say(f"{overrides}: new method {new.status}: {new.summary['message']}")
        default = _run(configs / "seed_default.yaml", overrides,
                       out / "runs" / f"{k:03d}_default")
        row |= {"default_reaches_s": default.t_s, "wall_s": new.summary["seconds_wall_total"]
                + default.summary["seconds_wall_total"]}
        rows.append(row)
        with atomic.replacing(out / "calibration.csv") as tmp, open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, columns)
            writer.writeheader()
            writer.writerows(rows)
        say(", ".join(f"{key} {v:.4g}" if isinstance(v, float) else f"{key} {v}"
                      for key, v in row.items()))
    return rows
