"""Everything a run does besides stepping: stop requests, checkpoints, restart, summary.

The time loop calls `safe_point(stepper)` at the top of every step (every rank, in step),
`resume(stepper)` once before the first step, and `stopped(...)`/`finished(...)` at the
end. A safe point is where the state is an accepted one (or restored to it after a
rejection): one allreduce there tells every rank whether to stop (signal, OUTDIR/STOP, a
failed write) or to write a checkpoint (simulated or wall-clock interval), so that all
ranks do the same. The state at the last safe point is kept, so that a run that stops for
any reason (Newton failure after all cuts, folding mesh, signal) writes a checkpoint of its
last good step.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import __version__, stopping
from .errors import FsiContactError
from .io import atomic, checkpoint


class Interrupted(FsiContactError):
    """A stop request (signal or OUTDIR/STOP) honoured at a safe point."""

    collective = True            # raised on every rank together

    def __init__(self, message: str, exit_status: int):
        super().__init__(message)
        self.exit_status = exit_status


# summary.json's keys, in order, whatever the status (docs/outputs.md says what each holds)
SUMMARY_KEYS = ("status", "message", "version", "scene", "t_s", "t_end_s", "steps",
                "newton_iterations", "rejected", "restarts", "ranks", "unknowns",
                "seconds_wall", "seconds_wall_total", "seconds_setup", "seconds_jit",
                "quantities", "mesh_motion_switched_s", "flutter")


@dataclass
class RunSummary:
    """What Simulation.run() returns (summary.json has it all, and more)."""

    steps: int
    t_s: float
    seconds_wall: float
    seconds_jit: float
    unknowns: int
    newton_iterations: int
    quantities: dict[str, float]
    rejected: int = 0
    seconds_setup: float = 0.0


@dataclass
class Progress:
    """How far a run is: the simulated time, the counters, the wall clock of this session."""

    t: float = 0.0
    steps: int = 0
    newton: int = 0
    rejected: int = 0
    wall_start: float = field(default_factory=time.perf_counter)

    def wall(self) -> float:
        return time.perf_counter() - self.wall_start


class RunControl:
    """`parts`: objects with state to keep in a checkpoint beside the solution
    (`state() -> dict`, `set_state(dict)`: the energy balance's last step, the mesh
    motion's fallback time, the notes said)."""

    def __init__(self, cfg, outdir: Path | None, problem, solver, outputs, progress: Progress,
                 log, failures, parts: list, seconds_setup: float = 0.0,
                 resume: checkpoint.Meta | None = None):
        self.outdir, self.problem, self.solver = outdir, problem, solver
        self.outputs, self.progress, self.log, self.failures = outputs, progress, log, failures
        self.parts, self.seconds_setup = parts, seconds_setup
        self.comm = problem.comm
        oc = cfg.output
        self.interval = oc.checkpoint_interval
        self.wall_interval = oc.checkpoint_wall_minutes * 60.0 \
            if oc.checkpoint_wall_minutes else None
        self.stop_file = outdir / stopping.STOP_FILE if outdir else None
        self.requests = stopping.StopRequests(log)
        self.record: checkpoint.Record | None = None   # the last safe point
        self.good: checkpoint.Record | None = None     # ... right after an accepted step
        self.written: checkpoint.Record | None = None  # the last checkpoint written
        self.resume_meta = resume
        self.previous_wall = 0.0                       # wall seconds of earlier sessions
        self.restarts = 0
        self.summary_data: dict = {}                  # what summary.json holds (all ranks)
        self._wall_mark = time.monotonic()
        # names of the dofs and the mesh, once (collective; only with an output folder)
        self.names = checkpoint.DofNames(problem) if outdir else None
        self.mesh = checkpoint.mesh_arrays(problem.sm) if outdir else None
        self.next_t = self.interval if self.interval else math.inf
        self.set_config(cfg)

    def set_config(self, cfg) -> None:
        """The case as it goes on (after the fallback to Winslow's mesh motion: with it)."""
        self.cfg, self.config_yaml = cfg, cfg.to_yaml()

    # ------------------------------------------------------------------ the loop
    def capture(self, stepper, kind: str) -> checkpoint.Record:
        pb, run = self.problem, self.progress
        tau = pb.contact.tau.x.array.copy() if pb.contact and pb.contact.tau_is_field \
            else None
        return checkpoint.Record(
            kind=kind, t=run.t, steps=run.steps, newton=run.newton, rejected=run.rejected,
            w=pb.w.x.array.copy(), tau=tau, stepper=stepper.state(),
            solver=self.solver.reuse_state(), outputs=self.outputs.sizes(), wall=self.wall(),
            config=self.config_yaml, ranks=self.comm.size, extra=self._extra())

    def _extra(self) -> dict:
        """What the parts keep in a checkpoint beside the solution."""
        extra = {}
        for part in self.parts:
            extra |= part.state()
        return extra

    def _is_written(self, record: checkpoint.Record) -> bool:
        """Is the last checkpoint written this record's state?"""
        w = self.written
        return w is not None and w.steps == record.steps and w.t == record.t \
            and w.stepper["failures"] == record.stepper["failures"]

    def safe_point(self, stepper, kind: str = "transient") -> None:
        """Collective, once per step: stop, or checkpoint, where every rank agrees."""
        run = self.progress
        self.record = self.capture(stepper, kind) if self.names is not None else None
        if stepper.failures == 0:           # no failed attempt since the last accepted step
            self.good = self.record
        wall_due = self.wall_interval is not None and self.comm.rank == 0 \
            and time.monotonic() - self._wall_mark >= self.wall_interval
        failed = self.failures.first is not None
        signum, stop_file, failed, wall_due = stopping.agree(
            self.comm, self.requests.signum, self.stop_file, failed, wall_due)
        if failed:
            why = next(m for m in self.comm.allgather(self.failures.first) if m)
            raise WriteStopped(f"stopped at t = {run.t:.6g} s (step {run.steps}): {why}; "
                               "outputs up to then are kept")
        if signum or stop_file:
            why = stopping.signal_name(signum) if signum else f"{self.stop_file} was found"
            if stop_file and self.comm.rank == 0:
                self.stop_file.unlink(missing_ok=True)    # or a resumed run stops again
            raise Interrupted(f"interrupted at t = {run.t:.6g} s after {run.steps} steps "
                              f"({why})", 128 + signum if signum
                              else stopping.STOP_FILE_STATUS)
        if self.record is not None and (run.t >= self.next_t - 1e-12 * max(1.0, run.t)
                                        or wall_due):
            self.checkpoint(self.record)
            if self.interval:
                self.next_t = (math.floor(run.t / self.interval + 1e-9) + 1) * self.interval
            self._wall_mark = time.monotonic()

    def checkpoint(self, record: checkpoint.Record) -> Path | None:
        """Write a checkpoint of `record` (collective). A failure is recorded as a failed
        write: the run stops at its next safe point."""
        try:
            path = checkpoint.write(record, self.names, self.outdir, self.mesh)
        except OSError as e:
            self.failures.first = self.failures.first or str(e)
            return None
        self.written = record
        return path

    def wall(self) -> float:
        return self.previous_wall + self.progress.wall()

    # ------------------------------------------------------------------ restart
    def resume(self, stepper) -> bool:
        """Put the state of the checkpoint back (collective); False for a fresh run."""
        if self.resume_meta is None:
            return False
        pb, run = self.problem, self.progress
        rec = checkpoint.read(self.resume_meta, self.names)
        self.solver.set_reuse_state(rec.solver)        # sets the problem: restore it after
        stepper.set_state(rec.stepper)
        pb.w.x.array[:] = rec.w
        if rec.tau is not None:
            pb.contact.tau.x.array[:] = rec.tau
        pb.set_time(rec.t)
        for part in self.parts:
            part.set_state(rec.extra)
        run.t, run.steps, run.newton, run.rejected = rec.t, rec.steps, rec.newton, rec.rejected
        self.previous_wall = rec.wall
        self.restarts = self._summary().get("restarts", 0) + 1
        if self.interval:
            self.next_t = (math.floor(rec.t / self.interval + 1e-9) + 1) * self.interval
        ranks = "" if rec.ranks == self.comm.size else (
            f"; written on {rec.ranks} rank(s), continued on {self.comm.size}: the numbers "
            "agree with the uninterrupted run to the accuracy of a run on a different "
            "number of ranks, not bit for bit")
        self.log(f"resumed from {self.resume_meta.path} at t = {rec.t:.6g} s (step "
                 f"{rec.steps}){ranks}")
        self.written = rec
        return True

    # ------------------------------------------------------------------ the end
    def stopped(self, status: str, message: str, checkpoint_it: bool = True,
                last_good: bool = False, advice: str | None = None) -> str:
        """A run that ends early: a checkpoint (of the last safe point after a stop
        request, so that the run goes on exactly; of the last accepted step after a
        failure, before the attempts that failed), unless a write has failed since the last
        one (it would record a hole in the tables); the message and how to go on in
        log.txt and on the terminal; summary.json. `advice`: what to do instead of
        resuming, where resuming the same case would stop the same way (a mesh fold)."""
        note = ""
        record = self.good if last_good else self.record
        if checkpoint_it and record is not None and self.failures.first is None:
            if not self._is_written(record):
                self.checkpoint(record)
            if self.written is not None and self.failures.first is None:
                note = (f"; checkpoint of t = {self.written.t:.6g} s (step "
                        f"{self.written.steps}) in {checkpoint.folder(self.outdir)}; go on "
                        f"with: fsi-contact resume {self.outdir}")
        elif self.written is not None:
            note = (f"; the last checkpoint is of t = {self.written.t:.6g} s (step "
                    f"{self.written.steps}); go on with: fsi-contact resume {self.outdir}")
        if advice:
            note = f"; {advice}"
        self.log(message + note)
        self.summary(status, message + note)
        return message + note

    def finished(self, stepper, flutter: dict | None) -> None:
        """A run that reached its end: a checkpoint of its last step (a later time.end goes
        on from there: `resume OUTDIR --set time.end=LATER`), then summary.json. A write
        that failed in the last steps (no safe point came after it) stops it instead, with
        no checkpoint: it would record a table cut short (collective)."""
        failed = self.comm.allgather(self.failures.first)
        if any(failed):
            raise WriteStopped(f"stopped at t = {self.progress.t:.6g} s (step "
                               f"{self.progress.steps}): {next(m for m in failed if m)}; "
                               "outputs up to then are kept")
        if self.names is not None:
            record = self.capture(stepper, "transient" if self.problem.transient
                                  else "steady")
            if not self._is_written(record) and self.checkpoint(record) is None:
                self.log(f"warning: no final checkpoint ({self.failures.first}): the "
                         "run cannot be extended to a later time.end")
        self.summary("completed", flutter=flutter)

    def summary(self, status: str, message: str = "", flutter: dict | None = None) -> None:
        """How the run ended and its numbers (`summary_data`, every rank), with the same
        keys whatever the status (SUMMARY_KEYS); summary.json (rank 0, atomically)."""
        run, extra = self.progress, self._extra()
        self.summary_data = {
            "status": status, "message": message, "version": __version__,
            "scene": self.cfg.scene, "t_s": run.t, "t_end_s": self.cfg.time.end,
            "steps": run.steps, "newton_iterations": run.newton, "rejected": run.rejected,
            "restarts": self.restarts, "ranks": self.comm.size,
            "unknowns": self.problem.W.dofmap.index_map.size_global,
            "seconds_wall": run.wall(), "seconds_wall_total": self.wall(),
            "seconds_setup": self.seconds_setup, "seconds_jit": self.problem.timers.jit,
            "quantities": dict(self.outputs.last_quantities),
            "mesh_motion_switched_s": extra.get("mesh_motion_switched"), "flutter": flutter}
        if self.outdir is None or self.comm.rank != 0:
            return
        try:
            atomic.write_text(self.outdir / "summary.json",
                              json.dumps(self.summary_data, indent=1, default=float) + "\n")
        except OSError as e:
            self.log(f"warning: {atomic.describe(e, self.outdir / 'summary.json')}")

    def _summary(self) -> dict:
        path = self.outdir / "summary.json" if self.outdir else None
        data = {}
        if self.comm.rank == 0 and path is not None and path.is_file():
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError):
                data = {}
        return self.comm.bcast(data, root=0)


class SimulationStopped(FsiContactError):
    """The run stopped before its end time; what it wrote up to then is kept."""

    exit_status = 4
    collective = True            # raised on every rank together


class WriteStopped(FsiContactError):
    """An output could not be written (full disk, folder gone): every rank stops."""

    exit_status = 4
    collective = True
