"""The Python API: load a case, change keys, run it, resume it, read its results.

    import fsi_contact as fc

    cfg = fc.load_config("configs/seed_new.yaml", ["time.end=0.5"])
    result = fc.run(cfg, "results/short")          # or fc.run("configs/seed_new.yaml", ...)
    result.status                                  # 'completed'
    result.quantities()["contact_force_N_per_m"]   # per output time (numpy arrays)
    fc.resume("results/short", ["time.end=1.0"])   # go on to a later end time

`fsi-contact run` and `fsi-contact resume` are this module with a command line around it.
Everything here works the same under mpirun (call it on every rank); errors a user can fix
are FsiContactError subclasses with one-line messages (the command line prints them).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mpi4py import MPI

from . import config
from .config import Config
from .errors import FsiContactError, OutputError
from .io import atomic, checkpoint
from .io.rank0 import on_rank0
from .io.run_folder import RUN, NewRun, absolute, check_kind, in_use, running
from .io.run_folder import adopt as mark_earlier_run
from .io.tables import read_table
from .runcontrol import Interrupted, WriteStopped
from .simulation import Simulation, SimulationStopped
from .stopping import StopRequests, signal_name

# what `resume --set` may change: how the case is solved and how long, never the case
RESUMABLE = ("solver.*", "time.end", "output.checkpoint_interval",
             "output.checkpoint_wall_minutes")


def load_config(source: str | Path | dict | Config | None = None,
                overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """A validated case: from a YAML file, a dict of the same shape, or a Config (None: the
    paper's scene with every default), with `overrides` ("key.path=value", as `--set`)
    applied on top."""
    if isinstance(source, Config):
        return config.load(raw=yaml.safe_load(source.to_yaml()), overrides=overrides)
    if isinstance(source, dict):
        return config.load(raw=source, overrides=overrides)
    return config.load(source, overrides)


@dataclass
class Result:
    """A run folder, read back: how the run ended (`summary`, summary.json) and its tables."""

    outdir: Path
    summary: dict[str, Any]

    @property
    def status(self) -> str:
        """completed | interrupted | stopped."""
        return self.summary["status"]

    @property
    def t_s(self) -> float:
        """The simulated time reached."""
        return self.summary["t_s"]

    def table(self, name: str) -> dict[str, np.ndarray]:
        """A CSV table of the run (solver, quantities, table3, table4, contact_profile,
        series) as columns."""
        path = self.outdir / (name if name.endswith(".csv") else f"{name}.csv")
        if not path.is_file():
            raise OutputError(f"{self.outdir}: the run wrote no {path.name}")
        return read_table(path)

    def quantities(self) -> dict[str, np.ndarray]:
        """The scene's quantities at the output times (quantities.csv)."""
        return self.table("quantities")

    def config(self) -> Config:
        """The resolved case the run ran (config.yaml)."""
        return load_config(yaml.safe_load((self.outdir / "config.yaml").read_text()))


def open_run(outdir: str | Path) -> Result:
    """A run folder's results (no solver is loaded)."""
    outdir = absolute(outdir)
    check_kind(outdir, RUN)
    try:
        summary = json.loads((outdir / "summary.json").read_text())
    except (OSError, ValueError) as e:
        raise OutputError(f"{outdir}: no readable summary.json (a run writes it when it "
                          f"ends; was it killed?): {e}") from None
    return Result(outdir, summary)


def run(case: str | Path | dict | Config, outdir: str | Path | None = None, *,
        overrides: list[str] | tuple[str, ...] = (), overwrite: bool = False,
        quiet: bool = False, comm=None) -> Result:
    """Run a case into `outdir` (default results/<case file's name>), a new or empty
    folder, or with `overwrite` an earlier run's folder (replaced once the new run has
    started). Raises FsiContactError subclasses: a config or folder that cannot be used
    (nothing written), or a run that stopped early (what it wrote is kept)."""
    comm = comm or MPI.COMM_WORLD
    cfg = load_config(case, overrides)
    case_file = case if isinstance(case, str | Path) else None
    name = Path(case_file).stem if case_file else cfg.scene
    outdir = Path(outdir) if outdir is not None else Path("results") / name
    with StopRequests():
        folder = NewRun.prepare(outdir, overwrite, case_file, comm)
        try:
            with running(folder.outdir, comm, taken=True):
                sim = Simulation(cfg, folder.outdir, comm, quiet)
                _started(sim)
                folder.keep()
                sim.run()
        except BaseException:
            if not folder.kept:          # failed or stopped before it started: undo it
                folder.undo()
            raise
    return Result(folder.outdir, sim.control.summary_data)


def resume(outdir: str | Path, overrides: list[str] | tuple[str, ...] = (), *,
           quiet: bool = False, comm=None) -> Result:
    """Continue a stopped run from its last checkpoint, or a finished one to a later
    time.end (`overrides`: only the RESUMABLE keys)."""
    comm = comm or MPI.COMM_WORLD
    shown, outdir = str(outdir), absolute(outdir)

    def check():
        if not outdir.is_dir():
            raise OutputError(f"{shown}: no such run folder")
        check_kind(outdir, RUN, shown)
        if message := in_use(outdir):
            raise OutputError(f"{shown}: {message}")
        try:
            return json.loads((outdir / "summary.json").read_text())
        except (OSError, ValueError):
            return {}                      # killed before it could write one
    summary = on_rank0(check, comm)
    for assignment in overrides:
        key = assignment.partition("=")[0].strip()
        if not any(key == k or (k.endswith("*") and key.startswith(k[:-1]))
                   for k in RESUMABLE):
            raise config.ConfigError(f"--set {assignment}: a resumed run keeps its case; only "
                                     f"{', '.join(RESUMABLE)} may change")
    meta = checkpoint.latest(outdir, comm)
    finished = summary.get("status") == "completed"
    if meta is None:
        raise OutputError(f"{shown}: " + (
            "the run finished but left no checkpoint to go on from (fsi-contact 0.1 wrote "
            "none at the end, nor does a run whose last write failed); run the case again "
            "with the later time.end" if finished else "no checkpoint to resume from (a "
            "run writes one when it stops early, every output.checkpoint_interval, and at "
            "its end)"))
    cfg = config.load(f"{meta.path}", overrides, raw=yaml.safe_load(meta.config))
    if cfg.time.end < meta.t - 1e-12 * max(1.0, meta.t):
        raise config.ConfigError(f"time.end: {cfg.time.end:g} s is before the checkpoint's "
                                 f"t = {meta.t:g} s")
    reached = summary.get("t_s", meta.t) if finished else meta.t
    if reached >= cfg.time.end - 1e-9 * cfg.time.end:
        raise OutputError(f"{shown}: the run is finished (it reached t = {reached:g} s, its "
                          f"time.end); to go on, give a later end: fsi-contact resume {shown} "
                          "--set time.end=SECONDS")
    with StopRequests(), running(outdir, comm):
        on_rank0(lambda: [atomic.remove_leftovers(d)          # a killed run's temporaries
                          for d in (outdir, checkpoint.folder(outdir))], comm)
        sim = Simulation(cfg, outdir, comm, quiet, resume=meta)
        _started(sim)
        sim.run()
    return Result(outdir, sim.control.summary_data)


def adopt(outdir: str | Path, comm=None) -> None:
    """Mark a run folder written by fsi-contact 0.1 (which wrote no marker) as a run
    folder, so that resume, report and paraview take it."""
    on_rank0(lambda: mark_earlier_run(absolute(outdir), str(outdir)), comm)


def _started(sim: Simulation) -> None:
    """A stop asked for during set-up: nothing was run (the caller undoes the folder)."""
    signum = StopRequests._active.signum if StopRequests._active else 0
    if signum:
        raise Interrupted(f"interrupted during set-up ({signal_name(signum)}); nothing "
                          "was run", 128 + signum)


__all__ = ["Config", "FsiContactError", "Interrupted", "RESUMABLE", "Result",
           "SimulationStopped", "WriteStopped", "adopt", "load_config", "open_run", "resume",
           "run"]
