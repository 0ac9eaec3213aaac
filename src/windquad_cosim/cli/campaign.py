"""`windquad run-campaign EXPERIMENT...`: every run of each experiment's design, resumable; one line
per campaign (`[3/14] robustness_wind: 156 runs, 61 s`) with the time so far and an estimate of
what is left, the run table under -v."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from .exitcodes import ExitCode, file_system_message
from .format import table
from .master_options import master_options, master_overrides
from .options import CONTROLLER_HELP, ByteSize, PositiveSeconds, check_controller_sets, controller_value, parse_sets
from .verbosity import NORMAL, QUIET, VERBOSE, level, say

SUMMARY_METRICS = ("rms_pos_error", "max_pos_error_ss", "rms_wind_estimate_error", "rms_heading_error",
                   "max_heading_rate")


@click.command("run-campaign")
@click.argument("experiments", nargs=-1, required=True, metavar="EXPERIMENT",
                type=click.Path(exists=True, dir_okay=False, path_type=Path))
@master_options
@click.option("--set", "sets", multiple=True, metavar="COMP.PARAM=VALUE", callback=parse_sets,
              help="Override a value in every run, e.g. controller.K_p_x=2 (comp.fmu=PATH swaps an FMU); repeatable.")
@click.option("--controller", metavar="X", callback=controller_value, help=CONTROLLER_HELP)
@click.option("-j", "--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes (default: one per core).")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local",
              help="Run on local worker processes or on a Dask cluster.")
@click.option("--scheduler", metavar="ADDRESS", help="Dask scheduler address, e.g. tcp://host:8786 "
              "(default: a LocalCluster).")
@click.option("--run-timeout", type=PositiveSeconds(),
              help="Seconds a run may take before its worker is killed: the run is `timeout` (default: none).")
@click.option("--run-memory", type=ByteSize(),
              help="Address space a worker process may use, e.g. 2G (RLIMIT_AS): a run beyond it is "
                   "`out_of_memory` (default: none).")
@click.option("-o", "--out-dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              help="Folder of the campaigns' results; each campaign's go to OUT_DIR/<campaign name>/.")
@click.option("--dry-run", is_flag=True, help="Print each run and whether it is done, to run or failed, and the "
              "stale runs the next run moves to stale/; run nothing.")
@click.option("--fresh", is_flag=True, help="Start over: move every earlier run of the campaign to stale/ "
              "(nothing is deleted) and run them all.")
@click.option("--retry-failed", is_flag=True, help="Run again the runs that did not complete.")
@click.option("--verify", is_flag=True, help="Check every finished run's series byte by byte (the sha256 its "
              "journal keeps) and run again those that changed (default: their Parquet footer only).")
@click.option("--no-report", is_flag=True, help="Do not write the report at the end.")
@click.option("--error-estimate", is_flag=True,
              help="Estimate every run's co-simulation error from a second pass at half the step "
                   "(master.error_estimate = \"richardson\"): cosim_err_* columns in runs.parquet; its stepping about "
                   "1.5 times the run's. It changes the runs' ids.")
def run_campaign_cmd(experiments: tuple[Path, ...], stop_time: float | None, step: float | None,
                     algorithm: str | None, extrapolation: str | None, sets: dict[str, Any], workers: int | None,
                     executor: str, scheduler: str | None, run_timeout: float | None, run_memory: int | None,
                     out_dir: Path, dry_run: bool, fresh: bool, retry_failed: bool, verify: bool, no_report: bool,
                     error_estimate: bool, controller=None) -> None:
    """Run the parameter campaign of each EXPERIMENT, one after another; resumable.

    EXPERIMENT is an experiment TOML file with a [design] section; several run in
    the order given, with the time so far and an estimate of what is left. Finished
    runs are kept: run the same command again (also after Ctrl-C or a crash) to
    finish. Writes OUT_DIR/<campaign>/runs.parquet, timeseries/ and the report (see
    `windquad report`); -v prints each campaign's run table. Exits 1 when none of a
    campaign's runs completed (each timed out, diverged, failed...); runs that did not
    complete among others are listed, and it exits 0."""
    import os

    from ..campaign.experiment import load_experiment
    from ..campaign.plan import plan_of

    if scheduler is not None and executor != "dask":
        raise click.BadParameter("only used with --executor dask", param_hint="--scheduler")
    check_controller_sets(controller, sets)
    loaded = []
    for path in experiments:
        overrides = master_overrides(path, sets, stop_time, step, algorithm, extrapolation)
        if error_estimate:
            overrides["master.error_estimate"] = "richardson"
        exp = load_experiment(path, overrides, controller)
        for line in exp.controller.lines() if exp.controller is not None else ():
            say(line)
        merged = exp.design_runs - len(exp.runs)
        if merged > 0:  # runs that became equal once a sweep was dropped are one run
            say(f"{exp.name}: {len(exp.runs)} runs ({exp.design_runs} in the design, {merged} identical to another "
                "and run once)")
        loaded.append((exp, plan_of(exp, out_dir, retry_failed, fresh)))
    _one_experiment_per_campaign([exp for exp, _ in loaded])
    if dry_run:
        for exp, plan in loaded:
            _dry_run(exp, plan)
        return
    options = dict(out_dir=out_dir, workers=workers or os.cpu_count() or 1, executor=executor, scheduler=scheduler,
                   run_timeout=run_timeout, run_memory=run_memory, fresh=fresh, retry_failed=retry_failed,
                   verify=verify)
    clock = _Clock(sum(plan.work_left for _, plan in loaded))
    nothing = []  # campaigns none of whose runs completed: the help's exit code 1, nothing to analyse
    for k, (exp, plan) in enumerate(loaded, 1):
        tag = f"[{k}/{len(loaded)}] " if len(loaded) > 1 else ""
        result = _run_one(exp, plan, options, no_report, tag, clock)
        if result.total and not result.counts.get("completed"):
            nothing.append(f"{exp.name}: none of the {result.total} runs completed "
                           f"({', '.join(f'{n} {s}' for s, n in sorted(result.counts.items()))})")
    if nothing:
        click.echo(f"Error: {'; '.join(nothing)}", err=True)
        raise click.exceptions.Exit(ExitCode.FAILED)


def _one_experiment_per_campaign(experiments: list) -> None:
    """Two experiments of one campaign name would share OUT_DIR/<name>/: the second would move the
    first's runs to stale/. The same runs twice (a file given twice) run once."""
    seen: dict[str, Any] = {}
    for exp in experiments:
        first = seen.setdefault(exp.name, exp)
        if first is not exp and {r.run_id for r in first.runs} != {r.run_id for r in exp.runs}:
            raise click.UsageError(f"{first.source} and {exp.source} are both campaign '{exp.name}' "
                                   "([campaign] name) with other runs: their results would share one folder, and the "
                                   "second would move the first's runs to stale/; give each its own name or "
                                   "run them one at a time")


