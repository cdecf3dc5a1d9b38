"""`fsi-contact report OUTDIR [OUTDIR2 ...]`: report.md (+ report.html) in each run folder.

Tables 3 and 4 beside the paper's values for the same method, the paper's qualitative
claims marked holds / does not hold with the evidence (when runs of both methods are given),
Figure 2 and 3 analogues, time series, and cost beside the paper's. Reads only the run
folders (CSV, JSON, fields.xdmf and its HDF5 files): no solver is loaded, so it works on
finished runs anywhere.
"""

from __future__ import annotations

import csv
import html
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .errors import FsiContactError

SEED = Path(__file__).resolve().parent / "data"   # the paper's tables (shared/seed, SI units)
PAPER_HOURS, PAPER_DOFS = 8.0, {"new": 2789, "default": 2820}
METHOD = {"transient_hertz": "new", "default_augmented": "default"}
TIMES = (1.0, 5.0, 10.0)


class ReportError(FsiContactError):
    exit_status = 2


def _read_csv(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return [{k: _num(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _num(text: str):
    try:
        return float(text)
    except (TypeError, ValueError):
        return text


def paper_tables(seed: Path = SEED) -> dict[str, list[dict]]:
    return {name: _read_csv(seed / f"paper_{name}.csv") for name in ("table3", "table4")}


@dataclass
class Run:
    path: Path
    config: dict
    tables: dict[str, list[dict]]
    quantities: list[dict]
    solver: list[dict]
    summary: dict
    profile: list[dict]

    @property
    def method(self) -> str:
        return METHOD.get(self.config.get("contact", {}).get("method"), "none")

    @property
    def label(self) -> str:
        return f"{self.path.name} ({self.method} method)"

    def row(self, table: str, t: float, stat: str) -> dict | None:
        for r in self.tables[table]:
            if abs(r["t_s"] - t) < 1e-9 and r["stat"] == stat:
                return r
        return None

    def onset(self) -> float:
        """First solved time with a contact pressure (per step: the transient run's steps,
        the default method's parametric steps)."""
        for r in self.solver:
            if r.get("accepted", 1) and r.get("contact_pressure_max_Pa", 0.0) > 0.0:
                return r["t_s"]
        return math.inf


def load_run(path: Path) -> Run:
    path = Path(path)
    if not (path / "config.yaml").is_file():
        raise ReportError(f"{path}: not a run folder (no config.yaml)")
    if not (path / "table3.csv").is_file():
        raise ReportError(f"{path}: the run wrote no table3.csv (did it stop early?)")
    summary = json.loads((path / "summary.json").read_text()) \
        if (path / "summary.json").is_file() else {}
    return Run(path, yaml.safe_load((path / "config.yaml").read_text()),
               {n: _read_csv(path / f"{n}.csv") for n in ("table3", "table4")},
               _read_csv(path / "quantities.csv"), _read_csv(path / "solver.csv"), summary,
               _read_csv(path / "contact_profile.csv"))


# ---------------------------------------------------------------------- tables

def _fmt(x) -> str:
    if isinstance(x, str):
        return x
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.3g}"


def comparison_table(run: Run, table: str, paper: list[dict]) -> str:
    """Ours / paper / ratio for each column at t = 1, 5, 10 s, max and min rows."""
    columns = [c for c in (run.tables[table][0].keys() if run.tables[table] else [])
               if c not in ("t_s", "stat")]
    head = "| t (s) | stat | " + " | ".join(columns) + " |"
    lines = [head, "|" + "---|" * (len(columns) + 2)]
    for t in TIMES:
        for stat in ("max", "min"):
            ours = run.row(table, t, stat)
            ref = next((r for r in paper if r["method"] == run.method and r["t_s"] == t
                        and r["stat"] == stat), None)
            if ours is None:
                continue
            cells = []
            for c in columns:
                o = ours.get(c)
                p = ref.get(c) if ref else None
                ratio = o / p if isinstance(p, float) and p not in (0.0,) else None
                cells.append(f"{_fmt(o)} / {_fmt(p)}" + (f" ({ratio:.2f})" if ratio else ""))
            lines.append(f"| {t:g} | {stat} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ---------------------------------------------------------------------- claims

def _max(run: Run, table: str, column: str, t: float) -> float:
    r = run.row(table, t, "max")
    return r[column] if r else math.nan


def _min(run: Run, table: str, column: str, t: float) -> float:
    r = run.row(table, t, "min")
    return r[column] if r else math.nan


def _contact_length(run: Run, t: float) -> float:
    return next((q["contact_length_m"] for q in run.quantities if abs(q["t_s"] - t) < 1e-9),
                math.nan)


def claims(new: Run, default: Run) -> list[tuple[str, bool, str]]:
    """The paper's claims (SPEC 3), each with holds / does not hold and the evidence."""
    out = []
    ratios = []
    for table in ("table3", "table4"):
        row_n, row_d = new.row(table, 10.0, "max"), default.row(table, 10.0, "max")
        if row_n and row_d:
            for c, v in row_n.items():
                if c in ("t_s", "stat") or not isinstance(v, float):
                    continue
                w = row_d.get(c)
                if isinstance(w, float) and v > 0 and w > 0:
                    ratios.append((c, w / v))
    similar = bool(ratios) and all(0.5 <= r <= 2.0 for _, r in ratios)
    spread = ", ".join(f"{c} {r:.2f}" for c, r in ratios)
    out.append(("Both methods give similar patterns (t = 10 s maxima within a factor 2)",
                similar, f"default / new: {spread}"))
    on_n, on_d = new.onset(), default.onset()
    out.append(("The new method makes contact earlier", on_n < on_d,
                f"onset new {on_n:.3g} s, default {on_d:.3g} s (default: parametric steps)"))
    p1n, p1d = _max(new, "table3", "contact_pressure_Pa", 1.0), \
        _max(default, "table3", "contact_pressure_Pa", 1.0)
    out.append(("At 1 s the new method has contact pressure and the default none "
                "(paper: 6.72 kPa against 0)", p1n > 0 and p1d == 0,
                f"new {p1n:.3g} Pa, default {p1d:.3g} Pa"))
    pn, pd = _max(new, "table3", "contact_pressure_Pa", 10.0), \
        _max(default, "table3", "contact_pressure_Pa", 10.0)
    ln, ld = _contact_length(new, 10.0), _contact_length(default, 10.0)
    out.append(("At 10 s the new method's peak contact pressure is higher, over a larger part "
                "of the leaflet (paper: 29 against 25 kPa)", pn > pd and ln > ld,
                f"peak new {pn:.3g} Pa, default {pd:.3g} Pa; contact length new {ln * 1e3:.3g}"
                f" mm, default {ld * 1e3:.3g} mm"))
    mins_d = [_min(default, "table3", "contact_pressure_Pa", t) for t in TIMES]
    mins_n = [_min(new, "table3", "contact_pressure_Pa", t) for t in TIMES]
    out.append(("The default method shows negative contact-pressure minima, the new one none "
                "(paper: -0.73 kPa at 5 s, -1.3 kPa at 10 s)",
                min(mins_d) < 0 and min(mins_n) >= 0,
                f"minima at 1, 5, 10 s: default {', '.join(_fmt(m) for m in mins_d)} Pa; "
                f"new {', '.join(_fmt(m) for m in mins_n)} Pa"))
    vort = [(_max(default, "table4", "vorticity_per_s", t),
             _max(new, "table4", "vorticity_per_s", t)) for t in TIMES]
    cre = [(_max(default, "table4", "cell_reynolds", t),
            _max(new, "table4", "cell_reynolds", t)) for t in TIMES]
    higher = all(d > n for d, n in vort[1:]) and all(d > n for d, n in cre[1:])
    out.append(("The default method shows higher vorticity and cell Reynolds numbers "
                "(t = 5 and 10 s)", higher,
                "vorticity default/new: " + ", ".join(f"{d:.3g}/{n:.3g}" for d, n in vort)
                + "; cell Re default/new: " + ", ".join(f"{d:.3g}/{n:.3g}" for d, n in cre)))
    vn, vd = _max(new, "table3", "von_mises_Pa", 10.0), _max(default, "table3", "von_mises_Pa",
                                                            10.0)
    out.append(("Max von Mises at 10 s is higher with the default method (the paper's Table 3: "
                "1.10e6 against 6.50e5; its text says the opposite)", vd > vn,
                f"default {vd:.3g} Pa, new {vn:.3g} Pa"))
    return out


# ---------------------------------------------------------------------- figures

def read_fields(path: Path):
    """Reference mesh (points, triangles) and the written fields {name: {t: array}}."""
    from .io.xdmf_index import read_fields as read

    points, cells, fields = read(path)
    return points, cells[:, :3], fields


def _nearest_time(series: dict, t: float):
    times = np.array(sorted(series))
    if times.size == 0:
        return None
    k = times[np.argmin(np.abs(times - t))]
    return k if abs(k - t) < 1e-6 else None


def figure2(run: Run, out: Path) -> list[Path]:
    """Figure 2 analogue, drawn in a process of its own: VTK and Debian's dolfinx clash in
    one process (std::bad_alloc when dolfinx was loaded first; notes/environment.md)."""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "fsi_contact.report", str(run.path),
                             str(out)], capture_output=True, text=True)
    if result.returncode != 0:
        tail = (result.stderr.strip().splitlines() or ["no message"])[-1]
        raise ReportError(f"{run.path}: drawing figure 2 failed: {tail}")
    return [Path(line) for line in result.stdout.splitlines() if line.endswith(".png")]


def _draw_figure2(run: Run, out: Path) -> list[Path]:
    """Deformed leaflets and fluid, coloured by speed and by von Mises, at t = 1, 5, 10 s."""
    import os

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # no X needed
    import pyvista as pv  # imported before anything of dolfinx (notes/environment.md)

    pv.OFF_SCREEN = True
    points, tri, fields = read_fields(run.path)
    written = []
    for t in TIMES:
        k = _nearest_time(fields.get("displacement", {}), t)
        if k is None:
            continue
        disp = fields["displacement"][k][:, :2]
        xyz = np.column_stack([points + disp, np.zeros(len(points))])
        grid = pv.UnstructuredGrid(np.column_stack([np.full(len(tri), 3), tri]).ravel(),
                                   np.full(len(tri), pv.CellType.TRIANGLE), xyz)
        plotter = pv.Plotter(off_screen=True, window_size=(1400, 800), shape=(1, 2))
        bar = {"vertical": False, "position_x": 0.15, "position_y": 0.04, "width": 0.7,
               "title_font_size": 14, "label_font_size": 12, "fmt": "%.3g"}
        plotter.subplot(0, 0)
        if "velocity" in fields:
            fluid = grid.copy()
            fluid.point_data["speed (m/s)"] = np.linalg.norm(fields["velocity"][k][:, :2], axis=1)
            plotter.add_mesh(fluid, scalars="speed (m/s)", cmap="viridis",
                             scalar_bar_args={"title": "speed (m/s)", **bar})
        plotter.add_text(f"{run.method} method, t = {t:g} s: speed", font_size=10)
        plotter.view_xy()
        plotter.subplot(0, 1)
        if "von_mises" in fields:
            vm = fields["von_mises"][k].ravel()
            solid = grid.copy()
            solid.cell_data["von Mises (Pa)"] = vm
            leaflets = solid.extract_cells(np.flatnonzero(vm > 0))
            plotter.add_mesh(leaflets, scalars="von Mises (Pa)", cmap="inferno",
                             scalar_bar_args={"title": "von Mises (Pa)", **bar})
            plotter.add_mesh(solid.extract_feature_edges(), color="grey", line_width=1)
            lo, hi = np.array(leaflets.bounds).reshape(3, 2)[:2].T
            centre, span = 0.5 * (lo + hi), max(hi - lo) * 0.75
            plotter.view_xy()
            plotter.camera.focal_point = (*centre, 0.0)
            plotter.camera.position = (*centre, 1.0)
            plotter.camera.parallel_projection = True
            plotter.camera.parallel_scale = span
        plotter.add_text("leaflets: von Mises (deformed)", font_size=10)
        png = out / f"figure2_{run.method}_t{t:g}.png"
        plotter.screenshot(str(png))
        plotter.close()
        written.append(png)
    return written


def figure3(runs: list[Run], out: Path) -> Path | None:
    """Contact pressure along the AL contact boundary at 10 s, for every run given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    drawn = False
    for run in runs:
        rows = [r for r in run.profile if r["boundary"] == "contact_al"
                and abs(r["t_s"] - 10.0) < 1e-9]
        if not rows:
            continue
        rows.sort(key=lambda r: r["y_m"])
        ax.plot([r["y_m"] * 1e3 for r in rows], [r["pressure_Pa"] / 1e3 for r in rows],
                "o-", ms=3, label=f"{run.method} method")
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel("y along the AL contact boundary (mm)")
    ax.set_ylabel("contact pressure (kPa)")
    ax.set_title("Figure 3 analogue: contact pressure at t = 10 s")
    ax.grid(alpha=0.3)
    ax.legend()
    png = out / "figure3_contact_pressure.png"
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return png


def time_series(runs: list[Run], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for run in runs:
        q = run.quantities
        t = [r["t_s"] for r in q]
        if q and "contact_force_N_per_m" in q[0]:
            axes[0].plot(t, [r["contact_force_N_per_m"] for r in q], "o-", ms=3,
                         label=run.method)
            axes[1].plot(t, [r["gap_min_m"] * 1e3 for r in q], "o-", ms=3, label=run.method)
        vm = [(r["t_s"], r["von_mises_Pa"]) for r in run.tables["table3"] if r["stat"] == "max"]
        axes[2].plot([a for a, _ in vm], [b / 1e3 for _, b in vm], "o-", ms=3, label=run.method)
    for ax, label in zip(axes, ("contact force (N/m)", "minimum gap (mm)",
                                "max von Mises (kPa)"), strict=True):
        ax.set_xlabel("t (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    png = out / "time_series.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def step_history(run: Run, out: Path, window: tuple[float, float] | None = None) -> Path | None:
    """Every step, not just the output times (which hide ringing and flutter): dt (and the
    rejected attempts), the BDF order, Newton iterations, peak contact pressure, minimum
    gap. `window`: a time range to zoom in on (contact onset, say)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in run.solver if isinstance(r.get("t_s"), float)]
    if not rows:
        return None
    if window:
        rows = [r for r in rows if window[0] <= r["t_s"] <= window[1]]
    ok = [r for r in rows if r.get("accepted", 1)]
    bad = [r for r in rows if not r.get("accepted", 1)]
    contact = ok and "contact_pressure_max_Pa" in ok[0]
    n = 4 if contact else 2
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.0 * n + 0.6), sharex=True)
    t = [r["t_s"] for r in ok]
    axes[0].semilogy(t, [r["dt_s"] for r in ok], ".-", ms=2, lw=0.6, label="accepted")
    if bad:
        axes[0].semilogy([r["t_s"] for r in bad], [r["dt_s"] for r in bad], "rx", ms=4,
                         label="rejected or failed")
    axes[0].set_ylabel("dt (s)")
    axes[0].legend(fontsize=7)
    ax = axes[1]
    ax.step(t, [r.get("order", 0) for r in ok], where="post", lw=0.8, label="BDF order")
    ax.plot(t, [r.get("newton_iterations", 0) for r in ok], ".", ms=2,
            label="Newton iterations")
    ax.legend(fontsize=7)
    if contact:
        axes[2].plot(t, [r["contact_pressure_max_Pa"] / 1e3 for r in ok], lw=0.7)
        axes[2].set_ylabel("peak contact\npressure (kPa)")
        axes[3].plot(t, [r["gap_min_m"] * 1e6 for r in ok], lw=0.7)
        axes[3].set_ylabel("min gap (um)")
    for a in axes:
        a.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(f"{run.path.name}: every step"
                      + (f", t = {window[0]:g}-{window[1]:g} s" if window else ""))
    fig.tight_layout()
    suffix = f"_{window[0]:g}-{window[1]:g}s" if window else ""
    png = out / f"step_history{suffix}.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


