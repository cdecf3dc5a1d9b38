"""fsi-contact command line: validate | mesh | run, each the same under mpirun.

Errors the user can fix print one line on rank 0 and exit with the error's status
(2 for bad input); tracebacks are for bugs only.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from . import __version__, config
from .errors import FsiContactError


def _rank() -> int:
    from mpi4py import MPI

    return MPI.COMM_WORLD.rank


def say(*lines: str, file=None) -> None:
    """Print on rank 0 only."""
    if _rank() == 0:
        print(*lines, sep="\n", file=file or sys.stdout, flush=True)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fsi-contact",
        description="Monolithic fluid-structure interaction with contact (FEniCSx).")
    p.add_argument("--version", action="version", version=f"fsi-contact {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def case(sp):
        sp.add_argument("case", metavar="CASE.yaml", help="case config")
        sp.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY.PATH=VALUE", help="override a config key (repeatable)")

    sp = sub.add_parser("validate", help="check a case config and print it fully resolved")
    case(sp)
    sp = sub.add_parser("mesh", help="build the case's mesh, check its tags, report counts")
    case(sp)
    sp.add_argument("-o", "--output", metavar="FILE.msh", help="write the gmsh mesh here")
    sp = sub.add_parser("run", help="run a case")
    case(sp)
    sp.add_argument("-o", "--output", metavar="OUTDIR",
                    help="output folder (default: results/<case name>)")
    sp.add_argument("--overwrite", action="store_true",
                    help="replace an existing output folder (otherwise refused)")
    sp = sub.add_parser("report", help="report.md (+ html, figures) in each run folder")
    sp.add_argument("outdirs", nargs="+", metavar="OUTDIR")
    sp.add_argument("--no-figures", action="store_true", help="tables and claims only")
    sp = sub.add_parser("paraview", help="ParaView pictures of a run (pvbatch under xvfb)")
    sp.add_argument("outdir", metavar="OUTDIR")
    sp.add_argument("--times", type=float, nargs="+", default=[1.0, 5.0, 10.0])
    sp = sub.add_parser("calibrate", help="grid search of the paper's unknown geometry (slow)")
    sp.add_argument("-o", "--output", default="results/calibration/calibration.csv",
                    metavar="FILE.csv")
    sp = sub.add_parser("bench", help="benchmarks against published values (slow)")
    sp.add_argument("suite", choices=["turek", "work-precision"],
                    help="turek: Turek-Hron CFD1-3, CSM1-3, FSI1-3 against the published "
                         "values; work-precision: run time against error, in time and space")
    sp.add_argument("--cases", nargs="+", metavar="CASE",
                    choices=["cfd1", "cfd2", "cfd3", "csm1", "csm2", "csm3", "fsi1", "fsi2",
                             "fsi3"],
                    help="turek: cases (default: the steady ones, cfd1 cfd2 csm1 csm2 fsi1; "
                         "cfd3 csm3 fsi2 fsi3 are periodic and long)")
    sp.add_argument("--levels", type=int, nargs="+", default=[0, 1],
                    help="turek: mesh refinement levels (default: 0 1)")
    sp.add_argument("--dt", type=float, nargs="+", metavar="SECONDS",
                    help="turek, periodic cases: fixed BDF steps, one run per value")
    sp.add_argument("--rtol", type=float, nargs="+",
                    help="turek, periodic cases: adaptive BDF tolerances, one run per value "
                         "(with neither --dt nor --rtol: each config's own time settings)")
    sp.add_argument("--end", type=float, metavar="SECONDS",
                    help="turek, periodic cases: end time (default: each config's)")
    sp.add_argument("--window", type=float, metavar="SECONDS",
                    help="turek, periodic cases: seconds analysed at the end of each run "
                         "(default: 3; CSM3: 4)")
    sp.add_argument("--tolerance", type=float,
                    help="turek: largest drift of the periods' amplitude and mean, relative "
                         "to the amplitude, still called periodic (default: 0.01; CSM3 0.02)")
    sp.add_argument("--ranks", type=int, default=1,
                    help="turek: MPI ranks of each run (mpirun -n RANKS; default 1)")
    sp.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY.PATH=VALUE",
                    help="turek: override a config key in every run (repeatable; part of "
                         "the run's name, so it is a run of its own)")
    sp.add_argument("--rerun", action="store_true",
                    help="turek: run again the runs that did not finish (default: keep them)")
    sp.add_argument("--scenes", nargs="+", choices=["seed", "csm3", "fsi1", "seed_undamped"],
                    help="work-precision: scenes (default: all)")
    sp.add_argument("--quick", action="store_true",
                    help="work-precision: a short smoke run of the machinery")
    sp.add_argument("--no-space", action="store_true", help="work-precision: time only")
    sp.add_argument("--limit", type=float, metavar="SECONDS",
                    help="wall-time limit of each run (default: work-precision 7200, "
                         "turek 21600)")
    sp.add_argument("-o", "--output", metavar="DIR",
                    help="the benchmark's folder (default results/bench/turek or "
                         "results/bench/work-precision); runs go to DIR/runs/<case>/<run>, "
                         "a run already there is read, not run again")
    return p


def cmd_bench(args) -> int:
    if args.suite == "work-precision":
        if _rank() != 0:            # each run is its own process (mpirun inside if wanted)
            return 0
        from . import workprecision

        out = Path(args.output or "results/bench/work-precision")
        md = workprecision.benchmark(out, args.scenes, args.quick, args.limit or 7200.0,
                                     space=not args.no_space, say=lambda line: say(line))
        say(f"wrote {md}")
        return 0
    from . import bench

    plan = bench.Plan(cases=tuple(args.cases or bench.STEADY), levels=tuple(args.levels),
                      dts=tuple(args.dt or ()), rtols=tuple(args.rtol or ()), end=args.end,
                      window=args.window, tolerance=args.tolerance,
                      limit_s=args.limit or 6 * 3600.0, ranks=args.ranks, rerun=args.rerun,
                      overrides=tuple(args.overrides))
    plan.check()
    if args.output and args.output.endswith(".md"):
        raise config.ConfigError(f"-o {args.output}: bench turek writes a folder (turek.md, "
                                 "turek.csv, figures, runs/); give a folder")
    if _rank() != 0:                # each run is its own process (--ranks for MPI runs)
        return 0
    out = Path(args.output or "results/bench/turek")
    command = " ".join(["fsi-contact", *sys.argv[1:]])
    md = bench.benchmark(out, plan, command, say=lambda line: say(line))
    say(f"wrote {md}")
    return 0


def cmd_report(args) -> int:
    if _rank() != 0:        # reading files and drawing: one process is enough
        return 0
    from . import report

    for path in report.report([Path(p) for p in args.outdirs], figures=not args.no_figures):
        say(f"wrote {path}")
    return 0


def cmd_paraview(args) -> int:
    """Run fsi_contact/paraview_views.py in Debian's ParaView (pvbatch), under xvfb-run."""
    import subprocess

    if _rank() != 0:
        return 0
    outdir = Path(args.outdir).resolve()
    if not (outdir / "fields.xdmf").is_file():
        raise config.ConfigError(f"{args.outdir}: no fields.xdmf (not a run folder?)")
    missing = [exe for exe in ("pvbatch", "xvfb-run") if shutil.which(exe) is None]
    if missing:
        raise config.ConfigError(f"paraview: {', '.join(missing)} not found; "
                                 "`make setup` installs ParaView and xvfb")
    script = Path(__file__).with_name("paraview_views.py")
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", "pvbatch", str(script),
           str(outdir), *map(str, args.times)]
    result = subprocess.run(cmd, capture_output=True, text=True)
    pngs = [line for line in result.stdout.splitlines() if line.endswith(".png")]
    for line in pngs:
        say(f"wrote {line}")
    if result.returncode != 0 or not pngs:
        tail = (result.stdout + result.stderr).strip().splitlines()[-1:] or ["no output"]
        raise config.ConfigError(f"paraview: pvbatch failed: {tail[0]}")
    return 0


