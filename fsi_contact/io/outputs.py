"""One output folder per run: config.yaml, log.txt, solver.csv, quantities.csv, fields.xdmf.

Every row is flushed when written, each output time's fields go to a file of their own
behind an atomically rewritten index, so a run that stops, however it stops, keeps
everything it wrote up to then, readable. A failed write (full disk) never raises on rank 0
alone: it is recorded (WriteFailures) and the time loop stops every rank together.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from dolfinx import fem

from ..errors import OutputError
from .atomic import remove_leftovers, replacing
from .failures import WriteFailures
from .gathered import GatheredMesh, NodalValues
from .terminal import on_a_terminal
from .xdmf_index import Entry, Item, Mesh, XdmfIndex, dataset_name


def quiet_compiler_logs() -> None:
    """Keep the form compiler's INFO lines ("building 'libffcx_forms_...'") off the terminal:
    FFCx installs a stderr handler on the root logger and the C build logs at INFO."""
    for handler in logging.getLogger().handlers:
        handler.setLevel(logging.WARNING)


class RunLog:
    """Messages to the terminal and log.txt (rank 0); a progress line that updates in place."""

    def __init__(self, path: Path | None, comm, quiet: bool = False,
                 failures: WriteFailures | None = None):
        self.comm, self.quiet, self.path = comm, quiet, path
        self.failures = failures or WriteFailures()
        self.file = None
        if path is not None and comm.rank == 0:
            try:
                self.file = open(path, "a")  # noqa: SIM115
            except OSError as e:
                self.failures.record(e, path)
        self._progress_open = False
        self._last_progress = 0.0

    def __call__(self, message: str) -> None:
        if self.comm.rank != 0:
            return
        self._end_progress()
        if not self.quiet:
            self._terminal(lambda: print(message, flush=True))
        if self.file:
            try:
                self.file.write(message + "\n")
                self.file.flush()
            except OSError as e:
                self.failures.record(e, self.path)
                self._drop()

    def progress(self, line: str, force: bool = False) -> None:
        """One updating line on a terminal; on a pipe, a line every 10 s at most."""
        if self.comm.rank != 0 or self.quiet:
            return
        now = time.monotonic()
        if on_a_terminal():
            self._terminal(lambda: (sys.stdout.write("\r" + line[:150].ljust(150)),
                                    sys.stdout.flush()))
            self._progress_open = not self.quiet
        elif force or now - self._last_progress > 10.0:
            self._terminal(lambda: print(line, flush=True))
            self._last_progress = now

    def step(self, trial, info, verdict, run, t_start: float, end: float, adaptive: bool,
             transient: bool = True) -> None:
        """The progress line after an accepted step: where, how, and the time left (from
        the simulated time done this session; none from its first 1 %, where an adaptive
        run's steps are 1e-8 of it)."""
        wall = run.wall()
        done = run.t - t_start
        eta = wall * (end - run.t) / done if done >= 0.01 * (end - t_start) else math.nan
        order = ("gen-alpha  " if trial.weight != 1.0 else f"BDF{trial.order}  ") \
            if transient else ""
        err = f"err {verdict.error:.2f}  " if verdict and math.isfinite(verdict.error) \
            and adaptive else ""
        self.progress(f"step {run.steps}  t = {run.t:.5g} / {end:g} s  dt = {trial.h:.3g} s  "
                      f"{order}Newton {info.iterations}  {err}rejected {run.rejected}  "
                      f"elapsed {_clock(wall)}  left ~{_clock(eta)}")

    def _end_progress(self) -> None:
        if self._progress_open:
            self._progress_open = False
            self._terminal(lambda: sys.stdout.write("\n"))

    def _terminal(self, write) -> None:
        """A terminal or pipe that went away (ssh dropped, `| head`, the parent process
        killed) must not stop the run: messages go on in log.txt only."""
        try:
            write()
        except OSError:
            self.quiet, self._progress_open = True, False
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (Python's exit flush too)
            if self.file:
                with contextlib.suppress(OSError):
                    self.file.write("(the terminal went away: messages go on here only)\n")

    def _drop(self) -> None:
        with contextlib.suppress(OSError):
            self.file.close()
        self.file = None

    def close(self) -> None:
        self._end_progress()
        if self.file:
            self._drop()


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


class FieldWriter:
    """fields.xdmf, an index over fields/t_NNNNNN.h5 (one file per output time): velocity,
    displacement and pressure at the mesh nodes, contact and cell fields.

    ParaView: open fields.xdmf, then Warp By Vector with `displacement` shows the deformed
    configuration (the mesh is stored once, fields/mesh.h5, in the reference
    configuration). Values are gathered on rank 0 in gmsh's numbering (io/gathered.py) and
    written with h5py, so the files do not depend on the number of ranks (a run resumed on
    another number fits the mesh written before). Each file is written under a temporary
    name and renamed once complete and synced; then the index is rewritten atomically
    (io/xdmf_index.py): a kill at any moment leaves a readable index of complete files.
    """

    NAMES = {"v": "velocity", "d": "displacement", "p": "pressure"}

    def __init__(self, path: Path, problem, failures: WriteFailures | None = None,
                 resume_count: int | None = None):
        self.path, self.problem = Path(path), problem
        self.folder = self.path.parent / "fields"
        self.failures = failures or WriteFailures()
        self.comm = problem.mesh.comm
        self.closed = False
        self.mesh = GatheredMesh(problem.mesh)
        self.nodal = {n: NodalValues(self.mesh, () if n == "p" else (2,))
                      for n in problem.names}
        self.contact_fields = None
        self.cell_fields = []        # DG0 derived fields, set by the simulation
        if problem.contact is not None:
            S = problem.contact.scalar_space
            self.contact_fields = [(name, fem.Function(S)) for name in ("contact_pressure",
                                                                         "gap")]
            self.scalar = NodalValues(self.mesh)
        self.index = XdmfIndex(self.path)      # kept on rank 0
        self.count = 0                          # output times listed, on every rank
        if resume_count is None:
            self._run(self._write_mesh)
        else:
            self._run(lambda: self._resume(resume_count))
            if self.closed:
                raise OutputError(f"{self.path}: cannot be continued ({self.failures.first})")
            self.count = resume_count

    def _run(self, job) -> None:
        """A write on rank 0; a failure there closes the writer on every rank and is
        recorded for the time loop, never raised on rank 0 alone."""
        error = None
        if not self.closed and self.comm.rank == 0:
            try:
                job()
            except OSError as e:
                error = e.strerror or str(e)
        error = self.comm.bcast(error, root=0)
        if error is not None:
            self.failures.first = self.failures.first or f"cannot write {self.path}: {error}"
            self.closed = True

    def _h5(self, name: str, datasets: dict) -> None:
        """Rank 0: one complete, synced HDF5 file under its final name."""
        import h5py

        with replacing(self.folder / name) as tmp, h5py.File(tmp, "w") as f:
            for key, value in datasets.items():
                f[key] = value

    def _write_mesh(self) -> None:
        m = self.mesh
        self.folder.mkdir(exist_ok=True)
        self._h5("mesh.h5", {"Mesh/mesh/geometry": m.x,
                             "Mesh/mesh/topology": m.topology.astype(np.int32)})
        self.index.mesh = Mesh("fields/mesh.h5", m.cell_type, m.topology.shape, m.x.shape)
        self.index.write()

    def _resume(self, n: int) -> None:
        """Continue the index of an earlier run: its first n output times are kept, the
        files of later ones (written after the checkpoint) are removed."""
        remove_leftovers(self.folder)
        self.index = XdmfIndex.read(self.path)
        if len(self.index.entries) < n:
            raise OSError(f"it lists {len(self.index.entries)} output times, the checkpoint "
                          f"expects {n}")
        if self.index.mesh.nodes[0] != self.mesh.x.shape[0]:
            raise OSError("its mesh is not this run's")
        for file in self.index.truncate(n):
            with contextlib.suppress(OSError):
                (self.path.parent / file).unlink()
        self.index.write()

    def write(self, t: float) -> None:
        if self.closed:
            return
        p = self.problem
        data = {}                                 # name -> (center, values on rank 0)
        for name, nodal in self.nodal.items():
            data[self.NAMES[name]] = ("Node", nodal.values(p.part(name)))
        for f in self.cell_fields:
            data[f.name] = ("Cell", self.mesh.cells(f.x.array[:, None]))
        if self.contact_fields is not None:
            (_, pressure), (_, gap) = self.contact_fields
            p.contact.nodal_fields(pressure, gap)
            for name, f in self.contact_fields:
                data[name] = ("Node", self.scalar.values(f))
        self._run(lambda: self._publish(t, data))
        if not self.closed:
            self.count += 1

    def _publish(self, t: float, data: dict) -> None:
        name = f"t_{self.count:06d}.h5"
        key = dataset_name(t)
        self._h5(name, {f"Function/{n}/{key}": v for n, (_, v) in data.items()})
        self.index.append(Entry(t, f"fields/{name}", [
            Item(n, center, v.shape, f"/Function/{n}/{key}") for n, (center, v) in
            data.items()]))
