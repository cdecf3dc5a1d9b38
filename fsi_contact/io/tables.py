"""CSV tables of a run: written a flushed row at a time (rank 0), read back as columns.

One writer and one reader for every table fsi-contact writes (solver.csv, quantities.csv,
table3.csv, ...) and the studies read: numbers at full precision (they read back as the
same doubles), other columns as strings.
"""

from __future__ import annotations

import contextlib
import csv
import math
from pathlib import Path

import numpy as np

from ..errors import OutputError
from .failures import WriteFailures


def read_table(path: Path) -> dict[str, np.ndarray]:
    """A CSV file as columns: numbers as floats (an empty cell as NaN), other columns as
    strings; {} for a file with no rows (a header only: a run that stopped before any)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        rows = [r for r in reader if len(r) == len(header)]
    if not rows:
        return {}
    out = {}
    for k, name in enumerate(header):
        values = [r[k] for r in rows]
        try:
            out[name] = np.array([float(v) if v != "" else math.nan for v in values])
        except ValueError:
            out[name] = np.array(values)
    return out


def read_rows(path: Path) -> list[dict]:
    """A CSV file as rows {column: value} (numbers as floats); [] if there is no file."""
    if not Path(path).is_file():
        return []
    table = read_table(path)
    n = len(next(iter(table.values()), []))
    return [{name: (float(col[i]) if col.dtype.kind == "f" else str(col[i]))
             for name, col in table.items()} for i in range(n)]


class CsvTable:
    """A CSV file with a fixed header, one flushed row per call (rank 0). Numbers are
    written at full precision (they round-trip to the same double).

    `resume_at`: continue a file written by an earlier run of the same case, cut back to
    that many bytes (what it held at the checkpoint): rows written after the checkpoint
    are written again by the resumed run, so none is missing and none is doubled. A file
    with fewer columns (a checkpoint of an earlier version) goes on with its own."""

    def __init__(self, path: Path, columns: list[str], comm,
                 failures: WriteFailures | None = None, resume_at: int | None = None):
        self.columns, self.path = columns, path
        self.failures = failures or WriteFailures()
        self.file = None
        if comm.rank != 0:
            return
        try:
            if resume_at is None:
                self.file = open(path, "w", newline="")  # noqa: SIM115
                self.writer = csv.writer(self.file)
                self.writer.writerow(columns)
            else:
                self.file = open(path, "r+", newline="")  # noqa: SIM115
                header = self.file.readline().rstrip("\r\n").split(",")
                if header != columns:
                    if not set(header) <= set(columns):
                        raise OutputError(f"{path}: its columns are not this run's")
                    self.columns = header      # an earlier version's file: its own columns
                self.file.seek(resume_at)
                self.file.truncate()
                self.writer = csv.writer(self.file)
            self.file.flush()
        except OSError as e:
            self.failures.record(e, path)
            self.file = None

    def write(self, row: dict) -> None:
        if self.file:
            try:
                self.writer.writerow([_fmt(row[c]) for c in self.columns])
                self.file.flush()
            except OSError as e:
                self.failures.record(e, self.path)
                self.close()

    def size(self) -> int:
        """Bytes written so far (rank 0; 0 elsewhere)."""
        return self.file.tell() if self.file else 0

    def close(self) -> None:
        if self.file:
            with contextlib.suppress(OSError):
                self.file.close()
            self.file = None


def _fmt(value) -> str:
    if isinstance(value, float):
        return repr(value + 0.0)     # + 0.0 turns -0.0 into 0; repr: shortest exact digits
    return str(value)
