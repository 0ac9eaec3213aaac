"""A Supervisor per thread: the threads of the local executor and of a Dask worker each
run their tasks in their own supervised child (supervisor.py), made on the thread's first
task and kept for the next. `supervised_run` is what an executor (or `windquad rerun`)
calls to run one task; the registry lets a campaign stop every child it started."""

from __future__ import annotations

import multiprocessing as mp
import threading

from ..master.fmi import InstancePool
from .records import RunRecord
from .run_task import RunTask, execute_run
from .supervisor import Supervisor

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
