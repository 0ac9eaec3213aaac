"""The units of a campaign's columns, as runs.parquet's field metadata carries them
(campaign/columns.py): what the reports and `compare` put on axes and in headers.

    column_units(results_dir) -> {column: unit}   ("-" for a column without one)
    labelled(name, units) -> "name [unit]", or the name alone when it has no unit"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..campaign.metrics import METRICS
from ..campaign.results_folder import ResultsFolder
from ..master.execution import NO_UNIT, describe_columns

# the metrics' own table: the fallback for a runs.parquet written before field metadata
METRIC_UNITS = {m.name: NO_UNIT if m.unit == "1" else m.unit for m in METRICS}


def column_units(results_dir: Path) -> dict[str, str]:
    """Every column of results_dir/runs.parquet with its unit; a metric the file gives no
    unit takes campaign/metrics.py's."""
    path = ResultsFolder(results_dir).runs_path
    try:
        columns = describe_columns(pq.read_schema(path))
    except (OSError, ValueError, pa.ArrowException):
        columns = []  # the report names an unreadable file itself; units are a nicety here
    units = {c["column"]: c["unit"] for c in columns if c["unit"]}
    for name, unit in METRIC_UNITS.items():
        units.setdefault(name, unit)
    return {c: NO_UNIT if u == "1" else u for c, u in units.items()}


def labelled(name: str, units: Mapping[str, str]) -> str:
    unit = units.get(name, NO_UNIT)
    return name if unit in ("", NO_UNIT) else f"{name} [{unit}]"


# "0 = line (...); 1 = sinusoid (...)": how the FMUs' descriptions name an integer code's values
_CODE = re.compile(r"^\s*(-?\d+)\s*=\s*([^(;:,]+)")
MAX_NAME_WORDS = 3  # a longer phrase is a sentence: its first word names the code


def code_names(description: str) -> dict[int, str]:
    """{code: name} of a description that lists its values as 'N = name ...; M = name ...'."""
    names = {}
    for part in str(description or "").split(";"):
        m = _CODE.match(part)
        if m:
            words = m.group(2).split()
            names[int(m.group(1))] = " ".join(words if len(words) <= MAX_NAME_WORDS else words[:1])
    return names if len(names) >= 2 else {}


def column_codes(results_dir: Path) -> dict[str, dict[int, str]]:
    """The integer-coded columns of results_dir/runs.parquet with their codes' names."""
    path = ResultsFolder(results_dir).runs_path
    try:
        columns = describe_columns(pq.read_schema(path))
    except (OSError, ValueError, pa.ArrowException):
        return {}
    return {c["column"]: names for c in columns if (names := code_names(c["description"]))}


def value_name(column: str, value, codes: Mapping[str, Mapping[int, str]]) -> str:
    """A value as a legend shows it: 'discretisation = mid-step' for a code, else the value."""
    names = codes.get(column) or {}
    try:
        code = int(value)
    except (TypeError, ValueError):
        return str(value)
    if code in names and float(value) == code:
        return f"{column.split('.', 1)[-1]} = {names[code]}"
    return str(value)
