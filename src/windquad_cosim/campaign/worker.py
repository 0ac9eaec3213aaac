"""Running campaign runs in worker processes that a crash or a hang cannot
take down with the campaign.

A Supervisor owns one child process. The child keeps extracted FMUs and an
InstancePool, so consecutive runs reset instances instead of loading them.
If the child dies (a segfault in an FMU) the run is `crashed`; if it exceeds
the run timeout it is killed and the run is `timeout`; either way the next
run gets a fresh child. The same Supervisor serves the local executor (one per
thread) and Dask workers (one per worker thread)."""

from __future__ import annotations

import multiprocessing as mp
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import pyarrow as pa

from ..errors import ExitReason, FmuError, SystemDescriptionError
from ..master.component import InstancePool, unpack
from ..master.system import parse_system
from .metrics import MetricSettings, compute_metrics
from .results_io import write_parquet_atomic


def _value(spec, component: str, name: str, default: float) -> float:
    """A parameter's value in a run: set in the spec, else the FMU's start."""
    comp = spec.components.get(component)
    if comp is None:
        return default
    if name in comp.parameters:
        return float(comp.parameters[name])
    var = unpack(comp.fmu).variables.get(name)
    return float(var.start) if var is not None and var.start is not None else default


def run_metrics(spec, series, metric_settings: dict) -> dict:
    """The metrics of a run's series under the experiment's [metrics]; what they
    leave open (t_change, tau_max) comes from the run's parameters."""
    settings = MetricSettings(**metric_settings)
    if settings.t_change is None:
        settings.t_change = _value(spec, "wind", "t_change", 20.0)
    if settings.tau_max is None:
        settings.tau_max = _value(spec, "controller", "tau_max", 50.0)
    return {**compute_metrics(series, settings), "metric_settings": dict(metric_settings)}


def execute_run(task: dict, pool: InstancePool | None = None) -> dict:
    """Run one campaign run and write its series; returns the row for the journal."""
    from ..master.execution import Simulation

    t0 = time.perf_counter()
    out: dict[str, Any] = {"run_id": task["run_id"], "status": ExitReason.COMPLETED.value, "message": ""}
    table = None
    try:
        spec = parse_system(task["data"], task["source"])
        sim = Simulation(spec, pool=pool)
    except SystemDescriptionError as exc:
        out.update(status=ExitReason.INVALID.value, message=str(exc), wall_time_s=time.perf_counter() - t0)
        return out
    try:
        sim.initialize()
        t1 = time.perf_counter()
        while sim.step():
            pass
        out["step_s"] = time.perf_counter() - t1
        out["status"], out["message"] = sim.exit_reason.value, sim.exit_message
    except FmuError as exc:
        out.update(status=ExitReason.ERROR.value, message=str(exc))
    finally:
        out.update(sim.timings)
        out["reused"] = bool(sim.components) and all(c.resets > 0 for c in sim.components.values())
        if sim.recorder is not None and sim.recorder.started:
            table = sim.table()
        sim.close()
    if table is not None and table.num_rows:
        t2 = time.perf_counter()
        out.update(run_metrics(spec, table.to_pandas(), task.get("metrics", {})))
        table = table.add_column(0, "run_id", pa.array([task["run_id"]] * table.num_rows, pa.string()))
        write_parquet_atomic(table.replace_schema_metadata(None), Path(task["timeseries"]))
        out["write_s"] = time.perf_counter() - t2
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def _child_main(conn, scratch: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the campaign's to handle
    tempfile.tempdir = scratch  # extracted FMUs go where the supervisor removes them, crash or not
    pool = InstancePool()
    conn.send("ready")  # the imports are done: a run's timeout starts with the run
    try:
        while True:
            try:
                task = conn.recv()
            except (EOFError, OSError):
                break  # the campaign is gone
            try:
                result = execute_run(task, pool)
            except Exception as exc:  # a bug, not an FMU failure: report it as the run's error
                result = {"run_id": task.get("run_id"), "status": ExitReason.ERROR.value,
                          "message": f"{type(exc).__name__}: {exc}"}
            conn.send(result)
    finally:
        pool.close()


STARTUP_TIMEOUT = 120.0  # s


class Supervisor:
    """One child process that runs tasks; see the module docstring."""

    def __init__(self, context: str = "spawn"):
        self._ctx = mp.get_context(context)
        self._proc = None
        self._conn = None
        self.started = 0  # children started (1 + restarts)

    def _start(self) -> None:
        parent, child = self._ctx.Pipe()
        self._scratch = tempfile.mkdtemp(prefix="windquad-worker-")
        self._proc = self._ctx.Process(target=_child_main, args=(child, self._scratch), daemon=True)
        self._proc.start()
        child.close()
        self._conn = parent
        self.started += 1
        # starting Python and importing numpy, pyarrow and fmpy is not the run's time
        if not (parent.poll(STARTUP_TIMEOUT) and parent.recv() == "ready"):
            raise RuntimeError(f"a worker process did not start within {STARTUP_TIMEOUT} s")

    def _dead(self, status: ExitReason, message: str, task: dict) -> dict:
        self.stop()
        return {"run_id": task["run_id"], "status": status.value, "message": message}

    def run(self, task: dict, timeout: float | None = None) -> dict:
        if self._proc is None or not self._proc.is_alive():
            try:
                self._start()
            except (RuntimeError, EOFError, OSError) as exc:
                return self._dead(ExitReason.CRASHED, f"the worker process could not start: {exc}", task)
        t0 = time.monotonic()
        self._conn.send(task)
        while True:
            left = None if timeout is None else timeout - (time.monotonic() - t0)
            wait = 0.2 if left is None else max(0.0, min(0.2, left))
            ready = False
            try:
                ready = self._conn.poll(wait)
                if ready:
                    result = self._conn.recv()
                    result.setdefault("wall_time_s", time.monotonic() - t0)
                    return result
            except (EOFError, OSError):
                pass
            if ready or not self._proc.is_alive():
                self._proc.join(1.0)
                code = self._proc.exitcode
                how = (f"signal {signal.Signals(-code).name}" if code is not None and code < 0
                       else f"exit code {code}")
                return self._dead(ExitReason.CRASHED, f"worker process died ({how}) during the run; "
                                  "a fresh worker takes the next run", task)
            if left is not None and left <= 0:
                return self._dead(ExitReason.TIMEOUT, f"run exceeded the run timeout of {timeout:g} s; "
                                  "its worker was killed", task)

    def stop(self) -> None:
        if self._proc is not None:
            if self._proc.is_alive():
                self._proc.kill()
            self._proc.join(2.0)
            self._conn.close()
            shutil.rmtree(self._scratch, ignore_errors=True)
        self._proc = self._conn = None


_local = threading.local()
_all: list[Supervisor] = []
_all_lock = threading.Lock()


def thread_supervisor() -> Supervisor:
    """The calling thread's Supervisor (made on first use)."""
    sup = getattr(_local, "supervisor", None)
    if sup is None:
        sup = _local.supervisor = Supervisor()
        with _all_lock:
            _all.append(sup)
    return sup


def stop_all() -> None:
    with _all_lock:
        for sup in _all:
            sup.stop()
        _all.clear()


def supervised_run(task: dict, timeout: float | None) -> dict:
    """What an executor calls: run the task in this thread's supervised child.
    In a daemonic process (which may not start children) run in-process."""
    if mp.current_process().daemon:
        pool = getattr(_local, "pool", None) or InstancePool()
        _local.pool = pool
        return execute_run(task, pool)
    return thread_supervisor().run(task, timeout)
