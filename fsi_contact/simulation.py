"""The time loop: BDF steps (or a steady parametric sweep), retries, outputs."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import dolfinx.mesh
import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI

from . import config
from .errors import FsiContactError
from .io import atomic, run_folder
from .io.failures import WriteFailures
from .io.outputs import FieldWriter, RunLog, quiet_compiler_logs
from .io.rank0 import on_rank0
from .io.tables import CsvTable, read_table
from .mesh import build_mesh
from .physics.kinematics import deformation_gradient
from .problem import Problem
from .quantities import Quantities
from .runcontrol import Interrupted, RunControl, WriteStopped
from .solver import NewtonSolver, SolverDiverged
from .tags import CELL_TAGS
from .timestepping import StepFailure, Stepper, StepperSettings, output_times

AL_RELAXATION_CUTS = 3     # a retried steady step halves the AL relaxation up to 3 times
MIN_MESH_JACOBIAN = 0.02   # stop before fluid cells invert (det F on a lattice in each cell)
# det F of a P2 displacement is not affine in a cell: a cell can fold at a corner while its
# midpoint looks fine (FSI3 at the flag's tip: 0.43 at the midpoint, -0.11 near a corner,
# and then NaN residuals, sqrt(J) in SUPG's cell size). Points i/8, j/8 of the reference
# triangle (45, vertices and edges included).
JACOBIAN_POINTS = np.array([[i / 8, j / 8] for i in range(9) for j in range(9 - i)])
CONTACT_QUANTITIES = ["contact_pressure_max_Pa", "contact_pressure_min_Pa", "contact_length_m",
                      "gap_min_m", "contact_force_N_per_m", "contact_slip_max_m"]


class MeshFolds(FsiContactError):
    """A step's fluid mesh is about to fold: the step is retried with a smaller one."""


class SimulationStopped(FsiContactError):
    """The run stopped before its end time; what it wrote up to then is kept."""

    exit_status = 4
    collective = True            # raised on every rank together


@dataclass
class RunSummary:
    steps: int
    t_s: float
    seconds_wall: float
    seconds_jit: float
    unknowns: int
    newton_iterations: int
    quantities: dict[str, float]
    rejected: int = 0
    seconds_setup: float = 0.0


