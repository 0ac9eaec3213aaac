"""Where a campaign's runs run, behind one interface: an Executor takes the tasks and gives
back each run's RunRecord as it finishes, in the order they finish.

    LocalExecutor  one thread per worker, each with its own supervised child process
                   (thread_supervisors.py, supervisor.py)
    DaskExecutor   batches of runs as Dask tasks on a cluster (a LocalCluster, or the
                   scheduler named), each batch run in its Dask worker thread's supervised child

`open_executor(options)` is the one place that chooses between them (--executor). The runner
only plans, journals and writes tables: it hands the executor its tasks, journals what
comes back, and closes the executor when it is done or stopped. As in dask/distributed, the
policy of one process (the supervisor: limits, restarts, death with the parent) is apart
from the executor that places the tasks, and both are apart from what a run does
(run_task.py)."""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import signal
import threading
from typing import Iterable, Iterator, Protocol

from ..errors import CampaignError, ExitReason, WorkerStartError
from .options import SCHEDULER_TIMEOUT, CampaignOptions
from .records import RunRecord, StartFailure
from .run_task import RunTask
from .thread_supervisors import stop_thread_supervisor, supervised_run, thread_supervisor


class Tasks(Protocol):
    """The tasks of a campaign: counted without being made (the runner makes each as it is taken)."""

    def __len__(self) -> int: ...

    def __iter__(self) -> Iterator[RunTask]: ...


class Executor(Protocol):
    """What runs a campaign's tasks. `results` yields one record per task as it finishes; closing
    the generator stops the runs in flight. `close` releases what the executor holds."""

    def results(self, tasks: Tasks) -> Iterator[RunRecord]: ...

    def close(self) -> None: ...


def open_executor(options: CampaignOptions) -> Executor:
    """The executor --executor names, ready to run (a Dask executor is connected: an unreachable
    scheduler fails here, before the campaign touches its results folder)."""
    if options.executor == "dask":
        return DaskExecutor.connect(options)
    return LocalExecutor(options.workers, options.run_timeout, options.run_memory)


_DONE = object()  # a runner thread's last word


class LocalExecutor:
    """The runs on local supervised workers: one thread per worker takes the next task and
    queues its result (constant work per run, however many runs wait)."""

    def __init__(self, workers: int, run_timeout: float | None = None, run_memory: int | None = None) -> None:
        self.workers, self.run_timeout, self.run_memory = workers, run_timeout, run_memory

    def results(self, tasks: Tasks) -> Iterator[RunRecord]:
        threads = max(1, min(self.workers, len(tasks)))  # never more processes than runs
        todo, take = iter(tasks), threading.Lock()
        results: queue.SimpleQueue = queue.SimpleQueue()
        stopping = threading.Event()
        mine: list = []  # this campaign's supervisors: another campaign of this process keeps its workers

        def runner() -> None:
            try:
                mine.append(thread_supervisor(self.run_memory))
                while not stopping.is_set():
                    with take:
                        task = next(todo, None)
                    if task is None:
                        break
                    results.put(supervised_run(task, self.run_timeout, self.run_memory))
            except BaseException as exc:  # a bug in the supervision: the campaign stops with it
                results.put(exc)
            finally:
                stop_thread_supervisor()  # also a child started after the stop below
                results.put(_DONE)

        pool = [threading.Thread(target=runner, name=f"windquad-run-{i}", daemon=True) for i in range(threads)]
        for t in pool:
            t.start()
        try:
            running, error = threads, None
            while running:
                try:
                    item = results.get(timeout=0.5)  # a timeout keeps Ctrl-C deliverable to this thread
                except queue.Empty:
                    continue
                if item is _DONE:
                    running -= 1
                elif isinstance(item, BaseException):
                    error = error or item
                    stopping.set()  # the other threads end their runs in flight, which are still journaled
                else:
                    yield item
            if error is not None:
                raise error
        finally:
            stopping.set()
            # kill the children, so threads blocked on them return at once; again until every thread has
            # ended: a thread that passed its stop check just before may start a child after the first pass
            while any(t.is_alive() for t in pool):
                for sup in list(mine):
                    sup.stop()
                for t in pool:
                    t.join(0.2)

    def close(self) -> None:
        """Nothing to release: the threads and their children end with `results`."""


# A Dask task carries a batch of runs: the scheduler's cost per task (about 1 ms,
# BENCHMARKS.md) is then a small share of a batch's tens of runs x 10-20 ms, at any
# cluster size; batches stay small enough that every worker thread gets several.
MAX_BATCH = 32
BATCHES_PER_THREAD = 4


def batch_size(runs: int, threads: int) -> int:
    """Runs per Dask task: about BATCHES_PER_THREAD batches per worker thread, at most MAX_BATCH runs."""
    return max(1, min(MAX_BATCH, math.ceil(runs / max(1, threads * BATCHES_PER_THREAD))))


