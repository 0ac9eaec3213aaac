"""`windquad simulate EXPERIMENT`: one run of an experiment and a short summary."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import click

from .exitcodes import ExitCode
from .format import number
from .master_options import master_options, master_overrides
from .options import CONTROLLER_HELP, PositiveSeconds, check_controller_sets, controller_value, parse_sets, table_output
from .verbosity import say

SET_HELP = ("Override a parameter, e.g. controller.K_p_x=2 (values are read as TOML: 1.5, true, \"x\", [1, 2]), "
            "record.interval=0.1, or swap an FMU with COMP.fmu=PATH or COMP.fmu=@fmus/MODEL; repeatable.")


@click.command()
@click.argument("experiment", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@master_options
@click.option("--set", "sets", multiple=True, metavar="COMP.PARAM=VALUE", callback=parse_sets, help=SET_HELP)
@click.option("--point", type=click.IntRange(min=0), default=None,
              help="Run this design point of an experiment with a [design] (its index in "
                   "`windquad run-campaign EXPERIMENT --dry-run`); required when the design has several "
                   "(default: the one run).")
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path), callback=table_output,
              help="Write the recorded series to this file, in the format of its extension: .parquet, .csv or "
                   ".feather/.arrow (Arrow IPC), with every column's unit and the run's provenance (system, "
                   "values, FMUs and sha256, master settings, versions) as metadata (a CSV's in FILE.json).")
@click.option("--controller", metavar="X", callback=controller_value, help=CONTROLLER_HELP)
@click.option("--error-estimate", is_flag=True,
              help="Estimate the co-simulation error: simulate again at half the step (master.step_parameters "
                   "halved too) and print the Richardson estimate (master.error_estimate = \"richardson\"; "
                   "its stepping about twice the run's).")
@click.option("--timeout", type=PositiveSeconds(),
              help="Seconds the simulation may take: past it, it is stopped and the command exits 1 "
                   "(default: none).")
def simulate(experiment: Path, stop_time: float | None, step: float | None, algorithm: str | None,
             extrapolation: str | None, sets: dict[str, Any], point: int | None, out: Path | None,
             error_estimate: bool, timeout: float | None, controller=None) -> None:
    """Run one simulation of EXPERIMENT and print a summary.

    EXPERIMENT is an experiment TOML file (experiments/*.toml); one with a [design]
    runs the design point given by --point. Exits 1 if the run did not complete
    (diverged, an FMU error, ...)."""
    from ..campaign.formats import write_table
    from ..campaign.metrics import compute_metrics
    from ..master.execution import PREFIX

    check_controller_sets(controller, sets)
    overrides = master_overrides(experiment, sets, stop_time, step, algorithm, extrapolation)
    if error_estimate:
        overrides["master.error_estimate"] = "richardson"
    spec, exp = design_point(experiment, overrides, point, controller, with_experiment=True)
    if exp.controller is not None:
        for line in exp.controller.lines():
            click.echo(line, err=True)
    from ..master.fmi import ProcessCrashed, run_located

    t0 = time.perf_counter()
    try:  # in a child process: an FMU that crashes is reported, with its component, not fatal
        table, reason, message, estimate = run_located(_run, spec, timeout=timeout)
    except ProcessCrashed as exc:
        raise click.ClickException(f"{spec.source}: {exc}") from None
    except KeyboardInterrupt:
        click.echo("\ninterrupted: nothing was written", err=True)
        raise click.exceptions.Exit(ExitCode.INTERRUPTED) from None
    wall = time.perf_counter() - t0
    if out:  # the recording's provenance, plus what this command line changed
        meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
        meta[PREFIX + "overrides"] = json.dumps(overrides, sort_keys=True, default=str)
        meta[PREFIX + "experiment"] = str(experiment.resolve())
        if point is not None:
            meta[PREFIX + "point"] = str(point)
        if exp.controller is not None:
            meta[PREFIX + "controller"] = json.dumps(exp.controller.record(), sort_keys=True, default=str)
        if exp.sources:
            meta[PREFIX + "sources"] = json.dumps(exp.sources, sort_keys=True, default=str)
        from ..campaign.results_io import tidy_tmp

        with tidy_tmp(out):  # the user's folder gets the file, no hidden .tmp beside it
            write_table(table.replace_schema_metadata(meta), out)
    m = compute_metrics(table) if reason.ok else {"final_pos_error": math.nan}
    said = f"{reason.value}: {message}" if message else reason.value  # the status once, then why
    click.echo(f"{spec.name}: {said}")
    # with nothing recorded there is no row to read the end from: a completed run reached the stop time
    span = table['time'][-1].as_py() - spec.master.start_time if table.num_rows else \
        (spec.master.stop_time - spec.master.start_time if reason.ok else 0.0)
    say(f"  simulated {span:g} s in {wall:.3f} s wall "
               f"({spec.master.algorithm}, step {spec.master.step:g} s)")
    if not math.isnan(m["final_pos_error"]):
        say(f"  tracking error: final {number(m['final_pos_error'])} m, RMS {number(m['rms_pos_error'])} m, "
                   f"max {number(m['max_pos_error'])} m")
    if estimate:
        say(f"  estimated co-simulation error (Richardson, p = {spec.master.error_order:g}): position "
                   f"max {number(estimate['cosim_err_pos_max'])} m, RMS {number(estimate['cosim_err_pos_rms'])} m; "
                   f"heading max {number(estimate['cosim_err_psi_max'])} rad; "
                   f"its stepping x{estimate['cost_ratio']:.2f} the plain run's")
    if out:
        say(f"  series: {out} ({table.num_rows} rows x {table.num_columns} columns)")
    else:
        say(f"  series: not written ({table.num_rows} rows x {table.num_columns} columns; -o FILE writes them: "
            ".parquet, .csv, .feather)")
    if not reason.ok:
        raise click.exceptions.Exit(ExitCode.FAILED)


def default_settings(spec) -> list[str]:
    """The master settings that decide the run but that nothing set (e.g. an SSP without a
    DefaultExperiment stopTime): the defaults are used, and said; and a system that records nothing."""
    given = spec.raw.get("master") or {}
    notes = [f"master.{key} is not set in {spec.source}: the default {getattr(spec.master, key):g} s is used "
             f"(--set master.{key}=... sets it)" for key in ("stop_time", "step") if key not in given]
    if not spec.record:
        notes.append(f"{spec.source} records nothing: it names no record.variables "
                     "([record] variables = [\"comp.variable\", ...] names what to record)")
    return notes


def design_point(experiment: Path, overrides: dict[str, Any], point: int | None, controller=None,
                 with_experiment: bool = False):
    """The system of the run to simulate: the experiment itself, or one point of its design
    (with with_experiment: (spec, experiment))."""
    from ..campaign.experiment import load_experiment

    exp = load_experiment(experiment, overrides, controller)
    spec = _point_of(exp, experiment, point)
    return (spec, exp) if with_experiment else spec


def _point_of(exp, experiment: Path, point: int | None):
    if "design" not in exp.data:
        if point not in (None, 0):
            raise click.BadParameter(f"{experiment} has no [design]: there is no point {point}",
                                     param_hint="--point")
        return exp.runs[0].spec
    if point is None:
        if len(exp.runs) == 1:
            return exp.runs[0].spec
        raise click.UsageError(f"{experiment} has a [design] of {len(exp.runs)} runs: choose one with --point N "
                               f"(0 to {len(exp.runs) - 1}; `windquad run-campaign {experiment} --dry-run` lists "
                               "them), or run them all with run-campaign")
    if point >= len(exp.runs):
        merged = exp.design_runs - len(exp.runs)
        why = (f"; {exp.design_runs} in the design, {merged} identical to another"
               + (f" once {', '.join(exp.controller.dropped)} was dropped for --controller"
                  if exp.controller is not None and exp.controller.dropped else "")) if merged > 0 else ""
        raise click.BadParameter(f"{experiment} has {len(exp.runs)} design points (0 to {len(exp.runs) - 1}{why})",
                                 param_hint="--point")
    return exp.runs[point].spec


def _run(spec):
    """The recorded table, why the run ended, and the error estimate's summary (or None); long runs get a
    progress bar."""
    from ..master import RunSettings, run

    for n in default_settings(spec):  # (an adaptive run too: it runs to the same default stop time)
        click.echo(f"note: {n}", err=True)
    bar = None
    m = spec.master
    steps = round((m.stop_time - m.start_time) / m.step) if m.step > 0 else 0
    if steps >= 200_000 and m.step_control == "fixed":  # a bar on a terminal, a line every 10 % in a log
        from ..campaign.progress import Progress
        bar = Progress(total=steps, desc=spec.name, unit="step")

    def progress(done: int, total: int) -> None:
        bar.update(done - bar.n)
    try:
        outcome = run(spec, RunSettings(progress=progress if bar else None))
    finally:
        if bar is not None:
            bar.close()
    for w in outcome.warnings:
        click.echo(f"warning: {w}", err=True)
    if outcome.error is not None:  # an FMU error is the command's error (an Error: line), as the FMU said it
        raise outcome.error
    for n in outcome.notes:  # an optional connection dropped: said, never silent
        click.echo(f"note: {n}", err=True)
    if outcome.adaptive is not None:
        hs = [h for _, h in outcome.adaptive.steps]
        click.echo(f"adaptive step: {len(hs)} steps accepted, {outcome.adaptive.rejected} rejected, "
                   f"{min(hs, default=0):g} to {max(hs, default=0):g} s (tolerance {m.tolerance:g} on "
                   f"{', '.join(m.error_variables)})", err=True)
    if outcome.estimate_note:
        click.echo(f"warning: error estimate: {outcome.estimate_note}", err=True)
    summary = None
    if outcome.estimate is not None:
        from ..campaign.metrics import estimate_metrics

        summary = estimate_metrics(outcome.estimate.errors)
        plain, fine = outcome.timings.get("step_s", 0.0), outcome.timings.get("estimate_s", math.nan)
        summary["cost_ratio"] = fine / plain if plain > 0 else math.nan
    table = outcome.table if outcome.table is not None else _empty_table()
    return table, outcome.status, outcome.message, summary


def _empty_table():
    import pyarrow as pa

    return pa.table({"time": pa.array([], pa.float64()), "step": pa.array([], pa.int64())})
