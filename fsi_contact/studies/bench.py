"""Turek & Hron benchmarks against the published values: `fsi-contact bench turek`.

Every run is its own process in its own folder, OUTDIR/runs/<case>/<run> (workprecision's
runner: a wall-time limit per run; a folder that holds a benchmark.json has been run and is
read, not run again, so a stopped benchmark resumes where it stopped; a run that stopped
keeps its files, and whatever it computed up to there is analysed and marked as such).
Every number in the tables is extracted from a run's files, so a run made by hand
(`fsi-contact run ...`) can be analysed the same way (`analyse`).

Steady cases (CFD1-2, CSM1-2, FSI1): the quantities at the end of the steady sweep.
Periodic cases (CFD3, CSM3, FSI2-3): the quantities at every accepted step (series.csv),
over the last `window` seconds (3 s: the published protocol asks for at least 3 s of
periodic motion after the smooth start; 4 s for CSM3 at 1.1 Hz), by periodic.py: mean and
amplitude from the peaks of the full periods in the window, the frequency from the upward
crossings of the mid-level, with a bound on its error; a signal whose periods still drift
by more than `tolerance` (1 % of the amplitude), or a run that ends before its smooth start
plus the window, is reported as not (yet) periodic and never as a result.
Outputs: OUTDIR/turek.md (tables), OUTDIR/turek.csv (one row per run, quantity, statistic),
OUTDIR/<case>_<quantity>.png (the last periods beside the published band).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

from .. import config
from ..errors import ConfigError
from ..io.run_folder import BENCH, claim
from ..io.tables import read_table
from .periodic import PeriodicStats, periodic_stats
from .references import TUREK_HRON, Benchmark, Published
from .runs import CONFIGS, Case, Record, Scene, run_case, run_folder
from .workprecision import breakdown

STEADY = tuple(n for n, b in TUREK_HRON.items() if not b.periodic)
LABELS = {"ux_A_m": ("u_x(A)", "m"), "uy_A_m": ("u_y(A)", "m"),
          "drag_N_per_m": ("drag", "N/m"), "lift_N_per_m": ("lift", "N/m")}
STATS = ("mean", "amplitude", "frequency")
STABILISATIONS = ("none", "streamline_diffusion", "supg")     # CFD1's study


# ------------------------------------------------------------------------- runs

@dataclass(frozen=True)
class Plan:
    """What to run: cases x levels x time settings (fixed dt, adaptive rtol, or the
    config's), and how to analyse the periodic ones."""

    cases: tuple[str, ...] = STEADY
    levels: tuple[int, ...] = (0, 1)
    dts: tuple[float, ...] = ()
    rtols: tuple[float, ...] = ()
    end: float | None = None
    window: float | None = None          # None: each case's own
    tolerance: float | None = None       # None: each case's own (1 %; CSM3 2 %)
    limit_s: float = 6 * 3600.0
    ranks: int = 1
    rerun: bool = False
    overrides: tuple[str, ...] = ()      # --set KEY=VALUE for every run (in its label too)

    def check(self) -> None:
        unknown = [c for c in self.cases if c not in TUREK_HRON]
        if unknown:
            raise ConfigError(f"--cases: unknown case {unknown[0]!r}; known: "
                              f"{', '.join(TUREK_HRON)}")
        for name, values, ok, rule in (
                ("--levels", self.levels, lambda v: 0 <= v <= 6, "0 to 6"),
                ("--dt", self.dts, lambda v: v > 0, "> 0 s"),
                ("--rtol", self.rtols, lambda v: 0 < v < 1, "between 0 and 1"),
                ("--end", [] if self.end is None else [self.end], lambda v: v > 0, "> 0 s"),
                ("--window", [] if self.window is None else [self.window], lambda v: v > 0,
                 "> 0 s"),
                ("--tolerance", [] if self.tolerance is None else [self.tolerance],
                 lambda v: 0 < v < 1, "between 0 and 1"),
                ("--limit", [self.limit_s], lambda v: v > 0, "> 0 s"),
                ("--ranks", [self.ranks], lambda v: v >= 1, ">= 1")):
            bad = [v for v in values if not (isinstance(v, int | float) and ok(v))]
            if bad:
                raise ConfigError(f"{name}: {bad[0]:g} is out of range: must be {rule}")


@dataclass
class Run:
    case: str
    level: int
    time: str                    # "config", "dt=...", "rtol=..."
    variant: str                 # "" or CFD1's stabilisation
    record: Record


def _cases(plan: Plan):
    """(case name, level, time label, variant, workprecision Case) for every run."""
    times = [(f"dt={dt:g}", ("time.adaptive=false", f"time.dt={dt}")) for dt in plan.dts]
    times += [(f"rtol={r:g}", ("time.adaptive=true", f"time.rtol={r}")) for r in plan.rtols]
    for name in plan.cases:
        bm = TUREK_HRON[name]
        variants = [("", ())]
        if name == "cfd1":
            variants += [(k, (f"numerics.stabilisation.kind={k}",)) for k in STABILISATIONS
                         if k != "none"]
        for level in plan.levels:
            for tlabel, tover in (times if bm.periodic and times else [("config", ())]):
                for vlabel, vover in variants:
                    label = " ".join(x for x in (
                        f"level {level}", "" if tlabel == "config" else tlabel,
                        f"end={plan.end:g}" if bm.periodic and plan.end else "", vlabel,
                        *(o.replace("/", "_").replace(" ", "") for o in plan.overrides))
                        if x)
                    over = (f"mesh.refinement={level}", *tover, *vover, *plan.overrides)
                    yield name, level, tlabel, vlabel, Case(label, "bench", tlabel, level,
                                                               over)


def _scene(name: str, plan: Plan) -> Scene:
    """The case as workprecision's runner sees it (output overrides, quantity extraction)."""
    bm = TUREK_HRON[name]
    base = ["output.fields=false", "output.tables=false"]
    if bm.periodic:
        end = plan.end or config.load(CONFIGS / bm.config).time.end
        base += ["output.series=true", f"output.interval={end}"]
        if plan.end:
            base.append(f"time.end={plan.end}")

    def qois(folder: Path) -> dict[str, float]:
        return flatten(analyse(bm, folder, plan.window, plan.tolerance))

    dummy = Case("", "bench", "", 0, ())
    return Scene(name, bm.config, tuple(base), qois, (), dummy, ())


def run_all(out: Path, plan: Plan, say=print) -> list[Run]:
    plan.check()
    planned = list(_cases(plan))
    scenes = {name: _scene(name, plan) for name in plan.cases}
    for name, _, _, _, case in planned:           # bad overrides: one line before any run
        config.load(CONFIGS / TUREK_HRON[name].config, [*scenes[name].base,
                                                            *case.overrides])
    launcher = () if plan.ranks == 1 else (shutil.which("mpirun") or "mpirun", "-n",
                                           str(plan.ranks))
    runs = []
    for name, level, tlabel, vlabel, case in planned:
        folder = run_folder(out, scenes[name], case)
        done = folder / "benchmark.json"
        if not done.is_file() or (plan.rerun and
                                  json.loads(done.read_text())["status"] != "finished"):
            say(f"  {name:5s} {case.label:24s} running (one row per step in {folder}/solver.csv)")
        rec = run_case(scenes[name], case, out, plan.limit_s, say, launcher, plan.rerun)
        runs.append(Run(name, level, tlabel, vlabel, rec))
    return runs


# ------------------------------------------------------------------------- analysis

@dataclass
class Analysis:
    """A run's quantities: steady values, or PeriodicStats per quantity."""

    values: dict[str, float | PeriodicStats]
    t_end: float = math.nan
    too_short: bool = False              # ends before the smooth start plus the window
    note: str = ""


def analyse(bm: Benchmark, folder: Path, window: float | None = None,
            tolerance: float | None = None) -> Analysis:
    """The benchmark quantities of one run folder (finished or not); window and tolerance
    default to the benchmark's own."""
    if not bm.periodic:
        path = folder / "quantities.csv"
        q = read_table(path) if path.is_file() else {}
        if not q or "t_s" not in q:
            return Analysis({}, note="no quantities written")
        return Analysis({n: float(q[n][-1]) for n in bm.values if n in q},
                        float(q["t_s"][-1]))
    path = folder / "series.csv"
    s = read_table(path) if path.is_file() else {}
    if not s or s["t_s"].size < 8:
        return Analysis({}, note="no series written (output.series)")
    window, tolerance = window or bm.window, tolerance or bm.tolerance
    t = s["t_s"]
    keep = t >= t[-1] - window
    values = {}
    for n in bm.values:
        if n in s and keep.sum() >= 8:
            values[n] = periodic_stats(t[keep], s[n][keep], periods=None,
                                       tolerance=tolerance)
    short = t[-1] < bm.start + window - 1e-9
    note = (f"ends at t = {t[-1]:.4g} s, before the smooth start ({bm.start:g} s) plus "
            f"{window:g} s of periodic motion") if short else ""
    return Analysis(values, float(t[-1]), short, note)


def flatten(a: Analysis) -> dict[str, float]:
    out = {"t_end_s": a.t_end}
    for n, v in a.values.items():
        if isinstance(v, PeriodicStats):
            out |= {f"{n}.mean": v.mean, f"{n}.amplitude": v.amplitude,
                    f"{n}.frequency": v.frequency, f"{n}.frequency_resolution":
                    v.frequency_resolution, f"{n}.periods": float(v.periods),
                    f"{n}.periodic": float(v.periodic and not a.too_short),
                    f"{n}.drift": v.drift}
        else:
            out[n] = v
    return out


def relative_error(ours: float, published: float) -> float:
    if not (math.isfinite(ours) and math.isfinite(published)) or published == 0:
        return math.nan
    return abs(ours - published) / abs(published)


def is_result(a: Analysis, n: str) -> bool:
    """A periodic quantity is a result only if periodic over a long enough run."""
    v = a.values.get(n)
    return isinstance(v, PeriodicStats) and v.periodic and not a.too_short


# ------------------------------------------------------------------------- tables

def _fmt(x: float, digits: int = 4) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2%}"


