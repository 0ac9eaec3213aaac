"""The report of a campaign: Markdown plus a self-contained HTML page.

    write_report(results_dir) -> (results_dir/report.md, results_dir/report.html)

Reads what the campaign runner leaves in a results directory (DESIGN.md, "Results"):
runs.parquet (one row per run), manifest.json (the swept keys, the selected runs, how
the campaign was run) and timeseries/<run_id>.parquet (the recorded series of a run).

Both files carry the same content: the campaign and how to reproduce it, the run table,
one figure per swept parameter (every main metric against it, completed runs only), and
for a few selected runs the figures the paper shows (MODEL.md section 5): trajectory
against the reference, tracking error, wind against its estimate per axis, heading
against psi_d, heading rate, and the inputs v_q and tau_psi.

The HTML embeds its figures as base64 PNG and refers to nothing outside itself. The
Markdown refers to the same PNGs written to results_dir/report_files/.

Figures are drawn on matplotlib Figure objects with the Agg canvas, never through
pyplot, so making a report neither changes the caller's backend nor leaves figures
open."""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from ..campaign.metrics import MetricSettings, wrap

MAIN_METRICS = (
    "rms_pos_error", "max_pos_error_ss", "rms_west_error", "final_west_error",
    "rms_heading_error", "max_heading_rate", "saturation_fraction", "tau_total_variation_rate",
)
METRIC_UNITS = {
    "rms_pos_error": "m", "max_pos_error": "m", "rms_pos_error_ss": "m", "max_pos_error_ss": "m",
    "final_pos_error": "m", "settling_time": "s", "final_west_error": "m/s", "rms_west_error": "m/s",
    "final_west_static_error": "m/s", "rms_west_static_error": "m/s",
    "rms_heading_error": "rad", "max_heading_rate": "rad/s", "max_heading_rate_error": "rad/s",
    "rms_tau_psi": "N.m", "rms_v_q": "m/s",
    "saturation_fraction": "-", "tau_total_variation_rate": "N.m/s",
}
STATUS_ORDER = ("completed", "diverged", "discarded", "error", "invalid", "crashed", "timeout")
BOOKKEEPING = ("run_id", "index", "status", "message", "replicate",
               "wall_time_s", "setup_s", "init_s", "step_s", "write_s")

DEFAULT_SELECTED = 4
MAX_SELECTED = 8
MAX_TABLE_ROWS = 50
MAX_MESSAGE = 160
FIG_DIR = "report_files"
DPI = 90



# ----------------------------------------------------------------------------- content
# The report is built once as a list of blocks, then rendered twice (Markdown, HTML).

@dataclass
class Heading:
    level: int
    text: str


@dataclass
class Para:
    text: str                       # `backticks` mark code


@dataclass
class Bullets:
    items: list[str]                # `backticks` mark code


@dataclass
class Code:
    text: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    numeric: list[bool]             # per column: right-aligned
    row_class: list[str] = field(default_factory=list)


@dataclass
class Image:
    png: bytes
    name: str                       # file name under report_files/
    alt: str


# ----------------------------------------------------------------------------- input

