"""The `windquad` command line."""

from __future__ import annotations

import math
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import click

from ..errors import FmuError, SystemDescriptionError, WindquadError


def parse_value(text: str) -> Any:
    """A --set value as TOML reads it (1.5, true, "x"); a bare word stays a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_sets(items: tuple[str, ...]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or "." not in key:
            raise click.BadParameter(f"'{item}' is not comp.param=value", param_hint="--set")
        out[key.strip()] = parse_value(value.strip())
    return out


@click.group()
@click.version_option(package_name="windquad-cosim")
def main() -> None:
    """Co-simulate a quadrotor under wind with separate FMUs and run parameter campaigns."""


@main.command()
@click.argument("experiment", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--stop-time", type=float, help="Simulated time [s] (default: the experiment's).")
@click.option("--step", type=float, help="Base communication step [s].")
@click.option("--algorithm", type=click.Choice(["jacobi", "gauss-seidel"]))
@click.option("--extrapolation", type=click.Choice(["zoh", "linear"]))
@click.option("--set", "sets", multiple=True, metavar="COMP.PARAM=VALUE",
              help="Override a parameter (or comp.fmu=PATH); repeatable.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), help="Write the recorded series as Parquet.")
def simulate(experiment: Path, stop_time, step, algorithm, extrapolation, sets, out) -> None:
    """Run one simulation of EXPERIMENT and print a short summary."""
    from ..campaign.metrics import compute_metrics
    from ..campaign.results_io import write_parquet_atomic
    from ..master.execution import Simulation
    from ..master.system import load_system

    overrides = parse_sets(sets)
    for key, value in (("master.stop_time", stop_time), ("master.step", step), ("master.algorithm", algorithm),
                       ("master.extrapolation", extrapolation)):
        if value is not None:
            overrides[key] = value
    try:
        spec = load_system(experiment, overrides)
        t0 = time.perf_counter()
        with Simulation(spec) as sim:
            bar = None
            if (sim.total_steps or 0) >= 200_000:  # long runs get a progress bar
                from tqdm import tqdm
                bar = tqdm(total=sim.total_steps, unit="step", unit_scale=True, desc=spec.name)

            def progress(done: int, total: int) -> None:
                bar.update(done - bar.n)
            try:
                table = sim.run(progress=progress if bar else None)
            finally:
                if bar is not None:
                    bar.close()
            reason, message = sim.exit_reason, sim.exit_message
    except (SystemDescriptionError, FmuError) as exc:
        raise click.ClickException(str(exc)) from None
    wall = time.perf_counter() - t0
    if out:
        write_parquet_atomic(table, out)
    m = compute_metrics(table.to_pandas())
    said = message if message.startswith(reason.value) else f"{reason.value}{' - ' + message if message else ''}"
    click.echo(f"{spec.name}: {said}")
    click.echo(f"  simulated {table['time'][-1].as_py() if table.num_rows else 0:g} s in {wall:.3f} s wall "
               f"({spec.master.algorithm}, step {spec.master.step:g} s)")
    if not math.isnan(m["final_pos_error"]):
        click.echo(f"  tracking error: final {m['final_pos_error']:.4g} m, RMS {m['rms_pos_error']:.4g} m, "
                   f"max {m['max_pos_error']:.4g} m")
    if out:
        click.echo(f"  series: {out} ({table.num_rows} rows x {table.num_columns} columns)")
    if reason.value != "completed":
        sys.exit(1)


@main.command()
@click.argument("results_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"))
def reproduce(results_dir: Path) -> None:
    """Write RESULTS_DIR/reproduction.md and .html: the paper's figures and claims table,
    from the results of the paper_* and robustness_* campaigns."""
    from ..study.reproduction import headline, write_reproduction

    try:
        md, html, items = write_reproduction(results_dir)
    except (FileNotFoundError, LookupError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(headline(items))
    for c in items:
        click.echo(f"  {c.number}. [{c.verdict}] {c.claim}")
    click.echo(f"reproduction: {md} and {html}")


from .accuracy import accuracy  # noqa: E402
from .report import report  # noqa: E402

main.add_command(report)
main.add_command(accuracy)


def run() -> None:
    try:
        main()
    except WindquadError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, str) and value.endswith(".fmu"):
        return Path(value).name  # the table stays narrow; runs.parquet has the path
    return str(value)


def _print_table(rows: list[dict], columns: list[str], limit: int = 25) -> None:
    shown = rows[:limit]
    widths = {c: max(len(c), *(len(_fmt(r.get(c, ""))) for r in shown)) if shown else len(c) for c in columns}
    click.echo("  ".join(c.ljust(widths[c]) for c in columns))
    for r in shown:
        click.echo("  ".join(_fmt(r.get(c, "")).ljust(widths[c]) for c in columns))
    if len(rows) > limit:
        click.echo(f"... {len(rows) - limit} more")


SUMMARY_METRICS = ("rms_pos_error", "max_pos_error_ss", "rms_west_error", "rms_heading_error", "max_heading_rate")


@main.command("run-campaign")
@click.argument("experiment", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--set", "sets", multiple=True, metavar="COMP.PARAM=VALUE",
              help="Override a value in every run (comp.fmu=PATH swaps an FMU); repeatable.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes (default: one per core).")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True)
@click.option("--scheduler", metavar="ADDRESS", help="Dask scheduler address (default: a LocalCluster).")
@click.option("--run-timeout", type=float, help="Seconds a run may take before its worker is killed.")
@click.option("--out-dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              show_default=True)
@click.option("--dry-run", is_flag=True, help="Print the table of runs and exit.")
@click.option("--fresh", is_flag=True, help="Delete earlier results of this campaign and start over.")
@click.option("--retry-failed", is_flag=True, help="Run again the runs that did not complete.")
@click.option("--no-report", is_flag=True, help="Do not write the report at the end.")
def run_campaign_cmd(experiment, sets, workers, executor, scheduler, run_timeout, out_dir, dry_run, fresh,
                     retry_failed, no_report) -> None:
    """Run the parameter campaign of EXPERIMENT; resumable (run it again to finish)."""
    import os

    from ..campaign.experiment import load_experiment
    from ..campaign.runner import CampaignOptions, run_campaign

    try:
        exp = load_experiment(experiment, parse_sets(sets))
    except SystemDescriptionError as exc:
        raise click.ClickException(str(exc)) from None
    rows = [{"index": r.index, "run_id": r.run_id, **r.values} for r in exp.runs]
    if dry_run:
        click.echo(f"{exp.name}: {len(exp.runs)} runs")
        _print_table(rows, ["index", "run_id", *exp.swept], limit=10_000)
        return
    options = CampaignOptions(out_dir=out_dir, workers=workers or os.cpu_count() or 1, executor=executor,
                              scheduler=scheduler, run_timeout=run_timeout, fresh=fresh, retry_failed=retry_failed)
    try:
        result = run_campaign(exp, options)
    except KeyboardInterrupt:
        click.echo("\ninterrupted: finished runs are kept; run the same command again to continue", err=True)
        sys.exit(130)
    except OSError as exc:  # the results folder, or a Dask scheduler that does not answer
        raise click.ClickException(f"{exc}; finished runs are kept") from None
    import pandas as pd

    runs = pd.read_parquet(result.directory / "runs.parquet")
    click.echo(f"\n{exp.name}: {result.total} runs, {result.ran} ran now, {result.skipped} already done; "
               + ", ".join(f"{n} {s}" for s, n in sorted(result.counts.items())))
    cols = ["run_id", "status", *exp.swept, *SUMMARY_METRICS]
    _print_table(runs.sort_values("index").to_dict("records"), [c for c in cols if c in runs.columns])
    failed = runs[runs.status != "completed"]
    for _, r in failed.head(10).iterrows():
        click.echo(f"  {r.run_id} {r.status}: {r.message}")
    if not no_report:
        from ..study.report import write_report

        md, html = write_report(result.directory)
        click.echo(f"report: {md} and {html}")
    click.echo(f"results: {result.directory}/runs.parquet, {result.directory}/timeseries/")


@main.command("check-interface")
@click.argument("fmu", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--role", type=click.Choice(["controller", "plant", "wind", "reference"]), default="controller",
              show_default=True, help="The component of the standard wiring the FMU would replace.")
def check_interface_cmd(fmu: Path, role: str) -> None:
    """List every incompatibility of FMU with ROLE in the standard wiring; exit 1 if any."""
    from ..master.interfaces import check_interface

    problems = check_interface(fmu, role)
    if not problems:
        click.echo(f"{fmu}: compatible with the {role} role")
        return
    click.echo(f"{fmu}: {len(problems)} incompatibilit{'y' if len(problems) == 1 else 'ies'} with the {role} role:")
    for p in problems:
        click.echo(f"  - {p}")
    sys.exit(1)
