"""`windquad export`: a campaign's runs table and series in another format.

    export(results_dir, "csv", runs=None, out=None) -> ExportResult

Writes OUT/runs.<ext> (the rows of the runs asked for, or every row) and
OUT/timeseries/<run_id>.<ext> for each of those runs that has a series;
OUT defaults to RESULTS_DIR/export/<format>/. A CSV file's units and
provenance go beside it (formats.py)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from ..errors import CampaignError
from .formats import FORMATS, write_table


@dataclass
class ExportResult:
    out: Path
    runs_file: Path
    series: list[Path] = field(default_factory=list)
    without_series: list[str] = field(default_factory=list)


def resolve_runs(run_ids: list[str], known: list[str], where: Path) -> list[str]:
    """Each id, or a unique prefix of one, as the full run id; CampaignError listing every unknown one."""
    out, problems = [], []
    for rid in run_ids:
        found = [k for k in known if k.startswith(rid)]
        if len(found) == 1:
            out.append(found[0])
        else:
            problems.append(f"{'no run' if not found else f'{len(found)} runs'} with id {rid!r}")
    if problems:
        raise CampaignError(f"{where}: " + "; ".join(problems))
    return list(dict.fromkeys(out))


def export(results_dir: Path | str, fmt: str, runs: list[str] | None = None,
           out: Path | str | None = None) -> ExportResult:
    results_dir = Path(results_dir)
    if fmt not in FORMATS:
        raise CampaignError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    ext = FORMATS[fmt]
    out = Path(out) if out is not None else results_dir / "export" / fmt
    table = pq.read_table(results_dir / "runs.parquet")
    ids = [str(r) for r in table.column("run_id").to_pylist()]
    if runs:
        chosen = resolve_runs(runs, ids, results_dir / "runs.parquet")
        table = table.filter(pc.is_in(table.column("run_id"), pa.array(chosen)))
    else:
        chosen = ids
    result = ExportResult(out=out, runs_file=write_table(table, out / f"runs{ext}"))
    for rid in chosen:
        stored = results_dir / "timeseries" / f"{rid}.parquet"
        if not stored.is_file():
            result.without_series.append(rid)
            continue
        result.series.append(write_table(pq.read_table(stored), out / "timeseries" / f"{rid}{ext}"))
    return result
