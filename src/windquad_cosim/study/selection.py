"""Picking runs out of a campaign's runs table by their parameters."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..errors import StudyError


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
