"""Runs of a study, each in its own process and folder, with a wall-time limit.

A study (a benchmark, the work-precision study, a stress map) runs `fsi-contact run` as a
child process per case: a stop of the study or the limit reaches the run as SIGTERM and is
waited for, so the run stops after its step with a checkpoint; a folder that holds a
benchmark.json has been run and is read, not run again, so a stopped study resumes where
it stopped.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io.run_folder import RUN, kind_of, mark
from ..io.tables import read_table

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@dataclass(frozen=True)
class Case:
    label: str
    study: str                  # "time", "space" or "reference"
    method: str                 # "bdf1", "bdf2", "adaptive", "steady"
    parameter: float            # dt (s), rtol, or mesh level
    overrides: tuple[str, ...]
    config: str | None = None   # another config than the scene's (then no scene.base)


@dataclass(frozen=True)
class Scene:
    name: str
    config: str
    base: tuple[str, ...]
    qois: Callable[[Path], dict[str, float]]
    time_cases: tuple[Case, ...]
    reference: Case
    space_cases: tuple[Case, ...]
    published: dict[str, float] = field(default_factory=dict)
    note: str = ""
    published_qois: Callable[[Path], dict[str, float]] | None = None   # as published


def fixed(method: str, dt: float, study: str = "time", extra=()) -> Case:
    return Case(f"{method} dt={dt:g}", study, method, dt,
                (f"time.scheme={method}", f"time.dt={dt}", "time.adaptive=false", *extra))


def adaptive(rtol: float, study: str = "time", extra=()) -> Case:
    """Adaptive BDF, whatever scheme the scene's config ships with."""
    return Case(f"adaptive rtol={rtol:g}", study, "adaptive", rtol,
                ("time.scheme=bdf2", "time.adaptive=true", f"time.rtol={rtol}", *extra))


def alpha(dt: float, rho: float, study: str = "time", extra=()) -> Case:
    """Fixed generalized-alpha steps with that rho_inf."""
    return Case(f"gen-alpha rho={rho:g} dt={dt:g}", study, f"gen-alpha {rho:g}", dt,
                ("time.scheme=generalized_alpha", f"time.rho_inf={rho}", f"time.dt={dt}",
                 "time.adaptive=false", *extra))


def alpha_adaptive(rtol: float, rho: float, study: str = "time", extra=()) -> Case:
    """Adaptive generalized-alpha steps with that rho_inf."""
    return Case(f"gen-alpha rho={rho:g} adaptive rtol={rtol:g}", study,
                f"gen-alpha {rho:g} adaptive", rtol,
                ("time.scheme=generalized_alpha", f"time.rho_inf={rho}", "time.adaptive=true",
                 f"time.rtol={rtol}", *extra))


def level(n: int, time_case: Case) -> Case:
    return Case(f"level {n}", "space", time_case.method, n,
                (*time_case.overrides, f"mesh.refinement={n}"), time_case.config)


def steady_level(n: int, config: str) -> Case:
    return Case(f"level {n}", "space", "steady", n, (f"mesh.refinement={n}",), config)


@dataclass
class Record:
    scene: str
    case: Case
    status: str                     # finished | failed | timeout
    message: str
    unknowns: int = 0
    steps: int = 0
    rejected: int = 0
    newton: int = 0
    seconds_process: float = math.nan
    seconds_run: float = math.nan
    seconds_setup: float = math.nan
    qois: dict[str, float] = field(default_factory=dict)
    folder: Path | None = None
    cpu_process: float = math.nan   # CPU seconds of the run's process (less sensitive to
                                    # other load on the machine than wall time)


def child_environment() -> dict[str, str]:
    """The environment for a run in its own process: this package first on the path, and
    without the variables of an enclosing mpirun (a child that inherits them takes itself
    for a rank of that job and aborts in MPI_Init)."""
    keep = ("OMPI_ALLOW_RUN_AS_ROOT", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM")
    env = {k: v for k, v in os.environ.items()
           if k in keep or not k.startswith(("OMPI_", "PMIX_", "PRTE_", "ORTE_"))}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[2])
    return env


def run_folder(root: Path, scene: Scene, case: Case) -> Path:
    return root / "runs" / scene.name / case.label.replace(" ", "_").replace("=", "")


def progress_from_files(rec: Record) -> None:
    """Unknowns, steps and Newton iterations of a run that did not finish (no summary.json),
    from its log.txt and solver.csv: what it did up to where it stopped."""
    folder = rec.folder
    log = folder / "log.txt"
    if log.is_file():
        found = re.findall(r"(\d+) unknowns", log.read_text())
        rec.unknowns = int(found[-1]) if found else 0
    if (folder / "solver.csv").is_file():
        t = read_table(folder / "solver.csv")
        if t:
            ok = t["accepted"] == 1
            rec.steps, rec.rejected = int(ok.sum()), int((~ok).sum())
            rec.newton = int(np.nansum(t["newton_iterations"][ok]))