def _status(r: Record) -> str:
    return r.status if r.status == "finished" else f"{r.status}: {r.message}"


def _cost(r: Record) -> list[str]:
    wall = r.seconds_process
    return [f"{r.steps}", f"{r.newton}", _fmt(wall, 4)]


def _time_setting(run: Run, folder: Path) -> str:
    """dt or rtol as run (from the run's resolved config)."""
    path = folder / "config.yaml"
    if not path.is_file():
        return run.time
    import yaml

    tc = yaml.safe_load(path.read_text()).get("time", {})
    if tc.get("scheme") == "steady":
        return "steady"
    end = f" to {tc['end']:g} s" if "end" in tc else ""
    scheme = tc.get("scheme", "bdf2")
    if scheme == "generalized_alpha":
        scheme = f"gen-alpha rho_inf {tc.get('rho_inf', 0.5):g}"
    if tc.get("adaptive"):
        return f"{'' if scheme.startswith('bdf') else scheme + ' '}adaptive rtol " \
               f"{tc.get('rtol'):g}{end}"
    return f"{scheme} dt {tc.get('dt'):g} s{end}"


def steady_rows(runs: list[Run], analyses: dict[int, Analysis]) -> list[str]:
    lines = ["| case | level | unknowns | quantity | ours | published | rel. error | steps | "
             "Newton | wall s | status |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for run in runs:
        bm = TUREK_HRON[run.case]
        if bm.periodic or run.variant:
            continue
        a = analyses[id(run)]
        for n, pub in bm.values.items():
            ours = a.values.get(n, math.nan)
            lines.append(f"| {run.case.upper()} | {run.level} | {run.record.unknowns:,} | "
                         f"{LABELS[n][0]} ({LABELS[n][1]}) | {_fmt(ours, 5)} | "
                         f"{pub.describe()} | {_pct(relative_error(ours, pub.value))} | "
                         + " | ".join(_cost(run.record)) + f" | {_status(run.record)} |")
    return lines


def _periodic_cells(v: PeriodicStats | None, pub: Published, a: Analysis):
    """(ours, errors, periods) cells of one periodic quantity."""
    if v is None:
        return "no data", "-", "-"
    if a.too_short:
        return f"not a result: {a.note}", "-", f"{v.periods}"
    if not v.periodic:
        return f"NOT periodic: {v.reason}", "-", f"{v.periods}"
    ours = (f"{v.mean:.4g} +- {v.amplitude:.4g} [{v.frequency:.4g} +- "
            f"{v.frequency_resolution:.2g}]")
    e_mean = relative_error(v.mean, pub.value)
    mean = _pct(e_mean)
    if abs(pub.value) < 0.1 * pub.amplitude:   # a mean near zero: also against the amplitude
        mean += f" ({abs(v.mean - pub.value) / pub.amplitude:.2%} of the amplitude)"
    errors = (f"{mean} / {_pct(relative_error(v.amplitude, pub.amplitude))} / "
              f"{_pct(relative_error(v.frequency, pub.frequency))}")
    return ours, errors, f"{v.periods}"


def periodic_rows(runs: list[Run], analyses: dict[int, Analysis], refined: bool = False
                  ) -> list[str]:
    lines = ["| case | level | unknowns | time | quantity | ours: mean +- amplitude "
             "[frequency +- bound, Hz] | published | error mean / amplitude / frequency | "
             "periods | steps | Newton | wall s | status |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for run in runs:
        bm = TUREK_HRON[run.case]
        if not bm.periodic or (refined and not bm.refined):
            continue
        a = analyses[id(run)]
        table = bm.refined if refined else bm.values
        for n, pub in table.items():
            ours, errors, periods = _periodic_cells(a.values.get(n), pub, a)
            lines.append(f"| {run.case.upper()} | {run.level} | {run.record.unknowns:,} | "
                         f"{_time_setting(run, run.record.folder)} | {LABELS[n][0]} "
                         f"({LABELS[n][1]}) | {ours} | {pub.describe()} | {errors} | "
                         f"{periods} | " + " | ".join(_cost(run.record))
                         + f" | {_status(run.record)} |")
    return lines


def stabilisation_rows(runs: list[Run], analyses: dict[int, Analysis]) -> list[str]:
    cfd1 = [r for r in runs if r.case == "cfd1"]
    if len({r.variant for r in cfd1}) < 2:
        return []
    refs = TUREK_HRON["cfd1"].values
    lines = ["", "CFD1 drag and lift by stabilisation (the paper's streamline diffusion is "
             "inconsistent: it adds O(h) error):", "",
             "| stabilisation | level | drag | rel. error | lift | rel. error | status |",
             "|---|---|---|---|---|---|---|"]
    for r in sorted(cfd1, key=lambda r: (STABILISATIONS.index(r.variant or "none"), r.level)):
        v = analyses[id(r)].values
        dr, li = v.get("drag_N_per_m", math.nan), v.get("lift_N_per_m", math.nan)
        lines.append(f"| {r.variant or 'none'} | {r.level} | {_fmt(dr, 5)} | "
                     f"{_pct(relative_error(dr, refs['drag_N_per_m'].value))} | {_fmt(li, 5)}"
                     f" | {_pct(relative_error(li, refs['lift_N_per_m'].value))} | "
                     f"{_status(r.record)} |")
    return lines


def convergence_rows(runs: list[Run], analyses: dict[int, Analysis]) -> list[str]:
    """Where the remaining error sits: the change from one level to the next finer at the
    same time setting (space), and from one time setting to the next on the same level
    (time), relative to the second run; only between runs whose quantities are results."""
    lines = []
    for name in dict.fromkeys(r.case for r in runs):
        bm = TUREK_HRON[name]
        mine = [r for r in runs if r.case == name]
        pairs = [("space", f"level {a.level} -> {b.level}, {a.time}", a, b)
                 for a in mine for b in mine if a.time == b.time and b.level == a.level + 1]
        pairs += [("time", f"{a.time} -> {b.time}, level {a.level}", a, b)
                  for a, b in zip(mine[:-1], mine[1:], strict=True)
                  if a.level == b.level and a.time != b.time]
        if not bm.periodic or not pairs:
            continue
        lines += ["", f"{name.upper()}: change of mean / amplitude / frequency between runs, "
                  "relative to the second run (space: one level finer; time: the next time "
                  "setting):", "",
                  "| study | runs | " + " | ".join(LABELS[n][0] for n in bm.values) + " |",
                  "|---|---|" + "---|" * len(bm.values)]
        for kind, label, a, b in pairs:
            cells = []
            for n in bm.values:
                if not (is_result(analyses[id(a)], n) and is_result(analyses[id(b)], n)):
                    cells.append("-")
                    continue
                va, vb = analyses[id(a)].values[n], analyses[id(b)].values[n]
                cells.append(" / ".join(_pct(relative_error(getattr(va, s), getattr(vb, s)))
                                        for s in STATS))
            lines.append(f"| {kind} | {label} | " + " | ".join(cells) + " |")
    return lines


def csv_rows(runs: list[Run], analyses: dict[int, Analysis]) -> list[dict]:
    rows = []
    for run in runs:
        bm = TUREK_HRON[run.case]
        a, rec = analyses[id(run)], run.record
        common = {"case": run.case, "level": run.level, "time": run.time,
                  "variant": run.variant, "status": rec.status, "unknowns": rec.unknowns,
                  "steps": rec.steps, "newton": rec.newton,
                  "seconds_process": rec.seconds_process, "t_end_s": a.t_end}
        for n, pub in bm.values.items():
            v = a.values.get(n)
            if not bm.periodic:
                ours = v if v is not None else math.nan
                rows.append({**common, "quantity": n, "statistic": "value", "ours": ours,
                             "published": pub.value,
                             "relative_error": relative_error(ours, pub.value),
                             "result": int(v is not None), "periods": "", "drift": "",
                             "frequency_resolution": ""})
                continue
            for stat, ref in zip(STATS, (pub.value, pub.amplitude, pub.frequency),
                                 strict=True):
                ours = getattr(v, stat) if v is not None else math.nan
                rows.append({**common, "quantity": n, "statistic": stat, "ours": ours,
                             "published": ref, "relative_error": relative_error(ours, ref),
                             "result": int(is_result(a, n)),
                             "periods": v.periods if v else 0,
                             "drift": v.drift if v else math.nan,
                             "frequency_resolution": v.frequency_resolution if v else
                             math.nan})
    return rows


METHOD = ("Periodic cases: the quantities at every accepted step (series.csv) over the "
          "last {window}; mean = (max + min) / 2 and amplitude = (max - min) / 2 over the "
          "peaks of all full periods in that window (each peak refined by the parabola "
          "through the extreme sample and its neighbours); frequency = full periods / their "
          "duration between upward crossings of the mid-level (linear interpolation, "
          "hysteresis 10 % of the half-range), +- a bound (the two end steps over the "
          "duration). Periodic only if every period's amplitude and mean (or every second "
          "period's) agree to {tol} of the amplitude and the run is longer than its "
          "smooth start plus the window; otherwise NOT periodic, never a result. The "
          "published frequencies of FSI2/FSI3 are given to 2-3 digits (3.8, 2.0, 10.9, "
          "5.3 Hz): a frequency error below their rounding (up to 2.5 %) means nothing.")


def report(out: Path, plan: Plan, runs: list[Run], command: str) -> Path:
    analyses = {id(r): analyse(TUREK_HRON[r.case], r.record.folder, plan.window,
                               plan.tolerance) for r in runs}
    lines = ["# Turek-Hron benchmarks", "", f"Command: `{command}` (the tables also hold "
             f"every earlier run of these cases in {out}/runs); one process per run "
             f"({plan.ranks} rank{'s' * (plan.ranks > 1)} each); wall s = the whole "
             "process (mesh, set-up, JIT, time loop).", ""]
    cases = dict.fromkeys(r.case for r in runs)
    lines += ["Published values:", ""] + [f"- {c.upper()}: {TUREK_HRON[c].source}"
                                          for c in cases] + [""]
    if any(not TUREK_HRON[c].periodic for c in cases):
        lines += ["## Steady", ""] + steady_rows(runs, analyses) \
            + stabilisation_rows(runs, analyses) + [""]
    if any(TUREK_HRON[c].periodic for c in cases):
        window = f"{plan.window:g} s" if plan.window else "3 s (CSM3: 4 s)"
        tol = f"{100 * plan.tolerance:g} %" if plan.tolerance else "1 % (CSM3: 2 %)"
        lines += ["## Periodic", "", METHOD.format(window=window, tol=tol),
                  ""] + periodic_rows(runs, analyses) + convergence_rows(runs, analyses)
        refined = [c for c in cases if TUREK_HRON[c].refined]
        if refined:
            lines += ["", "Against the refined reference values: " + "; ".join(
                f"{c.upper()}: {TUREK_HRON[c].refined_source}" for c in refined), ""]
            lines += periodic_rows(runs, analyses, refined=True)
        lines += ["", "Where the time goes (shares of the time loop, solver.csv):", "",
                  *breakdown([r.record for r in runs if TUREK_HRON[r.case].periodic])]
        for c in cases:
            if TUREK_HRON[c].periodic:
                png = figure_for(out, c, [r for r in runs if r.case == c])
                if png:
                    lines += [f"![{c}]({png.name})", ""]
    md = out / "turek.md"
    md.write_text("\n".join(lines) + "\n")
    rows = csv_rows(runs, analyses)
    with open(out / "turek.csv", "w", newline="") as f:
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return md


# ------------------------------------------------------------------------- figures

MAIN_QUANTITY = {"cfd3": "lift_N_per_m"}          # the others: u_y(A)


def figure_for(out: Path, case: str, runs: list[Run]) -> Path | None:
    folders = [r.record.folder for r in runs if (r.record.folder / "series.csv").is_file()]
    if not folders:
        return None
    q = MAIN_QUANTITY.get(case, "uy_A_m")
    labels = [f"level {r.level}, {_time_setting(r, r.record.folder)}" for r in runs
              if (r.record.folder / "series.csv").is_file()]
    return last_periods_figure(folders, labels, out / f"{case}_{q}.png", q,
                               TUREK_HRON[case].values[q], title=case.upper())


def last_periods_figure(folders: list[Path], labels: list[str], png: Path,
                        quantity: str = "uy_A_m", published: Published | None = None,
                        periods: int = 3, title: str = "FSI3") -> Path:
    """Side by side, one panel per run folder: `quantity` over its last `periods` periods
    (of the published frequency, else of the run's own) against time, with the published
    mean +- amplitude as a band. Works on any run folders with a series.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name, unit = LABELS.get(quantity, (quantity, ""))
    fig, axes = plt.subplots(1, len(folders), figsize=(4.2 * len(folders) + 0.8, 3.6),
                             sharey=True, squeeze=False)
    for ax, folder, label in zip(axes[0], folders, labels, strict=True):
        s = read_table(folder / "series.csv")
        t, y = s["t_s"], s[quantity]
        f = published.frequency if published and published.frequency else \
            periodic_stats(t, y, periods=None).frequency
        span = periods / f if f and math.isfinite(f) else t[-1] - t[0]
        keep = t >= t[-1] - span
        if published is not None and published.periodic:
            lo, hi = published.value - published.amplitude, \
                published.value + published.amplitude
            ax.axhspan(lo, hi, color="tab:orange", alpha=0.15,
                       label="published mean +- amplitude")
            for v, ls in ((lo, "--"), (hi, "--"), (published.value, ":")):
                ax.axhline(v, color="tab:orange", lw=0.9, ls=ls)
        ax.plot(t[keep], y[keep], "-", color="tab:blue", lw=1.2, label="ours")
        ax.set_title(f"{title}: {label}", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(f"{name} ({unit})")
    axes[0][0].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return png


def collect(out: Path, plan: Plan, runs: list[Run]) -> list[Run]:
    """`runs` and every other run of the plan's cases already in OUTDIR/runs (from earlier
    commands into the same folder: one report covers them all), in case, level and time
    order."""
    have = {r.record.folder.resolve() for r in runs}
    found = list(runs)
    for name in plan.cases:
        scene = _scene(name, plan)
        for done in sorted((out / "runs" / name).glob("*/benchmark.json")):
            if done.parent.resolve() in have:
                continue
            case = Case(**{k: (tuple(v) if k == "overrides" else v)
                              for k, v in json.loads(done.read_text())["case"].items()})
            rec = run_case(scene, case, out, plan.limit_s)      # read, not run
            variant = next((k for k in STABILISATIONS if case.label.endswith(k)), "")
            found.append(Run(name, int(case.parameter), case.method, variant, rec))
    order = {n: i for i, n in enumerate(TUREK_HRON)}

    def time_key(label: str):          # config, then dt, then rtol; each coarse to fine
        kind, _, value = label.partition("=")
        return (("config", "dt", "rtol").index(kind) if kind in ("dt", "rtol") else 0,
                -float(value) if value else 0.0)

    return sorted(found, key=lambda r: (order[r.case], r.variant, r.level, time_key(r.time)))


def benchmark(out: Path, plan: Plan, command: str, say=print) -> Path:
    claim(out, BENCH)                     # new, empty, or a benchmark's own
    runs = collect(out, plan, run_all(out, plan, say))
    md = report(out, plan, runs, command)
    (out / "plan.json").write_text(json.dumps(plan.__dict__, indent=1, default=list) + "\n")
    return md
