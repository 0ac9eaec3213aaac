"""Running campaign runs in worker processes that a crash or a hang cannot
take down with the campaign.

A Supervisor owns one child process. The child keeps extracted FMUs and an
InstancePool, so consecutive runs reset instances instead of loading them.
If the child dies (a segfault in an FMU) the run is `crashed`; if it exceeds
the run timeout it is killed and the run is `timeout`; either way the next
run gets a fresh child. The same Supervisor serves the local executor (one per
thread) and Dask workers (one per worker thread).

A child dies with its parent: Linux's PR_SET_PDEATHSIG, and a check of the
parent's pid between runs for the rest. A run's memory can be bounded
(RLIMIT_AS in the child): a run that exceeds it is `out_of_memory`."""

from __future__ import annotations

import ctypes
import gc
import json
import multiprocessing as mp
import os
import resource
import shutil
import signal
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from ..errors import ExitReason, SystemDescriptionError, WorkerStartError
from ..master.execution import PREFIX, RUN_ID_FIELD, read_provenance
from ..master.fmi import InstancePool, unpack
from ..master.system import CheckReport, check_report, parse_system
from ..scratch import make_scratch
from .extra_metrics import extra_metrics
from .metric_record import metrics_spec
from .metrics import MetricSettings, compute_metrics, estimate_metrics, metric_notes
from .records import RunRecord, StartFailure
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
    if settings.tau_max is None:
        settings.tau_max = _value(values, "controller.tau_max", 50.0)
    metrics = compute_metrics(series, settings)
    return {**metrics, **extra_metrics(series, settings.extra), "notes": metric_notes(series, metrics, settings),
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


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent(parent: int) -> None:
    """The kernel kills this process when its parent dies (Linux); elsewhere the
    parent check between runs is the only guard."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _limit_memory(limit_bytes: int | None) -> None:
    if limit_bytes:
        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))


def _child_main(conn, scratch: str, parent: int, memory_limit: int | None = None) -> None:
    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the campaign's to handle
    tempfile.tempdir = scratch  # extracted FMUs go where the supervisor removes them, crash or not
    pool = InstancePool()
    started = _vm_size(os.getpid())
    if memory_limit and started and memory_limit < started + WORKER_HEADROOM:
        conn.send(("too small", started))  # every run would fail to load its FMUs, blaming them
        return
    _limit_memory(memory_limit)  # after the imports: they are the worker's, not the run's
    gc.freeze()  # the imported modules' objects are never garbage: the collector stops walking them
    conn.send("ready")  # the imports are done: a run's timeout starts with the run
    try:
        while True:
            try:
                while not conn.poll(1.0):
                    if os.getppid() != parent:
                        return  # orphaned: the campaign is gone
                task = conn.recv()
            except (EOFError, OSError):
                break  # the campaign is gone
            try:
                result = execute_run(task, pool)
            except MemoryError:
                result = {"run_id": task.run_id, "status": ExitReason.OUT_OF_MEMORY.value,
                          "message": f"run exceeded the memory limit of {_mib(memory_limit)} (--run-memory)"}
            except Exception as exc:  # a bug, not an FMU failure: report it as the run's error
                result = {"run_id": task.run_id, "status": ExitReason.ERROR.value,
                          "message": f"{type(exc).__name__}: {exc}"}
            try:
                conn.send(result)
            except (OSError, ValueError):  # the pipe is gone (an FMU closed the process's descriptors):
                os._exit(PIPE_LOST)        # no console traceback; the supervisor records the run crashed
    finally:
        pool.close()


def _mib(n: int | None) -> str:
    return f"{(n or 0) / (1 << 20):.0f} MiB"


def _vm_size(pid: int) -> int:
    """The process's virtual memory size in bytes (what RLIMIT_AS bounds); 0 if unknown."""
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[0]) * resource.getpagesize()
    except (OSError, ValueError, IndexError):
        return 0


STARTUP_TIMEOUT = 120.0  # s
WORKER_HEADROOM = 256 << 20  # address space a run needs beyond the started worker to load its FMUs
START_ATTEMPTS = 2
START_HINT = ("A script that runs a campaign must do so under `if __name__ == \"__main__\":`: the workers are "
              "spawned Python processes, and each imports the script's main module")


PIPE_LOST = 75  # a worker's exit code when its pipe to the campaign was closed under it


def _exit_text(code: int | None) -> str:
    if code == PIPE_LOST:
        return "its pipe to the campaign was closed under it: an FMU closed the process's file descriptors?"
    return f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"


class MemoryLimitTooSmall(RuntimeError):
    """--run-memory leaves a worker no room to load a run's FMUs."""


