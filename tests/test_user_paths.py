"""What a new user meets first: a short run, a finished run extended, a unit slip warned
about, a mesh fold with advice that works, one summary.json schema, every shipped config
valid, a report and pictures for every scene, clean output under mpirun."""

import json
import subprocess
import sys

import pytest

from fsi_contact import api, cli, config
from fsi_contact.runcontrol import SUMMARY_KEYS

from .conftest import CONFIGS
from .test_restart import assert_same_run

CASE = CONFIGS / "seed_new.yaml"
FAST = ["output.fields=false", "time.dt=0.01"]


def fsi_contact(*args, env, cwd=None, mpi=0):
    import shutil

    cmd = ([shutil.which("mpirun"), "-n", str(mpi)] if mpi else []) + \
        [sys.executable, "-m", "fsi_contact.cli", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd, timeout=600)


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_config_is_valid(path):
    cfg = config.load(path)
    assert cfg.scene and config.warnings(cfg) == []
    assert config.load(raw=json.loads(json.dumps(cfg.to_dict()))) == cfg   # round trip


def test_the_first_short_run_works_with_the_shipped_output_interval(tmp_path):
    """output.interval is 1 s in seed_new.yaml; a run to 0.5 s writes t = 0 and its end."""
    result = api.run(CASE, tmp_path / "run", overrides=["time.end=0.5", *FAST], quiet=True)
    assert result.status == "completed" and result.t_s == pytest.approx(0.5)
    assert list(result.quantities()["t_s"]) == [0.0, 0.5]


def test_a_finished_run_says_so_and_extends_to_a_later_end(tmp_path):
    """resume of a finished run: one line that says it is finished and how to go on; with
    --set time.end=LATER it goes on from its last step (its final checkpoint) to the numbers
    of a run made to the later end at once."""
    short, longer = tmp_path / "short", tmp_path / "longer"
    common = ["time.dt=0.01", "output.interval=0.1"]
    api.run(CASE, short, overrides=["time.end=0.3", *common], quiet=True)
    with pytest.raises(api.FsiContactError, match="the run is finished .* --set time.end="):
        api.resume(short, quiet=True)
    with pytest.raises(api.FsiContactError, match="the run is finished"):
        api.resume(short, ["time.end=0.3"], quiet=True)
    extended = api.resume(short, ["time.end=0.6"], quiet=True)
    assert extended.status == "completed" and extended.t_s == pytest.approx(0.6)
    assert extended.summary["restarts"] == 1
    api.run(CASE, longer, overrides=["time.end=0.6", *common], quiet=True)
    assert_same_run(longer, short, rtol=1e-10)


def test_unit_slips_in_material_values_are_warned_about(capsys, tmp_path):
    status = cli.main(["validate", str(CASE),
                       "--set", "materials.leaflet_al.young_modulus=5",
                       "--set", "materials.fluid.viscosity=5",
                       "--set", "materials.fluid.density=1.06"])
    err = capsys.readouterr().err.splitlines()
    assert status == 0 and len(err) == 3 and all(e.startswith("fsi-contact: warning: ")
                                                 for e in err)
    said = "\n".join(err)
    assert "materials.leaflet_al.young_modulus = 5 Pa" in said and "write 5e6" in said
    assert "materials.fluid.viscosity = 5 Pa s" in said and "write 0.005" in said
    assert "materials.fluid.density = 1.06 kg/m^3" in said and "write 1060" in said
    status = cli.main(["validate", str(CASE), "--set", "materials.leaflet_al.young_modulus=5e3"])
    assert status == 0 and capsys.readouterr().err == ""         # a soft gel: no warning


FOLDING = ["--set", "materials.leaflet_al.young_modulus=5", "--set", "time.end=1",
           "--set", "numerics.mesh_motion.fallback=none", "--set", "solver.max_retries=2",
           "--set", "output.fields=false"]


def test_a_mesh_fold_stop_gives_advice_that_works(tmp_path, cli_env):
    """A fold is the case's own (resume keeps the case and folds again), so the stop says
    what to change in a new run instead of 'go on with resume'; following the advice (its
    first option, here a stiffer mesh) is a run that gets further (E = 5 Pa: 0.0349 s, then
    0.0375 s with stiffening 2)."""
    r = fsi_contact("run", CASE, "-o", tmp_path / "run", *FOLDING, env=cli_env)
    assert r.returncode == 4, r.stderr
    said = [line for line in r.stderr.splitlines() if line.startswith("fsi-contact:")]
    assert len(said) == 1 and "the fluid mesh is about to fold" in said[0]
    assert "fsi-contact resume" not in said[0] and "resume keeps" in said[0]
    assert "--set numerics.mesh_motion.stiffening=2" in said[0]
    assert "--set numerics.mesh_motion.kind=winslow" in said[0]
    assert "warning: materials.leaflet_al.young_modulus = 5 Pa" in r.stdout
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert tuple(summary) == SUMMARY_KEYS and summary["status"] == "stopped"
    advised = said[0].split("run the case again with ")[1].split(" or ")[0].split()
    r = fsi_contact("run", CASE, "-o", tmp_path / "advised", *FOLDING, *advised, env=cli_env)
    assert r.returncode in (0, 4), r.stderr                 # taken, not refused
    again = json.loads((tmp_path / "advised" / "summary.json").read_text())
    assert again["t_s"] > summary["t_s"]