def _load(results_dir: Path) -> tuple[pd.DataFrame, dict]:
    results_dir = Path(results_dir)
    runs_path = results_dir / "runs.parquet"
    if not results_dir.is_dir():
        raise FileNotFoundError(f"{results_dir}: no such results directory")
    if not runs_path.is_file():
        raise FileNotFoundError(f"{runs_path}: missing runs.parquet (is {results_dir} a campaign results directory?)")
    runs = pd.read_parquet(runs_path)
    missing = [c for c in ("run_id", "status") if c not in runs.columns]
    if missing:
        raise ValueError(f"{runs_path}: missing column(s) {', '.join(missing)}")
    if "index" in runs.columns:
        runs = runs.sort_values("index", kind="stable")
    runs = runs.reset_index(drop=True)
    runs["run_id"] = runs["run_id"].astype(str)
    runs["status"] = runs["status"].astype(str)
    runs["message"] = runs["message"].fillna("").astype(str) if "message" in runs.columns else ""

    manifest_path = results_dir / "manifest.json"
    manifest: dict = {}
    if manifest_path.is_file():
        try:
            manifest = json.loads(manifest_path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{manifest_path}: not valid JSON ({exc})") from None
        if not isinstance(manifest, dict):
            raise ValueError(f"{manifest_path}: expected a JSON object")
    return runs, manifest


def _parameter_columns(runs: pd.DataFrame) -> list[str]:
    return [c for c in runs.columns if "." in c and c not in BOOKKEEPING
            and not c.endswith(".fmu") and not c.endswith(".fmu_sha256")]


def _swept(runs: pd.DataFrame, manifest: dict, notes: list[str]) -> list[str]:
    if "swept" in manifest and manifest["swept"] is not None:
        swept = [str(k) for k in manifest["swept"]]
    else:  # no manifest: the parameters that vary
        swept = [c for c in _parameter_columns(runs) if runs[c].astype(str).nunique() > 1]
        if swept:
            notes.append("manifest.json has no swept keys: taking the parameter columns that vary.")
    absent = [k for k in swept if k not in runs.columns]
    if absent:
        notes.append(f"swept key(s) without a column in runs.parquet: {', '.join(absent)}")
    return [k for k in swept if k in runs.columns]


def _read_series(results_dir: Path, run_id: str) -> tuple[pd.DataFrame | None, str]:
    """(series sorted by time, '') or (None, why not)."""
    ts_dir = results_dir / "timeseries"
    path = ts_dir / f"{run_id}.parquet"
    try:
        if path.is_file():
            df = pd.read_parquet(path)
        elif ts_dir.is_dir() and any(ts_dir.glob("*.parquet")):
            # a dataset laid out differently: filter on run_id
            df = pd.read_parquet(ts_dir, filters=[("run_id", "==", run_id)])
            if df.empty:
                return None, "no time series recorded"
        else:
            return None, "no time series recorded"
    except Exception as exc:  # a damaged or partial file: say so, keep the report going
        return None, f"time series unreadable: {type(exc).__name__}: {exc}"
    if "run_id" in df.columns:
        df = df[df["run_id"].astype(str) == run_id]
    if df.empty or "time" not in df.columns:
        return None, "time series empty" if df.empty else "time series has no time column"
    return df.sort_values("time", kind="stable").reset_index(drop=True), ""


# ----------------------------------------------------------------------------- formatting

def _is_missing(v: Any) -> bool:
    if v is None or v is pd.NA or v is pd.NaT:
        return True
    try:
        return isinstance(v, (float, np.floating)) and math.isnan(v)
    except TypeError:
        return False


def fmt(v: Any) -> str:
    """A value in a table cell, compactly: 4 significant digits, true/false, '-' for missing."""
    if _is_missing(v):
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v == 0:
            return "0"
        return f"{v:.4g}"
    return str(v)


def _short(text: str, n: int = MAX_MESSAGE) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[: n - 1] + "\u2026"


def _label(metric: str) -> str:
    unit = METRIC_UNITS.get(metric)
    return f"{metric} [{unit}]" if unit else metric


def _swept_text(row: pd.Series, swept: list[str]) -> str:
    return ", ".join(f"{k} = {fmt(row[k])}" for k in swept)


# ----------------------------------------------------------------------------- figures

def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    FigureCanvasAgg(fig)
    fig.savefig(buf, format="png", dpi=DPI)
    fig.clear()
    return buf.getvalue()


def _is_categorical(s: pd.Series) -> bool:
    if pd.api.types.is_bool_dtype(s):
        return True
    if pd.api.types.is_numeric_dtype(s):
        return False
    values = s.dropna()
    if values.map(lambda v: isinstance(v, (bool, np.bool_))).any():
        return True
    return pd.to_numeric(values, errors="coerce").isna().any()


# tick labels without a separate offset or power-of-ten text (it would collide with titles)
COMPACT = FuncFormatter(lambda v, _pos: "0" if v == 0 else f"{v:.4g}")


def _no_data(ax, text: str = "no data") -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.5")


def _metric_figure(done: pd.DataFrame, param: str, metrics: list[str]) -> Figure:
    ncols = min(4, len(metrics))
    nrows = math.ceil(len(metrics) / ncols)
    height = 2.7 * nrows + 0.6
    fig = Figure(figsize=(3.3 * ncols, height), dpi=DPI)
    fig.subplots_adjust(left=0.06, right=0.985, bottom=0.5 / height, top=1 - 0.55 / height,
                        hspace=0.55, wspace=0.28)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    s = done[param]
    keep = ~s.map(_is_missing)
    s = s[keep]
    categorical = _is_categorical(s)
    if categorical:
        cats = sorted(s.unique(), key=lambda v: (str(type(v)), v if isinstance(v, (int, float, bool, np.bool_))
                                                 else str(v)))
        pos = {c: i for i, c in enumerate(cats)}
        x = s.map(pos).to_numpy(dtype=float)
        # spread points of one category (replicates, other swept keys) a little apart;
        # a fixed seed, so the same results give the same figure
        x_plot = x + np.random.default_rng(0).uniform(-0.15, 0.15, len(x))
    else:
        x = pd.to_numeric(s).to_numpy(dtype=float)
        x_plot = x
    repeated = len(np.unique(x)) < len(x)
    log_x = (not categorical and len(x) and np.all(x > 0) and x.max() / x.min() >= 100)
    for ax, metric in zip(axes, metrics):
        y = pd.to_numeric(done.loc[keep, metric], errors="coerce").to_numpy(dtype=float)
        ok = np.isfinite(y)
        ax.set_title(_label(metric), fontsize=9)
        ax.tick_params(labelsize=8)
        ax.yaxis.set_major_formatter(COMPACT)
        ax.grid(True, alpha=0.3)
        if not ok.any():
            _no_data(ax)
        else:
            ax.scatter(x_plot[ok], y[ok], s=20, alpha=0.65, color="C0", edgecolors="none")
            if repeated:  # median per value when values repeat (grids, replicates)
                med = pd.Series(y[ok]).groupby(x[ok]).median()
                if categorical:
                    ax.hlines(med.to_numpy(), med.index - 0.25, med.index + 0.25, color="C1", lw=1.5)
                else:
                    ax.plot(med.index, med.to_numpy(), color="C1", lw=1.2, alpha=0.9)
        if categorical:
            ax.set_xticks(range(len(cats)), [fmt(c) for c in cats])
            ax.set_xlim(-0.5, len(cats) - 0.5)
        elif log_x:
            ax.set_xscale("log")
        ax.set_xlabel(param, fontsize=8)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    note = ", orange: median per value" if repeated else ""
    fig.suptitle(f"Metrics against {param} ({len(s)} completed runs{note})", fontsize=11)
    return fig


def _series(df: pd.DataFrame, name: str) -> np.ndarray | None:
    return df[name].to_numpy(dtype=float) if name in df.columns else None


def _plot_lines(ax, t, lines: list[tuple[np.ndarray | None, str, dict]], ylabel: str, title: str) -> None:
    ax.set_title(title, fontsize=9)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_xlabel("time [s]", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.yaxis.set_major_formatter(COMPACT)
    ax.grid(True, alpha=0.3)
    drawn = [(v, label, kw) for v, label, kw in lines if v is not None]
    if not drawn:
        _no_data(ax, "not recorded")
        return
    absent = [label for v, label, _ in lines if v is None]
    if absent:
        ax.set_title(f"{title} ({', '.join(absent)}: not recorded)", fontsize=9)
    for v, label, kw in drawn:
        ax.plot(t, v, label=label, lw=1.1, **kw)
    ax.legend(fontsize=7, loc="best")


def _run_figure(df: pd.DataFrame, title: str, tau_max: float | None, tau_max_note: str) -> Figure:
    fig = Figure(figsize=(11, 15), dpi=DPI)
    gs = fig.add_gridspec(5, 2, height_ratios=[1.4, 1, 1, 1, 1], left=0.07, right=0.985, bottom=0.035,
                          top=0.925, hspace=0.42, wspace=0.2)
    t = df["time"].to_numpy(dtype=float)
    x, y, xd, yd = (_series(df, n) for n in ("plant.x", "plant.y", "reference.x_d", "reference.y_d"))

    ax = fig.add_subplot(gs[0, :])
    ax.set_title("trajectory in the plane", fontsize=9)
    ax.set_xlabel("x (east) [m]", fontsize=8)
    ax.set_ylabel("y (north) [m]", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.grid(True, alpha=0.3)
    if xd is not None and yd is not None:
        ax.plot(xd, yd, "--", color="0.35", lw=1.2, label="reference (x_d, y_d)")
    if x is not None and y is not None:
        ax.plot(x, y, color="C0", lw=1.2, label="quadrotor (x, y)")
        ax.plot(x[:1], y[:1], "o", color="C0", ms=4, label="start")
    if ax.lines:
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=7, loc="best")
    else:
        _no_data(ax, "not recorded")

    ax = fig.add_subplot(gs[1, 0])
    e = np.hypot(x - xd, y - yd) if all(v is not None for v in (x, y, xd, yd)) else None
    _plot_lines(ax, t, [(e, "|zeta - zeta_d|", {"color": "C3"})], "position error [m]", "tracking error")

    ax = fig.add_subplot(gs[1, 1])
    lines = [(_series(df, "plant.r"), "r", {"color": "C2"})]
    if "controller.e_r" in df.columns:  # recorded by newer controllers: the paper's bounded psi_2 (A2)
        lines.append((_series(df, "controller.e_r"), "e_r = r - psi_d'", {"color": "C5", "ls": "--"}))
    _plot_lines(ax, t, lines, "heading rate [rad/s]", "heading rate r")

    for col, axis in enumerate("xy"):
        ax = fig.add_subplot(gs[2, col])
        _plot_lines(ax, t, [(_series(df, f"wind.wind_{axis}"), f"wind_{axis}", {"color": "0.3"}),
                            (_series(df, f"controller.w_hat_{axis}"), f"estimate w_hat_{axis}",
                             {"color": "C1", "ls": "--"})],
                    "wind [m/s]", f"wind and its estimate, {axis} axis")

    psi, psi_d = _series(df, "plant.psi"), _series(df, "controller.psi_d")
    ax = fig.add_subplot(gs[3, 0])
    _plot_lines(ax, t, [(psi, "psi", {"color": "C0"}), (psi_d, "psi_d (command)", {"color": "C1", "ls": "--"})],
                "heading [rad]", "heading and its command (as recorded)")
    ax = fig.add_subplot(gs[3, 1])
    err = wrap(psi - psi_d) if psi is not None and psi_d is not None else None
    _plot_lines(ax, t, [(err, "wrap(psi - psi_d)", {"color": "C4"})], "heading error [rad]",
                "heading error, wrapped to (-pi, pi]")

    ax = fig.add_subplot(gs[4, 0])
    _plot_lines(ax, t, [(_series(df, "controller.v_q"), "v_q", {"color": "C0"})], "v_q [m/s]",
                "speed command v_q")
    ax = fig.add_subplot(gs[4, 1])
    tau = _series(df, "controller.tau_psi")
    _plot_lines(ax, t, [(tau, "tau_psi", {"color": "C0"})], "tau_psi [N.m]", "yaw torque tau_psi")
    if tau is not None and tau_max is not None and math.isfinite(tau_max):
        for sign in (1, -1):
            ax.axhline(sign * tau_max, color="C3", lw=0.8, ls=":",
                       label=f"\u00b1tau_max = {tau_max:g}{tau_max_note}" if sign > 0 else None)
        ax.legend(fontsize=7, loc="best")

    fig.suptitle(title, fontsize=11)
    return fig


# ----------------------------------------------------------------------------- sections

def _selected_ids(runs: pd.DataFrame, manifest: dict, selected: int | None, notes: list[str]) -> tuple[list[str], str]:
    known = set(runs["run_id"])
    from_manifest = manifest.get("selected_runs")
    if from_manifest is not None:
        ids = [str(r) for r in from_manifest]
        unknown = [r for r in ids if r not in known]
        if unknown:
            notes.append(f"selected run(s) not in runs.parquet: {', '.join(unknown)}")
        ids = list(dict.fromkeys(r for r in ids if r in known))
        how = "the runs manifest.json selects"
    else:
        n = DEFAULT_SELECTED if selected is None else selected
        ids = runs.loc[runs["status"] == "completed", "run_id"].tolist()[:n]
        how = f"the first {len(ids)} completed run{'s' if len(ids) != 1 else ''} in design order"
        if len(ids) < n:
            how += f" ({n} asked for)"
    if len(ids) > MAX_SELECTED:
        notes.append(f"{len(ids)} runs selected; drawing the first {MAX_SELECTED}.")
        ids = ids[:MAX_SELECTED]
    return ids, how


def _tau_max(row: pd.Series) -> tuple[float | None, str]:
    for key in ("controller.tau_max", "plant.tau_max"):
        if key in row.index and not _is_missing(row[key]):
            try:
                return float(row[key]), ""
            except (TypeError, ValueError):
                pass
    return MetricSettings().tau_max, " (default)"


def _build(results_dir: Path, selected: int | None) -> tuple[str, list]:
    runs, manifest = _load(results_dir)
    notes: list[str] = []
    swept = _swept(runs, manifest, notes)
    metrics = [m for m in MAIN_METRICS if m in runs.columns]
    missing_metrics = [m for m in MAIN_METRICS if m not in runs.columns]
    if missing_metrics:
        notes.append(f"metric column(s) not in runs.parquet: {', '.join(missing_metrics)}")
    name = str(manifest.get("campaign") or results_dir.resolve().name)
    blocks: list = [Heading(1, f"Campaign report: {name}")]

    # 1. the campaign
    if manifest.get("description"):
        blocks.append(Para(str(manifest["description"]).strip()))
    counts = runs["status"].value_counts()
    order = [s for s in STATUS_ORDER if s in counts.index] + sorted(s for s in counts.index if s not in STATUS_ORDER)
    blocks.append(Para(f"{len(runs)} runs: " + ", ".join(f"{counts[s]} {s}" for s in order) + "."))
    facts = []
    if swept:
        facts.append("swept parameters: " + ", ".join(f"`{k}`" for k in swept))
    else:
        facts.append("swept parameters: none (a single configuration)")
    if "replicate" in runs.columns and runs["replicate"].nunique() > 1:
        facts.append(f"replicates: {runs['replicate'].nunique()}")
    for key, label in (("started", "started"), ("finished", "finished"), ("host", "host"),
                       ("git_revision", "git revision")):
        if manifest.get(key):
            facts.append(f"{label}: {manifest[key]}")
    if "wall_time_s" in runs.columns:
        wall = pd.to_numeric(runs["wall_time_s"], errors="coerce")
        if wall.notna().any():
            facts.append(f"run wall time: total {fmt(wall.sum())} s, median {fmt(wall.median())} s per run")
    if isinstance(manifest.get("versions"), dict) and manifest["versions"]:
        facts.append("versions: " + ", ".join(f"{k} {v}" for k, v in manifest["versions"].items()))
    blocks.append(Bullets(facts))
    if isinstance(manifest.get("fmus"), dict) and manifest["fmus"]:
        rows = [[str(c), str((f or {}).get("path", "")), str((f or {}).get("sha256", ""))[:16]]
                for c, f in manifest["fmus"].items()]
        blocks.append(Table(["component", "FMU", "sha256 (first 16)"], rows, [False] * 3))
    blocks.append(Heading(2, "Reproduce"))
    experiment = manifest.get("experiment") or "<experiment.toml>"
    command = str(manifest.get("command") or "")
    ran = "windquad " + command[command.index("run-campaign"):] if "run-campaign" in command else \
        f"windquad run-campaign {experiment}"  # as it was run, with its --set options
    blocks.append(Code(f"{ran}\nwindquad report {results_dir}"))
    blocks.append(Para("A rerun picks up where a campaign stopped; runs are identified by a hash "
                       "of their content (run_id)."))

    # 2. the run table
    blocks.append(Heading(2, "Runs"))
    shown = runs.head(MAX_TABLE_ROWS)
    if len(runs) > MAX_TABLE_ROWS:
        blocks.append(Para(f"The first {MAX_TABLE_ROWS} of {len(runs)} runs in design order; "
                           "every run is in `runs.parquet`."))
    has_message = bool((runs["message"].str.strip() != "").any())
    header = ["run_id", "status"] + swept + metrics + (["message"] if has_message else [])
    numeric = [False, False] + [not _is_categorical(runs[k]) for k in swept] + [True] * len(metrics) + \
        ([False] if has_message else [])
    rows, classes = [], []
    for _, row in shown.iterrows():
        cells = [row["run_id"], row["status"]] + [fmt(row[k]) for k in swept] + [fmt(row[m]) for m in metrics]
        if has_message:
            cells.append(_short(row["message"]))
        rows.append(cells)
        classes.append("" if row["status"] == "completed" else "failed")
    blocks.append(Table(header, rows, numeric, classes))
    units = ", ".join(f"{m} [{METRIC_UNITS[m]}]" for m in metrics if METRIC_UNITS.get(m, "-") != "-")
    if units:
        blocks.append(Para(f"Units: {units}."))
    failed = runs[runs["status"] != "completed"]
    if len(failed):
        blocks.append(Heading(3, f"Runs that did not complete ({len(failed)})"))
        if len(failed) > MAX_TABLE_ROWS:
            blocks.append(Para(f"The first {MAX_TABLE_ROWS} of {len(failed)}."))
        frows = [[r["run_id"], r["status"]] + [fmt(r[k]) for k in swept] + [_short(r["message"], 400) or "-"]
                 for _, r in failed.head(MAX_TABLE_ROWS).iterrows()]
        blocks.append(Table(["run_id", "status"] + swept + ["message"], frows,
                            [False, False] + [False] * len(swept) + [False], ["failed"] * len(frows)))

    # 2b. a swept FMU (a controller comparison): one table per main metric, FMU x condition
    done = runs[runs["status"] == "completed"]
    for key in [k for k in swept if k.endswith(".fmu")]:
        conditions = [k for k in swept if k != key and k in done.columns]
        blocks.append(Heading(2, f"Comparison of `{key}`"))
        blocks.append(Para("Completed runs; one row per FMU, one column per combination of the other swept "
                           "values" + (f" ({', '.join(conditions)})" if conditions else "") + "."))
        label = done[conditions].apply(lambda r: ", ".join(fmt(v) for v in r), axis=1) if conditions else \
            pd.Series("all", index=done.index)
        table = done.assign(_condition=label, _fmu=done[key].map(lambda v: Path(str(v)).name))
        for metric in [m for m in ("rms_pos_error_ss", "max_pos_error_ss", "rms_west_static_error",
                                   "rms_tau_psi", "tau_total_variation_rate") if m in done.columns]:
            pivot = table.pivot_table(index="_fmu", columns="_condition", values=metric, aggfunc="median",
                                      sort=False)
            unit = METRIC_UNITS.get(metric)
            blocks.append(Heading(3, f"{metric}" + (f" [{unit}]" if unit and unit != "-" else "")))
            blocks.append(Table([key] + [str(c) for c in pivot.columns],
                                [[str(i)] + [fmt(v) for v in r] for i, r in zip(pivot.index, pivot.to_numpy())],
                                [False] + [True] * len(pivot.columns)))

    # 3. metrics against each swept parameter
    blocks.append(Heading(2, "Metrics against the swept parameters"))
    done = runs[runs["status"] == "completed"]
    if not swept:
        blocks.append(Para("No parameter was swept."))
    elif done.empty:
        blocks.append(Para("No run completed: nothing to draw."))
    elif not metrics:
        blocks.append(Para("runs.parquet has none of the main metrics."))
    else:
        blocks.append(Para(f"Completed runs only ({len(done)}); every point is a run, replicates included."))
        for i, param in enumerate(swept):
            blocks.append(Heading(3, param))
            png = _png(_metric_figure(done, param, metrics))
            blocks.append(Image(png, f"metrics_{i:02d}_{_safe(param)}.png", f"metrics against {param}"))

    # 4. selected runs
    ids, how = _selected_ids(runs, manifest, selected, notes)
    blocks.append(Heading(2, "Selected runs"))
    if not ids:
        blocks.append(Para("No run selected."))
    else:
        blocks.append(Para(f"Time series of {how}."))
    by_id = runs.set_index("run_id", drop=False)
    for rid in ids:
        row = by_id.loc[rid]
        if isinstance(row, pd.DataFrame):  # a duplicated run_id: take its first row
            row = row.iloc[0]
        blocks.append(Heading(3, rid))
        facts = [f"status: {row['status']}" + (f" ({_short(row['message'])})" if row["message"] else "")]
        if swept:
            facts.append(_swept_text(row, swept))
        if metrics and row["status"] == "completed":
            facts.append(", ".join(f"{m} = {fmt(row[m])}" for m in metrics))
        blocks.append(Bullets(facts))
        df, why = _read_series(results_dir, rid)
        if df is None:
            blocks.append(Para(f"No figure: {why}."))
            continue
        title = rid + (f" ({row['status']})" if row["status"] != "completed" else "")
        if swept:
            parts = [f"{k} = {fmt(row[k])}" for k in swept]
            title += "\n" + "\n".join(", ".join(parts[i:i + 3]) for i in range(0, len(parts), 3))
        tau_max, note = _tau_max(row)
        png = _png(_run_figure(df, title, tau_max, note))
        blocks.append(Image(png, f"run_{rid}.png", f"time series of run {rid}"))

    if notes:
        blocks.append(Heading(2, "Notes"))
        blocks.append(Bullets(notes))
    return name, blocks


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


# ----------------------------------------------------------------------------- rendering

def _md_inline(text: str) -> str:
    return text.replace("<", "&lt;")


def _md_cell(text: str) -> str:
    return " ".join(str(text).split()).replace("\\", "\\\\").replace("|", "\\|").replace("<", "&lt;") or " "


def _render_md(blocks: list) -> str:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(_md_inline(b.text))
        elif isinstance(b, Bullets):
            out.append("\n".join("- " + _md_inline(i) for i in b.items))
        elif isinstance(b, Code):
            out.append("```\n" + b.text + "\n```")
        elif isinstance(b, Table):
            lines = ["| " + " | ".join(_md_cell(h) for h in b.header) + " |",
                     "|" + "|".join("---:" if n else "---" for n in b.numeric) + "|"]
            lines += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in b.rows]
            out.append("\n".join(lines))
        elif isinstance(b, Image):
            out.append(f"![{b.alt}]({FIG_DIR}/{b.name})")
    return "\n\n".join(out) + "\n"


def _html_inline(text: str) -> str:
    parts = text.split("`")
    if len(parts) % 2 == 0:  # unbalanced backticks: plain text
        return html.escape(text)
    return "".join(f"<code>{html.escape(p)}</code>" if i % 2 else html.escape(p) for i, p in enumerate(parts))


CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1150px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; border-bottom: 2px solid #ddd; padding-bottom: .2em; }
h2 { font-size: 1.3em; margin-top: 1.8em; border-bottom: 1px solid #eee; }
h3 { font-size: 1.05em; margin-top: 1.4em; font-family: ui-monospace, Menlo, Consolas, monospace; }
code, pre { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: .92em; }
pre { background: #f5f5f5; padding: .6em .8em; border-radius: 4px; overflow-x: auto; }
code { background: #f3f3f3; padding: 0 .2em; border-radius: 3px; }
.table-wrap { overflow-x: auto; }
table { border-collapse: collapse; font-size: .82em; margin: .6em 0; }
th, td { border: 1px solid #ddd; padding: .2em .45em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; position: sticky; top: 0; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.failed td { background: #fdeeee; }
img { max-width: 100%; height: auto; display: block; margin: .6em 0; }
"""


def _render_html(title: str, blocks: list) -> str:
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{html.escape(title)}</title>", f"<style>{CSS}</style>", "</head>", "<body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{html.escape(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{_html_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_html_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Code):
            out.append(f"<pre>{html.escape(b.text)}</pre>")
        elif isinstance(b, Table):
            rows = []
            head = "".join(f"<th>{html.escape(h)}</th>" for h in b.header)
            for i, r in enumerate(b.rows):
                cls = b.row_class[i] if i < len(b.row_class) else ""
                cells = "".join(f'<td class="num">{html.escape(c)}</td>' if b.numeric[j] else
                                f"<td>{html.escape(c)}</td>" for j, c in enumerate(r))
                rows.append(f'<tr class="{cls}">{cells}</tr>' if cls else f"<tr>{cells}</tr>")
            out.append(f'<div class="table-wrap"><table><thead><tr>{head}</tr></thead><tbody>'
                       + "".join(rows) + "</tbody></table></div>")
        elif isinstance(b, Image):
            data = base64.b64encode(b.png).decode("ascii")
            out.append(f'<img alt="{html.escape(b.alt)}" src="data:image/png;base64,{data}">')
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp makes it private
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def write_document(directory: Path, stem: str, title: str, blocks: list) -> tuple[Path, Path]:
    """Render blocks to directory/<stem>.md (figures in directory/<stem>_files/, or
    report_files/ for the campaign report) and a self-contained directory/<stem>.html."""
    fig_name = FIG_DIR if stem == "report" else f"{stem}_files"
    fig_dir = directory / fig_name
    fig_dir.mkdir(parents=True, exist_ok=True)
    for old in fig_dir.glob("*.png"):  # figures of an earlier report
        old.unlink()
    for b in blocks:
        if isinstance(b, Image):
            _write_atomic(fig_dir / b.name, b.png)
    md_path, html_path = directory / f"{stem}.md", directory / f"{stem}.html"
    _write_atomic(md_path, _render_md(blocks).replace(f"]({FIG_DIR}/", f"]({fig_name}/").encode("utf-8"))
    _write_atomic(html_path, _render_html(title, blocks).encode("utf-8"))
    return md_path, html_path


def write_report(results_dir: Path, selected: int | None = None) -> tuple[Path, Path]:
    """Write results_dir/report.md (figures in results_dir/report_files/) and a
    self-contained results_dir/report.html; return both paths.

    `selected`: how many completed runs get time-series figures (default 4, at most 8)
    when manifest.json does not list `selected_runs`; the manifest's list wins."""
    results_dir = Path(results_dir)
    if selected is not None and selected < 0:
        raise ValueError(f"selected must be >= 0, not {selected}")
    title, blocks = _build(results_dir, selected)
    return write_document(results_dir, "report", f"Campaign report: {title}", blocks)
