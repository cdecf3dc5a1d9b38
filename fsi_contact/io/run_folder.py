"""Which folders a command may write into: only new ones, empty ones, and ones it made.

Every folder fsi-contact makes (a run's, a stress map's, a benchmark's) gets a marker file,
MARKER, before anything else is written there: a JSON line that names its kind. A command
writes only into a folder that does not exist, is empty, or carries the marker of its own
kind; `--overwrite` replaces only a run folder, and only one that holds nothing but what
fsi-contact writes there. Any other folder is refused with one line, and nothing in it is
touched: a folder with a user's files in it is never emptied, however it is named.

File-system work happens on rank 0; its verdict reaches every rank (io/rank0.py).
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import os
import shutil
import socket
import time
from pathlib import Path

from .. import __version__
from ..errors import OutputError
from . import atomic
from .rank0 import on_rank0

MARKER = ".fsi-contact"
LOCK = ".running"              # host:pid of the run writing into a folder
RUN, STRESS, BENCH, WORK_PRECISION, CALIBRATION = ("run", "stress map", "benchmark",
                                                   "work-precision", "calibration")
# what fsi-contact writes into a run folder (the run, its report, its pictures, the studies
# that run it): anything else in it is a user's, and stops --overwrite
OWN = ("config.yaml", "log.txt", "summary.json", "fields.xdmf", "fields_*.xmf", "fields",
       "checkpoints", "*.csv", "report.md", "report.html", "*.png", "benchmark.json",
       "verdict.json", "stdout.txt", MARKER, LOCK, "STOP", ".*.tmp*")


def absolute(path: str | Path) -> Path:
    """`path` made absolute and normalised ('.' and '..' resolved), links kept."""
    return Path(os.path.abspath(path))


def kind_of(folder: Path) -> str | None:
    """The kind its marker names (None: no marker, not a folder fsi-contact made)."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("made_by") != "fsi-contact":
        return None
    return str(data.get("kind"))


