"""`windquad columns PATH`: the columns of results files, with unit and meaning."""

from __future__ import annotations

from pathlib import Path

import click

from .format import table

KINDS = ("time", "variable", "parameter", "setting", "metric", "fmu", "bookkeeping")  # describe_columns' kinds


@click.command()
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option("--kind", type=click.Choice(KINDS), default=None,
              help="Only columns of this kind (default: every column).")
def columns(path: Path, kind: str | None) -> None:
    """List the columns of results files with their unit and meaning.

    PATH is a campaign's results folder (its runs.parquet and its timeseries files)
    or one Parquet file (e.g. of `simulate --out`). Units and descriptions come from
    the files' field metadata; unit "-" means none, and the note says why."""
    from ..campaign.columns import column_docs

    if path.is_dir() and not (path / "runs.parquet").exists() and not any((path / "timeseries").glob("*.parquet")):
        raise click.BadParameter(f"{path} has neither runs.parquet nor timeseries/*.parquet: is it a campaign's "
                                 "results folder or a Parquet file?", param_hint="'PATH'")  # a usage error (help)
    for label, cols in column_docs(path):
        shown = [c for c in cols if kind is None or c["kind"] == kind]
        click.echo(f"{label}: {len(cols)} columns" + (f", {len(shown)} of kind {kind}" if kind else ""))
        rows = [{**c, "meaning": c["description"] + (f" ({c['note']})" if c["note"] else "")} for c in shown]
        click.echo(table(rows, ["column", "type", "unit", "meaning"]))
        click.echo("")
