"""`windquad tune EXPERIMENT`: the [tune] table's values that do best over the design (Optuna), resumable."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import click

from .exitcodes import ExitCode
from .options import ByteSize, PositiveSeconds, parse_sets


@click.command()
@click.argument("experiment", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--trials", type=click.IntRange(min=1), default=None,
              help="Finished trials the study should have (default: tune.trials); a resumed study runs only "
                   "the missing ones.")
@click.option("--batch", type=click.IntRange(min=1), default=None,
              help="Trials run at once, as one campaign invocation (default: enough to keep the workers busy).")
@click.option("--set", "sets", multiple=True, metavar="COMP.PARAM=VALUE", callback=parse_sets,
              help="Override a value in every run (not a tuned one); repeatable.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes (default: one per core).")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local",
              help="Run the trials' runs on local worker processes or on a Dask cluster.")
@click.option("--scheduler", metavar="ADDRESS", help="Dask scheduler address (default: a LocalCluster).")
@click.option("--run-timeout", type=PositiveSeconds(), help="Seconds a run may take (default: none).")
@click.option("--run-memory", type=ByteSize(), help="Address space a worker process may use, e.g. 2G.")
@click.option("--out-dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              help="Folder of the results; this study's go to OUT_DIR/<campaign name>/.")
@click.option("--fresh", is_flag=True, help="Delete the study and its runs and start over.")
@click.option("--no-report", is_flag=True, help="Do not write the report at the end.")
def tune(experiment: Path, trials: int | None, batch: int | None, sets: dict[str, Any], workers: int | None,
         executor: str, scheduler: str | None, run_timeout: float | None, run_memory: int | None, out_dir: Path,
         fresh: bool, no_report: bool) -> None:
    """Tune the [tune] parameters of EXPERIMENT over its design (Optuna); resumable.

    EXPERIMENT is an experiment TOML with a [tune] table (docs/tune.md): the
    parameters and their ranges, the objective metric(s), the aggregate over the
    design's conditions, constraints, the sampler. The study is kept in
    OUT_DIR/<name>/tune.db (SQLite): the same command again continues it to
    --trials finished trials. Every run is a campaign run in OUT_DIR/<name>/
    runs.parquet with a `trial` column. Writes best.toml (a settings file of the
    best values), tune.json and the report's Tuning section. Exits 1 when no trial
    completed and met every constraint (there is then no best.toml).

    \b
    Example:
      windquad tune experiments/tune_paper_gains.toml --trials 24 --workers 2"""
    from ..campaign.runner import CampaignOptions
    from ..campaign.tune import BEST_FILE
    from ..campaign.tune import tune as run_tune

    if scheduler is not None and executor != "dask":
        raise click.BadParameter("only used with --executor dask", param_hint="--scheduler")
    options = CampaignOptions(out_dir=out_dir, workers=workers or os.cpu_count() or 1, executor=executor,
                              scheduler=scheduler, run_timeout=run_timeout, run_memory=run_memory, fresh=fresh,
                              progress=False)
    try:
        result = run_tune(experiment, sets, options, trials, batch, say=click.echo)
    except KeyboardInterrupt:
        click.echo("\ninterrupted: finished trials are kept; run the same command again to continue", err=True)
        raise click.exceptions.Exit(ExitCode.INTERRUPTED) from None
    click.echo(f"\n{result.directory.name}: {result.trials} trials finished, {result.ran} ran now")
    for best in result.best:
        shown = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in best["params"].items())
        click.echo(f"best: trial {best['number']}{' (the defaults)' if best['defaults'] else ''}: "
                   f"{', '.join(f'{v:.6g}' for v in best['values'])} at {shown}")
    for note in result.notes:
        click.echo(f"note: {note}")
    if result.best:
        click.echo(f"settings: {result.directory / BEST_FILE}")
    if not no_report:
        from ..study.updates import update_report

        md, html, _ = update_report(result.directory, force=True)
        click.echo(f"report: {md} and {html}")
    if not result.best:  # as run-campaign when no run completed: a script must not take it for a result
        raise click.exceptions.Exit(ExitCode.FAILED)