# ---------------------------------------------------------------------- the report

def flutter_section(summary: dict) -> list[str]:
    """The run's own contact-force oscillation (summary.json's `flutter`), if it had one."""
    f = summary.get("flutter")
    if not f:
        return []
    text = (f"The contact force oscillates at {f['frequency_Hz']:.4g} Hz, "
            f"{100 * f['amplitude']:.3g} % of its mean over its last 2 s of contact, with "
            f"{f['steps_per_period']:.3g} steps a period" + (
                f": BDF{f['order']} there gives a linear oscillation "
                f"{100 * (1 - f['bdf_frequency_ratio']):.2g} % too low a frequency and keeps "
                f"{100 * f['bdf_amplitude_per_period']:.3g} % of it a period."
                if math.isfinite(f["bdf_frequency_ratio"]) else "."))
    verdict = ("Not resolved in time: " + f["note"].removeprefix("note: ").split(": ", 1)[-1]
               if f["note"] else "Resolved in time (BDF's frequency error below 0.5 %).")
    return ["## Contact flutter", "", text, verdict, ""]


def write_report(run: Run, others: list[Run], paper: dict, figures: bool = True) -> Path:
    out = run.path
    lines = [f"# Report: {run.label}", ""]
    s = run.summary
    dofs = s.get("unknowns", "?")
    wall = s.get("seconds_wall_total", s.get("seconds_wall", math.nan))   # all sessions
    lines += ["## Cost", "",
              f"Our run: {wall:.1f} s wall clock ({wall / 3600:.4f} h), {s.get('steps', '?')} "
              f"solves, {s.get('newton_iterations', '?')} Newton iterations, {dofs} unknowns. "
              f"The paper: up to {PAPER_HOURS:g} h on a 2009 PC, "
              f"{PAPER_DOFS.get(run.method, '?')} unknowns.", ""]
    lines += flutter_section(s)
    lines += ["## Table 3 (leaflets): ours / paper (ratio)", "",
              comparison_table(run, "table3", paper["table3"]), "",
              "## Table 4 (fluid): ours / paper (ratio)", "",
              comparison_table(run, "table4", paper["table4"]), ""]
    new = next((r for r in [run, *others] if r.method == "new"), None)
    default = next((r for r in [run, *others] if r.method == "default"), None)
    lines += ["## The paper's claims", ""]
    if new and default:
        lines += ["| claim | verdict | evidence |", "|---|---|---|"]
        for text, holds, evidence in claims(new, default):
            lines.append(f"| {text} | {'holds' if holds else 'does not hold'} | {evidence} |")
    else:
        lines.append("Give runs of both methods (`fsi-contact report NEW_DIR DEFAULT_DIR`) "
                     "to check the claims.")
    lines.append("")
    if figures:
        lines += ["## Figures", ""]
        pictures = figure2(run, out)
        for other in others:
            pictures += [p for p in figure2(other, out)]
        for png in pictures:
            lines.append(f"![{png.stem}]({png.name})")
        fig3 = figure3([run, *others], out)
        if fig3:
            lines += ["", f"![Figure 3 analogue]({fig3.name})"]
        lines += ["", f"![time series]({time_series([run, *others], out).name})", ""]
        history = step_history(run, out)
        if history:
            lines += [f"![every step]({history.name})", ""]
        onset = run.onset()
        if math.isfinite(onset):
            zoom = step_history(run, out, (max(0.0, onset - 0.1), onset + 0.3))
            if zoom:
                lines += [f"![around contact onset]({zoom.name})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    (out / "report.html").write_text(_html(lines, run.label))
    return report


def _html(lines: list[str], title: str) -> str:
    """A plain HTML rendering (tables and images), no external dependencies."""
    body, table = [], []

    def flush():
        if table:
            rows = [r.strip("|").split("|") for r in table if not set(r) <= set("|-")]
            cells = ["<tr>" + "".join(f"<td>{html.escape(c.strip())}</td>" for c in r) + "</tr>"
                     for r in rows]
            body.append("<table border=1 cellpadding=3>" + "".join(cells) + "</table>")
            table.clear()

    for line in lines:
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.startswith("!["):
            src = line.split("(")[1].rstrip(")")
            body.append(f'<p><img src="{html.escape(src)}" width="800"></p>')
        elif line:
            body.append(f"<p>{html.escape(line)}</p>")
    flush()
    return f"<html><head><title>{html.escape(title)}</title></head><body>" + \
        "".join(body) + "</body></html>\n"


def report(paths: list[Path], figures: bool = True) -> list[Path]:
    runs = [load_run(p) for p in paths]
    paper = paper_tables()
    return [write_report(run, [r for r in runs if r is not run], paper, figures)
            for run in runs]


if __name__ == "__main__":      # python -m fsi_contact.report RUN_DIR OUT_DIR: figure 2 only
    import sys

    for png in _draw_figure2(load_run(Path(sys.argv[1])), Path(sys.argv[2])):
        print(png)
