"""What one campaign run does, wherever it runs (a supervised worker process, a Dask
worker, `windquad rerun`): check its system (once per structure, holding its FMUs to the
sha256 the campaign checked), run it through `master.run`, measure its metrics and write
its series. The row it returns is the run's journal entry.

    RunTask         what a worker needs to run one run (picklable)
    execute_run     run one task; returns its journal row
    run_metrics     the metrics of a run's series under the experiment's [metrics]
    campaign_series a recording as its timeseries file holds it

Where the run runs, and what happens when its process dies, is the supervisor's
(supervisor.py) and the executors' (executors.py) business, not this module's."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from ..errors import ExitReason, SystemDescriptionError
from ..master.execution import PREFIX, RUN_ID_FIELD, read_provenance
from ..master.fmi import InstancePool, unpack
from ..master.system import CheckReport, check_report, parse_system
from .extra_metrics import extra_metrics
from .metric_record import metrics_spec
from .metrics import DEFAULT_TAU_MAX, MetricSettings, compute_metrics, estimate_metrics, metric_notes
from .results_io import SERIES_OPTIONS, file_sha256, series_footer, write_parquet_atomic


def _value(values: dict, name: str, default: float) -> float:
    """A parameter's value in a run, as its provenance records it (set, or the FMU's start)."""
    value = values.get(name)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else default


# Runs whose series are whole: the others get NaN metrics (their series is still written).
MEASURED = (ExitReason.COMPLETED.value, ExitReason.TERMINATED.value)


def run_metrics(series: pa.Table, metric_settings: dict) -> dict:
    """The metrics of a run's series under the experiment's [metrics]; what they leave open
    (t_change, tau_max) comes from the run's parameter values in the series' provenance."""
    settings = MetricSettings(**metric_settings)
    values = read_provenance(series.schema).get("values") or {}
    if settings.t_change is None:
        settings.t_change = _value(values, "wind.t_change", 20.0)
    basis = ""  # what saturation_fraction counts against when the controller has no tau_max of its own
    if settings.tau_max is None:
        # the controller's limit; else the plant's, which saturates the torque too (the actuator's limit)
        where, settings.tau_max = next(((k, v) for k in ("controller.tau_max", "plant.tau_max")
                                        if not math.isnan(v := _value(values, k, math.nan))),
                                       ("the default", DEFAULT_TAU_MAX))
        if where != "controller.tau_max":
            basis = (f"the controller has no tau_max: saturation_fraction counts against {where} = "
                     f"{settings.tau_max:g} N.m ([metrics] tau_max sets it)")
    metrics = compute_metrics(series, settings)
    notes = metric_notes(series, metrics, settings)
    if basis and not math.isnan(metrics.get("saturation_fraction", math.nan)):
        notes = "; ".join(n for n in (notes, basis) if n)
    return {**metrics, **extra_metrics(series, settings.extra), "notes": notes,
            "metric_settings": dict(metric_settings)}


@dataclass(frozen=True)
class RunTask:
    """What a worker needs to run one run (picklable: it travels to Dask workers)."""

    run_id: str
    index: int
    data: dict                     # the run's resolved system description
    source: str                    # where it came from, for messages
    timeseries: str                # the Parquet file its series goes to
    metrics: dict = field(default_factory=dict)  # the experiment's [metrics] settings
    overrides: dict = field(default_factory=dict)  # the command line's --set values (provenance only)
    check_key: str = ""  # the structure the campaign checked (Run.check_key); "": check this run in full
    fmu_sha256: dict = field(default_factory=dict)  # component -> the sha256 of the FMU the campaign checked
    provenance: dict = field(default_factory=dict)  # more entries for the series' metadata (--controller, sources)
    series: bool = True  # False: a metrics-only run, measured in memory, no series file written


_RUN_ID_META = {k.encode(): str(v).encode() for k, v in RUN_ID_FIELD.items()}  # the run_id column's field metadata


def campaign_series(table: pa.Table, task: RunTask) -> pa.Table:
    """A run's recording as its timeseries file holds it: a `run_id` column first,
    the recording's units and provenance kept (master/execution/provenance.py), and the run
    id, index and the command line's overrides added to the schema metadata."""
    meta = {**{k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()},
            PREFIX + "run_id": task.run_id, PREFIX + "index": str(task.index),
            PREFIX + "overrides": json.dumps(task.overrides, sort_keys=True, default=str),
            **{PREFIX + k: json.dumps(v, sort_keys=True, default=str) for k, v in task.provenance.items()}}
    run_id = pa.field("run_id", pa.string(), metadata=_RUN_ID_META)
    table = table.replace_schema_metadata(meta)
    return table.add_column(0, run_id, pa.repeat(pa.scalar(task.run_id, pa.string()), table.num_rows))


