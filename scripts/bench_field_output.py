"""The cost of one output time (fields, tables, quantities) against the run's length.

    .venv/bin/python -P scripts/bench_field_output.py [CASE.yaml] [N]

Sets the case up once (default: Turek-Hron CSM3, 1,460 unknowns) in a scratch folder, then
writes N output times (default 2,000) of its state one after another, as a run with
fields at every output time does, timing each. Prints the median seconds of an output
time in the first and the last 10 % and their ratio: 1 is a flat cost. Only the output is
timed (no solve), so any commit can be measured side by side the same way (checkout, then
this script from the new commit's scripts/).
"""

import statistics
import sys
import tempfile
import time
from pathlib import Path

from mpi4py import MPI

from fsi_contact import config
from fsi_contact.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    case = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "configs/turek_hron_csm3.yaml"
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 2000
    with tempfile.TemporaryDirectory() as scratch:
        cfg = config.load(case, ["output.interval=0.005"])
        sim = Simulation(cfg, Path(scratch) / "run", MPI.COMM_SELF, quiet=True)
        write = getattr(sim, "write_output", None) or sim.outputs.write   # any version
        seconds = []
        for k in range(n):
            t0 = time.perf_counter()
            write(0.005 * (k + 1))
            seconds.append(time.perf_counter() - t0)
        tenth = max(n // 10, 1)
        first, last = statistics.median(seconds[:tenth]), statistics.median(seconds[-tenth:])
        print(f"{case.name}: {n} output times, {sim.problem.W.dofmap.index_map.size_global} "
              f"unknowns; median s per output time: first 10 % {first:.4f}, last 10 % "
              f"{last:.4f}, ratio {last / first:.2f}; total {sum(seconds):.1f} s")


if __name__ == "__main__":
    main()
