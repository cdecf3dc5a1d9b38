"""`fsi-contact run|resume ... --ranks N`: the same command on N MPI ranks, under mpirun.

Three things a bare `mpirun -n N fsi-contact ...` does badly are done here instead:
- Open MPI prints a dozen-line banner after any rank exits non-zero, so a one-line error
  is buried: mpirun runs with -q, which keeps the exit status and drops the banner;
- mpirun answers Ctrl-C or SIGTERM with SIGTERM to the ranks and SIGKILL one second later,
  too soon for a clean stop: the first such signal is passed on as SIGUSR1, which mpirun
  forwards untouched and the run takes as a stop request (a second one stops at once);
- a rank's stdout is a pseudo-terminal whatever mpirun's own is: the ranks are told
  whether the progress line may update in place (a terminal) or is written as lines.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

from .errors import ConfigError
from .io.terminal import PROGRESS

STOPS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def without_ranks(argv: list[str]) -> list[str]:
    """The command line without its --ranks option."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--ranks":
            skip = True
        elif not a.startswith("--ranks="):
            out.append(a)
    return out


def launch(argv: list[str], ranks: int) -> int:
    """Run `fsi-contact ARGV` (without --ranks) on `ranks` ranks; its exit status."""
    mpirun = shutil.which("mpirun")
    if mpirun is None:
        raise ConfigError("--ranks: mpirun not found (`make setup` installs Open MPI)")
    cmd = [mpirun, "-q", "-n", str(ranks)]
    if ranks > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    cmd += [sys.executable, "-m", "fsi_contact.cli", *without_ranks(argv)]
    env = dict(os.environ, **{PROGRESS: "tty" if sys.stdout.isatty() else "lines"})
    # its own session: a Ctrl-C on the terminal reaches this process only, not mpirun
    proc = subprocess.Popen(cmd, env=env, start_new_session=True)
    asked: list[int] = []

    def forward(signum, frame):
        asked.append(signum)
        proc.send_signal(signal.SIGUSR1 if len(asked) == 1 else signal.SIGTERM)

    previous = {s: signal.signal(s, forward) for s in STOPS}
    try:
        while True:
            try:
                status = proc.wait()
                break
            except KeyboardInterrupt:      # not with the handler above; to be sure
                continue
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if asked and status == 128 + signal.SIGUSR1:
        status = 128 + asked[0]            # the stop the user asked for, as without MPI
    return status