class Simulation:
    def __init__(self, cfg, outdir: Path | None, comm=MPI.COMM_WORLD, quiet: bool = False,
                 resume=None):
        """resume: a checkpoint.Meta to continue from (its run folder is `outdir`)."""
        self.cfg, self.outdir, self.comm = cfg, outdir, comm
        self.resume = resume
        self.failures = WriteFailures()
        if outdir is not None:       # config.yaml, the resolved case, by rank 0
            on_rank0(lambda: (run_folder.enter(outdir, fresh=resume is None),
                              atomic.write_text(outdir / "config.yaml", cfg.to_yaml())),
                     comm, oserror=lambda e: atomic.describe(e, outdir / "config.yaml"))
        self.log = RunLog(outdir / "log.txt" if outdir else None, comm, quiet, self.failures)
        for line in config.warnings(cfg) if resume is None else ():
            self.log(f"warning: {line}")
        quiet_compiler_logs()
        t0 = time.perf_counter()
        self.sm = build_mesh(cfg, comm)
        counts = self.sm.counts()
        self.log(f"scene {cfg.scene} ({self.sm.physics.describe()})\n{counts.summary()}")
        self.problem = Problem(cfg, self.sm)
        self.solver = NewtonSolver(self.problem, cfg.solver)
        self.quantities = Quantities(self.problem, self.sm.scene.quantities(cfg))
        self.seconds_setup = time.perf_counter() - t0
        self.log(f"set-up {self.seconds_setup:.1f} s, of which form compilation (JIT) "
                 f"{self.problem.timers.jit:.1f} s; {self.problem.W.dofmap.index_map.size_global}"
                 " unknowns")
        self._min_jacobian = self._mesh_jacobian_expression()
        self.fields = FieldWriter(outdir / "fields.xdmf", self.problem, self.failures,
                                  resume.outputs.get("fields") if resume else None) \
            if outdir and cfg.output.fields else None
        cols = ["step", "t_s", "dt_s", "order", "accepted", "reason", "error_estimate",
                "error_field", "newton_iterations", "jacobians", "residual",
                *SECONDS_COLUMNS, "seconds_other"]
        if self.problem.contact is not None:       # per step: when contact starts
            cols += ["contact_pressure_max_Pa", "gap_min_m", "contact_force_N_per_m"]
        if self.sm.physics.mesh_motion:            # per step: how close the mesh is to folding
            cols += ["mesh_jacobian_min"]
        from .energy import COLUMNS as ENERGY_COLUMNS
        from .energy import EnergyBalance, UnpaidInflowWatch

        self.energy = EnergyBalance(self.problem)
        self.inflow_watch = UnpaidInflowWatch()
        if self.energy.active:                     # per step: is energy being created?
            cols += ENERGY_COLUMNS
        self.energy_row: dict[str, float] = {}
        self.last_jacobian = math.nan
        self._first_fold = None                    # (t, dt) of the first step that folded
        self._last_failure = None                  # what failed the last attempt, if it did
        self.mesh_motion_switched = None           # t of the fallback to Winslow's motion
        self._warned_penetration = False
        self.stepper = None                        # the time stepper or the steady sweep
        self.solver_table = self._table("solver.csv", cols) if outdir else None
        names = list(self.quantities.names)
        if self.problem.contact is not None:
            names += CONTACT_QUANTITIES
        self.quantity_table = self._table("quantities.csv", ["t_s", *names]) \
            if outdir else None
        from .derived import TABLE3, TABLE4, Derived

        self.derived = Derived(self.problem)
        if self.fields:
            self.fields.cell_fields = list(self.derived.cell_fields.values())
        has_contact = self.problem.contact is not None
        self.table3 = self._table("table3.csv", ["t_s", "stat", *TABLE3]
                                  + (["contact_pressure_Pa"] if has_contact else [])) \
            if outdir and self.derived.structure is not None and cfg.output.tables else None
        self.table4 = self._table("table4.csv", ["t_s", "stat", *TABLE4]
                                  + (["lambda5_Pa", "lambda6_Pa"] if self.derived._interface
                                     else [])) \
            if outdir and self.derived.fluid is not None and cfg.output.tables else None
        self.profile = self._table("contact_profile.csv",
                                   ["t_s", "boundary", "x_m", "y_m", "pressure_Pa", "gap_m"]) \
            if outdir and has_contact else None
        self.last_quantities: dict[str, float] = {}
        self.last_tables: dict[str, dict] = {}
        self.series: list[dict[str, float]] = []          # quantities at output times
        self.step_series: list[dict[str, float]] = []     # ... and at every step (series)
        self.step_table = self._table("series.csv", ["t_s", *names]) \
            if outdir and cfg.output.series else None
        self.control = RunControl(self, resume)    # stops, checkpoints, restart, summary

    def _table(self, name: str, columns: list[str]) -> CsvTable:
        at = self.resume.outputs.get(name) if self.resume else None
        return CsvTable(self.outdir / name, columns, self.comm, self.failures, at)

    def tables(self) -> dict[str, CsvTable]:
        return {t.path.name: t for t in (self.solver_table, self.quantity_table, self.table3,
                                         self.table4, self.profile, self.step_table) if t}

    # ------------------------------------------------------------------ checks
    def _mesh_jacobian_expression(self):
        if not self.sm.physics.mesh_motion:
            return None
        d = self.problem.field("d")
        expr = fem.Expression(ufl.det(deformation_gradient(d)), JACOBIAN_POINTS)
        cells = self.sm.cell_tags.find(CELL_TAGS["fluid"])
        n_owned = self.sm.mesh.topology.index_map(2).size_local
        return expr, cells[cells < n_owned]

    def min_mesh_jacobian(self) -> tuple[float, np.ndarray]:
        """The smallest det F over the fluid cells and the (reference) midpoint of the cell
        where it is, the same on every rank."""
        if self._min_jacobian is None:
            return 1.0, np.full(2, np.nan)
        expr, cells = self._min_jacobian
        where = np.full(2, np.nan)
        local = 1.0
        if cells.size:
            per_cell = expr.eval(cells).reshape(cells.size, -1).min(axis=1)
            worst = int(np.argmin(per_cell))
            local = float(per_cell[worst])
            where = dolfinx.mesh.compute_midpoints(self.sm.mesh, 2,
                                                   cells[worst:worst + 1])[0, :2]
        jmin, rank = self.comm.allreduce((local, self.comm.rank), op=MPI.MINLOC)
        return jmin, self.comm.bcast(where, root=rank)

    # ------------------------------------------------------------------ output
    def current_quantities(self) -> dict[str, float]:
        """The scene's named quantities (and the contact ones) at the current state."""
        values = self.quantities.evaluate()
        if self.problem.contact is not None:
            values |= self.problem.contact.quantities()
        return values

    def write_output(self, t: float) -> None:
        values = self.current_quantities()
        contact = self.problem.contact
        self.last_quantities = values
        self.series.append({"t_s": t, **values})
        if self.quantity_table:
            self.quantity_table.write({"t_s": t, **values})
        t3, t4 = self.derived.evaluate() if self.cfg.output.tables else ({}, {})
        if contact is not None:
            t3["contact_pressure_Pa"] = (values["contact_pressure_max_Pa"],
                                         values["contact_pressure_min_Pa"])
        self.last_tables = {"table3": t3, "table4": t4}
        for table, row in ((self.table3, t3), (self.table4, t4)):
            for k, stat in enumerate(("max", "min")):
                if table:
                    table.write({"t_s": t, "stat": stat,
                                 **{n: _report(v[k]) for n, v in row.items()}})
        if self.profile:
            for side, (gap, pressure) in zip(contact.sides, contact.nodal_gap_and_pressure(),
                                             strict=True):
                for (x, y), g, pc in zip(side.x, gap, pressure, strict=True):
                    self.profile.write({"t_s": t, "boundary": side.name, "x_m": x, "y_m": y,
                                        "pressure_Pa": _report(pc), "gap_m": g})
        if self.fields:
            self.fields.write(t)

    # ------------------------------------------------------------------ loop
    def run(self) -> RunSummary:
        t_wall = time.perf_counter()
        self._t_wall0 = t_wall
        self.t, self.steps, self.newton, self.rejected = 0.0, 0, 0, 0
        self._t_start = 0.0
        control = self.control
        with control.requests:
            try:
                if self.problem.transient:
                    self._transient()
                else:
                    self._steady_sweep()
                wall = time.perf_counter() - t_wall
                self.log(f"done: {self.steps} steps to t = {self.t:.6g} s in {wall:.1f} s "
                         f"({self.newton} Newton iterations, {self.rejected} rejected or "
                         "retried attempts)")
                control.finished(self._flutter_check())
            except Interrupted as e:
                raise Interrupted(control.stopped("interrupted", f"{e}; outputs up to then "
                                                  "are kept"), e.exit_status) from None
            except KeyboardInterrupt:         # a second Ctrl-C: at once, mid-step
                control.stopped("interrupted", f"stopped at once during the step after t = "
                                f"{self.t:.6g} s (step {self.steps}); outputs up to then are "
                                "kept", checkpoint_it=False)
                raise
            except (SolverDiverged, StepFailure) as e:
                raise SimulationStopped(control.stopped("stopped", (
                    f"stopped at t = {self.t:.6g} s (step {self.steps}): {e}"
                    f"{self._since_switch()}; outputs up to then are kept"), last_good=True,
                    advice=self._fold_advice())) from None
            except WriteStopped as e:
                raise WriteStopped(control.stopped("stopped", str(e), checkpoint_it=False)) \
                    from None
            except SimulationStopped as e:
                raise SimulationStopped(control.stopped("stopped", str(e), last_good=True,
                                                        advice=self._fold_advice())) from None
            finally:
                for table in self.tables().values():
                    table.close()
                self.log.close()
        return RunSummary(self.steps, self.t, wall, self.problem.timers.jit,
                          self.problem.W.dofmap.index_map.size_global, self.newton,
                          self.last_quantities, self.rejected, self.seconds_setup)

    def _flutter_check(self) -> dict | None:
        """At the end of a transient run with contact (rank 0): the contact force's own
        oscillation from solver.csv (every accepted step, also before a restart), and a
        note when the steps do not resolve it in time (oscillation.resolution_note)."""
        if not (self.problem.transient and self.problem.contact is not None
                and self.solver_table and self.comm.rank == 0):
            return None
        from .oscillation import resolution_note

        try:       # rank 0 alone: a file it could not write or read must not raise here
            rows = read_table(self.solver_table.path)
            if "contact_force_N_per_m" not in rows:     # a run resumed from an older version
                return None
            ok = (rows["accepted"] == 1) & np.isfinite(rows["contact_force_N_per_m"])
            found = resolution_note(rows["t_s"][ok], rows["contact_force_N_per_m"][ok],
                                    rows["dt_s"][ok], rows["order"][ok],
                                    self.cfg.time.adaptive)
        except (OSError, ValueError, TypeError, KeyError) as e:
            self.log(f"warning: the contact-flutter check could not read "
                     f"{self.solver_table.path.name}: {e}")
            return None
        if found and found["note"]:
            self.log(found["note"])
        return found

    def _stepper_settings(self) -> StepperSettings:
        tc = self.cfg.time
        dt_max = tc.dt_max if tc.dt_max is not None else np.inf
        self.vibration_step = self._vibration_step()
        if tc.adaptive and tc.resolve_vibrations and self.vibration_step < dt_max:
            dt_max = self.vibration_step
            self.log(f"adaptive steps capped at {dt_max:.3g} s to resolve that mode "
                     "(time.resolve_vibrations)")
        elif not tc.adaptive and tc.dt > self.vibration_step:
            self.log(f"note: time.dt = {tc.dt:g} s is longer than {self.vibration_step:.3g} s "
                     "(1/20 of that mode's period): BDF damps the structure's vibrations "
                     "numerically, so ringing, impacts and flutter are lost and the answer "
                     "is that of a damped model (docs/time-stepping.md)")
        self._warned_vibrations = False
        return StepperSettings(
            adaptive=tc.adaptive, order=tc.order, dt=tc.dt,
            dt_min=tc.dt_min if tc.dt_min is not None else 1e-9 * tc.end,
            dt_max=dt_max, max_retries=self.cfg.solver.max_retries)

    def _vibration_step(self) -> float:
        """The step that resolves the structure's lowest lightly damped natural mode."""
        if not self.sm.physics.structure:
            return np.inf
        from . import modes

        found = modes.natural_modes(self.problem)
        step, mode = modes.resolving_step(found)
        self.log(f"natural modes of the structure (dry, at rest): {modes.describe(found)}"
                 + (f"; lowest lightly damped: {mode.frequency_hz:.4g} Hz" if mode else ""))
        return step

    def _check_vibration_step(self, h: float) -> None:
        if h > self.vibration_step and not self._warned_vibrations and self.cfg.time.adaptive:
            self._warned_vibrations = True
            self.log(f"note: t = {self.t:.6g} s: steps of {h:.3g} s exceed "
                     f"{self.vibration_step:.3g} s (1/20 of the lowest lightly damped mode's "
                     "period): from here the structure's vibrations are damped numerically "
                     "(time.resolve_vibrations is off)")

    def _transient(self):
        cfg, pb = self.cfg, self.problem
        end = cfg.time.end
        targets = output_times(end, cfg.output.interval)
        pb.set_time(0.0)
        self.error_norm = ErrorNorm(pb, cfg.time, self.log)
        if cfg.time.adaptive and cfg.solver.newton_test == "error":
            self.solver.correction_norm = self.error_norm.correction
        algebraic = np.asarray(pb.collapsed["p"][1]) if "p" in pb.index else None
        stepper = self.stepper = Stepper(self._stepper_settings(), 0.0, pb.w.x.array,
                                         targets, self.error_norm, algebraic)
        if not self.control.resume(stepper):
            self.write_output(0.0)
        if self.energy.previous is None:     # a fresh run (a resumed one has it back)
            self.energy.start()
        self._t_start = self.t
        backup = pb.snapshot()
        while not stepper.done(end):
            self.control.safe_point(stepper)              # stop or checkpoint: all ranks
            trial = stepper.trial()
            pb.set_time(trial.t)
            pb.set_step(trial.alpha[0], trial.past, trial.h, trial.guess)
            t0 = time.perf_counter()
            try:
                info = self._solve()
                self._check_mesh(trial.t)
            except (SolverDiverged, MeshFolds) as e:
                pb.restore(backup)
                self.rejected += 1
                self._last_failure = e
                kind = "newton" if isinstance(e, SolverDiverged) else "mesh"
                self._record(trial, None, None, f"{kind}: {e}", time.perf_counter() - t0)
                if isinstance(e, MeshFolds) and self._fold_stuck(trial, e):
                    continue                   # the mesh motion switched: the step again
                try:
                    stepper.solve_failed(trial, str(e))
                except StepFailure:            # out of retries before 2^10 cuts: fall back
                    if not (isinstance(e, MeshFolds) and self._can_fall_back()):
                        raise
                    first = self._first_fold
                    self._switch_to_winslow(first[1] if first else trial.h, e)
                    continue
                self.log(f"t = {trial.t:.6g} s: {e}; retrying with dt {stepper.h:.3g} s")
                if note := stepper.creep_note():
                    self.log(f"t = {trial.t:.6g} s: {note}")
                continue
            t1 = time.perf_counter()
            verdict = stepper.judge(trial, pb.w.x.array)
            seconds_error = time.perf_counter() - t1
            if not verdict.accepted:
                pb.restore(backup)
                self.rejected += 1
                self._record(trial, verdict, info, verdict.reason, time.perf_counter() - t0,
                             seconds_error)
                continue
            self.t, self._last_failure = trial.t, None
            self.energy_row = self.energy.after_step(trial.h)
            if self.energy_row and (note := self.inflow_watch.update(
                    trial.t, trial.h, self.energy_row["pressure_work_W_per_m"],
                    self.energy_row["inlet_unpaid_kinetic_W_per_m"])):
                self.log(note)
            self._accept_contact_state()
            backup = pb.snapshot()
            self.steps += 1
            self.newton += info.iterations
            t2 = time.perf_counter()
            if np.any(np.isclose(targets, self.t, rtol=0, atol=1e-9 * end)):
                self.write_output(self.t)
            if cfg.output.series:
                self._write_series()
            seconds_output = time.perf_counter() - t2
            self._record(trial, verdict, info, "", time.perf_counter() - t0, seconds_error,
                         seconds_output)
            self._check_vibration_step(trial.h)
            self._progress(trial, info, verdict)

    def _steady_sweep(self):
        """Steady solves at the loads of t = dt, 2 dt, ..., end (continuation in t);
        a failed solve is retried at a parameter half-way from the last solved one."""
        cfg, pb = self.cfg, self.problem
        end = cfg.time.end
        targets = output_times(end, cfg.output.interval)
        settings = StepperSettings(adaptive=False, order=1, dt=cfg.time.dt,
                                   max_retries=cfg.solver.max_retries)
        sweep = self.stepper = Stepper(settings, 0.0, np.zeros(1), targets,
                                       lambda *a: (0.0, ""))
        self.control.resume(sweep)
        self._t_start = self.t
        backup = pb.snapshot()
        while not sweep.done(end):
            self.control.safe_point(sweep, "steady")      # stop or checkpoint: all ranks
            trial = sweep.trial()
            pb.set_time(trial.t)
            t0 = time.perf_counter()
            try:
                info = self._solve()
                self._check_mesh(trial.t)
            except (SolverDiverged, MeshFolds) as e:
                pb.restore(backup)
                self.rejected += 1
                self._last_failure = e
                sweep.solve_failed(trial, str(e))
                self.log(f"t = {trial.t:.6g} s: {e}; continuation step {sweep.h:.3g} s")
                if sweep.h < cfg.time.dt / 2**self.FOLD_CUTS:
                    raise SimulationStopped(
                        f"stopped at t = {self.t:.6g} s (step {self.steps}): the steady "
                        f"continuation stalls (its step fell below time.dt / 2^"
                        f"{self.FOLD_CUTS} = {cfg.time.dt / 2**self.FOLD_CUTS:.3g} s; last: "
                        f"{e}); the steady problem may have no solution near this load, or "
                        "the continuation went astray: try a shorter time.dt, a smaller "
                        "contact.augmented_relaxation, or the transient method "
                        "(contact.method: transient_hertz); outputs up to then are kept"
                    ) from None
                continue
            sweep.judge(trial, np.zeros(1))
            backup = pb.snapshot()
            self.t, self._last_failure = trial.t, None
            self.steps += 1
            self.newton += info.iterations
            t2 = time.perf_counter()
            if np.any(np.isclose(targets, self.t, rtol=0, atol=1e-9 * end)):
                self.write_output(self.t)
            self._record(trial, None, info, "", time.perf_counter() - t0, 0.0,
                         time.perf_counter() - t2)
            self._progress(trial, info, None)

    def _solve(self):
        """One Newton solve; with the default (augmented-Lagrangian) contact method, the
        outer loop tau <- B(g; tau) around it until tau settles."""
        contact = self.problem.contact
        if contact is None or self.cfg.contact.method != "default_augmented":
            return self.solver.solve()
        cc = self.cfg.contact
        # a retried step damps the outer loop more: its path decides where it lands (with
        # C = 1e8 Pa/m the sweep stalled at t = 9.43 s with relaxation 0.5, not with 0.25)
        retries = min(self.stepper.failures, AL_RELAXATION_CUTS) if self.stepper else 0
        relaxation = cc.augmented_relaxation * 0.5**retries
        total = None
        for _ in range(cc.augmented_max_iterations * 2**retries):   # slower when damped
            info = self.solver.solve()
            if total is None:
                total = info
            else:
                total.add(info)
            change = contact.set_tau_from_pressure(cc.tau.floor, relaxation)
            if change < cc.augmented_tolerance:
                return total
        raise SolverDiverged(-7, total.iterations, change)  # the outer (AL) loop did not settle

    def _accept_contact_state(self):
        """After an accepted step: the true-transient method with tau = previous pressure."""
        contact = self.problem.contact
        if contact is not None and self.cfg.contact.method == "transient_hertz" \
                and self.cfg.contact.tau.kind == "previous_pressure":
            contact.set_tau_from_pressure(self.cfg.contact.tau.floor)

    def _check_mesh(self, t):
        """A step whose mesh is about to fold is failed (and retried smaller by the caller;
        after the last retry the run stops with this message)."""
        jmin, where = self.min_mesh_jacobian()
        self.last_jacobian = jmin
        if jmin < MIN_MESH_JACOBIAN:
            raise MeshFolds(
                f"at t = {t:.6g} s the fluid mesh is about to fold near "
                f"x = {where[0]:.4g}, y = {where[1]:.4g} m (reference position; min det F = "
                f"{jmin:.3g} < {MIN_MESH_JACOBIAN})")

    def _fold_advice(self) -> str | None:
        """After a stop on a folding mesh: resuming the same case folds again, so what to
        change in a new run (None: the last failure was not a fold)."""
        if not isinstance(self._last_failure, MeshFolds):
            return None
        mm, refinement = self.cfg.numerics.mesh_motion, self.cfg.mesh.refinement
        options = []
        if mm.stiffening < 4.0:
            options.append(f"--set numerics.mesh_motion.stiffening="
                           f"{min(max(2 * mm.stiffening, 1.0), 4.0):g}")
        if mm.kind != "winslow":
            options.append("--set numerics.mesh_motion.kind=winslow")
        if refinement < 6:
            options.append(f"--set mesh.refinement={refinement + 1} (a finer mesh)")
        return ("the mesh motion and the mesh are the case's own, which resume keeps (it "
                "would fold again): run the case again with "
                + (" or ".join(options) if options else "a finer mesh near that point"))

    PENETRATION_WARNING = 0.1   # of the widest rest gap: the penalty is too soft

    def _check_penetration(self, t: float, penetration: float) -> None:
        """Say once when the bodies sink into each other by more than a tenth of the rest
        gap (C = 1e6 Pa/m on the paper's scene: 2.6 mm, through the 2 mm gap)."""
        contact = self.problem.contact
        if self._warned_penetration or penetration <= self.PENETRATION_WARNING \
                * contact.rest_gap_max:
            return
        self._warned_penetration = True
        through = " (they pass through each other)" if penetration > contact.rest_gap_max \
            else ""
        self.log(f"warning: t = {t:.6g} s: the contact boundaries overlap by "
                 f"{penetration * 1e3:.3g} mm, more than {self.PENETRATION_WARNING:g} of the "
                 f"rest gap ({contact.rest_gap_max * 1e3:.3g} mm){through}: contact.penalty = "
                 f"{self.cfg.contact.penalty:g} Pa/m is too soft for these loads")

    FOLD_CUTS = 10        # a fold still there after steps 2^10 times shorter: not the step's

    def _fold_stuck(self, trial, e: MeshFolds) -> bool:
        """When shorter steps do not take a fold away (the state is folding the mesh, the
        step is not overshooting): go on with the fallback mesh motion (True), or stop
        (otherwise fixed steps are halved after each success again and again, ever closer
        to the fold, until Newton gives up at dt ~ 1e-11 s and the run stops blaming
        Newton). False: cut the step as after any failure."""
        start = trial.t - trial.h
        first = self._first_fold
        if first is None or start > first[0] + first[1]:       # a full step on since then
            self._first_fold = (start, trial.h)
            return False
        if trial.h >= first[1] / 2**self.FOLD_CUTS:
            return False
        if self._can_fall_back():
            self._switch_to_winslow(first[1], e)
            return True
        raise SimulationStopped(
            f"stopped at t = {self.t:.6g} s (step {self.steps}): {e}; steps cut from "
            f"{first[1]:.3g} s to {trial.h:.3g} s do not avoid it (the mesh folds "
            f"here whatever the step){self._since_switch()}; outputs up to then are kept")

    def _can_fall_back(self) -> bool:
        mm = self.cfg.numerics.mesh_motion
        return mm.kind == "harmonic" and mm.fallback == "winslow"

    def _since_switch(self) -> str:
        return "" if self.mesh_motion_switched is None else \
            f" (with Winslow's mesh motion since t = {self.mesh_motion_switched:.6g} s)"

    def _switch_to_winslow(self, h: float, e: MeshFolds) -> None:
        """The harmonic extension cannot follow the structure any further: Winslow's mesh
        motion (which resists inverting cells) from here on, retrying the step that folded.
        Its mesh at the same boundary differs inside the fluid: in that step the ALE
        convection carries the velocity onto the moved nodes (a first-order remap), so it
        is a BDF1 step from the current state alone, and the history restarts after it."""
        self.log(f"t = {self.t:.6g} s: {e}; shorter steps do not avoid it: the mesh motion "
                 "goes on as Winslow's from here (numerics.mesh_motion.fallback)")
        self.problem.switch_mesh_motion("winslow")
        self.cfg = config.with_value(self.cfg, "numerics.mesh_motion.kind", "winslow")
        self.control.config_yaml = self.cfg.to_yaml()    # a resumed run goes on with it
        self.mesh_motion_switched = self.t
        self.solver.fresh_next = True
        self.stepper.restart(h)
        self._first_fold = None

    def _write_series(self) -> None:
        row = {"t_s": self.t, **self.current_quantities()}
        self.step_series.append(row)
        if self.step_table:
            self.step_table.write(row)

    # ------------------------------------------------------------------ records
    def _record(self, trial, verdict, info, reason, seconds_step, seconds_error=0.0,
                seconds_output=0.0):
        """One row of solver.csv per attempt, accepted or not."""
        if not self.solver_table:
            return
        accepted = not reason
        row = {"step": self.steps + (0 if accepted else 1), "t_s": trial.t, "dt_s": trial.h,
               "order": trial.order if self.problem.transient else 0,
               "accepted": int(accepted),
               "reason": reason.replace(",", ";")[:160],
               "error_estimate": verdict.error if verdict else math.nan,
               "error_field": verdict.field if verdict else ""}
        if info is not None:
            parts = {"seconds_residual": info.seconds_residual,
                     "seconds_jacobian": info.seconds_jacobian,
                     "seconds_factorisation": info.seconds_factorisation,
                     "seconds_solve": info.seconds_solve,
                     "seconds_contact": info.seconds_contact,
                     "seconds_error": seconds_error, "seconds_output": seconds_output}
            row |= {"newton_iterations": info.iterations, "jacobians": info.jacobians,
                    "residual": info.residual, **parts,
                    "seconds_other": max(seconds_step - sum(parts.values()), 0.0)}
        else:
            row |= {"newton_iterations": 0, "jacobians": 0, "residual": math.nan,
                    **{c: 0.0 for c in SECONDS_COLUMNS}, "seconds_other": seconds_step}
        if self.problem.contact is not None:
            if accepted:
                nodal = self.problem.contact.nodal_gap_and_pressure()
                row["contact_pressure_max_Pa"] = _report(max(p.max() for _, p in nodal))
                row["gap_min_m"] = min(g.min() for g, _ in nodal)
                row["contact_force_N_per_m"] = self.problem.contact.force()
                self._check_penetration(trial.t, -row["gap_min_m"])
            else:
                row["contact_pressure_max_Pa"] = row["gap_min_m"] = math.nan
                row["contact_force_N_per_m"] = math.nan
        if self.sm.physics.mesh_motion:
            row["mesh_jacobian_min"] = self.last_jacobian if accepted else math.nan
        if self.energy.active:
            row |= self.energy_row if accepted else dict.fromkeys(self.energy.columns, math.nan)
        self.solver_table.write(row)

    def _progress(self, trial, info, verdict):
        end = self.cfg.time.end
        wall = time.perf_counter() - self._t_wall0
        done = self.t - self._t_start
        # no estimate from the first 1 % (an adaptive run's first steps are 1e-8 of it)
        eta = wall * (end - self.t) / done if done >= 0.01 * (end - self._t_start) \
            else math.nan
        order = f"BDF{trial.order}  " if self.problem.transient else ""
        err = f"err {verdict.error:.2f}  " if verdict and math.isfinite(verdict.error) \
            and self.cfg.time.adaptive else ""
        self.log.progress(f"step {self.steps}  t = {self.t:.5g} / {end:g} s  "
                          f"dt = {trial.h:.3g} s  {order}Newton {info.iterations}  {err}"
                          f"rejected {self.rejected}  elapsed {_clock(wall)}  "
                          f"left ~{_clock(eta)}")


