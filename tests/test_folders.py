"""The folder rules where they are hardest to keep: a user's file anywhere in a run folder,
a symbolic link, a failure or a kill in the middle of --overwrite, a run folder of the
previous version, a write that fails in a run's last step."""

import errno
import json
import os
import shutil

import pytest
from mpi4py import MPI

from fsi_contact import api, config
from fsi_contact.errors import OutputError
from fsi_contact.io import checkpoint, run_folder
from fsi_contact.io.run_folder import MARKER, NewRun
from fsi_contact.runcontrol import WriteStopped
from fsi_contact.simulation import Simulation

from .conftest import CONFIGS

CASE = CONFIGS / "seed_new.yaml"
SHORT = ["time.end=0.02", "output.interval=0.01"]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A finished run, to copy."""
    out = tmp_path_factory.mktemp("made") / "run"
    api.run(CASE, out, overrides=SHORT, quiet=True, comm=MPI.COMM_SELF)
    return out


def files(folder):
    return {p: p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("where", ["notes.csv", "fields/notes.txt", "checkpoints/mine.h5",
                                   "report.md/inside"])
def test_a_users_file_anywhere_in_a_run_folder_stops_overwrite(made, tmp_path, where):
    """Only the files a run writes, by their exact names, may go: a .csv of one's own, a
    file put into fields/ or checkpoints/, a folder named like a run's file."""
    run = tmp_path / "run"
    shutil.copytree(made, run)
    (run / where).parent.mkdir(parents=True, exist_ok=True)
    (run / where).write_text("mine")
    before = files(run)
    with pytest.raises(OutputError, match=f"holds {where.split('/inside')[0]}, which no"):
        NewRun.prepare(run, overwrite=True, comm=MPI.COMM_SELF)
    assert files(run) == before and sorted(tmp_path.iterdir()) == [run]


def test_a_symbolic_link_is_not_replaced(made, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(made, run)
    (tmp_path / "link").symlink_to(run)
    with pytest.raises(OutputError, match="is a symbolic link"):
        NewRun.prepare(tmp_path / "link", overwrite=True, comm=MPI.COMM_SELF)
    assert (tmp_path / "link").is_symlink() and (run / MARKER).is_file()


def test_a_failure_after_the_old_run_was_moved_aside_puts_it_back(made, tmp_path,
                                                                   monkeypatch):
    """A full disk when the new folder is made (its marker cannot be written): the old
    run comes back under its name, nothing is left aside, one clear error."""
    run = tmp_path / "run"
    shutil.copytree(made, run)
    before = files(run)

    def full(folder, kind):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(run_folder, "mark", full)
    with pytest.raises(OutputError, match="No space left on device"):
        NewRun.prepare(run, overwrite=True, comm=MPI.COMM_SELF)
    assert files(run) == before and sorted(tmp_path.iterdir()) == [run]


def test_an_overwrite_killed_during_set_up_leaves_the_old_run_to_be_found(made, tmp_path):
    """SIGKILL during set-up leaves the old run under its hidden name: the next command
    says where it is instead of replacing the folder again."""
    run = tmp_path / "run"
    shutil.copytree(made, run)
    aside = tmp_path / ".run.replaced-999999999"          # a process that is gone
    shutil.copytree(made, aside)
    with pytest.raises(OutputError, match=f"the run it was replacing is kept in {aside}"):
        NewRun.prepare(run, overwrite=True, comm=MPI.COMM_SELF)
    assert aside.is_dir() and (run / MARKER).is_file()


def test_a_run_folder_of_the_previous_version_is_adopted_before_use(made, tmp_path):
    """fsi-contact 0.1 wrote no marker: such a folder is refused with the command that
    marks it, then taken."""
    old = tmp_path / "old"
    shutil.copytree(made, old)
    (old / MARKER).unlink()
    with pytest.raises(OutputError, match=f"fsi-contact adopt {old}"):
        api.resume(old, ["time.end=0.03"], quiet=True, comm=MPI.COMM_SELF)
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "config.yaml").write_text("scene: two_leaflets\n")
    with pytest.raises(OutputError, match="does not look like a run folder"):
        api.adopt(plain, comm=MPI.COMM_SELF)
    api.adopt(old, comm=MPI.COMM_SELF)
    result = api.resume(old, ["time.end=0.03"], quiet=True, comm=MPI.COMM_SELF)
    assert result.status == "completed" and result.t_s == pytest.approx(0.03)


def test_a_write_that_fails_in_the_last_step_stops_the_run_without_a_final_checkpoint(
        tmp_path):
    """No safe point follows the last step: the end of the run looks at the failures
    itself (a final checkpoint would record the table cut short)."""
    cfg = config.load(CASE, SHORT)
    sim = Simulation(cfg, tmp_path, MPI.COMM_SELF, quiet=True)
    record = sim._record

    def failing(*args, **kwargs):
        record(*args, **kwargs)
        if sim.steps == 2:
            sim.failures.first = "cannot write solver.csv: No space left on device"
    sim._record = failing
    with pytest.raises(WriteStopped, match="No space left on device"):
        sim.run()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "stopped" and summary["t_s"] == pytest.approx(0.02)
    assert checkpoint.latest(tmp_path, MPI.COMM_SELF) is None    # no final checkpoint
    assert not os.path.exists(tmp_path / ".running")