def run_case(scene: Scene, case: Case, root: Path, limit_s: float, say=print,
             launcher: tuple[str, ...] = (), rerun: bool = False,
             load_only: bool = False) -> Record | None:
    """Run one case in its own process (`launcher` in front, e.g. mpirun -n 2), in its own
    folder; a folder with a benchmark.json is a case already run: read, not run again
    (unless it did not finish and `rerun`). load_only: never run (None if not done)."""
    folder = run_folder(root, scene, case)
    done = folder / "benchmark.json"
    if load_only and not done.is_file():
        return None
    if done.is_file() and rerun and json.loads(done.read_text())["status"] != "finished":
        done.unlink()
    if done.is_file():
        data = json.loads(done.read_text())
        rec = Record(scene.name, case, data["status"], data["message"], data["unknowns"],
                     data["steps"], data["rejected"], data["newton"],
                     data["seconds_process"], data["seconds_run"], data["seconds_setup"],
                     data["qois"], folder, data.get("cpu_process", math.nan))
        if rec.status == "finished":
            rec.qois = scene.qois(folder)      # the extraction may have changed since
        return rec
    cmd = [*launcher, sys.executable, "-m", "fsi_contact.cli", "run",
           str(CONFIGS / (case.config or scene.config)), "-o", str(folder), "--overwrite"]
    for o in ((*scene.base, *case.overrides) if case.config is None else case.overrides):
        cmd += ["--set", o]
    t0 = time.perf_counter()
    cpu0 = _children_cpu()
    try:
        returncode, stderr = run_child(cmd, limit_s)
        status = "finished" if returncode == 0 else "failed"
        message = (stderr.strip().splitlines() or [""])[-1] if returncode else ""
    except subprocess.TimeoutExpired:
        status, message = "timeout", f"wall-time limit of {limit_s:g} s"
    except Stopped as stop:            # keep what the run wrote, say so, then stop
        _write_record(Record(scene.name, case, "interrupted", f"interrupted ({stop})",
                             seconds_process=time.perf_counter() - t0, folder=folder), done)
        raise KeyboardInterrupt from None
    wall = time.perf_counter() - t0
    rec = Record(scene.name, case, status, message, seconds_process=wall, folder=folder,
                 cpu_process=_children_cpu() - cpu0)
    summary = folder / "summary.json"
    if status != "finished":
        progress_from_files(rec)
    if status == "finished" and summary.is_file():
        s = json.loads(summary.read_text())
        rec.unknowns, rec.steps, rec.rejected = s["unknowns"], s["steps"], s.get("rejected", 0)
        rec.newton, rec.seconds_run = s["newton_iterations"], s["seconds_wall"]
        rec.seconds_setup = s.get("seconds_setup", math.nan)
        try:
            rec.qois = scene.qois(folder)
        except Exception as e:  # noqa: BLE001 (a run whose files do not give the quantity)
            rec.status, rec.message = "failed", f"quantities: {e}"
    say(f"  {scene.name:5s} {case.label:24s} {rec.status:8s} {wall:7.1f} s  "
        f"{rec.steps} steps {rec.message}")
    _write_record(rec, done)
    return rec


class Stopped(Exception):
    """The benchmark itself was asked to stop (Ctrl-C, SIGTERM, SIGHUP)."""


STOP_GRACE_S = 600.0     # how long a run may take to finish its step and checkpoint


def run_child(cmd: list[str], limit_s: float) -> tuple[int, str]:
    """Run `cmd` in its own session (a Ctrl-C on the terminal reaches this process only)
    and wait. A stop of this process, or the wall-time limit, is passed on to the run as
    SIGTERM and waited for, so that it stops after its step with a checkpoint (killing it,
    as subprocess.run does, would lose that). Returns (exit status, stderr); raises
    subprocess.TimeoutExpired after the limit, Stopped on a stop request."""
    import signal

    def stop(signum, frame):
        raise Stopped(signal.Signals(signum).name)

    asked = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {s: signal.signal(s, stop) for s in asked} \
        if threading.current_thread() is threading.main_thread() else {}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=child_environment(), start_new_session=True)
    try:
        _, stderr = p.communicate(timeout=limit_s)
        return p.returncode, stderr
    except (subprocess.TimeoutExpired, Stopped):
        for s, h in previous.items():            # a second Ctrl-C: stop waiting
            signal.signal(s, h)
        p.send_signal(signal.SIGTERM)
        try:
            p.communicate(timeout=STOP_GRACE_S)
        except (subprocess.TimeoutExpired, KeyboardInterrupt):
            p.kill()
            p.communicate()
        raise
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _children_cpu() -> float:
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _write_record(rec: Record, done: Path) -> None:
    """The case's record, in its run folder; never into a folder the run refused (one that
    no run made); a folder the run never made (it failed before) is made as a run's."""
    folder = done.parent
    if not folder.exists():
        folder.mkdir(parents=True)
        mark(folder, RUN)
    elif kind_of(folder) != RUN:
        return
    done.write_text(json.dumps({**rec.__dict__, "case": rec.case.__dict__,
                                "folder": str(rec.folder)}, indent=1, default=float) + "\n")


