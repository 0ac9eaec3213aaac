"""Table files by extension (`simulate --out`, `windquad export`): Parquet, CSV and
Arrow IPC (Feather v2). Parquet and Arrow keep every column's unit and the
run's provenance in their metadata; a CSV file cannot, so its metadata is
written beside it as <file>.json ({"columns": [...], "schema": {...}}).

CSV round-trips: doubles are written in their shortest exact decimal form, so
reading the file back gives every value and `time` bit for bit."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pyarrow as pa

from ..errors import CampaignError
from ..master.execution import describe_columns
from .results_io import _temp_beside, write_json_atomic, write_parquet_atomic

# extension -> format name
EXTENSIONS = {".parquet": "parquet", ".csv": "csv", ".feather": "arrow", ".arrow": "arrow"}
FORMATS = {"parquet": ".parquet", "csv": ".csv", "arrow": ".arrow"}


def format_of(path: Path | str) -> str:
    """The format a file name asks for; CampaignError naming the known extensions otherwise."""
    ext = Path(path).suffix.lower()
    if ext not in EXTENSIONS:
        raise CampaignError(f"{path}: unknown extension {ext or '(none)'!r}; known: {', '.join(EXTENSIONS)}")
    return EXTENSIONS[ext]


def sidecar(path: Path | str) -> Path:
    """Where a CSV file's units and provenance go."""
    return Path(str(path) + ".json")


def _csv_ready(table: pa.Table) -> pa.Table:
    """Lists (array variables) and binaries as JSON text: CSV has only scalars."""
    for i, field in enumerate(table.schema):
        if pa.types.is_list(field.type) or pa.types.is_large_list(field.type) or pa.types.is_fixed_size_list(
                field.type):
            text = pa.array([None if v is None else json.dumps(v) for v in table.column(i).to_pylist()], pa.string())
            table = table.set_column(i, field.with_type(pa.string()), text)
        elif pa.types.is_binary(field.type) or pa.types.is_large_binary(field.type):
            text = pa.array([None if v is None else v.hex() for v in table.column(i).to_pylist()], pa.string())
            table = table.set_column(i, field.with_type(pa.string()), text)
    return table


def write_table(table: pa.Table, path: Path | str) -> Path:
    """Write a table in the format of its extension, atomically; returns the path."""
    import pyarrow.csv as pcsv
    import pyarrow.feather as feather

    path = Path(path)
    kind = format_of(path)
    if kind == "parquet":
        return write_parquet_atomic(table, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    try:
        if kind == "arrow":
            feather.write_feather(table, tmp, compression="uncompressed")
        else:
            pcsv.write_csv(_csv_ready(table), tmp)
            meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
            write_json_atomic({"columns": describe_columns(table.schema), "schema": meta}, sidecar(path))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read_table(path: Path | str) -> pa.Table:
    """A file written by write_table, back as a table (a CSV's types as pyarrow infers them)."""
    import pyarrow.csv as pcsv
    import pyarrow.feather as feather
    import pyarrow.parquet as pq

    kind = format_of(path)
    if kind == "parquet":
        return pq.read_table(path)
    if kind == "arrow":
        return feather.read_table(path)
    return pcsv.read_csv(path)
