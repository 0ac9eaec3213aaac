"""`windquad report RESULTS_DIR`: the Markdown and HTML report of a campaign."""

from __future__ import annotations

from pathlib import Path

import click

from .options import ResultsDir


@click.command()
@click.argument("results_dir", type=ResultsDir("runs.parquet"))
@click.option("--selected", type=click.IntRange(min=0, max=8), default=None, metavar="N",  # study.report.MAX_SELECTED
              help="Draw time series for N completed runs spread over the ranking by the tracking error "
                   "(default 3: the best, the median and the worst; at most 8) when manifest.json "
                   "lists no selected_runs.")
@click.option("--force", is_flag=True, help="Draw the report even when its inputs have not changed.")
def report(results_dir: Path, selected: int | None, force: bool) -> None:
    """Write the report of a campaign.

    RESULTS_DIR is a campaign's results folder (OUT_DIR/<campaign> of run-campaign,
    with runs.parquet); writes RESULTS_DIR/report.md and a self-contained
    RESULTS_DIR/report.html. A report whose inputs (runs.parquet, the manifest,
    the options, the code) have not changed is not drawn again (--force draws it)."""
    from ..study.updates import update_report

    md, page, drawn = update_report(results_dir, selected, force)
    if not drawn:
        click.echo(f"up to date: {page} (inputs unchanged; --force draws it again)")
        return
    click.echo(f"wrote {md}")
    click.echo(f"wrote {page}")
