"""`windquad report RESULTS_DIR`: the Markdown and HTML report of a campaign
(registered on the main group in cli/main.py)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("results_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--selected", type=click.IntRange(min=0), default=None, metavar="N",
              help="Draw time series for the first N completed runs (default 4, at most 8) "
                   "when manifest.json lists no selected_runs.")
def report(results_dir: Path, selected: int | None) -> None:
    """Write RESULTS_DIR/report.md and a self-contained RESULTS_DIR/report.html."""
    from ..study.report import write_report

    try:
        md, page = write_report(results_dir, selected)
    except (FileNotFoundError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"wrote {md}")
    click.echo(f"wrote {page}")
