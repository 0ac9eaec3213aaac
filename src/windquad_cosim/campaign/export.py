"""`windquad export`: a campaign's runs table and series in another format.

    export(results_dir, "csv", runs=None, out=None) -> ExportResult

Writes OUT/runs.<ext> (the rows of the runs asked for, or every row) and
OUT/timeseries/<run_id>.<ext> for each of those runs that has a series;
OUT defaults to RESULTS_DIR/export/<format>/. A CSV file's units and
provenance go beside it (formats.py). The series of an earlier export of other
runs are removed from that default folder, which windquad owns, once the new
export is written; a folder given as OUT that holds them is refused instead."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc

from ..errors import CampaignError
from .formats import FORMATS, write_table
from .results_folder import ResultsFolder, check_output


@dataclass
class ExportResult:
    out: Path
    runs_file: Path
    series: list[Path] = field(default_factory=list)
    without_series: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)  # an earlier export's series, gone from the default folder


def export(results_dir: Path | str, fmt: str, runs: list[str] | None = None,
           out: Path | str | None = None) -> ExportResult:
    """See the module docstring. Every series goes through ResultsFolder.series (a damaged or
    swapped one is refused before anything is written); OUT may not be the campaign's own files."""
    folder = ResultsFolder.open(results_dir)
    if fmt not in FORMATS:
        raise CampaignError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    ext = FORMATS[fmt]
    owned = out is None  # RESULTS_DIR/export/<fmt>: windquad's, emptied of an earlier export's other runs
    out = Path(out) if out is not None else folder.path / "export" / fmt
    for target in (out, out / f"runs{ext}", out / "timeseries" / f"x{ext}"):
        check_output(target, "export --out")
    table = folder.runs()
    if runs is not None:
        chosen = folder.resolve(runs)
        table = table.filter(pc.is_in(table.column("run_id"), pa.array(chosen)))
    else:
        chosen = folder.run_ids()
    for row in table.to_pylist():
        folder.check_row(row)
    stored = [rid for rid in chosen if folder.promises_series(rid)]
    for rid in stored:  # every footer checked before anything is written (reads no data)
        folder.check_series(rid)
    others = sorted(p.name for p in (out / "timeseries").glob(f"*{ext}") if p.name[: -len(ext)] not in stored)
    if others and not owned:  # an earlier export of more runs: the new runs table would not list them
        raise CampaignError(f"{out / 'timeseries'} holds the series of {len(others)} runs this export does not "
                            f"write ({', '.join(others[:3])}{', ...' if len(others) > 3 else ''}): runs{ext} "
                            "would not list them; export into another --out, or remove that folder first")
    result = ExportResult(out=out, runs_file=write_table(table, out / f"runs{ext}"),
                          without_series=[rid for rid in chosen if rid not in stored])
    for rid in stored:
        result.series.append(write_table(folder.series(rid), out / "timeseries" / f"{rid}{ext}"))
    for name in others:  # after the new export is whole: an interruption leaves more, never less
        for path in (out / "timeseries" / name, out / "timeseries" / f"{name}.json"):
            path.unlink(missing_ok=True)
        result.removed.append(name[: -len(ext)])
    return result