def cmd_calibrate(args) -> int:
    from . import calibration

    configs = Path(__file__).resolve().parents[1] / "configs"
    calibration.calibrate(configs, Path(args.output), say=lambda line: say(line))
    return 0


def cmd_validate(args) -> int:
    cfg = config.load(args.case, args.overrides)
    from .scenes import SCENES

    physics = SCENES[cfg.scene].physics(cfg)
    say(f"# {args.case}: valid; scene {cfg.scene} ({physics.describe()})", cfg.to_yaml())
    return 0


def cmd_mesh(args) -> int:
    cfg = config.load(args.case, args.overrides)
    from .mesh import build_mesh

    sm = build_mesh(cfg, msh_file=args.output)
    counts = sm.counts()  # collective: every rank computes, rank 0 prints
    say(f"scene {cfg.scene} ({sm.physics.describe()}), refinement {cfg.mesh.refinement}",
        counts.summary())
    if args.output:
        say(f"wrote {args.output}")
    return 0


def prepare_output(outdir: Path, overwrite: bool) -> None:
    """Refuse to mix a new run into an old one's folder unless asked to replace it."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    problem = None
    if comm.rank == 0:
        if outdir.exists() and not outdir.is_dir():
            problem = f"{outdir}: exists and is not a folder"
        elif outdir.is_dir() and any(outdir.iterdir()):
            if overwrite:
                shutil.rmtree(outdir)
            else:
                problem = (f"{outdir}: holds an earlier run; choose another -o OUTDIR or pass "
                           "--overwrite to replace it")
        if problem is None:
            outdir.mkdir(parents=True, exist_ok=True)
    problem = comm.bcast(problem, root=0)
    if problem:
        raise config.ConfigError(problem)


def cmd_run(args) -> int:
    cfg = config.load(args.case, args.overrides)
    outdir = Path(args.output or Path("results") / Path(args.case).stem)
    prepare_output(outdir, args.overwrite)
    from .simulation import Simulation

    summary = Simulation(cfg, outdir).run()
    say(f"wrote {outdir}/ (fields.xdmf, quantities.csv, solver.csv, log.txt); "
        f"{summary.steps} steps in {summary.seconds_wall:.1f} s")
    return 0


COMMANDS = {"validate": cmd_validate, "mesh": cmd_mesh, "run": cmd_run, "bench": cmd_bench,
            "calibrate": cmd_calibrate, "report": cmd_report, "paraview": cmd_paraview}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except FsiContactError as e:
        say(f"fsi-contact: error: {e}", file=sys.stderr)
        return e.exit_status
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stdout = open("/dev/null", "w")  # noqa: SIM115 (keep Python's exit flush quiet)
        return 0
    except KeyboardInterrupt:
        say("fsi-contact: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