class Supervisor:
    """One child process that runs tasks; see the module docstring."""

    def __init__(self, context: str = "spawn", memory_limit: int | None = None):
        self._ctx = mp.get_context(context)
        self._proc = None
        self._conn = None
        self.memory_limit = memory_limit  # bytes of address space per child; None: unbounded
        self.started = 0  # children started (1 + restarts)
        self._stopping = threading.Lock()  # the campaign's thread and the run's may stop it at once

    def _start(self) -> None:
        parent, child = self._ctx.Pipe()
        self._scratch = make_scratch("worker")  # owned by this process, which removes it
        self._conn = parent
        self._proc = self._ctx.Process(target=_child_main, args=(child, self._scratch, os.getpid(),
                                                                 self.memory_limit), daemon=True)
        try:
            self._proc.start()
        except BaseException:
            self._proc = None  # never started: nothing to join
            raise
        finally:
            child.close()
        self.started += 1
        # starting Python and importing numpy, pyarrow and fmpy is not the run's time
        try:
            answer = parent.recv() if parent.poll(STARTUP_TIMEOUT) else None
        except (EOFError, OSError):
            self._proc.join(5.0)
            raise RuntimeError(f"it ended ({_exit_text(self._proc.exitcode)}) before it was ready; its error "
                               "output above says why") from None
        if isinstance(answer, tuple) and answer[0] == "too small":
            raise MemoryLimitTooSmall(f"the memory limit of {_mib(self.memory_limit)} (--run-memory) is below what "
                                      f"a worker needs: {_mib(answer[1])} once started, plus "
                                      f"{_mib(WORKER_HEADROOM)} to load FMUs; give at least "
                                      f"{_mib(answer[1] + WORKER_HEADROOM)}")
        if answer != "ready":
            raise RuntimeError(f"a worker process did not start within {STARTUP_TIMEOUT} s")

    def start(self) -> None:
        """Start the child now (run() starts it when needed)."""
        if self._proc is None or not self._proc.is_alive():
            self._start()

    def _dead(self, status: ExitReason, message: str, task: RunTask) -> RunRecord:
        self.stop()
        return RunRecord.ended(task.run_id, status, message)

    def run(self, task: RunTask, timeout: float | None = None) -> RunRecord:
        if self._proc is None or not self._proc.is_alive():
            for attempt in range(START_ATTEMPTS):
                try:
                    self._start()
                    break
                except MemoryLimitTooSmall as exc:
                    return self._dead(ExitReason.OUT_OF_MEMORY, str(exc), task)
                except (RuntimeError, EOFError, OSError) as exc:
                    self.stop()
                    if attempt == START_ATTEMPTS - 1:  # not the run's failure: none is recorded
                        raise WorkerStartError(f"a worker process could not start, {START_ATTEMPTS} times: "
                                               f"{exc}. {START_HINT}") from None
        t0 = time.monotonic()
        self._conn.send(task)
        poll = 0.02 if self.memory_limit else 0.2  # a leak is watched closely
        peak = 0
        while True:
            left = None if timeout is None else timeout - (time.monotonic() - t0)
            wait = poll if left is None else max(0.0, min(poll, left))
            if self.memory_limit:
                peak = max(peak, _vm_size(self._proc.pid))
            ready = False
            try:
                ready = self._conn.poll(wait)
                if ready:
                    result = self._conn.recv()
                    result.setdefault("wall_time_s", time.monotonic() - t0)
                    return RunRecord.from_row(result)
            except (EOFError, OSError):
                pass
            if ready or not self._proc.is_alive():
                self._proc.join(1.0)
                code = self._proc.exitcode
                how = _exit_text(code)
                if self.memory_limit and peak >= 0.8 * self.memory_limit:
                    return self._dead(ExitReason.OUT_OF_MEMORY, f"worker process died ({how}) at "
                                      f"{_mib(peak)} of address space, against the memory limit of "
                                      f"{_mib(self.memory_limit)} (--run-memory)", task)
                return self._dead(ExitReason.CRASHED, f"worker process died ({how}) during the run; "
                                  "a fresh worker takes the next run", task)
            if left is not None and left <= 0:
                return self._dead(ExitReason.TIMEOUT, f"run exceeded the run timeout of {timeout:g} s; "
                                  "its worker was killed", task)

    def stop(self) -> None:
        with self._stopping:
            proc, conn = self._proc, self._conn
            if proc is not None and proc.pid is not None:  # (pid None: made, not yet started)
                if proc.is_alive():
                    proc.kill()
                proc.join(2.0)
            if conn is not None:
                conn.close()
                shutil.rmtree(self._scratch, ignore_errors=True)
            self._proc = self._conn = None


_local = threading.local()
_all: list[Supervisor] = []
_all_lock = threading.Lock()


def thread_supervisor(memory_limit: int | None = None) -> Supervisor:
    """The calling thread's Supervisor (made on first use)."""
    sup = getattr(_local, "supervisor", None)
    if sup is not None and sup.memory_limit != memory_limit:
        sup.stop()
        sup = None
    if sup is None:
        sup = _local.supervisor = Supervisor(memory_limit=memory_limit)
        with _all_lock:
            _all.append(sup)
    return sup


def stop_thread_supervisor() -> None:
    """Stop the calling thread's Supervisor, if it has one (a thread that ends does this)."""
    sup = getattr(_local, "supervisor", None)
    if sup is not None:
        sup.stop()
        _local.supervisor = None
        with _all_lock:
            if sup in _all:
                _all.remove(sup)


def stop_all() -> None:
    with _all_lock:
        for sup in _all:
            sup.stop()
        _all.clear()


def supervised_run(task: RunTask, timeout: float | None, memory_limit: int | None = None) -> RunRecord:
    """What an executor calls: run the task in this thread's supervised child.
    In a daemonic process (which may not start children) run in-process."""
    if mp.current_process().daemon:
        pool = getattr(_local, "pool", None) or InstancePool()
        _local.pool = pool
        return RunRecord.from_row(execute_run(task, pool))
    return thread_supervisor(memory_limit).run(task, timeout)


def supervised_batch(tasks: list[RunTask], timeout: float | None,
                     memory_limit: int | None = None) -> list[RunRecord | StartFailure]:
    """A batch of runs (one Dask task), one after the other in this thread's supervised child.
    If its worker cannot be started (again), the batch ends with the runs done so far, which
    are kept, and a StartFailure: the campaign stops with it (runner._dask_results)."""
    out: list[RunRecord | StartFailure] = []
    for task in tasks:
        try:
            out.append(supervised_run(task, timeout, memory_limit))
        except WorkerStartError as exc:
            out.append(StartFailure(str(exc)))
            break
    return out
