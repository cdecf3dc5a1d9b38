"""The command line as a user meets it: exit statuses, one-line errors, MPI runs."""

import shutil
import subprocess

import pytest

from .conftest import BIN, CONFIGS, ROOT

EXE = str(BIN / "fsi-contact")


def run(args, env, mpi=0, cwd=ROOT):
    cmd = ([shutil.which("mpirun"), "-n", str(mpi)] if mpi else []) + [EXE, *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd, timeout=300)


@pytest.mark.parametrize("name", ["seed_new", "seed_default"])
def test_validate_prints_the_resolved_config(name, cli_env):
    r = run(["validate", CONFIGS / f"{name}.yaml"], cli_env)
    assert r.returncode == 0, r.stderr
    assert "leaflet_offset: 0.0245" in r.stdout and "young_modulus: 5000000.0" in r.stdout


@pytest.mark.parametrize("args, text", [
    (["--set", "contact.methd=none"], "contact.methd: unknown key (did you mean 'method'?)"),
    (["--set", "time.dt=abc"], "time.dt: expected a number in s"),
    (["--set", "geometry.gap=-1e-3"], "the leaflets overlap"),
    (["--set", "materials.fluid.viscosity=0"], "must be > 0 Pa s"),
])
def test_bad_input_is_one_line_with_status_2(args, text, cli_env):
    r = run(["validate", CONFIGS / "seed_new.yaml", *args], cli_env)
    assert r.returncode == 2
    assert text in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_missing_file(cli_env, tmp_path):
    r = run(["mesh", tmp_path / "nope.yaml"], cli_env)
    assert r.returncode == 2 and "no such config file" in r.stderr and "Traceback" not in r.stderr


def test_mesh_reports_counts_and_writes_msh(cli_env, tmp_path):
    out = tmp_path / "m" / "seed.msh"
    r = run(["mesh", CONFIGS / "seed_new.yaml", "-o", out], cli_env)
    assert r.returncode == 0, r.stderr
    assert out.is_file() and "triangles" in r.stdout and "unknowns:" in r.stdout


def test_run_writes_its_folder_and_keeps_earlier_results(cli_env, tmp_path):
    outdir = tmp_path / "run"
    short = ["--set", "contact.method=none", "--set", "time.end=0.03",
             "--set", "output.interval=0.01"]
    r = run(["run", CONFIGS / "seed_new.yaml", "-o", outdir, *short], cli_env)
    assert r.returncode == 0, r.stderr
    for name in ("config.yaml", "log.txt", "solver.csv", "quantities.csv", "fields.xdmf",
                 "fields/mesh.h5", "fields/t_000003.h5"):
        assert (outdir / name).is_file(), name
    assert len((outdir / "quantities.csv").read_text().splitlines()) == 1 + 4   # t = 0 .. 0.03
    (outdir / "precious.txt").write_text("earlier result")
    r = run(["run", CONFIGS / "seed_new.yaml", "-o", outdir, *short], cli_env)
    assert r.returncode == 2 and "holds an earlier run" in r.stderr
    assert (outdir / "precious.txt").read_text() == "earlier result"
    r = run(["run", CONFIGS / "seed_new.yaml", "-o", outdir, "--set", "time.dt=x"], cli_env)
    assert r.returncode == 2 and (outdir / "precious.txt").exists()


def test_version(cli_env):
    r = run(["--version"], cli_env)
    assert r.returncode == 0 and r.stdout.startswith("fsi-contact ")


def test_mesh_under_mpirun_matches_serial(cli_env):
    serial = run(["mesh", CONFIGS / "seed_new.yaml"], cli_env)
    parallel = run(["mesh", CONFIGS / "seed_new.yaml"], cli_env, mpi=2)
    assert serial.returncode == 0 and parallel.returncode == 0, parallel.stderr
    assert parallel.stdout == serial.stdout


def test_validate_error_under_mpirun(cli_env):
    r = run(["validate", CONFIGS / "seed_new.yaml", "--set", "geometry.gap=0"], cli_env, mpi=2)
    assert r.returncode == 2 and r.stderr.count("the gap must be > 0") == 1


def test_run_under_mpirun_writes_the_serial_tables(cli_env, tmp_path):
    short = ["--set", "time.end=0.9", "--set", "time.dt=0.03", "--set", "output.interval=0.3"]
    for ranks, name in ((0, "serial"), (2, "parallel")):
        r = run(["run", CONFIGS / "seed_new.yaml", "-o", tmp_path / name, *short], cli_env,
                mpi=ranks)
        assert r.returncode == 0, r.stderr
    for table in ("quantities.csv", "table3.csv", "table4.csv"):
        a = (tmp_path / "serial" / table).read_text().splitlines()
        b = (tmp_path / "parallel" / table).read_text().splitlines()
        assert a[0] == b[0] and len(a) == len(b) > 2
        for line_a, line_b in zip(a[1:], b[1:], strict=True):
            va = [float(x) for x in line_a.split(",") if x not in ("max", "min")]
            vb = [float(x) for x in line_b.split(",") if x not in ("max", "min")]
            assert vb == pytest.approx(va, rel=1e-7, abs=1e-9), table


def test_bench_turek_under_mpirun_runs_each_case_in_its_own_process(cli_env, tmp_path):
    """Rank 0 drives; the child run must not take itself for a rank of the enclosing job."""
    r = run(["bench", "turek", "--cases", "csm2", "--levels", "0", "-o", tmp_path], cli_env,
            mpi=2)
    assert r.returncode == 0, r.stderr
    rows = [x for x in (tmp_path / "turek.md").read_text().splitlines()
            if x.startswith("| CSM2 | 0 |")]
    assert len(rows) == 2 and all(x.endswith("| finished |") for x in rows)
    assert "1.06%" in rows[0]                         # u_x(A) at level 0, as measured serially


@pytest.mark.parametrize("args, text", [
    (["--cases", "fsi3", "--dt", "-1"], "--dt: -1 is out of range: must be > 0 s"),
    (["--cases", "fsi3", "--rtol", "1.5"], "--rtol: 1.5 is out of range"),
    (["-o", "results/x.md"], "bench turek writes a folder"),
])
def test_bench_turek_bad_input_is_one_line_with_status_2(args, text, cli_env, tmp_path):
    r = run(["bench", "turek", *args], cli_env, cwd=tmp_path)
    assert r.returncode == 2 and text in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
