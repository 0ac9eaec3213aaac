"""`windquad report RESULTS_DIR`: the Markdown and HTML report of a campaign."""

from __future__ import annotations

from pathlib import Path

import click

from .options import ResultsDir


@click.command()
@click.argument("results_dir", type=ResultsDir("runs.parquet"))
@click.option("--selected", type=click.IntRange(min=0), default=None, metavar="N",
              help="Draw time series for the first N completed runs (default 4, at most 8) "
                   "when manifest.json lists no selected_runs.")
def report(results_dir: Path, selected: int | None) -> None:
    """Write the report of a campaign.

    RESULTS_DIR is a campaign's results folder (OUT_DIR/<campaign> of run-campaign,
    with runs.parquet); writes RESULTS_DIR/report.md and a self-contained
    RESULTS_DIR/report.html."""
    from ..study.report import write_report

    md, page = write_report(results_dir, selected)
    click.echo(f"wrote {md}")
    click.echo(f"wrote {page}")
