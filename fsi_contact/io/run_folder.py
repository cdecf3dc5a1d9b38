"""Which folders a command may write into: only new ones, empty ones, and ones it made.

Every folder fsi-contact makes (a run's, a stress map's, a benchmark's) gets a marker file,
MARKER, before anything else is written there: a JSON line that names its kind. A command
writes only into a folder that does not exist, is empty, or carries the marker of its own
kind; `--overwrite` replaces only a run folder, and only one that holds nothing but the
files a run writes there (by their exact names): a folder with a user's file in it is never
emptied, however it is named. A folder written by fsi-contact 0.1 (which wrote no marker)
is taken as a run folder only once `fsi-contact adopt` has marked it.

File-system work happens on rank 0; its verdict reaches every rank (io/rank0.py).
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import os
import shutil
import socket
import sys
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
# what fsi-contact writes into a run folder (the run, its report and pictures, the studies
# that run it), name by name: anything else in it is a user's, and stops --overwrite
OWN = {".": ("config.yaml", "log.txt", "summary.json", "fields.xdmf", "fields_[0-9]*.xmf",
             "solver.csv", "quantities.csv", "table3.csv", "table4.csv",
             "contact_profile.csv", "series.csv", "report.md", "report.html",
             "figure2_*.png", "figure3_contact_pressure.png", "time_series.png",
             "step_history*.png", "paraview_*.png", "benchmark.json", MARKER, LOCK, "STOP",
             "fields", "checkpoints"),
       "fields": ("mesh.h5", "mesh.xmf", "t_[0-9]*.h5"),
       "checkpoints": ("step_[0-9]*.h5",)}
TEMPORARY = ".*.tmp*"           # atomic.temporary_name's, left by a killed run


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
    """Entries of a run folder (and of its fields/ and checkpoints/) that fsi-contact does
    not write there, as paths relative to it."""
    out = []
    for sub, patterns in OWN.items():
        where = Path(folder) / sub
        if not where.is_dir():
            continue                              # (a file named so is foreign: below)
        for p in sorted(where.iterdir()):
            name = p.name if sub == "." else f"{sub}/{p.name}"
            folder_of_ours = sub == "." and p.name in OWN
            if p.is_dir() != folder_of_ours or not any(
                    fnmatch.fnmatchcase(p.name, pattern) for pattern in (*patterns, TEMPORARY)):
                out.append(name)
    return out


def _listing(names: list[str]) -> str:
    shown = ", ".join(names[:3])
    return shown + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def _looks_like_an_earlier_run(folder: Path) -> bool:
    """What fsi-contact 0.1 left in a run folder (it wrote no marker)."""
    return (Path(folder) / "config.yaml").is_file() and (
        (Path(folder) / "log.txt").is_file() or (Path(folder) / "checkpoints").is_dir())


def check_kind(folder: Path, kind: str, shown: str | None = None) -> None:
    """Refuse a folder that is not one of `kind` that fsi-contact made (rank 0)."""
    shown = shown or str(folder)
    if not Path(folder).is_dir():
        raise OutputError(f"{shown}: no such {kind} folder")
    found = kind_of(folder)
    if found == kind:
        return
    if found:
        raise OutputError(f"{shown}: not a {kind} folder (it is a {found} folder); nothing "
                          "was changed")
    hint = ""
    if kind == RUN and _looks_like_an_earlier_run(folder):
        hint = (f"; if fsi-contact 0.1 wrote it (it wrote no marker), mark it as a run "
                f"folder first: fsi-contact adopt {shown}")
    raise OutputError(f"{shown}: not a {kind} folder (no {MARKER} marker: no fsi-contact "
                      f"command made it){hint}; nothing was changed")


def adopt(folder: Path, shown: str | None = None) -> None:
    """Mark a run folder of fsi-contact 0.1 as a run folder (rank 0)."""
    shown = shown or str(folder)
    if not Path(folder).is_dir():
        raise OutputError(f"{shown}: no such run folder")
    if kind_of(folder):
        raise OutputError(f"{shown}: is a {kind_of(folder)} folder already")
    if not _looks_like_an_earlier_run(folder):
        raise OutputError(f"{shown}: does not look like a run folder (no config.yaml and "
                          "log.txt or checkpoints/): not marked")
    mark(folder, RUN)


def in_use(folder: Path) -> str | None:
    """A message if a live process on this host (or on another: we cannot tell) writes into
    the folder (rank 0)."""
    try:
        host, pid = (Path(folder) / LOCK).read_text().strip().rsplit(":", 1)
        pid = int(pid)
    except (OSError, ValueError):
        return None
    if host == socket.gethostname() and not _alive(pid):
        return None                                 # a run that was killed: no longer
    return (f"a run is still writing into it (process {pid} on {host}); stop it first "
            f"(touch {Path(folder) / 'STOP'})")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def take_lock(folder: Path) -> None:
    """Say that this process writes into the folder (rank 0): refused if a live process
    does already; a killed run's lock is taken over."""
    path = Path(folder) / LOCK
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            if message := in_use(folder):
                raise OutputError(message) from None
            path.unlink(missing_ok=True)             # a killed run's
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{socket.gethostname()}:{os.getpid()}\n")
        return
    raise OutputError(f"{folder}: another run took it at the same moment")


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
    """The folder of a new run, never mixed into an old one's, and held by this run (its
    lock) from the moment it is made. With `overwrite` the old run folder is moved aside
    (not deleted): `keep()` deletes it once the new run has started, `undo()` puts it back
    if the new run fails before."""

    def __init__(self, outdir: Path, aside: Path | None, created: bool, comm):
        self.outdir, self.aside, self.created, self.comm = outdir, aside, created, comm
        self.kept = False

    @classmethod
    def prepare(cls, outdir: str | Path, overwrite: bool = False,
                case: str | Path | None = None, comm=None) -> NewRun:
        from mpi4py import MPI

        comm = comm or MPI.COMM_WORLD
        shown = str(outdir)
        target = absolute(outdir)

        def job():
            _no_hidden_earlier_run(target)
            aside, created = None, not target.exists()
            if target.is_symlink():
                raise OutputError("is a symbolic link: give the folder it points to")
            if target.exists() and not target.is_dir():
                raise OutputError("exists and is not a folder")
            if target.is_dir() and any(target.iterdir()):
                _may_replace(target, overwrite, case)
                aside = target.with_name(f".{target.name}.replaced-{os.getpid()}")
                target.rename(aside)
                created = True
            made = cls(target, aside, created, comm)
            try:
                if created:
                    target.mkdir(parents=True)       # not exist_ok: it is ours, or refused
                take_lock(target)
                mark(target, RUN)
            except FileExistsError:
                made._put_back(new_is_ours=False)
                raise OutputError("another run made it at the same moment") from None
            except BaseException:
                made._put_back()
                raise
            return str(aside) if aside else None, created

        try:
            aside, created = on_rank0(job, comm, oserror=lambda e: (
                f"cannot make or write this folder ({e.strerror or e})"))
        except OutputError as e:
            raise OutputError(f"-o {shown}: {e}") from None
        return cls(target, Path(aside) if aside else None, created, comm)

    def keep(self) -> None:
        """The new run has started: the old folder goes."""
        self.kept = True
        if self.aside is not None:
            on_rank0(lambda: shutil.rmtree(self.aside, ignore_errors=True), self.comm)

    def undo(self) -> None:
        """The new run failed before it started: remove what it wrote, put the old back
        (what went wrong then is said, not raised: the failure that led here is the one
        to report)."""
        if self.comm.rank == 0:
            try:
                self._put_back()
            except OutputError as e:
                print(f"fsi-contact: warning: {e}", file=sys.stderr, flush=True)

    def _put_back(self, new_is_ours: bool = True) -> None:
        """Rank 0. Renames first (each all or nothing), deleting last: whatever fails in
        the deleting, the old run is back under its name."""
        trash = self.outdir.with_name(f".{self.outdir.name}.failed-{os.getpid()}")
        with contextlib.suppress(OSError):
            if new_is_ours and self.created:
                if self.outdir.exists():
                    self.outdir.rename(trash)
            elif new_is_ours:                    # an empty folder we were given: ours go
                for name in set(os.listdir(self.outdir)) - set(foreign(self.outdir)):
                    p = self.outdir / name
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
        if self.aside is not None:
            try:
                self.aside.rename(self.outdir)
            except OSError as e:
                raise OutputError(f"{self.outdir}: the run it was to replace could not be put "
                                  f"back ({e.strerror or e}): it is kept in {self.aside}") \
                    from None
        shutil.rmtree(trash, ignore_errors=True)