_REPORTS: dict[str, CheckReport] = {}  # check_key -> the interface check of its first run in this process
MAX_REPORTS = 256


def _same_files(spec, report: CheckReport) -> bool:
    """Each component's FMU file is still the one the report checked (unpack's cache is by path,
    size and mtime): an error estimate's or adaptive run's own Simulation loads the file again,
    and a rebuilt one must meet the sha256 check, not fly under the old FMU's run id."""
    return all(report.fmus.get(n) is unpack(c.fmu) for n, c in spec.components.items())


def checked_report(spec, task: RunTask) -> CheckReport:
    """The interface check of a task's system: made in full for the first run of a
    structure, reused for the others (the campaign checked the values they differ
    in). The FMUs must be the ones the campaign checked and named in the run id."""
    report = _REPORTS.get(task.check_key) if task.check_key else None
    if report is not None and _same_files(spec, report):
        return report
    report = check_report(spec)
    problems = list(report.problems)
    for name, expected in task.fmu_sha256.items():
        fmu = report.fmus.get(name)
        if fmu is not None and fmu.sha256 != expected:
            problems.append(f"component '{name}': its FMU {fmu.path} changed after the campaign checked it "
                            f"(sha256 {expected[:12]}... expected, {fmu.sha256[:12]}... found); "
                            "run the campaign again to run it with the new FMU")
    if problems:
        raise SystemDescriptionError(problems, spec.source)
    if task.check_key:
        if len(_REPORTS) >= MAX_REPORTS:
            _REPORTS.clear()
        _REPORTS[task.check_key] = report
    return report


def execute_run(task: RunTask, pool: InstancePool | None = None) -> dict:
    """Run one campaign run (master.run) and write its series; returns the row for the journal."""
    from ..master import run

    t0 = time.perf_counter()
    out: dict[str, Any] = {"run_id": task.run_id, "status": ExitReason.COMPLETED.value, "message": ""}
    try:
        spec = parse_system(task.data, task.source)
        report = checked_report(spec, task)  # of the whole system, as the campaign checked it
        if not task.series:  # metrics-only: in memory only the columns its metrics read
            spec = metrics_spec(spec, task.metrics)
        outcome = run(spec, pool=pool, report=report)
    except SystemDescriptionError as exc:
        out.update(status=ExitReason.INVALID.value, message=str(exc), wall_time_s=time.perf_counter() - t0)
        return out
    out["status"], out["message"] = outcome.status.value, outcome.message
    out.update(outcome.timings)
    out["loop"] = outcome.loop  # "native" or "python": which stepping loop ran, and why the Python one
    if outcome.loop_reason:
        out["loop_reason"] = outcome.loop_reason
    out["reused"] = outcome.reused
    if outcome.adaptive is not None:
        out.update(adaptive_steps=len(outcome.adaptive.steps), adaptive_rejected=outcome.adaptive.rejected,
                   adaptive_at_minimum=outcome.adaptive.at_minimum)
        floor = [w for w in outcome.warnings if w.startswith("adaptive step:")]
        if floor:  # recorded with the run, not only on a console nobody watches
            out["message"] = "; ".join([m for m in (out["message"], *floor) if m])
    if outcome.coupling is not None:  # master.coupling = iterative on a loop (master/execution/coupling.py)
        out.update(outcome.coupling.columns())
        if outcome.coupling.slow and out["status"] in MEASURED:
            out["message"] = (out["message"] + "; " if out["message"] else "") + outcome.coupling.slow
    if outcome.estimate is not None:
        out.update(estimate_metrics(outcome.estimate.errors))
    elif outcome.estimate_note and out["status"] in MEASURED:
        out["message"] = (out["message"] + "; " if out["message"] else "") + f"error estimate: {outcome.estimate_note}"
    table = outcome.table
    if table is not None and table.num_rows:
        t2 = time.perf_counter()
        if out["status"] in MEASURED:  # a diverged or failed run's numbers would look plausible
            out.update(run_metrics(table, task.metrics))
        if task.series:
            write_parquet_atomic(campaign_series(table, task), Path(task.timeseries), **SERIES_OPTIONS)
            out["series_footer"] = series_footer(task.timeseries)  # what a resume finds again, or reruns
            out["series_sha256"] = file_sha256(task.timeseries)  # what a command that serves it checks
        out["write_s"] = time.perf_counter() - t2
        out["series"] = task.series  # True: the journal entry promises a readable series file
        out["recorded_columns"] = table.num_columns  # time and step included (metrics-only: metric_record.py)
    out["wall_time_s"] = time.perf_counter() - t0
    return out
