"""The report section of `windquad sensitivity` (sensitivity.parquet): a table and a
figure per metric, S1 and ST with their confidence intervals (saltelli) or mu_star
against sigma (morris). study/report.py adds it when the file is there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import ResultsError
from .document import DPI, Block, Heading, Image, Para, Table, figure_png, fmt

SENSITIVITY_FILE = "sensitivity.parquet"  # campaign/sensitivity.py writes it
MAX_METRICS = 12  # figures; the table lists every metric


def _figure(df: pd.DataFrame, metrics: list[str], method: str) -> Figure:
    n = len(metrics)
    fig = Figure(figsize=(6.0, 2.4 * n + 0.6), dpi=DPI, layout="constrained")
    axes = fig.subplots(n, 1, squeeze=False)[:, 0]
    for ax, metric in zip(axes, metrics):
        rows = df[(df.metric == metric) & df.parameter_2.isna()]
        y = np.arange(len(rows))
        if method == "saltelli":
            ax.barh(y - 0.2, rows.S1, 0.4, xerr=rows.S1_conf, label="S1 (first order)", color="tab:blue")
            ax.barh(y + 0.2, rows.ST, 0.4, xerr=rows.ST_conf, label="ST (total)", color="tab:orange")
            ax.set_xlabel("Sobol' index (95 % interval)")
        else:
            ax.barh(y - 0.2, rows.mu_star, 0.4, xerr=rows.mu_star_conf, label="mu* (importance)", color="tab:blue")
            ax.barh(y + 0.2, rows.sigma, 0.4, label="sigma (non-linearity)", color="tab:orange")
            ax.set_xlabel("elementary effect, metric's unit")
        ax.set_yticks(y, list(rows.parameter))
        ax.invert_yaxis()
        ax.set_title(metric, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()  # the same two bars in every panel: one legend
    fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    return fig


def _read(path: Path) -> pd.DataFrame:
    """sensitivity.parquet, refused (naming it and the remedy) when damaged or not of `windquad sensitivity`."""
    import pyarrow as pa

    again = f"run `windquad sensitivity {path.parent}` again to write it anew, or delete it"
    try:
        df = pd.read_parquet(path)
    except (OSError, pa.ArrowException) as exc:
        raise ResultsError(f"{path}: not a readable Parquet file ({str(exc).splitlines()[0][:160]}); {again}") \
            from None
    method = set(df.method) if "method" in df.columns else set()
    if not {"metric", "parameter", "parameter_2", "method"} <= set(df.columns) or \
            not method <= {"saltelli", "morris"} or len(method) > 1:
        raise ResultsError(f"{path}: not a table of `windquad sensitivity` (columns {', '.join(df.columns[:8])}); "
                           f"{again}")
    return df


def figure_metrics(metrics: list[str]) -> list[str]:
    """The metrics the figure draws: the tracking errors first (the question the studies ask, a
    kinematic twin's as well as the vehicle's), then the others in the table's order, MAX_METRICS in all."""
    tracking = [m for m in metrics if "pos_error" in m]
    return (tracking + [m for m in metrics if m not in tracking])[:MAX_METRICS]


def sensitivity_section(results_dir: Path) -> list[Block]:
    path = Path(results_dir) / SENSITIVITY_FILE
    if not path.is_file():
        return []
    df = _read(path)
    if df.empty:
        return [Heading(2, "Sensitivity"), Para("sensitivity.parquet holds no index (no finite metric).")]
    method = str(df.method.iloc[0])
    metrics = list(dict.fromkeys(df.metric))
    first = df[df.parameter_2.isna()]
    blocks: list[Block] = [Heading(2, "Sensitivity")]
    if method == "saltelli":
        blocks.append(Para("Sobol' indices by SALib (`windquad sensitivity`, docs/sensitivity.md): S1 the share of "
                           "a metric's variance a parameter causes alone, ST the share it takes part in; ± the "
                           "95 % bootstrap interval. ST much above S1: the parameter acts through interactions."))
        cols = ["S1", "S1_conf", "ST", "ST_conf"]
    else:
        blocks.append(Para("Morris elementary effects by SALib (`windquad sensitivity`): mu* ranks the parameters; "
                           "sigma large against mu*: non-linear or interacting."))
        cols = ["mu", "mu_star", "mu_star_conf", "sigma"]
    rows = [[r.metric, r.parameter, *(fmt(getattr(r, c)) for c in cols)] for r in first.itertuples()]
    blocks.append(Table(["metric", "parameter", *cols], rows, [False, False, *[True] * len(cols)]))
    if "S2" in df.columns and df.parameter_2.notna().any():
        pairs = df[df.parameter_2.notna()]
        rows = [[r.metric, f"{r.parameter} × {r.parameter_2}", fmt(r.S2), fmt(r.S2_conf)]
                for r in pairs.itertuples()]
        blocks += [Heading(3, "Second-order indices"), Table(["metric", "pair", "S2", "S2_conf"], rows,
                                                              [False, False, True, True])]
    shown = figure_metrics(metrics)
    blocks.append(Image(figure_png(_figure(df, shown, method)), "sensitivity.png",
                        f"sensitivity indices of {', '.join(shown)}"))
    if len(metrics) > MAX_METRICS:
        blocks.append(Para(f"The figure shows {MAX_METRICS} of {len(metrics)} metrics, the tracking errors first "
                           "(every `*pos_error*` metric, a twin's too); the table lists all."))
    return blocks
