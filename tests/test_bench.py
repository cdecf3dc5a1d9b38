"""The Turek-Hron benchmark tables on synthetic run folders (no solver runs): values beside
the published ones, relative errors, and signals that must never be quoted as results."""

import csv
import json
import math

import numpy as np
import pytest

from fsi_contact.io import run_folder
from fsi_contact.studies import bench, runs
from fsi_contact.studies import workprecision as wp
from fsi_contact.studies.references import TUREK_HRON

FSI3 = TUREK_HRON["fsi3"]
STEPS = 100


def _signal(pub, t, growth=0.0, scale=1.0):
    """mean + amplitude * sin(2 pi f t), switched on smoothly over the first 2 s."""
    on = np.clip(t / 2.0, 0.0, 1.0) * np.exp(growth * t)
    return pub.value + scale * pub.amplitude * on * np.sin(2 * np.pi * pub.frequency * t)


def fake_run(root, name, end=6.0, growth=0.0, scale=1.0, status="finished", level=0,
             case="fsi3", values=None):
    """A run folder as `fsi-contact run` writes it (the files the bench reads), its signals
    those of `values` (default: the case's published ones)."""
    folder = root / name
    folder.mkdir(parents=True)
    run_folder.mark(folder, run_folder.RUN)
    t = np.arange(0.0, end + 1e-12, 1e-3)
    values = values or TUREK_HRON[case].values
    cols = {n: _signal(p, t, growth, scale) for n, p in values.items()}
    with open(folder / "series.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", *cols])
        w.writerows(zip(t, *cols.values(), strict=True))
    (folder / "config.yaml").write_text("time: {scheme: bdf2, dt: 0.001, adaptive: false}\n")
    (folder / "summary.json").write_text(json.dumps({"unknowns": 44100, "steps": STEPS,
                                                     "seconds_setup": 1.0,
                                                     "seconds_jit": 0.0}))
    with open(folder / "solver.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"seconds_{p}" for p in wp.TIME_PARTS])
        w.writerows([[0.1] * len(wp.TIME_PARTS)] * STEPS)
    wp_case = runs.Case(name, "bench", "config", level, ())
    rec = runs.Record(case, wp_case, status, "" if status == "finished" else "stopped at t = 3 s",
                    44100, STEPS, 0, 2 * STEPS, 60.0, 50.0, 1.0, {}, folder)
    return bench.Run(case, level, "config", "", rec)


def test_a_periodic_run_gives_the_published_values_back(tmp_path):
    run = fake_run(tmp_path, "exact")
    a = bench.analyse(FSI3, run.record.folder)
    assert not a.too_short and a.t_end == pytest.approx(6.0)
    for n, pub in FSI3.values.items():
        s = a.values[n]
        assert s.periodic and bench.is_result(a, n)
        assert s.mean == pytest.approx(pub.value, abs=1e-4 * pub.amplitude), n
        assert s.amplitude == pytest.approx(pub.amplitude, rel=1e-4), n
        assert s.frequency == pytest.approx(pub.frequency, rel=1e-3), n
        assert s.periods >= 3 * pub.frequency - 1               # all periods of the last 3 s


def test_the_tables_quote_results_and_never_a_transient_or_a_short_run(tmp_path):
    runs = [fake_run(tmp_path, "exact", level=0),
            fake_run(tmp_path, "growing", growth=0.05, level=1),     # 5 %/s: a transient
            fake_run(tmp_path, "stopped", end=3.0, status="failed", level=2)]
    plan = bench.Plan(cases=("fsi3",), levels=(0, 1, 2))
    md = bench.report(tmp_path, plan, runs, "fsi-contact bench turek --cases fsi3").read_text()
    rows = [line for line in md.splitlines() if line.startswith("| FSI3 |")]
    assert len(rows) == 2 * 3 * 4              # 3 runs x 4 quantities, published and refined
    exact = [r for r in rows if r.startswith("| FSI3 | 0 |")]
    assert all(" +- " in r.split("|")[6] for r in exact)
    # published values: errors ~0; the refined set (Turek et al. 2010) is off by its own gap
    errors = [r.split("|")[8] for r in exact[:4]]
    assert all(e.strip().startswith("0.0") for e in errors), errors
    growing = [r for r in rows if r.startswith("| FSI3 | 1 |")]
    assert all("NOT periodic" in r and "drifts" in r for r in growing)
    assert all(r.split("|")[8].strip() == "-" for r in growing)       # no error quoted
    stopped = [r for r in rows if r.startswith("| FSI3 | 2 |")]
    assert all("not a result" in r and "failed: stopped at t = 3 s" in r for r in stopped)
    assert (tmp_path / "fsi3_uy_A_m.png").stat().st_size > 10_000
    # the CSV: one row per run, quantity and statistic; only the first run is a result
    with open(tmp_path / "turek.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 3 * 4 * 3
    assert {r["level"] for r in table if r["result"] == "1"} == {"0"}
    uy = next(r for r in table if r["level"] == "0" and r["quantity"] == "uy_A_m"
              and r["statistic"] == "amplitude")
    assert float(uy["published"]) == 34.38e-3 and float(uy["relative_error"]) < 1e-3


def test_the_space_study_reports_the_change_between_levels(tmp_path):
    runs = [fake_run(tmp_path, "coarse", scale=1.02, level=0), fake_run(tmp_path, "fine")]
    runs[1].level = 1
    analyses = {id(r): bench.analyse(FSI3, r.record.folder) for r in runs}
    rows = [r for r in bench.convergence_rows(runs, analyses) if r.startswith("| space")]
    assert len(rows) == 1
    uy = rows[0].split("|")[4]                  # u_y(A): mean / amplitude / frequency
    mean, amplitude, frequency = (float(x.strip().rstrip("%")) for x in uy.split("/"))
    assert amplitude == pytest.approx(2.0, abs=0.02)        # the coarse level's 2 % more
    assert frequency < 0.05


def test_a_steady_case_against_its_published_values(tmp_path):
    folder = tmp_path / "runs" / "csm2" / "level_0"
    folder.mkdir(parents=True)
    (folder / "quantities.csv").write_text("t_s,ux_A_m,uy_A_m\n0.5,0,0\n1,-0.47369e-3,-16.97e-3\n")
    rec = runs.Record("csm2", runs.Case("level 0", "bench", "config", 0, ()), "finished", "", 730,
                    4, 0, 24, 1.7, 0.1, 1.0, {}, folder)
    plan = bench.Plan(cases=("csm2",), levels=(0,))
    md = bench.report(tmp_path, plan, [bench.Run("csm2", 0, "config", "", rec)], "cmd")
    rows = [r for r in md.read_text().splitlines() if r.startswith("| CSM2 |")]
    assert len(rows) == 2
    assert "| -0.00047369 | -0.000469 | 1.00% |" in rows[0]       # the last row, t = 1
    assert "| 0.00% |" in rows[1]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert bench.analyse(TUREK_HRON["csm2"], empty).values == {}


def test_bad_plans_are_one_clear_error():
    from fsi_contact.errors import ConfigError

    for plan, text in ((bench.Plan(cases=("fsi4",)), "unknown case 'fsi4'"),
                       (bench.Plan(dts=(-1.0,)), "--dt: -1 is out of range"),
                       (bench.Plan(rtols=(2.0,)), "--rtol: 2 is out of range"),
                       (bench.Plan(levels=(9,)), "--levels: 9 is out of range")):
        with pytest.raises(ConfigError, match=text):
            plan.check()


def test_a_child_run_does_not_inherit_an_enclosing_mpirun(monkeypatch):
    monkeypatch.setenv("OMPI_COMM_WORLD_RANK", "0")
    monkeypatch.setenv("PMIX_RANK", "0")
    monkeypatch.setenv("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env = runs.child_environment()
    assert "OMPI_COMM_WORLD_RANK" not in env and "PMIX_RANK" not in env
    assert env["OMPI_ALLOW_RUN_AS_ROOT"] == "1" and env["PYTHONPATH"]


def test_every_published_value_names_its_source_and_periodic_ones_are_complete():
    for name, bm in TUREK_HRON.items():
        assert "doi:10.1007/3-540-34596-5_15" in bm.source, name
        assert (bm.window is not None) == (name in ("cfd3", "csm3", "fsi2", "fsi3")), name
        for pub in [*bm.values.values(), *bm.refined.values()]:
            assert pub.periodic == bm.periodic, name
            assert not bm.periodic or (pub.amplitude > 0 and pub.frequency > 0), name
            assert math.isfinite(pub.value)


def test_each_case_with_a_refined_set_is_tabled_against_it_under_its_own_source(tmp_path):
    """FSI2 has a refined set too (FEATFLOW level 4+0): a run that gives it back has errors
    ~0 there and not against 2006, and the heading names FSI2's source, not FSI3's."""
    fsi2 = TUREK_HRON["fsi2"]
    runs = [fake_run(tmp_path, "fsi2", case="fsi2", values=fsi2.refined)]
    md = bench.report(tmp_path, bench.Plan(cases=("fsi2",), levels=(0,)), runs,
                      "fsi-contact bench turek --cases fsi2").read_text()
    assert "FSI2: " + fsi2.refined_source in md
    assert FSI3.refined_source not in md
    rows = [line for line in md.splitlines() if line.startswith("| FSI2 |")]
    assert len(rows) == 2 * 4                  # 4 quantities, published and refined
    against_2006, against_refined = rows[:4], rows[4:]
    assert all(r.split("|")[8].strip().startswith("0.0") for r in against_refined)
    assert not all(r.split("|")[8].strip().startswith("0.0") for r in against_2006)


def test_runs_from_earlier_commands_in_the_folder_join_the_report(tmp_path):
    """Runs are resumable by folder: a second command into the same folder reports the
    earlier command's runs too (read from their benchmark.json, never run again)."""
    scene = bench._scene("fsi3", bench.Plan(cases=("fsi3",)))
    for level, dt in ((1, 0.001), (0, 0.0005), (0, 0.001)):
        case = runs.Case(f"level {level} dt={dt:g}", "bench", f"dt={dt:g}", level, ())
        run = fake_run(tmp_path / "made", f"{level}_{dt}", level=level)
        folder = runs.run_folder(tmp_path, scene, case)
        folder.parent.mkdir(parents=True, exist_ok=True)
        run.record.folder.rename(folder)
        run.record.folder, run.record.case = folder, case
        runs._write_record(run.record, folder / "benchmark.json")
    collected = bench.collect(tmp_path, bench.Plan(cases=("fsi3",), levels=(0,)), [])
    assert [(r.level, r.time) for r in collected] == [(0, "dt=0.001"), (0, "dt=0.0005"),
                                                  (1, "dt=0.001")]   # coarse to fine
    assert all(r.record.status == "finished" and r.record.steps == STEPS for r in collected)
    analyses = {id(r): bench.analyse(FSI3, r.record.folder) for r in collected}
    studies = [row.split("|")[1:3] for row in bench.convergence_rows(collected, analyses)
               if row.startswith(("| space", "| time"))]
    assert [s[0].strip() for s in studies] == ["space", "time"]
    assert "dt=0.001 -> dt=0.0005, level 0" in studies[1][1]


def test_overrides_name_their_runs_and_a_bad_one_stops_before_any_run(tmp_path):
    from fsi_contact.errors import ConfigError

    plan = bench.Plan(cases=("fsi3",), levels=(0,), dts=(0.001, 0.0005),
                      overrides=("numerics.mesh_motion.kind=winslow",))
    cases = list(bench._cases(plan))
    assert [c[-1].label for c in cases] == [
        "level 0 dt=0.001 numerics.mesh_motion.kind=winslow",
        "level 0 dt=0.0005 numerics.mesh_motion.kind=winslow"]
    assert cases[0][-1].overrides == ("mesh.refinement=0", "time.adaptive=false",
                                      "time.dt=0.001", "numerics.mesh_motion.kind=winslow")
    bad = bench.Plan(cases=("csm2",), levels=(0,), overrides=("numerics.mesh_motion.kin=x",))
    with pytest.raises(ConfigError, match="did you mean 'kind'"):
        bench.run_all(tmp_path, bad, say=lambda line: None)
    assert not (tmp_path / "runs").exists()
