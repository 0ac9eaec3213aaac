"""How a campaign is run (`windquad run-campaign`'s options), apart from what it runs: where
its results go, which executor runs its runs (executors.py) on how many workers, the limits
of one run, and what a resume does again. Checked before anything starts, each problem
naming its option."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import CampaignError

EXECUTORS = ("local", "dask")
SCHEDULER_TIMEOUT = 5.0  # s: a scheduler that does not answer by then is reported, not waited for


@dataclass
class CampaignOptions:
    out_dir: Path = Path("results")   # made absolute: Dask workers may run elsewhere
    workers: int = os.cpu_count() or 1
    executor: str = "local"           # local | dask
    scheduler: str | None = None      # Dask scheduler address; None: a LocalCluster
    run_timeout: float | None = None  # s per run
    run_memory: int | None = None     # bytes of address space per worker process
    fresh: bool = False
    retry_failed: bool = False
    progress: bool = True
    verify: bool = False              # check every finished run's series byte by byte (its sha256)

    def problems(self) -> list[str]:
        """What is wrong with these options, each naming the option."""
        out = []
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            out.append(f"--workers {self.workers!r}: expected a whole number of at least 1")
        for name, value in (("--run-timeout", self.run_timeout), ("--run-memory", self.run_memory)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                      or not math.isfinite(value) or value <= 0):
                out.append(f"{name} {value!r}: expected a positive, finite number (leave it out for no limit)")
        if self.executor not in EXECUTORS:
            out.append(f"--executor {self.executor!r}: expected one of {', '.join(EXECUTORS)}")
        if self.scheduler is not None:
            if self.executor != "dask":
                out.append(f"--scheduler {self.scheduler}: only used with --executor dask")
            elif "://" not in str(self.scheduler) or not str(self.scheduler).split("://", 1)[1]:
                out.append(f"--scheduler {self.scheduler!r}: expected an address such as tcp://host:8786")
        return out

    def check(self) -> None:
        problems = self.problems()
        if problems:
            raise CampaignError("; ".join(problems))
