"""`windquad rerun RESULTS_DIR RUN_ID`: one stored run again, compared with its stored series."""

from __future__ import annotations

from pathlib import Path

import click

from .exitcodes import ExitCode
from .options import PositiveSeconds, ResultsDir


def _parquet_or_folder(ctx: click.Context, param: click.Parameter, path: Path | None) -> Path | None:
    """A file of another format is refused: the series would be Parquet under its name."""
    if path is not None and not path.is_dir() and path.suffix and path.suffix.lower() != ".parquet":
        raise click.BadParameter(f"{path}: a rerun's series is a Parquet file (.parquet); `windquad export "
                                 "--format csv` converts a campaign's series", ctx=ctx, param=param)
    return path


@click.command()
@click.argument("results_dir", type=ResultsDir("runs.parquet", writable=False))
@click.argument("run_id")
@click.option("-o", "--out", type=click.Path(path_type=Path), callback=_parquet_or_folder,
              help="Write the new series to this Parquet file, or into this folder as RUN_ID.parquet "
                   "(default: RESULTS_DIR/reruns/RUN_ID.parquet, numbered when taken; never the stored series).")
@click.option("--run-timeout", type=PositiveSeconds(),
              help="Seconds the run may take before its worker is killed (default: the campaign's run timeout, "
                   "from its manifest; none when it had none).")
def rerun(results_dir: Path, run_id: str, out: Path | None, run_timeout: float | None) -> None:
    """Reproduce one run of a campaign from its row and journal alone.

    RESULTS_DIR is a campaign's results folder; RUN_ID a run's id (a unique prefix
    will do). The run's FMUs must have the sha256 its row records. The new series
    is compared with the stored one exactly, value by value; exits 1 if they
    differ or the run cannot be reproduced."""
    from ..campaign.rerun import rerun as rerun_run
    from ..campaign.results_io import tidy_tmp

    with tidy_tmp(*((out, out / "x.parquet") if out is not None else ())):  # a file, or a folder for it
        result = rerun_run(results_dir, run_id, out, run_timeout)
    said = f"{result.status} ({result.message})" if result.message else result.status
    click.echo(f"run {result.run_id}: {said}; series written to {result.out}")
    if result.stored is None:
        click.echo("  no stored series to compare with")
    elif result.identical:
        click.echo(f"  identical to the stored series {result.stored} (every value compared exactly)")
    else:
        click.echo(f"  differs from the stored series {result.stored}:")
        for line in result.differences[:20]:
            click.echo(f"    {line}")
        raise click.exceptions.Exit(ExitCode.FAILED)