def mark(folder: Path, kind: str) -> None:
    """Write the marker (rank 0; raises OSError)."""
    text = json.dumps({"made_by": "fsi-contact", "kind": kind, "version": __version__,
                       "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    atomic.write_text(Path(folder) / MARKER, text + "\n")


def foreign(folder: Path) -> list[str]:
    """Top-level entries of a run folder that fsi-contact does not write there."""
    return sorted(p.name for p in Path(folder).iterdir()
                  if not any(fnmatch.fnmatch(p.name, pattern) for pattern in OWN))


def _listing(names: list[str]) -> str:
    shown = ", ".join(names[:3])
    return shown + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def check_kind(folder: Path, kind: str, shown: str | None = None) -> None:
    """Refuse a folder that is not one of `kind` that fsi-contact made (rank 0)."""
    shown = shown or str(folder)
    if not Path(folder).is_dir():
        raise OutputError(f"{shown}: no such {kind} folder")
    found = kind_of(folder)
    if found != kind:
        what = f"a {found} folder" if found else "a folder no fsi-contact command made"
        raise OutputError(f"{shown}: not a {kind} folder (it is {what}: no {MARKER} "
                          f"marker of a {kind}); nothing was changed")


def in_use(folder: Path) -> str | None:
    """A message if a live process on this host (or on another: we cannot tell) writes into
    the folder (rank 0)."""
    try:
        host, pid = (Path(folder) / LOCK).read_text().strip().rsplit(":", 1)
        pid = int(pid)
    except (OSError, ValueError):
        return None
    if host == socket.gethostname():
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return None                              # a run that was killed: no longer
        except PermissionError:
            pass
    return (f"a run is still writing into it (process {pid} on {host}); stop it first "
            f"(touch {Path(folder) / 'STOP'})")


def claim(folder: Path, kind: str, shown: str | None = None) -> bool:
    """Make `folder` (or take it empty, or take it back if it is one of `kind` already) for
    a study's outputs and mark it (rank 0). Returns True if it was made or taken empty.
    Refuses (OutputError) a folder with files that fsi-contact did not put there."""
    shown = shown or str(folder)
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{shown}: exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()):
        check_kind(folder, kind, shown)
        return False
    folder.mkdir(parents=True, exist_ok=True)
    mark(folder, kind)
    return True


class NewRun:
    """The folder of a new run, never mixed into an old one's. With `overwrite` the old run
    folder is moved aside (not deleted): `keep()` deletes it once the new run has started,
    `undo()` puts it back if the new run fails before."""

    def __init__(self, outdir: Path, aside: Path | None, created: bool):
        self.outdir, self.aside, self.created = outdir, aside, created

    @classmethod
    def prepare(cls, outdir: str | Path, overwrite: bool = False,
                case: str | Path | None = None, comm=None) -> NewRun:
        shown = str(outdir)
        target = absolute(outdir)

        def job():
            aside, created = None, not target.exists()
            if target.exists() and not target.is_dir():
                raise OutputError("exists and is not a folder")
            if target.is_dir() and any(target.iterdir()):
                _may_replace(target, overwrite, case)
                aside = target.with_name(f".{target.name}.replaced-{os.getpid()}")
                target.rename(aside)
                created = True
            target.mkdir(parents=True, exist_ok=True)
            mark(target, RUN)
            return str(aside) if aside else None, created

        try:
            aside, created = on_rank0(job, comm, oserror=lambda e: (
                f"cannot make or write this folder ({e.strerror or e})"))
        except OutputError as e:
            raise OutputError(f"-o {shown}: {e}") from None
        return cls(target, Path(aside) if aside else None, created)

    def keep(self) -> None:
        """The new run has started: the old folder goes."""
        if self.aside is not None:
            on_rank0(lambda: shutil.rmtree(self.aside, ignore_errors=True))

    def undo(self, comm=None) -> None:
        """The new run failed before it started: remove what it wrote, put the old back."""
        from mpi4py import MPI

        if (comm or MPI.COMM_WORLD).rank != 0:
            return
        with contextlib.suppress(OSError):
            if self.created:
                shutil.rmtree(self.outdir)
            else:                        # an empty folder we were given: ours only go
                for name in set(os.listdir(self.outdir)) - set(foreign(self.outdir)):
                    p = self.outdir / name
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
            if self.aside is not None:
                self.aside.rename(self.outdir)


def _may_replace(target: Path, overwrite: bool, case: str | Path | None) -> None:
    """Refuse to replace a non-empty folder unless it is a run folder holding only what
    fsi-contact wrote, --overwrite was given, no run writes into it, and neither the case
    being run nor the current folder is inside it (rank 0)."""
    kind = kind_of(target)
    if kind != RUN:
        what = f"a {kind} folder" if kind else \
            f"no fsi-contact run made it; it holds {_listing(sorted(os.listdir(target)))}"
        raise OutputError(f"not a run folder ({what}); nothing was changed: give a new or "
                          "empty folder")
    if not overwrite:
        raise OutputError("holds an earlier run; choose another -o OUTDIR or pass "
                          "--overwrite to replace it")
    if message := in_use(target):
        raise OutputError(message)
    if extra := foreign(target):
        raise OutputError(f"holds {_listing(extra)}, which no fsi-contact command wrote; "
                          "--overwrite replaces nothing but a run's own files: move "
                          f"{'it' if len(extra) == 1 else 'them'} out first; nothing was "
                          "changed")
    cwd = absolute(Path.cwd())
    if cwd == target or target in cwd.parents:
        raise OutputError("is the folder you are working in (or holds it): --overwrite "
                          "would delete it from under you; run from another folder")
    if case is not None and target in absolute(case).parents:
        raise OutputError(f"holds the case being run ({case}): --overwrite would delete it; "
                          "nothing was changed")


@contextlib.contextmanager
def running(outdir: Path, comm=None):
    """Mark the folder as in use by this process while a run goes (rank 0)."""
    from mpi4py import MPI

    comm = comm or MPI.COMM_WORLD

    def take():
        (Path(outdir) / LOCK).write_text(f"{socket.gethostname()}:{os.getpid()}\n")
    on_rank0(take, comm, oserror=lambda e: f"{outdir}: cannot write ({e.strerror or e})")
    try:
        yield
    finally:
        if comm.rank == 0:
            with contextlib.suppress(OSError):
                (Path(outdir) / LOCK).unlink()


def enter(outdir: Path, fresh: bool) -> None:
    """The folder a run writes into (rank 0): a fresh run's is new, empty, or holds only
    the marker NewRun.prepare wrote (an earlier run's files are never mixed with a new
    run's); a resumed run's is a run folder."""
    outdir = Path(outdir)
    if not fresh:
        check_kind(outdir, RUN)
        return
    if outdir.is_dir():
        earlier = sorted(set(os.listdir(outdir)) - {MARKER, LOCK})
        if earlier:
            raise OutputError(f"{outdir}: holds {_listing(earlier)}: a new run goes into a "
                              "new or empty folder (or one it may replace: --overwrite)")
    outdir.mkdir(parents=True, exist_ok=True)
    if kind_of(outdir) != RUN:
        mark(outdir, RUN)
