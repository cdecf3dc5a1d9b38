"""Stop requests: SIGINT (Ctrl-C), SIGTERM, SIGHUP (the terminal closed), SIGUSR1 or a
file OUTDIR/STOP.

A handler only records the request; the time loop looks at it once per step, at a safe
point, where every rank agrees through one allreduce (under mpirun a signal reaches the
ranks at different moments, or only some of them), so all ranks stop at the same step and
none is left waiting in a collective call. A second Ctrl-C stops at once; further SIGTERMs
are ignored while stopping (mpirun sends one to every rank when the first rank exits).

Under mpirun: Open MPI's mpirun answers SIGINT/SIGTERM by sending SIGTERM to the ranks and
SIGKILL one second later, too soon for a clean stop; it forwards SIGUSR1 untouched. So stop
an MPI run with `kill -USR1 <mpirun pid>`, by signalling the ranks themselves (what batch
schedulers do), or with `touch OUTDIR/STOP`.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from pathlib import Path

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc  # noqa: F401 (initialised first: it installs its own handlers)

# PETSc's handlers turn SIGPIPE and SIGHUP into MPI_Abort: a run whose terminal or pipe
# went away (ssh dropped, `| head`, a killed parent process) died at its next message,
# with nothing saved. SIGPIPE is ignored again, as Python does (a write to the closed pipe
# then fails, and RunLog goes on in log.txt only); SIGHUP is a stop request below.
signal.signal(signal.SIGPIPE, signal.SIG_IGN)

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGUSR1)
STOP_FILE = "STOP"
STOP_FILE_STATUS = 130        # exit status of a run stopped by OUTDIR/STOP (as for Ctrl-C)


def signal_name(signum: int) -> str:
    with contextlib.suppress(ValueError):
        return signal.Signals(signum).name
    return f"signal {signum}"


class StopRequests:
    """Context manager: record stop signals while a run is on (main thread only). Nested
    use (the command line around set-up and run, the run itself) shares one record."""

    _active: StopRequests | None = None

    def __init__(self, announce=None):
        self.announce = announce
        self._signum = 0
        self._outer: StopRequests | None = None
        self._previous = {}

    @property
    def signum(self) -> int:
        return self._outer.signum if self._outer is not None else self._signum

    def __enter__(self) -> StopRequests:
        outer = StopRequests._active
        if outer is not None and outer is not self:
            self._outer = outer
            if self.announce is not None:
                outer.announce = self.announce      # messages go to the run's log
            return self
        StopRequests._active = self
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._outer is not None:
            self._outer = None
            return
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}
        StopRequests._active = None

    def _handle(self, signum, frame) -> None:
        if self._signum:
            return
        self._signum = signum
        hint = ""
        if signum == signal.SIGINT:       # a second Ctrl-C acts at once (KeyboardInterrupt)
            signal.signal(signum, signal.default_int_handler)
            hint = " (Ctrl-C again stops at once)"
        if self.announce is not None:
            self.announce(f"{signal_name(signum)} received: stopping after this step{hint}")


def agree(comm, signum: int, stop_file: Path | None, write_failed: bool,
          wall_due: bool) -> tuple[int, bool, bool, bool]:
    """The one collective call per step: (signal, STOP file, write failure, wall-clock
    checkpoint due), each the maximum over the ranks. Rank 0 alone looks at the file
    system."""
    stop = comm.rank == 0 and stop_file is not None and stop_file.exists()
    local = np.array([signum, stop, write_failed, wall_due], dtype=np.int64)
    flags = np.empty_like(local)
    comm.Allreduce(local, flags, op=MPI.MAX)
    return int(flags[0]), bool(flags[1]), bool(flags[2]), bool(flags[3])
