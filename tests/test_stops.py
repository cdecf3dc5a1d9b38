"""Real runs stopped by real signals and kills, in serial and under mpirun -n 2: they stop
together, say where, keep readable outputs, and resume to the uninterrupted numbers."""

import contextlib
import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest
from mpi4py import MPI

from fsi_contact import config
from fsi_contact.io import checkpoint
from fsi_contact.io.xdmf_index import XdmfIndex, read_fields
from fsi_contact.simulation import Simulation

from .conftest import CONFIGS
from .test_restart import assert_same_run

CASE = CONFIGS / "seed_new.yaml"
# a run that cannot end before the test stops it, however fast the machine
LONG = ["--set", "time.end=1000", "--set", "output.interval=0.1"]
REFERENCE = ["time.end=1.0", "output.interval=0.1"]                 # contact from 0.91 s


def cli(*args, mpi=0):
    """The command as a user types it: [mpirun -n N] python -m fsi_contact.cli ARGS."""
    return ([shutil.which("mpirun"), "-n", str(mpi)] if mpi else []) + \
        [sys.executable, "-m", "fsi_contact.cli", *map(str, args)]


def start(args, env, mpi=0):
    return subprocess.Popen(cli(*args, mpi=mpi), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def rows(path: Path) -> int:
    try:
        return max(len(path.read_text().splitlines()) - 1, 0)
    except OSError:
        return 0


def wait_for(condition, proc, timeout=120.0):
    t0 = time.monotonic()
    while not condition():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "the run never got there"
        time.sleep(0.02)


def ranks_of(proc) -> list[int]:
    """The rank processes mpirun started (its children), in pid order."""
    children = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == proc.pid:
            children.append(int(stat.parent.name))
    return sorted(children)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted serial run to t = 1 s."""
    out = tmp_path_factory.mktemp("reference") / "run"
    Simulation(config.load(CASE, REFERENCE), out, MPI.COMM_SELF, quiet=True).run()
    return out


def assert_readable(outdir: Path) -> int:
    """Every output a killed run leaves can be read: each CSV row whole, the index and
    every dataset it lists, every checkpoint. Returns the number of output times listed."""
    for path in outdir.glob("*.csv"):
        with open(path, newline="") as f:
            table = list(csv.reader(f))
        assert table and all(len(r) == len(table[0]) for r in table), path
    n = 0
    if (outdir / "fields.xdmf").exists():
        points, cells, fields = read_fields(outdir)         # h5py, every dataset
        assert points.shape[0] > 0 and cells.shape[0] > 0
        n = len(XdmfIndex.read(outdir / "fields.xdmf").entries)
        assert all(len(series) == n for series in fields.values())
    for path in checkpoint.existing(outdir):
        with h5py.File(path, "r") as f:
            assert f["state"].shape[0] == f["keys"].shape[0]
    return n


def finish(proc, timeout=120):
    """Wait for a run; if it hangs (a rank stuck in a collective call), kill it and fail."""
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        for pid in [*ranks_of(proc), proc.pid]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the run hung for {timeout} s after the stop request")


def check_interrupted(proc, outdir, status, name):
    out, err = finish(proc)
    assert proc.returncode == status, (out, err)
    assert "Traceback" not in err
    said = [line for line in err.splitlines() if line.startswith("fsi-contact:")]
    assert len(said) == 1 and f"{name})" in said[0] and "interrupted at t =" in said[0]
    assert f"go on with: fsi-contact resume {outdir}" in said[0]
    log = (outdir / "log.txt").read_text()
    assert said[0].split("fsi-contact: ", 1)[1] in log                # log says it too
    summary = json.loads((outdir / "summary.json").read_text())
    assert summary["status"] == "interrupted" and name in summary["message"]
    meta = checkpoint.latest(outdir, MPI.COMM_SELF)
    assert meta is not None and abs(meta.t - summary["t_s"]) < 1e-12
    assert_readable(outdir)
    return meta


def test_ctrl_c_on_one_process_stops_cleanly_and_resumes_to_the_same_numbers(
        cli_env, tmp_path, reference):
    outdir = tmp_path / "run"
    proc = start(["run", CASE, "-o", outdir, *LONG], cli_env)
    wait_for(lambda: rows(outdir / "solver.csv") >= 15, proc)
    proc.send_signal(signal.SIGINT)
    meta = check_interrupted(proc, outdir, 130, "SIGINT")
    assert 0.15 <= meta.t < 1.0
    r = subprocess.run(cli("resume", outdir, "--set", "time.end=1.0"), capture_output=True,
                       text=True, env=cli_env, timeout=300)
    assert r.returncode == 0, r.stderr
    # serial repeats bit for bit (the restart rebuilds the kept Jacobian and its LU)
    assert_same_run(reference, outdir, rtol=1e-10)


def test_sighup_stops_cleanly(cli_env, tmp_path):
    """The terminal closing (ssh dropped) sends SIGHUP: PETSc's own handler made that an
    MPI_Abort with nothing saved."""
    outdir = tmp_path / "run"
    proc = start(["run", CASE, "-o", outdir, *LONG], cli_env)
    wait_for(lambda: rows(outdir / "solver.csv") >= 15, proc)
    proc.send_signal(signal.SIGHUP)
    check_interrupted(proc, outdir, 128 + signal.SIGHUP, "SIGHUP")


def test_a_run_outlives_its_closed_terminal(cli_env, tmp_path):
    """stdout piped into a reader that goes away (`| head`, a killed parent): PETSc's
    SIGPIPE handler aborted the run at its next message; it now finishes, logging to
    log.txt only."""
    outdir = tmp_path / "run"
    proc = start(["run", CASE, "-o", outdir, "--set", "time.end=0.3",
                  "--set", "output.interval=0.1"], cli_env)
    proc.stdout.readline()
    proc.stdout.close()                         # the reader goes away
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert json.loads((outdir / "summary.json").read_text())["status"] == "completed"
    log = (outdir / "log.txt").read_text()
    assert "the terminal went away" in log and "done:" in log
    assert rows(outdir / "quantities.csv") == 4                 # t = 0, 0.1, 0.2, 0.3


def test_a_benchmark_passes_its_stop_on_to_the_run(cli_env, tmp_path):
    """runs.run_child: a SIGTERM to the benchmark (or its wall-time limit) reaches
    the run as SIGTERM and is waited for, so the run checkpoints (subprocess.run kills it
    with SIGKILL, which loses that; and a run orphaned by a killed benchmark lost its pipe)."""
    import threading

    from fsi_contact.studies import runs

    outdir = tmp_path / "run"
    cmd = cli("run", CASE, "-o", outdir, "--set", "time.end=30", "--set", "output.interval=1")

    def stop_when_running():
        t0 = time.monotonic()
        while rows(outdir / "solver.csv") < 15 and time.monotonic() - t0 < 120:
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGTERM)      # as `kill <benchmark pid>`

    threading.Thread(target=stop_when_running, daemon=True).start()
    with pytest.raises(runs.Stopped):
        runs.run_child(cmd, limit_s=300.0)
    summary = json.loads((outdir / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "SIGTERM" in summary["message"]
    assert 0 < summary["t_s"] < 30
    assert checkpoint.latest(outdir, MPI.COMM_SELF) is not None
    assert_readable(outdir)


def test_sigterm_reaching_two_ranks_at_different_moments(cli_env, tmp_path, reference):
    """Each rank gets SIGTERM on its own, at different moments (as from a batch scheduler):
    both stop at the same step, none hangs; the run then resumes on ONE rank."""
    outdir = tmp_path / "run"
    proc = start(["run", CASE, "-o", outdir, *LONG], cli_env, mpi=2)
    wait_for(lambda: rows(outdir / "solver.csv") >= 15, proc)
    ranks = ranks_of(proc)
    assert len(ranks) == 2
    os.kill(ranks[1], signal.SIGTERM)
    time.sleep(0.05)                  # both stop at the next step, the other rank too:
    with contextlib.suppress(ProcessLookupError):      # it may be gone already
        os.kill(ranks[0], signal.SIGTERM)
    meta = check_interrupted(proc, outdir, 143, "SIGTERM")
    assert meta.ranks == 2
    r = subprocess.run(cli("resume", outdir, "--set", "time.end=1.0"), capture_output=True,
                       text=True, env=cli_env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "written on 2 rank(s), continued on 1" in (outdir / "log.txt").read_text()
    # Across rank counts the LU pivots differ: Newton's iterates differ by round-off (and a
    # step could take one iteration more), so the bound is the Newton tolerance's, not
    # 1e-10 (measured: 5e-14). Same rank count: tests/mpi/test_restart_parallel.py, 1e-10.
    assert_same_run(reference, outdir, rtol=1e-8)


def test_sigusr1_to_mpirun_and_the_stop_file(cli_env, tmp_path):
    """Open MPI's mpirun kills the ranks 1 s after forwarding SIGTERM/SIGINT; it forwards
    SIGUSR1 untouched. OUTDIR/STOP works under any launcher."""
    for how, status, name in (("usr1", 138, "SIGUSR1"), ("file", 130, "STOP was found")):
        outdir = tmp_path / how
        proc = start(["run", CASE, "-o", outdir, *LONG], cli_env, mpi=2)
        wait_for(lambda o=outdir: rows(o / "solver.csv") >= 5, proc)
        if how == "usr1":
            proc.send_signal(signal.SIGUSR1)
        else:
            # while it runs, its folder can be neither resumed nor overwritten
            for args in (["resume", outdir], ["run", CASE, "-o", outdir, "--overwrite"]):
                r = subprocess.run(cli(*args), capture_output=True, text=True, env=cli_env)
                assert r.returncode == 2 and "a run is still writing into it" in r.stderr, \
                    r.stderr
            (outdir / "STOP").touch()
        check_interrupted(proc, outdir, status, name)
        assert not (outdir / "STOP").exists()           # or the resumed run stops again


PVREAD = """
import sys
from paraview import servermanager as sm
from paraview.simple import Xdmf3ReaderS
for path in sys.argv[1:]:
    reader = Xdmf3ReaderS(FileName=[path])
    reader.UpdatePipelineInformation()
    times = list(reader.TimestepValues) if reader.TimestepValues else []
    for t in times or [0.0]:
        reader.UpdatePipeline(t)
        data = sm.Fetch(reader)          # one grid with every field (fields_NNNNN.xmf)
        piece = data if data.IsA("vtkUnstructuredGrid") else data.GetBlock(0).GetPiece(0)
        assert piece.GetNumberOfPoints() > 0, (path, t)
        assert piece.GetPointData().GetArray("velocity") is not None, (path, t)
    print("read", path, len(times))
"""


def test_kills_at_random_moments_leave_readable_outputs_that_resume(cli_env, tmp_path,
                                                                      reference):
    """SIGKILL (no handler can run) at random moments, with fields written at every step:
    at a random time (serial and 2 ranks), and, with strace, at a random write system
    call (so the kill lands inside a write). h5py and ParaView read what is left, and the
    serial runs resume from their last periodic checkpoint, cutting back what was written
    after it, to the uninterrupted numbers."""
    seed = int(os.environ.get("KILL_SEED", time.time_ns() % 10_000))
    rng = random.Random(seed)
    every_step = ["--set", "time.end=1000", "--set", "output.interval=0.01",
                  "--set", "output.checkpoint_interval=0.07"]
    folders = []
    for k, how in enumerate(("time", "write", "time on 2 ranks")):
        outdir = tmp_path / f"kill{k}"
        args = cli("run", CASE, "-o", outdir, *every_step, mpi=2 if "ranks" in how else 0)
        if how == "write" and shutil.which("strace"):
            # about 35 of each per step (CSV rows, index and log: write; HDF5: pwrite64);
            # the N-th, counted per system call, past the first checkpoint, t < 0.5 s
            call, n = rng.choice(["write", "pwrite64"]), rng.randint(450, 1500)
            args = ["strace", "-f", "-o", "/dev/null", "-e", f"trace={call}",
                    "-e", f"inject={call}:signal=KILL:when={n}", *args]
            proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    env=cli_env)
        else:
            proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    env=cli_env)
            target = rng.randint(10, 45)            # after the first checkpoint, t < 0.6 s
            wait_for(lambda o=outdir, n=target: rows(o / "solver.csv") >= n, proc)
            time.sleep(rng.uniform(0.0, 0.05))      # and anywhere within a step
            for pid in (ranks_of(proc) if "ranks" in how else [proc.pid]):
                os.kill(pid, signal.SIGKILL)
        proc.communicate(timeout=120)
        assert proc.returncode != 0, f"seed {seed}: the run was not killed ({how})"
        assert assert_readable(outdir) >= 1, f"seed {seed}"
        folders.append(outdir)
    if shutil.which("pvbatch"):
        script = tmp_path / "pvread.py"
        script.write_text(PVREAD)
        r = subprocess.run(["pvbatch", str(script),
                            *[str((f / "fields.xdmf").resolve()) for f in folders]],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0 and r.stdout.count("read ") == len(folders), \
            (seed, r.stdout, r.stderr[-2000:])
    for outdir in folders[:2]:                           # serial: resume and compare
        r = subprocess.run(cli("resume", outdir, "--set", "time.end=0.6",
                               "--set", "output.checkpoint_interval=10"),
                           capture_output=True, text=True, env=cli_env, timeout=300)
        assert r.returncode == 0, (seed, r.stderr)
        assert_same_run(_every_step_reference(reference.parent), outdir, rtol=1e-10)


def _every_step_reference(root: Path) -> Path:
    out = root / "every_step"
    if not out.exists():
        cfg = config.load(CASE, ["time.end=0.6", "output.interval=0.01"])
        Simulation(cfg, out, MPI.COMM_SELF, quiet=True).run()
    return out


FULL_DISK = """import resource, sys
from mpi4py import MPI
resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))   # after MPI's own files
from fsi_contact.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_full_disk_stops_the_run_with_one_line(cli_env, tmp_path):
    """A file-size limit makes writes fail as on a full disk (EFBIG instead of ENOSPC)."""
    outdir = tmp_path / "run"
    r = subprocess.run([sys.executable, "-c", FULL_DISK, "run", CASE, "-o", outdir,
                        "--set", "time.end=0.5", "--set", "output.interval=0.01"],
                       capture_output=True, text=True, env=cli_env, timeout=300)
    assert r.returncode == 4, r.stderr
    assert "Traceback" not in r.stderr
    said = [line for line in r.stderr.splitlines() if line.startswith("fsi-contact:")]
    assert len(said) == 1 and "cannot write" in said[0] and "File too large" in said[0]
    assert json.loads((outdir / "summary.json").read_text())["status"] == "stopped"
    assert assert_readable(outdir) >= 1


