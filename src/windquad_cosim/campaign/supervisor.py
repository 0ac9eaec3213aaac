"""The supervisor of a campaign's worker process (dask/distributed's nanny): one child
process that runs tasks, and that a crash or a hang cannot take down with the campaign.

A Supervisor owns one child process. The child keeps extracted FMUs and an
InstancePool, so consecutive runs reset instances instead of loading them.
If the child dies (a segfault in an FMU) the run is `crashed`; if it exceeds
the run timeout it is killed and the run is `timeout`; either way the next
run gets a fresh child. The same Supervisor serves the local executor (one per
thread) and Dask workers (one per worker thread): thread_supervisors.py.

A child dies with its parent: Linux's PR_SET_PDEATHSIG, and a check of the
parent's pid between runs for the rest. A run's memory can be bounded
(RLIMIT_AS in the child): a run that exceeds it is `out_of_memory`."""

from __future__ import annotations

import ctypes
import gc
import multiprocessing as mp
import os
import resource
import shutil
import signal
import tempfile
import threading
import time

from ..errors import ExitReason, WorkerStartError
from ..master.fmi import InstancePool
from ..scratch import make_scratch
from .records import RunRecord
from .run_task import RunTask, execute_run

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
