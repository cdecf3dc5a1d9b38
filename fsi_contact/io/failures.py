"""The first failed write of a run, kept until every rank can stop together."""

from __future__ import annotations

from .atomic import describe


class WriteFailures:
    """The first failed write of a run (full disk, folder gone, ...). Rank 0 writes the text
    outputs alone, so it must not raise there (the other ranks would wait for it in the next
    collective call): it records the failure, writes nothing more, and the time loop stops
    every rank together at its next safe point."""

    def __init__(self):
        self.first: str | None = None

    def record(self, error: OSError, path) -> None:
        if self.first is None:
            self.first = describe(error, path)
