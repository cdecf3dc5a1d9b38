"""Whether the progress line may update in place: is stdout a terminal?"""

from __future__ import annotations

import os
import sys

PROGRESS = "FSI_CONTACT_PROGRESS"     # tty | lines: how the progress line is written


def on_a_terminal() -> bool:
    """Whether stdout is a terminal that an updating line suits. Under mpirun a rank's
    stdout is a pseudo-terminal whatever mpirun's own is (a batch log file too), so there
    it is not, unless the launcher says so (`fsi-contact run --ranks N` does)."""
    said = os.environ.get(PROGRESS)
    if said in ("tty", "lines"):
        return said == "tty"
    if any(k in os.environ for k in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK")):
        return False
    return sys.stdout.isatty()
