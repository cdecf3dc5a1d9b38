"""`fsi-contact paraview OUTDIR`: pictures of a run in Debian's ParaView (pvbatch).

paraview_views.py runs inside ParaView's own Python under xvfb-run (rendering needs an X
server); this side picks the times (the run's own output times unless asked for others,
and says which asked-for times the run did not write) and checks the folder first.
Not named paraview.py: pvbatch puts the script's folder first on sys.path, where a
paraview.py would hide ParaView's own package.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..io.run_folder import RUN, check_kind
from ..io.xdmf_index import XdmfIndex

MAX_DEFAULT_TIMES = 6     # a run with fields every step has thousands of output times


def choose_times(written: list[float], asked: list[float] | None
                 ) -> tuple[list[float], list[float]]:
    """(times to draw, asked-for times the run did not write). Default: every output time
    after t = 0 (t = 0 alone if that is all), or MAX_DEFAULT_TIMES of them evenly spread
    with the last one."""
    written = sorted(written)
    if asked is None:
        later = [t for t in written if t > 0] or written
        if len(later) > MAX_DEFAULT_TIMES:
            picks = np.linspace(0, len(later) - 1, MAX_DEFAULT_TIMES).round().astype(int)
            later = [later[i] for i in picks]
        return later, []
    tol = 1e-9 * max(1.0, max(map(abs, written), default=1.0))
    found = [min(written, key=lambda w: abs(w - t)) for t in asked]
    keep = [w for t, w in zip(asked, found, strict=True) if abs(w - t) <= tol]
    skipped = [t for t, w in zip(asked, found, strict=True) if abs(w - t) > tol]
    return list(dict.fromkeys(keep)), skipped


def pictures(outdir: Path, asked: list[float] | None = None
             ) -> tuple[list[Path], list[float], list[float]]:
    """Draw the run's fields: (PNG files, times drawn, asked-for times skipped)."""
    outdir = Path(outdir).resolve()              # the XDMF reader needs absolute paths
    check_kind(outdir, RUN)
    index = outdir / "fields.xdmf"
    if not index.is_file():
        raise OutputError(f"{outdir}: the run wrote no fields.xdmf (output.fields: false?)")
    written = [e.t for e in XdmfIndex.read(index).entries]
    times, skipped = choose_times(written, asked)
    if not times:
        raise OutputError(f"{outdir}: none of the times asked for is an output time of the "
                          f"run (it wrote {_times(written)} s)")
    missing = [exe for exe in ("pvbatch", "xvfb-run") if shutil.which(exe) is None]
    if missing:
        raise OutputError(f"paraview: {', '.join(missing)} not found; "
                          "`make setup` installs ParaView and xvfb")
    script = Path(__file__).with_name("paraview_views.py")
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", "pvbatch", str(script),
           str(outdir), *map(repr, times)]
    for _ in range(2):
        # pvbatch under xvfb-run aborts now and then (about 1 run in 5 in a full test
        # session, never twice in a row): one more try before calling it a failure
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode == 0:
            break
    pngs = [Path(line) for line in result.stdout.splitlines() if line.endswith(".png")]
    if result.returncode != 0 or not pngs:
        tail = (result.stdout + result.stderr).strip().splitlines()[-1:] or ["no output"]
        raise OutputError(f"paraview: pvbatch failed: {tail[0]}")
    return pngs, times, skipped


def _times(values: list[float]) -> str:
    shown = ", ".join(f"{t:g}" for t in values[:8])
    return shown + (f", ... {values[-1]:g} ({len(values)} in all)" if len(values) > 8 else "")
