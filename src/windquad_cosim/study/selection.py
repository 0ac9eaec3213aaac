"""Picking runs out of a campaign's runs table by their parameters, and what a run's
journal entry keeps beside its row."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ..campaign.metrics import MetricSettings
from ..errors import StudyError


def journal_settings(campaign_dir: Path, run_id: str) -> MetricSettings:
    """The campaign's [metrics] settings of a run, as its journal entry (runs/<id>.json)
    keeps them (runs.parquet has no column for them); the defaults without an entry."""
    entry = Path(campaign_dir) / "runs" / f"{run_id}.json"
    try:
        stored = json.loads(entry.read_text()).get("metric_settings")
    except (OSError, json.JSONDecodeError):
        stored = None
    return MetricSettings(**(stored or {}))


def one_completed(runs: pd.DataFrame, where: dict, source: Path) -> pd.Series:
    """The one completed run whose columns equal `where` (keys with "__" for "."), or a
    StudyError naming the runs table `source` and what did not match."""
    mask = runs.status == "completed"
    for key, value in where.items():
        column = key.replace("__", ".")
        if column not in runs.columns:
            raise StudyError(f"{source}: no column {column}")
        mask &= runs[column] == value
    found = runs[mask]
    if len(found) != 1:
        raise StudyError(f"{source}: {len(found)} completed runs match {where}, expected one")
    return found.iloc[0]


# the metric the report ranks runs by when the campaign names none: the tracking error after the transient
RANKING_METRICS = ("rms_pos_error_ss", "rms_pos_error", "max_pos_error_ss")


def ranking_metric(runs: pd.DataFrame, metrics: list[str]) -> str | None:
    """The first of RANKING_METRICS, then of `metrics`, that some completed run has a value of."""
    done = runs[runs["status"] == "completed"]
    for metric in [*RANKING_METRICS, *metrics]:
        if metric in done.columns and pd.to_numeric(done[metric], errors="coerce").notna().any():
            return metric
    return None


def _ordinal(n: int) -> str:
    """1st, 2nd, 3rd, 4th, 11th, 12th, 13th, 21st, 43rd."""
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def representative(runs: pd.DataFrame, metric: str, count: int) -> list[tuple[str, str]]:
    """`count` completed runs spread over the ranking by `metric` (lowest first), each with its
    place: (run_id, 'best' | 'median' | 'worst' | 'Nth percentile'); 3 gives best, median, worst."""
    done = runs[runs["status"] == "completed"]
    ranked = done.assign(_v=pd.to_numeric(done[metric], errors="coerce")).dropna(subset=["_v"])
    ranked = ranked.sort_values("_v", kind="stable")["run_id"].tolist()
    if not ranked or count < 1:
        return []
    n = len(ranked)
    if n == 1:
        return [(ranked[0], "the only one")]
    if count == 1:
        return [(ranked[(n - 1) // 2], "median")]
    picked: dict[str, str] = {}
    for i in range(min(count, n)):
        share = i / (min(count, n) - 1)
        position = round(share * (n - 1))
        place = ("best" if i == 0 else "worst" if share == 1 else "median" if share == 0.5
                 else f"{_ordinal(round(100 * share))} percentile")
        picked.setdefault(ranked[position], place)
    return list(picked.items())
