"""File-system work done on rank 0 alone, its verdict shared by every rank.

A job that fails on rank 0 must fail on every rank, or the others wait for rank 0 in
their next collective call for ever: the error travels as a message and is raised
everywhere as OutputError (one line for the user, exit status 2).
"""

from __future__ import annotations

from ..errors import FsiContactError, OutputError


def on_rank0(job, comm=None, oserror=None):
    """Run `job()` on rank 0 and return its result on every rank. An FsiContactError or an
    OSError (described by `oserror(e)`, or as 'FILE: reason') raised there is raised on
    every rank as OutputError, or as the FsiContactError's own type."""
    from mpi4py import MPI

    comm = comm or MPI.COMM_WORLD
    result, error = None, None
    if comm.rank == 0:
        try:
            result = job()
        except FsiContactError as e:
            error = (type(e), str(e))
        except OSError as e:
            text = oserror(e) if oserror else f"{e.filename or ''}: {e.strerror or e}"
            error = (OutputError, text.lstrip(": "))
    result, error = comm.bcast((result, error), root=0)
    if error is not None:
        kind, text = error
        raise kind(text)
    return result
