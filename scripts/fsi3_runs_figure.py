"""u_y(A) over the last periods of FSI3 run folders side by side, with the 2010 refined
mean +- amplitude as the band (the bench's figure, for runs made with `fsi-contact run`).

usage: .venv/bin/python scripts/fsi3_runs_figure.py OUT.png FOLDER=LABEL [FOLDER=LABEL ...]
"""

import sys
from pathlib import Path

from fsi_contact.studies import bench


def main(argv: list[str]) -> None:
    if len(argv) < 2 or any("=" not in a for a in argv[1:]):
        sys.exit(__doc__.strip().splitlines()[-1])
    folders, labels = zip(*(a.split("=", 1) for a in argv[1:]), strict=True)
    for f in folders:
        if not (Path(f) / "series.csv").is_file():
            sys.exit(f"{f}: no series.csv (a run with output.series: true)")
    png = bench.last_periods_figure([Path(f) for f in folders], list(labels), Path(argv[0]),
                                    "uy_A_m", bench.TUREK_HRON["fsi3"].refined["uy_A_m"])
    print(f"wrote {png}")


if __name__ == "__main__":
    main(sys.argv[1:])
