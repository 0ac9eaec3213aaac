"""`windquad benchmark BENCHMARK`: every controller over the paper's scenarios
(experiments/controller_benchmark.toml)."""

from __future__ import annotations

from pathlib import Path

import click

from .options import CONTROLLER_HELP, controller_value


def _controllers(ctx: click.Context, param: click.Parameter, values: tuple[str, ...]) -> list:
    return [controller_value(ctx, param, v) for v in values]


def _not_completed(directory: Path, shown: int = 5) -> None:
    """The runs of a campaign that did not complete, with why (as run-campaign lists them): a controller
    of one's own that fails says so here, not only in runs.parquet."""
    import pyarrow.parquet as pq

    rows = pq.read_table(directory / "runs.parquet", columns=["run_id", "status", "message"]).to_pylist()
    failed = [r for r in rows if r["status"] != "completed"]
    for r in failed[:shown]:
        click.echo(f"    {r['run_id']} {r['status']}: {r['message']}" if r["message"] else f"    {r['run_id']} "
                   f"{r['status']}")
    if len(failed) > shown:
        click.echo(f"    ... {len(failed) - shown} more in {directory / 'runs.parquet'}")


@click.command("benchmark")
@click.argument("benchmark", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--controller", "extra", multiple=True, metavar="X", callback=_controllers,
              help="Add a controller to the benchmark's (repeatable). " + CONTROLLER_HELP.split(": ", 1)[1])
@click.option("--short", is_flag=True, help="The short form ([short]: a few seeds, short runs, as make run-campaign "
                                            "runs it); its results go to OUT_DIR/<name>_short/.")
@click.option("--scenario", "only", multiple=True, metavar="NAME", help="Only this scenario (repeatable).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes (default: one per core).")
@click.option("--out-dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              help="The benchmark's campaigns go to OUT_DIR/<name>/<plant>-<scenario>/, its report to "
                   "OUT_DIR/<name>/benchmark.html.")
@click.option("--campaign-reports", is_flag=True, help="Write each campaign's own report too.")
def benchmark_cmd(benchmark: Path, extra: list, short: bool, only: tuple[str, ...], workers: int | None,
                  out_dir: Path, campaign_reports: bool) -> None:
    """Fly every controller of BENCHMARK (and each --controller X) over its scenarios and plants,
    resumable like run-campaign; write the ranked tables and figures to benchmark.html."""
    import os
    import time

    from ..campaign.benchmark import benchmark_entries, read_benchmark
    from ..campaign.runner import CampaignOptions, run_campaign
    from ..study.benchmark import Campaign, write_benchmark_report

    bench = read_benchmark(benchmark)
    known = {s.name for s in bench.scenarios}
    unknown = [s for s in only if s not in known]
    if unknown:
        raise click.BadParameter(f"{', '.join(unknown)}: not a scenario of {benchmark} ({', '.join(sorted(known))})",
                                 param_hint="--scenario")
    entries = benchmark_entries(bench, extra, short, list(only) or None)  # every campaign checked before any runs
    for setting in extra:
        click.echo(f"controller added: {setting.name} ({setting.given})")
    folder = out_dir / (bench.name + ("_short" if short else ""))
    total = sum(len(e.experiment.runs) for e in entries)
    click.echo(f"{bench.name}{' (short)' if short else ''}: {len(entries)} campaigns, {total} runs")
    campaigns, failed, t0 = [], 0, time.perf_counter()
    for e in entries:
        options = CampaignOptions(out_dir=folder, workers=workers or os.cpu_count() or 1, progress=False)
        result = run_campaign(e.experiment, options)
        bad = sum(n for s, n in result.counts.items() if s != "completed")
        failed += bad
        click.echo(f"  {e.experiment.name}: {', '.join(e.controllers)}: {result.total} runs, {result.ran} ran now"
                   + (f", {bad} did not complete" if bad else ""))
        if bad:
            _not_completed(result.directory)
        if campaign_reports:
            from ..study.updates import update_report

            update_report(result.directory)
        title = e.scenario.title + (" (short form)" if short else "")  # what it shortened: in the notes
        campaigns.append(Campaign(e.plant, e.scenario.name, title, result.directory))
    seeds = int(bench.short.get("seeds", 3)) if short else bench.seeds
    stop = bench.short.get("stop_time")
    notes = [f"short form: {seeds} seeds, every run "
             + (f"{stop:g} s" if stop is not None else "its experiment's stop_time") + ", the events moved to "
             + ", ".join(f"{k} = {v:g}" for k, v in bench.short.get("set", {}).items())
             + " where a scenario does not set them (the titles give the full form's times)" if short else
             f"full form: {seeds} seeds"]
    order = list(dict.fromkeys(n for e in entries for n in e.controllers))
    md, html = write_benchmark_report(folder, bench.name, campaigns, seeds, notes, order)
    click.echo(f"benchmark: {html} and {md} ({time.perf_counter() - t0:.0f} s)")
    if failed:
        click.echo(f"{failed} runs did not complete: see the campaigns' runs.parquet", err=True)
