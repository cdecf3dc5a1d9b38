"""fsi-contact command line: validate | mesh | run | resume, each the same under mpirun.

Errors the user can fix print one line on rank 0 and exit with the error's status
(2 for bad input); tracebacks are for bugs only. Exit statuses of `run` and `resume`:
0 done, 2 bad input (nothing written), 4 stopped early (Newton failed after all step
cuts, the mesh about to fold, an output could not be written), 128 + N stopped by signal N
(130 Ctrl-C or OUTDIR/STOP, 143 SIGTERM, 138 SIGUSR1); an early stop leaves a checkpoint
to `resume` from.
"""

from __future__ import annotations

import argparse
import contextlib
import os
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
    sp.add_argument("case", metavar="CASE.yaml", nargs="?", help="case config")
    sp.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY.PATH=VALUE", help="override a config key (repeatable)")
    sp.add_argument("-o", "--output", metavar="OUTDIR",
                    help="output folder (default: results/<case name>)")
    sp.add_argument("--overwrite", action="store_true",
                    help="replace an existing output folder (once the new run has started)")
    sp.add_argument("--restart", metavar="OUTDIR",
                    help="continue the run in OUTDIR from its last checkpoint (= resume)")
    sp = sub.add_parser("resume", help="continue a stopped run from its last checkpoint")
    sp.add_argument("outdir", metavar="OUTDIR")
    sp.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY.PATH=VALUE",
                    help=f"change {', '.join(RESUMABLE)} (repeatable)")
    sp = sub.add_parser("report", help="report.md (+ html, figures) in each run folder")
    sp.add_argument("outdirs", nargs="+", metavar="OUTDIR")
    sp.add_argument("--no-figures", action="store_true", help="tables and claims only")
    sp = sub.add_parser("paraview", help="ParaView pictures of a run (pvbatch under xvfb)")
    sp.add_argument("outdir", metavar="OUTDIR")
    sp.add_argument("--times", type=float, nargs="+", default=[1.0, 5.0, 10.0])
    sp = sub.add_parser("calibrate", help="grid search of the paper's unknown geometry (slow)")
    sp.add_argument("-o", "--output", default="results/calibration/calibration.csv",
                    metavar="FILE.csv")
    sp = sub.add_parser("stress", help="stability stress map: a grid of variations of a case")
    sp.add_argument("case", metavar="CASE.yaml", help="case config")
    sp.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2,...",
                    help="a swept config key (repeatable; the sweeps are crossed); also "
                         "load=, stiffness_ratio=, adaptive_rtol= (default: the method's "
                         "default studies, README)")
    sp.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY.PATH=VALUE", help="override a config key in every cell")
    sp.add_argument("--jobs", type=int, default=1, help="cells run side by side (default 1)")
    sp.add_argument("--ranks", type=int, default=1,
                    help="MPI ranks of each cell (mpirun -n RANKS; default 1)")
    sp.add_argument("--limit", type=float, default=1800.0, metavar="SECONDS",
                    help="wall-time limit of each cell (default 1800)")
    sp.add_argument("--rerun", action="store_true",
                    help="run again the cells that failed or ran out of time")
    sp.add_argument("--dt-check", action="store_true",
                    help="run each finished fixed-step cell whose contact force oscillates "
                         "again at dt/2 and dt/4, then at dt/8 and dt/16 (each up to 2 and "
                         "4 x --limit) while it has not converged, then with adaptive "
                         "steps at rtol 1e-2, 1e-3, 1e-4 (4 x --limit): an oscillation "
                         "that converges in dt or rtol is the model's own, not chattering")
    sp.add_argument("-o", "--output", metavar="OUTDIR", required=True,
                    help="the map's folder: stress.md, stress.csv, heat maps, cells/")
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


def cmd_stress(args) -> int:
    if _rank() != 0:                # each cell is its own process (--ranks for MPI cells)
        return 0
    from . import stress
    from .workprecision import Stopped

    command = " ".join(["fsi-contact", *sys.argv[1:]])
    try:
        md = stress.stress(Path(args.case), Path(args.output), args.sweep, args.overrides,
                           args.jobs, args.limit, args.ranks, args.rerun, command,
                           say=lambda line: say(line), dt_check=args.dt_check)
    except Stopped as e:
        say(f"fsi-contact: stress stopped ({e}); the cells done are kept and reported in "
            f"{Path(args.output) / 'stress.md'}; run the same command again to go on",
            file=sys.stderr)
        return 130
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
    for _ in range(2):
        # pvbatch under xvfb-run aborts now and then (about 1 run in 5 in a full test
        # session, never twice in a row): one more try before calling it a failure
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode == 0:
            break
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
    if args.output:
        out = Path(args.output)
        if out.suffix != ".msh":
            raise config.ConfigError(f"-o {out}: a gmsh .msh file is written here, not "
                                     f"'{out.suffix or 'no extension'}'")
        _on_rank0(lambda: out.parent.mkdir(parents=True, exist_ok=True),
                  oserror=lambda e: f"-o {out}: cannot write there ({e.strerror or e})")
    from .mesh import build_mesh

    sm = build_mesh(cfg, msh_file=args.output)
    counts = sm.counts()  # collective: every rank computes, rank 0 prints
    say(f"scene {cfg.scene} ({sm.physics.describe()}), refinement {cfg.mesh.refinement}",
        counts.summary())
    if args.output:
        say(f"wrote {args.output}")
    return 0