def _no_hidden_earlier_run(target: Path) -> None:
    """An --overwrite killed during set-up (SIGKILL: no undo) leaves the earlier run under
    a hidden name beside the folder: say so rather than replace the folder again."""
    for aside in target.parent.glob(f".{target.name}.replaced-*"):
        pid = aside.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            raise OutputError(f"an earlier --overwrite of it was killed during set-up, and "
                              f"the run it was replacing is kept in {aside}: put it back "
                              f"(rm -r {target} && mv {aside} {target}) or delete it first")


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
    cwd, real = Path(os.path.realpath(Path.cwd())), Path(os.path.realpath(target))
    if cwd == real or real in cwd.parents:
        raise OutputError("is the folder you are working in (or holds it): --overwrite "
                          "would delete it from under you; run from another folder")
    if case is not None and real in Path(os.path.realpath(case)).parents:
        raise OutputError(f"holds the case being run ({case}): --overwrite would delete it; "
                          "copy it out of the folder first; nothing was changed")


@contextlib.contextmanager
def running(outdir: Path, comm=None, taken: bool = False):
    """The folder is in use by this process while a run goes (its lock: taken here, or
    already by NewRun.prepare when `taken`), released at the end (rank 0)."""
    from mpi4py import MPI

    comm = comm or MPI.COMM_WORLD
    if not taken:
        on_rank0(lambda: take_lock(outdir), comm,
                 oserror=lambda e: f"{outdir}: cannot write ({e.strerror or e})")
    try:
        yield
    finally:
        if comm.rank == 0:
            with contextlib.suppress(OSError):
                (Path(outdir) / LOCK).unlink()


def enter(outdir: Path, fresh: bool) -> None:
    """The folder a run writes into (rank 0): a fresh run's is new, empty, or holds only
    the marker and lock NewRun.prepare wrote (an earlier run's files are never mixed with a
    new run's); a resumed run's is a run folder."""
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