def test_overwrite_keeps_the_old_run_until_the_new_one_has_started(cli_env, tmp_path):
    outdir = tmp_path / "run"
    short = ["--set", "time.end=0.02", "--set", "output.interval=0.01"]
    assert subprocess.run(cli("run", CASE, "-o", outdir, *short), env=cli_env,
                          capture_output=True).returncode == 0
    before = {p.relative_to(outdir): p.read_bytes() if p.is_file() else None
              for p in outdir.rglob("*")}

    def untouched():
        assert {p.relative_to(outdir): p.read_bytes() if p.is_file() else None
                for p in outdir.rglob("*")} == before
        assert [p.name for p in tmp_path.iterdir()] == ["run"]        # nothing left aside

    # a failure found only once set-up is under way (PETSc reads its options)
    r = subprocess.run(cli("run", CASE, "-o", outdir, "--overwrite", *short, "--set",
                           "solver.petsc_options.pc_type=lu_typo"),
                       capture_output=True, text=True, env=cli_env)
    assert r.returncode == 2 and "solver.petsc_options.pc_type" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    untouched()
    # Ctrl-C during set-up: the old run comes back
    proc = start(["run", CASE, "-o", outdir, "--overwrite", *LONG], cli_env)   # never ends
    wait_for(lambda: any(p.name.startswith(".run.replaced") for p in tmp_path.iterdir()),
             proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "during set-up" in err, err
    untouched()
    # a run that starts replaces it
    r = subprocess.run(cli("run", CASE, "-o", outdir, "--overwrite", *short),
                       capture_output=True, text=True, env=cli_env)
    assert r.returncode == 0, r.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert (outdir / "summary.json").read_text() != before[Path("summary.json")].decode()


def test_overwrite_never_deletes_what_a_run_did_not_write(cli_env, tmp_path):
    """--overwrite replaces a run's own folder only: a user's file put into it, a folder no
    run made, the folder the user works in or the one holding the case are refused with
    one line, and nothing in them changes."""
    run = tmp_path / "run"
    short = ["--set", "time.end=0.02", "--set", "output.interval=0.01"]
    assert subprocess.run(cli("run", CASE, "-o", run, *short), env=cli_env,
                          capture_output=True).returncode == 0
    (run / "notes.txt").write_text("mine")
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "thesis.tex").write_text("\\documentclass{article}")
    here = tmp_path / "here"
    here.mkdir()
    shutil.copy(CASE, here / "case.yaml")
    cases = [(run, ["-o", run], tmp_path, "holds notes.txt, which no fsi-contact command wrote"),
             (thesis, ["-o", thesis], tmp_path, "not a run folder"),
             (here, ["-o", "."], here, "-o .: not a run folder"),
             (here, ["-o", here], tmp_path, "not a run folder")]
    for folder, out, cwd, expected in cases:
        before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
        r = subprocess.run(cli("run", here / "case.yaml" if folder is here else CASE, *out,
                               "--overwrite", *short),
                           capture_output=True, text=True, env=cli_env, cwd=cwd)
        assert r.returncode == 2 and expected in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before
    # a run folder the user works in: not replaced from under them
    (run / "notes.txt").unlink()
    r = subprocess.run(cli("run", CASE, "-o", ".", "--overwrite", *short),
                       capture_output=True, text=True, env=cli_env, cwd=run)
    assert r.returncode == 2 and "the folder you are working in" in r.stderr, r.stderr
    # the run's own case (its config.yaml) run again into the folder it would replace
    r = subprocess.run(cli("run", run / "config.yaml", "-o", run, "--overwrite", *short),
                       capture_output=True, text=True, env=cli_env, cwd=tmp_path)
    assert r.returncode == 2 and "holds the case being run" in r.stderr, r.stderr
    assert (run / "config.yaml").is_file()


