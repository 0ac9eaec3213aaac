"""`windquad plot`: runs chosen by id or by a metric, drawn with the figures of the
reports (figures.py); `windquad compare` is in comparison.py.

    choose_runs(runs, ids, best=..., worst=..., count=...) -> [run_id, ...]
    plot_runs(results_dir, ids, variables, out) -> out"""

from __future__ import annotations

import io
from pathlib import Path

import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg

from ..campaign.metrics import METRIC_NAMES
from ..campaign.results_folder import ResultsFolder, match_run_id
from ..errors import StudyError
from .document import DPI, fmt, write_atomic
from .figures import fmu_name, overlay_figure, run_figure
from .stamps import manifest_view

FIGURE_EXTENSIONS = (".png", ".pdf", ".svg")


def read_runs(results_dir: Path) -> pd.DataFrame:
    """runs.parquet through the results folder's door (campaign/results_folder.py)."""
    return ResultsFolder.open(results_dir).runs_frame()


def resolve_id(runs: pd.DataFrame, rid: str, where: Path) -> str:
    found, problem = match_run_id(list(runs["run_id"]), rid)
    if problem:
        raise StudyError(f"{where}/runs.parquet: {problem}")
    return found


def choose_runs(runs: pd.DataFrame, ids: list[str], best: str | None = None, worst: str | None = None,
                count: int = 1, where: Path = Path(".")) -> list[str]:
    """The runs asked for by id (a unique prefix will do), then the `count` completed runs with
    the lowest (best) or highest (worst) value of a metric; no choice at all: the first completed run."""
    chosen = [resolve_id(runs, r, where) for r in ids]
    done = runs[runs["status"] == "completed"]
    for metric, ascending in ((best, True), (worst, False)):
        if metric is None:
            continue
        if metric not in runs.columns or not pd.api.types.is_numeric_dtype(runs[metric]):
            raise StudyError(f"{where}/runs.parquet has no metric {metric!r} (metrics: "
                             f"{', '.join(m for m in METRIC_NAMES if m in runs.columns)})")
        ranked = done[pd.to_numeric(done[metric], errors="coerce").notna()]
        if ranked.empty and not done.empty:  # not the first run in their place, as if it were the best
            raise StudyError(f"{where}/runs.parquet: {metric} has no value in any of the {len(done)} completed "
                             "runs (nan: its window is empty or a variable it needs was not recorded; "
                             "docs/metrics.md)")
        chosen += ranked.sort_values(metric, ascending=ascending, kind="stable")["run_id"].head(count).tolist()
    if not chosen:
        if done.empty:
            raise StudyError(f"{where}: no completed run to plot")
        chosen = done["run_id"].head(1).tolist()
    return list(dict.fromkeys(chosen))


def read_series(results_dir: Path, rid: str) -> pd.DataFrame:
    """A run's series, only if it is that run's, whole, and its row agrees with its journal."""
    folder = ResultsFolder.open(results_dir)
    folder.row(rid)
    return folder.series_frame(rid)


def save_figure(fig, out: Path) -> Path:
    """A figure to .png, .pdf or .svg by its extension."""
    ext = Path(out).suffix.lower()
    if ext not in FIGURE_EXTENSIONS:
        raise StudyError(f"{out}: unknown figure extension {ext or '(none)'!r}; known: {', '.join(FIGURE_EXTENSIONS)}")
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    buf = io.BytesIO()  # drawn whole first, then renamed into place: Ctrl-C leaves the earlier file
    fig.savefig(buf, format=ext[1:], dpi=DPI)
    write_atomic(Path(out), buf.getvalue())
    return Path(out)


def _label(runs: pd.DataFrame, rid: str, swept: list[str]) -> str:
    row = runs.set_index("run_id").loc[rid]
    values = ", ".join(f"{k.split('.', 1)[-1]}={fmu_name(row[k]) if k.endswith('.fmu') else fmt(row[k])}"
                       for k in swept if k in row.index)
    return f"{rid[:8]}" + (f" ({values})" if values else "")


def plot_runs(results_dir: Path, ids: list[str], variables: list[str] | None, out: Path) -> Path:
    """One run without --var: the report's figure of a run; else the runs overlaid."""
    results_dir = Path(results_dir)
    runs = read_runs(results_dir)
    swept = swept_columns(results_dir, runs)
    series = {rid: read_series(results_dir, rid) for rid in ids}
    missing = sorted({v for v in variables or [] for df in series.values() if v not in df.columns})
    if missing:
        known = ", ".join(c for c in next(iter(series.values())).columns if c not in ("run_id", "step"))
        raise StudyError(f"--var {', '.join(missing)}: not recorded (recorded: {known})")
    if len(ids) == 1 and not variables:
        rid = ids[0]
        row = runs.set_index("run_id").loc[rid]
        tau = next((float(row[k]) for k in ("controller.tau_max", "plant.tau_max") if k in row.index), None)
        fig = run_figure(series[rid], _label(runs, rid, swept), tau, "")
    else:
        fig = overlay_figure({_label(runs, r, swept): df for r, df in series.items()},
                             f"{results_dir.name}: {len(ids)} run{'s' if len(ids) > 1 else ''}", variables)
    return save_figure(fig, out)


def campaign_manifest(results_dir: Path) -> dict:
    return manifest_view(ResultsFolder(results_dir).manifest())


def swept_columns(results_dir: Path, runs: pd.DataFrame) -> list[str]:
    swept = campaign_manifest(results_dir).get("swept")
    return [k for k in swept if k in runs.columns] if swept else []