def supervised_batch(tasks: list[RunTask], timeout: float | None,
                     memory_limit: int | None = None) -> list[RunRecord | StartFailure]:
    """A batch of runs (one Dask task), one after the other in this thread's supervised child.
    If its worker cannot be started (again), the batch ends with the runs done so far, which
    are kept, and a StartFailure: the campaign stops with it (DaskExecutor.results)."""
    out: list[RunRecord | StartFailure] = []
    for task in tasks:
        try:
            out.append(supervised_run(task, timeout, memory_limit))
        except WorkerStartError as exc:
            out.append(StartFailure(str(exc)))
            break
    return out


class DaskExecutor:
    """The runs as batches on a Dask cluster. A batch whose worker dies is rescheduled by
    Dask (its runs run again; their series are rewritten whole); one Dask gives up
    on (KilledWorker) has each of its runs recorded as crashed: none is lost."""

    def __init__(self, client, cluster=None, workers: int = 1, run_timeout: float | None = None,
                 run_memory: int | None = None) -> None:
        self.client, self.cluster = client, cluster  # cluster: the LocalCluster this executor made, or None
        self.workers, self.run_timeout, self.run_memory = workers, run_timeout, run_memory

    @classmethod
    def connect(cls, options: CampaignOptions) -> "DaskExecutor":
        """Connected to --scheduler, or to a LocalCluster of --workers processes made for the campaign."""
        try:
            import dask
            from distributed import Client
        except ImportError as exc:
            raise CampaignError(f"--executor dask needs Dask: `make extra-dask` in the repository, "
                                f"or pip install 'windquad-cosim[dask]' ({exc})") from None

        def made(client, cluster=None) -> "DaskExecutor":
            return cls(client, cluster, options.workers, options.run_timeout, options.run_memory)

        # workers must be allowed to start the supervised child processes
        with dask.config.set({"distributed.worker.daemon": False}):
            if options.scheduler:
                try:
                    return made(Client(options.scheduler, timeout=SCHEDULER_TIMEOUT))
                except (OSError, TimeoutError) as exc:
                    raise CampaignError(f"--scheduler {options.scheduler}: no Dask scheduler answered within "
                                        f"{SCHEDULER_TIMEOUT:g} s ({type(exc).__name__}: {exc})") from None
            # Ctrl-C goes to the whole process group: the workers ignore it (started with SIGINT ignored, so
            # neither Python nor asyncio installs a handler there) and this process alone stops them, once
            with _sigint_ignored():
                cluster = local_cluster(max(1, options.workers))
            client = Client(cluster)
            client.run(_quiet_cancellations)  # our workers: a run cancelled by Ctrl-C is not a warning
            return made(client, cluster)

    def results(self, tasks: Tasks) -> Iterator[RunRecord]:
        from distributed import as_completed

        tasks = list(tasks)
        threads = sum(self.client.nthreads().values()) or self.workers
        size = batch_size(len(tasks), threads)
        batches = [tasks[i:i + size] for i in range(0, len(tasks), size)]
        futures = [self.client.submit(supervised_batch, b, self.run_timeout, self.run_memory,
                                      key=f"runs-{b[0].run_id}-{len(b)}", pure=False) for b in batches]
        by_key = {f.key: b for f, b in zip(futures, batches)}
        for fut in as_completed(futures):
            try:
                results: Iterable[RunRecord | StartFailure] = fut.result()
            except Exception as exc:  # e.g. KilledWorker: the whole Dask worker died, again and again
                results = [RunRecord.ended(task.run_id, ExitReason.CRASHED,
                                           f"Dask worker lost: {type(exc).__name__}: {exc}")
                           for task in by_key[fut.key]]
            for result in results:
                if isinstance(result, StartFailure):  # the batch's finished runs are journaled first
                    raise WorkerStartError(result.message)
                yield result

    def close(self) -> None:
        """Close the client and the cluster; what Dask logs about the runs it cancels is noise then,
        and so is a worker of our own cluster whose heartbeat finds the scheduler gone."""
        quiet = logging.getLogger("distributed")
        level = quiet.level
        quiet.setLevel(logging.ERROR if self.cluster is None else logging.CRITICAL)
        try:
            if self.cluster is not None:
                with contextlib.suppress(Exception):  # a worker that does not answer is closed all the same
                    self.client.run(_quiet_shutdown, wait=True)
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            quiet.setLevel(level)


def local_cluster(workers: int):
    """A LocalCluster of `workers` processes, one thread each, without a dashboard. Its scheduler's
    HTTP server (health checks) takes a free port: on the default 8787 a second cluster on the
    machine (another campaign's, a user's own) would print a warning about the port."""
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                        scheduler_kwargs={"dashboard": False})


def _quiet_cancellations() -> None:
    logging.getLogger("distributed.worker.state_machine").setLevel(logging.ERROR)


def _quiet_shutdown() -> None:
    """In a worker of a cluster the campaign closes: the scheduler's going is no error."""
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while the block runs (in the main thread; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