def test_a_ctrl_c_while_the_mesh_is_built_reaches_the_run():
    """gmsh's module sets SIGINT to SIG_DFL on import and gmsh.finalize() puts back the
    handler of that moment: a Ctrl-C while gmsh loaded inside a run's set-up killed the run
    (exit -2: test_overwrite_keeps_the_old_run_until_the_new_one_has_started found the old
    run left hidden, in a fresh root). In a fresh process: the handler set before importing
    the engine is still there after it (gmsh is imported with fsi_contact.mesh, before any
    run), a SIGINT sent during a build reaches it, and it is still the handler after a
    first and a second mesh."""
    script = """
import os, signal
got, after = [], []
def mine(signum, frame):
    got.append(signum)
signal.signal(signal.SIGINT, mine)
from fsi_contact import config, mesh, scenes
after.append(signal.getsignal(signal.SIGINT) is mine)
build = scenes.SCENES["hertz"].build
def interrupted(cfg, model):
    os.kill(os.getpid(), signal.SIGINT)
    build(cfg, model)
scenes.SCENES["hertz"].build = interrupted
cfg = config.load(raw={"scene": "hertz"})
for _ in range(2):
    mesh.build_mesh(cfg)
    after.append(signal.getsignal(signal.SIGINT) is mine)
print(len(got), after)
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[1])
    assert r.returncode == 0, (r.returncode, r.stderr)
    assert r.stdout.strip().splitlines()[-1] == "2 [True, True, True]", r.stdout