class ErrorNorm:
    """The size of a local error estimate, field by field (velocity, displacement,
    pressure, contact pressure): the RMS of the error over the field's dofs against
    rtol times the RMS of the field plus the field's own absolute tolerance, in its own
    units. Norm-wise, not dof by dof: a vibration that is small next to the field as a
    whole does not set the step. The norm is the largest over the fields (pass <= 1), so a
    field with few dofs (the contact nodes) is not drowned by the others."""

    def __init__(self, problem, tc, log):
        self.problem = problem
        self.comm = problem.comm
        self.rtol = tc.rtol
        sc = problem.scene.scales(problem.cfg)
        # sizes below which a field's values are noise, as fractions of the scene's scales
        reference = {"velocity": 1e-2 * sc.velocity, "displacement": 1e-3 * sc.length,
                     "pressure": 1e-2 * sc.stress, "contact_pressure": 1e-2 * sc.stress}

        def tolerance(name):
            given = getattr(tc.atol, name)
            return given if given is not None else tc.rtol * reference[name]

        contact = ["contact_pressure"] if problem.contact else []
        self.dofs = problem.error_dofs()
        self.atol = {name: tolerance(name) for name in [*self.dofs, *contact]}
        # Newton's test looks at every free dof of every field, the pressure too
        self.newton_dofs = problem.error_dofs(every_dof=True)
        self.newton_atol = {name: tolerance(name) for name in [*self.newton_dofs, *contact]}
        if tc.atol.pressure is None:
            # the pressure of incompressible flow is an index-2 algebraic variable: its
            # predictor difference follows every acceleration of the structure, not the
            # time error of a state (IDA leaves such variables out too); opt in with a value
            self.atol["pressure"] = None
        if tc.adaptive:
            log("adaptive BDF (orders 1-" f"{tc.max_order}), rtol {tc.rtol:g}, atol "
                + ", ".join(f"{n} {a:.3g} {UNITS[n]}" for n, a in self.atol.items()
                            if a is not None))

    def correction(self, dx, x) -> float:
        """The size of a Newton correction dx at the iterate x (local arrays, ghosts
        included) in the same norm, over every free dof of every field (the pressure, the
        structure's velocity and the fluid mesh too: an iterate must converge in all of
        them); infinite while a contact node still opens or closes
        (the contraction of an active-set change says nothing about the error left)."""
        # x - (-dx) is the iterate before: the contact pressures of both iterates compared
        return self._norm(-dx, x, x, False, self.newton_atol, self.newton_dofs,
                          switches_count=True)[0]

    def __call__(self, e, y, y_ref, first):
        return self._norm(e, y, y_ref, first, self.atol, self.dofs)

    def _norm(self, e, y, y_ref, first, atol, field_dofs, switches_count=False):
        names, sums = [], []       # per field: sum e^2, sum y^2, sum y_ref^2, count
        for name, dofs in field_dofs.items():
            if name == "pressure" and (first or atol[name] is None):
                continue        # algebraic (first: its start value is not a state)
            names.append(name)
            e_f, y_f = e[dofs], y[dofs]
            y_ref_f = y_f if y_ref is y else y_ref[dofs]
            sums += [e_f @ e_f, y_f @ y_f, y_ref_f @ y_ref_f, dofs.size]
        contact = self.problem.contact
        if contact is not None and not first:
            (p_new, g_new), (p_low, g_low) = (contact.pressures_of(y, gaps=True),
                                              contact.pressures_of(y - e, gaps=True))
            names.append("contact_pressure")
            sums += [float((p_new - p_low) @ (p_new - p_low)), float(p_new @ p_new),
                     float(p_low @ p_low), p_new.size]
            if switches_count and self.comm.allreduce(      # a node closed or opened
                    int(np.count_nonzero((g_new < 0) != (g_low < 0))), op=MPI.SUM):
                return math.inf, "contact_pressure"
        sums = np.array(sums, dtype=float)
        totals = np.empty_like(sums)            # buffer reduction: no pickling (30 us a call)
        self.comm.Allreduce(sums, totals, op=MPI.SUM)
        totals = totals.reshape(-1, 4)
        count = np.maximum(totals[:, 3], 1.0)
        rms_e = np.sqrt(totals[:, 0] / count)
        rms_y = np.sqrt(np.maximum(totals[:, 1], totals[:, 2]) / count)
        norms = rms_e / (self.rtol * rms_y + np.array([atol[n] for n in names]))
        worst = int(np.argmax(norms))
        return float(norms[worst]), names[worst]


UNITS = {"velocity": "m/s", "displacement": "m", "pressure": "Pa", "contact_pressure": "Pa"}
SECONDS_COLUMNS = ["seconds_residual", "seconds_jacobian", "seconds_factorisation",
                   "seconds_solve", "seconds_contact", "seconds_error", "seconds_output"]


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


def _report(value: float) -> float:
    """Values below 1e-10 in magnitude are reported as 0, as in the paper's tables."""
    return 0.0 if abs(value) < 1e-10 else float(value)
