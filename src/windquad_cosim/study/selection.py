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
