"""`windquad export RESULTS_DIR --format csv|parquet|arrow`: a campaign's results in another format."""

from __future__ import annotations

from pathlib import Path

import click

from .options import ResultsDir


def split_ids(ctx: click.Context | None, param: click.Parameter | None,
              items: tuple[str, ...]) -> list[str] | None:
    """--runs a,b --runs c -> [a, b, c]; not given: None (every run). An empty id is refused: a
    --runs "" that exported every run would do the opposite of what was asked."""
    if not items:
        return None
    ids = [i.strip() for item in items for i in item.split(",")]
    if not all(ids):
        raise click.BadParameter(f"{','.join(items)!r}: an empty run id (give ids or unique prefixes, "
                                 "comma-separated; leave --runs out for every run)", ctx=ctx, param=param)
    return ids


@click.command()
@click.argument("results_dir", type=ResultsDir("runs.parquet", writable=False))
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet", "arrow"]), default="csv",
              help="The format of the files written (arrow: Arrow IPC, the Feather v2 format).")
@click.option("--runs", "runs", multiple=True, metavar="ID[,ID...]", callback=split_ids,
              help="Export only these runs (ids or unique prefixes, comma-separated or repeated) "
                   "(default: every run).")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              help="The folder to write runs.<ext> and timeseries/<run_id>.<ext> to "
                   "(default: RESULTS_DIR/export/<format>).")
def export(results_dir: Path, fmt: str, runs: list[str] | None, out: Path | None) -> None:
    """Export the runs table and the series of a campaign.

    RESULTS_DIR is a campaign's results folder. Writes runs.<ext> with the rows
    of the runs asked for and timeseries/<run_id>.<ext> for each; a CSV file's
    units and provenance are written beside it as <file>.json. CSV values
    read back exactly (time included)."""
    from ..campaign.export import export as export_runs
    from ..campaign.results_io import tidy_tmp

    with tidy_tmp((out or results_dir / "export" / fmt) / "runs"):  # runs.<ext> and timeseries/ share it
        result = export_runs(results_dir, fmt, runs, out)
    click.echo(f"wrote {result.runs_file}")
    click.echo(f"wrote {len(result.series)} series to {result.out / 'timeseries'}")
    if result.removed:
        click.echo(f"  removed the series of {len(result.removed)} run(s) of an earlier export from {result.out}")
    if result.without_series:
        click.echo(f"  no series stored for {len(result.without_series)} run(s): {', '.join(result.without_series)}")