class _Clock:
    """The time since the command started and an estimate of what is left, from the steps done so far."""

    def __init__(self, work: float):
        import time

        self.t0, self.work, self.done = time.monotonic(), work, 0.0

    def account(self, work: float) -> str:
        import time

        self.done += work
        elapsed = time.monotonic() - self.t0
        left = self.work - self.done
        if left <= 0 or self.done <= 0:
            return f"{_seconds(elapsed)} so far"
        return f"{_seconds(elapsed)} so far, about {_seconds(elapsed / self.done * left)} left"


def _seconds(t: float) -> str:
    return f"{t:.0f} s" if t < 90 else f"{int(t // 60)} min {t % 60:02.0f} s"


def _dry_run(exp, plan) -> None:
    """The runs and their state, and the stale runs; nothing is touched."""
    click.echo(f"{exp.name}: {len(exp.runs)} runs in {plan.directory}: {plan.summary()}")
    if level() > QUIET:
        rows = [{"index": r.index, "run_id": r.run_id, "state": plan.states[r.run_id], **r.values} for r in exp.runs]
        click.echo(table(rows, ["index", "run_id", "state", *exp.swept]))
    for run_id in plan.stale[:10]:
        click.echo(f"  stale {run_id}")
    if len(plan.stale) > 10:
        click.echo(f"  ... {len(plan.stale) - 10} more stale")


