"""Files that are either the old version or the new one, never half of either.

A file is written under a temporary name in the same folder, flushed to the disk (fsync),
then renamed over the old name (rename is atomic on POSIX file systems), and the folder
entry itself is synced. A kill at any moment leaves the old file or the new one.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path


def fsync_file(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):       # not every file system syncs folders
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def temporary_name(path: Path) -> Path:
    """A hidden name beside `path` that no reader takes for the real file."""
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def replace(tmp: Path, path: Path) -> None:
    """Move a complete, synced temporary file over `path`."""
    os.replace(tmp, path)
    fsync_dir(path.parent)


@contextlib.contextmanager
def replacing(path: Path):
    """Write `path` whole or not at all: yields a temporary name beside it to write; once
    that is written and closed, it is synced and renamed over `path`. If anything fails,
    the temporary file is removed and the old `path` is untouched."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        yield tmp
        fsync_file(tmp)
        replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_text(path: Path, text: str) -> None:
    """Write a text file atomically (raises OSError; the old file is then untouched)."""
    with replacing(path) as tmp, open(tmp, "w") as f:
        f.write(text)


def remove_leftovers(folder: Path) -> None:
    """Temporary files a killed run left behind (never read by anyone: hidden names)."""
    if Path(folder).is_dir():
        for p in Path(folder).glob(".*.tmp*"):
            with contextlib.suppress(OSError):
                p.unlink()


def describe(error: OSError, path: Path | str | None = None) -> str:
    """One line for a failed write: the file and the system's reason."""
    where = path if path is not None else (error.filename or "")
    reason = error.strerror or str(error)
    return f"cannot write {where}: {reason}" if where else f"cannot write: {reason}"