def test_summary_has_one_schema_whatever_the_status(tmp_path):
    done = api.run(CASE, tmp_path / "done", overrides=["time.end=0.05", *FAST], quiet=True)
    with pytest.raises(api.SimulationStopped):          # Newton cannot converge in 1 step
        api.run(CASE, tmp_path / "stopped", quiet=True,
                overrides=["time.end=0.05", *FAST, "solver.max_iterations=1",
                           "solver.max_retries=0"])
    stopped = api.open_run(tmp_path / "stopped")
    for result, status in ((done, "completed"), (stopped, "stopped")):
        assert tuple(result.summary) == SUMMARY_KEYS and result.status == status
        assert result.summary["unknowns"] > 0 and isinstance(result.summary["quantities"], dict)


@pytest.fixture(scope="module")
def scene_runs(tmp_path_factory):
    """A Turek-Hron CFD1 run, a Hertz run, a short run of the paper's scene, and one that
    stopped early."""
    root = tmp_path_factory.mktemp("scenes")
    runs = {name: api.run(CONFIGS / f"{case}.yaml", root / name, quiet=True,
                          overrides=overrides).outdir
            for name, case, overrides in (
                ("cfd1", "turek_hron_cfd1", []), ("hertz", "hertz", []),
                ("short", "seed_new", ["time.end=0.1", "output.interval=0.05"]))}
    with pytest.raises(api.SimulationStopped):
        api.run(CASE, root / "stopped", quiet=True, overrides=[
            "time.end=0.05", *FAST, "solver.max_iterations=1", "solver.max_retries=0"])
    runs["stopped"] = root / "stopped"
    return runs


def test_every_scene_gets_a_report_against_its_own_reference(scene_runs):
    from fsi_contact.studies.report import report

    texts = {name: path.read_text() for name, path in
             zip(scene_runs, report(list(scene_runs.values()), figures=False), strict=True)}
    cfd1 = texts["cfd1"]
    assert "Completed: t = " in cfd1 and "## Against the published values" in cfd1
    assert "CFD1; published: Turek & Hron (2006)" in cfd1
    assert "| drag N/m | 14.29 | 14.29 | 0.00% |" in cfd1         # 14.290 at level 0
    hertz = texts["hertz"]
    assert "## Against Hertz's solution" in hertz and "Johnson" in hertz
    half_width_error = float(hertz.split("| contact half-width a (m) |")[1].split("|")[2]
                             .strip().rstrip("%"))
    assert 0 < half_width_error < 3                  # 0.88 % measured at refinement 0
    short = texts["short"]
    assert "this run wrote none of those times (it ended at t = 0.1 s)" in short
    assert "| 0.05 | max |" in short and "| 0.1 | min |" in short       # its own tables
    stopped = texts["stopped"]
    assert "Stopped early: t = 0 s" in stopped and "Message: stopped at t = 0 s" in stopped
    assert "unknowns" in stopped and "? unknowns" not in stopped


def test_paraview_draws_the_runs_own_output_times_and_says_what_it_skipped(scene_runs,
                                                                            cli_env):
    import shutil

    if shutil.which("pvbatch") is None or shutil.which("xvfb-run") is None:
        pytest.skip("ParaView (pvbatch) or xvfb-run is not installed: run `make setup`")
    short = scene_runs["short"]
    r = fsi_contact("paraview", short, env=cli_env)
    assert r.returncode == 0, r.stderr
    drawn = sorted(p.name for p in short.glob("paraview_*.png"))
    assert drawn == ["paraview_speed_t0.05.png", "paraview_speed_t0.1.png",
                     "paraview_von_mises_t0.05.png", "paraview_von_mises_t0.1.png"]
    r = fsi_contact("paraview", short, "--times", "0.1", "7", env=cli_env)
    assert r.returncode == 0 and "skipped t = 7 s: not an output time" in r.stdout, r.stdout
    r = fsi_contact("paraview", short, "--times", "7", env=cli_env)
    assert r.returncode == 2 and "none of the times asked for" in r.stderr


def test_on_two_ranks_a_refusal_is_one_line_and_progress_is_plain_lines(tmp_path, cli_env):
    """Open MPI's banner after a non-zero exit buries a one-line error: --ranks runs mpirun
    with -q. A rank's stdout is a pseudo-terminal even when mpirun's is a file: progress
    is written as lines there, never with carriage returns."""
    r = fsi_contact("run", CASE, "--ranks", "2", "-o", tmp_path / "bad", "--set",
                    "contact.methd=none", env=cli_env)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"fsi-contact: error: {CASE}: contact.methd: unknown key (did you mean 'method'?)"]
    assert not (tmp_path / "bad").exists()
    r = fsi_contact("run", CASE, "-o", tmp_path / "good", "--set", "time.end=0.05",
                    "--set", "output.fields=false", env=cli_env, mpi=2)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stdout and "\nstep 1  t = 0.01 / 0.05 s" in r.stdout, r.stdout
    assert json.loads((tmp_path / "good" / "summary.json").read_text())["ranks"] == 2