def _run_one(exp, plan, options: dict, no_report: bool, tag: str, clock: _Clock):
    """One campaign: its runs, its report unless --no-report, and its line."""
    import time

    from ..campaign.runner import CampaignOptions, run_campaign

    t0 = time.monotonic()
    try:  # a bar on a terminal (gone when done), else a line every 10 s of a long campaign
        result = run_campaign(exp, CampaignOptions(**options, progress=level() >= NORMAL))
    except KeyboardInterrupt:
        click.echo("\ninterrupted: finished runs are kept; run the same command again to continue", err=True)
        raise click.exceptions.Exit(ExitCode.INTERRUPTED) from None
    except OSError as exc:  # the results folder, or a Dask scheduler that does not answer: not a bug
        raise click.ClickException(f"{file_system_message(exc)}; finished runs are kept") from None
    report = None
    if not no_report:
        from ..study.updates import update_report

        if result.ran:  # drawn again, since it has new runs: up to a minute for a large campaign
            say(f"{tag}{exp.name}: drawing its report ...", err=True)

        _, html, drawn = update_report(result.directory)
        report = f"report {html}" + ("" if drawn else " (up to date)")
    failed = {s: n for s, n in sorted(result.counts.items()) if s != "completed"}
    if result.ran:
        said = f"{result.total} runs" + (f" ({result.ran} ran now, {result.skipped} done already)"
                                         if result.skipped else "")
        said += f", {time.monotonic() - t0:.0f} s"
    else:
        said = f"{result.total} done already"
    if failed:
        said += "; not completed: " + ", ".join(f"{n} {s}" for s, n in failed.items())
    say(f"{tag}{exp.name}: {said}; {clock.account(plan.work_left)}", at=QUIET)
    if report is not None:
        say(f"  {report}", at=VERBOSE)
    _summary(exp, result)
    return result


def _nan_reasons(rows: list[dict], metrics: list[str]) -> None:
    """Why a shown metric is nan in the completed runs shown (runs.parquet's notes), each reason once."""
    from ..study.report import nan_reason

    said: dict[str, list[str]] = {}
    for row in rows:
        for m in metrics:
            value = row.get(m)
            why = nan_reason(row.get("notes") or "", m) if row["status"] == "completed" and value != value else ""
            if why and m not in said.setdefault(why, []):
                said[why].append(m)
    for why, names in said.items():
        click.echo(f"  nan {', '.join(names)}: {why}")


def _summary(exp, result) -> None:
    """The run table with the main metrics (-v), the runs that did not complete (always), and where the
    results are (-v)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = result.directory / "runs.parquet"
    cols = ["run_id", "status", *exp.swept, *SUMMARY_METRICS]
    present = set(pq.read_schema(path).names)
    cols = [c for c in cols if c in present]
    # the columns shown, the rows shown: a 10,000-run table is neither read whole nor converted
    extra = ["notes"] if "notes" in present else []
    runs = pq.read_table(path, columns=list(dict.fromkeys([*cols, "index", "message", *extra])))
    runs = runs.take(pc.sort_indices(runs, [("index", "ascending")]))
    if level() >= VERBOSE:
        units = {c: _unit(pq.read_schema(path), c) for c in cols}
        click.echo(table(runs.slice(0, 25).to_pylist(), cols, total=runs.num_rows, units=units))
        _nan_reasons(runs.slice(0, 25).to_pylist(), [m for m in SUMMARY_METRICS if m in cols])
        click.echo("  (nan: not measured: the run did not complete, a variable the metric needs was not recorded, "
                   "or its window is empty, e.g. a run shorter than the transient; docs/metrics.md)")
    failed = runs.filter(pc.not_equal(runs["status"], "completed")).slice(0, 10).to_pylist()
    for r in failed:
        said = f"{r['status']}: {r['message']}" if r["message"] else r["status"]
        click.echo(f"  {r['run_id']} {said}")
    say(f"  results: {result.directory}/runs.parquet, {result.directory}/timeseries/", at=VERBOSE)


def _unit(schema, column: str) -> str:
    meta = schema.field(column).metadata or {}
    return meta.get(b"unit", b"-").decode()