RESUMABLE = ("solver.*", "time.end", "output.checkpoint_interval",
             "output.checkpoint_wall_minutes")


def _on_rank0(job, oserror=None):
    """Run a file-system job on rank 0; its error (a message) reaches every rank."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    result, error = None, None
    if comm.rank == 0:
        try:
            result = job()
        except config.ConfigError as e:
            error = str(e)
        except OSError as e:
            error = oserror(e) if oserror else \
                f"{e.filename or ''}: {e.strerror or e}".lstrip(": ")
    result, error = comm.bcast((result, error), root=0)
    if error:
        raise config.ConfigError(error)
    return result


def prepare_output(outdir: Path, overwrite: bool):
    """The folder of a new run, never mixed into an old one's. With --overwrite the old
    folder is moved aside (not deleted): `Output.keep()` deletes it once the new run has
    started, `Output.undo()` puts it back if the new run fails before."""

    def job():
        aside, created = None, not outdir.exists()
        if outdir.exists() and not outdir.is_dir():
            raise config.ConfigError(f"{outdir}: exists and is not a folder")
        if outdir.is_dir() and any(outdir.iterdir()):
            if not overwrite:
                raise config.ConfigError(f"{outdir}: holds an earlier run; choose another -o "
                                         "OUTDIR or pass --overwrite to replace it")
            _refuse_if_in_use(outdir)
            aside = outdir.with_name(f".{outdir.name}.replaced-{os.getpid()}")
            outdir.rename(aside)
            created = True
        outdir.mkdir(parents=True, exist_ok=True)
        probe = outdir / ".write-test"
        probe.write_text("")
        probe.unlink()
        return str(aside) if aside else None, created
    try:
        aside, created = _on_rank0(job, oserror=lambda e: (
            f"-o {outdir}: cannot make or write this folder ({e.strerror or e})"))
    except config.ConfigError as e:
        message = str(e)
        if message.startswith(f"{outdir}: "):
            message = f"-o {message}"
        elif not message.startswith("-o "):
            message = f"-o {outdir}: {message}"
        raise config.ConfigError(message) from None
    return Output(outdir, Path(aside) if aside else None, created)


class Output:
    def __init__(self, outdir: Path, aside: Path | None, created: bool):
        self.outdir, self.aside, self.created = outdir, aside, created

    def keep(self) -> None:
        """The new run has started: the old folder goes."""
        if self.aside is not None:
            _on_rank0(lambda: shutil.rmtree(self.aside, ignore_errors=True))

    def undo(self) -> None:
        """The new run failed before it started: remove what it wrote, put the old back."""
        from mpi4py import MPI

        if MPI.COMM_WORLD.rank != 0:
            return
        with contextlib.suppress(OSError):
            if self.created:
                shutil.rmtree(self.outdir)
            else:                                  # an empty folder we were given
                for p in self.outdir.iterdir():
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
            if self.aside is not None:
                self.aside.rename(self.outdir)


def cmd_run(args) -> int:
    if args.restart:
        clash = [flag for flag, given in (("CASE.yaml", args.case), ("-o", args.output),
                                          ("--overwrite", args.overwrite)) if given]
        if clash:
            raise config.ConfigError(f"run --restart: continues the case stored in "
                                     f"{args.restart}; do not give {' or '.join(clash)}")
        return _resume(Path(args.restart), args.overrides)
    if not args.case:
        raise config.ConfigError("run: give a CASE.yaml (or --restart OUTDIR)")
    cfg = config.load(args.case, args.overrides)
    outdir = Path(args.output or Path("results") / Path(args.case).stem)
    from .stopping import StopRequests

    with StopRequests():
        output = prepare_output(outdir, args.overwrite)
        with _running(outdir):
            sim = _start(lambda: _simulation(cfg, outdir, None), output)
            summary = sim.run()
    say(f"wrote {outdir}/ (fields.xdmf, quantities.csv, solver.csv, log.txt); "
        f"{summary.steps} steps in {summary.seconds_wall:.1f} s")
    return 0


LOCK = ".running"          # host:pid of the run writing into a folder


def _refuse_if_in_use(outdir: Path) -> None:
    """Rank 0: a run still writing into this folder (its lock names a live process)."""
    import socket

    try:
        host, pid = (outdir / LOCK).read_text().strip().rsplit(":", 1)
        pid = int(pid)
    except (OSError, ValueError):
        return
    if host == socket.gethostname():
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return                                  # a run that was killed: no longer
        except PermissionError:
            pass
    raise config.ConfigError(f"{outdir}: a run is still writing into it (process {pid} on "
                             f"{host}); stop it first (touch {outdir}/STOP)")


@contextlib.contextmanager
def _running(outdir: Path):
    """Mark the folder as in use by this run while it goes (rank 0)."""
    import socket

    def take():
        (outdir / LOCK).write_text(f"{socket.gethostname()}:{os.getpid()}\n")
    _on_rank0(take, oserror=lambda e: f"{outdir}: cannot write ({e.strerror or e})")
    try:
        yield
    finally:
        from mpi4py import MPI

        if MPI.COMM_WORLD.rank == 0:
            with contextlib.suppress(OSError):
                (outdir / LOCK).unlink()


def _simulation(cfg, outdir, meta):
    from .simulation import Simulation

    return Simulation(cfg, outdir, resume=meta)


def _start(make, output: Output | None):
    """Set up a run; until it has started, a failure or a stop request undoes the folder."""
    from .runcontrol import Interrupted
    from .stopping import StopRequests, signal_name

    try:
        sim = make()
        signum = StopRequests._active.signum if StopRequests._active else 0
        if signum:
            raise Interrupted(f"interrupted during set-up ({signal_name(signum)}); nothing "
                              "was run", 128 + signum)
    except BaseException:
        if output is not None:
            output.undo()
        raise
    if output is not None:
        output.keep()
    return sim


def cmd_resume(args) -> int:
    return _resume(Path(args.outdir), args.overrides)


def _resume(outdir: Path, overrides: list[str]) -> int:
    import yaml
    from mpi4py import MPI

    from .io import atomic, checkpoint
    from .stopping import StopRequests

    def check():
        if not outdir.is_dir():
            raise config.ConfigError(f"{outdir}: no such run folder")
        if not (outdir / "config.yaml").is_file():
            raise config.ConfigError(f"{outdir}: not a run folder (no config.yaml)")
        _refuse_if_in_use(outdir)
        for d in (outdir, checkpoint.folder(outdir)):
            atomic.remove_leftovers(d)
    _on_rank0(check)
    meta = checkpoint.latest(outdir, MPI.COMM_WORLD)
    if meta is None:
        raise config.ConfigError(f"{outdir}: no checkpoint to resume from (a run writes one "
                                 "when it stops early, and every output.checkpoint_interval)")
    for assignment in overrides:
        key = assignment.partition("=")[0].strip()
        if not any(key == k or (k.endswith("*") and key.startswith(k[:-1]))
                   for k in RESUMABLE):
            raise config.ConfigError(f"--set {assignment}: a resumed run keeps its case; only "
                                     f"{', '.join(RESUMABLE)} may change")
    cfg = config.load(f"{meta.path}", overrides, raw=yaml.safe_load(meta.config))
    if cfg.time.end < meta.t - 1e-12 * max(1.0, meta.t):
        raise config.ConfigError(f"time.end: {cfg.time.end:g} s is before the checkpoint's "
                                 f"t = {meta.t:g} s")
    if meta.t >= cfg.time.end - 1e-9 * cfg.time.end:
        say(f"{outdir}: the run already reached time.end = {cfg.time.end:g} s; nothing to do")
        return 0
    with StopRequests(), _running(outdir):
        sim = _start(lambda: _simulation(cfg, outdir, meta), None)
        summary = sim.run()
    say(f"resumed {outdir}/ at t = {meta.t:g} s; {summary.steps} steps in all, "
        f"{summary.seconds_wall:.1f} s")
    return 0


COMMANDS = {"validate": cmd_validate, "mesh": cmd_mesh, "run": cmd_run, "resume": cmd_resume,
            "bench": cmd_bench, "stress": cmd_stress,
            "calibrate": cmd_calibrate, "report": cmd_report, "paraview": cmd_paraview}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except FsiContactError as e:
        from .runcontrol import Interrupted

        kind = "" if isinstance(e, Interrupted) else "error: "
        say(f"fsi-contact: {kind}{e}", file=sys.stderr)
        if getattr(e, "collective", False):
            _leave_together()
        return e.exit_status
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stdout = open("/dev/null", "w")  # noqa: SIM115 (keep Python's exit flush quiet)
        return 0
    except KeyboardInterrupt:
        say("fsi-contact: interrupted", file=sys.stderr)
        return 130


def _leave_together() -> None:
    """Every rank stops here: leave at once, and ignore the SIGTERM that mpirun sends the
    others when the first rank exits non-zero (it would kill them mid-exit)."""
    import signal

    from mpi4py import MPI

    if MPI.COMM_WORLD.size > 1:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        MPI.COMM_WORLD.barrier()


if __name__ == "__main__":
    sys.exit(main())
