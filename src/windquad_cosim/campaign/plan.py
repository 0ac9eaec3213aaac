"""What a campaign would do now, read from its results folder without changing it: each run of
the design done, failed (kept; --retry-failed runs it again) or to run, and the runs of other
versions of the experiment that the next run moves to stale/. `run-campaign --dry-run` prints it,
and the estimate of what is left across several campaigns weighs each run by its steps."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ExitReason
from .experiment import Experiment, Run
from .folder import campaign_folder
from .runner import read_journal

DONE, FAILED, TO_RUN = "done", "failed", "to run"
# The weights of an estimate of the time left (only their ratios matter): starting the workers and
# checking the systems, a run's load, initialisation and write, and a communication step of the
# native kernel on a four-FMU system (BENCHMARKS.md: about 1 us; the vehicle's FMUs cost more).
CAMPAIGN_START_S, RUN_FIXED_S, STEP_S = 3.0, 0.03, 2e-6


@dataclass
class Plan:
    """One campaign's runs by state, and the stale runs its folder holds."""

    name: str
    directory: Path
    states: dict[str, str]               # run_id -> DONE, FAILED or TO_RUN, in design order
    stale: list[str] = field(default_factory=list)   # finished runs in the folder not in this design
    cost: dict[str, float] = field(default_factory=dict)  # run_id -> communication steps it takes

    def count(self, state: str) -> int:
        return sum(1 for s in self.states.values() if s == state)

    @property
    def work_left(self) -> float:
        """What is left to do, in nominal seconds (an estimate of time left scales it by the pace
        measured so far): a start-up per campaign with runs to run, a fixed cost per run and its steps."""
        todo = [self.cost[r] for r, s in self.states.items() if s == TO_RUN]
        return CAMPAIGN_START_S + sum(RUN_FIXED_S + STEP_S * steps for steps in todo) if todo else 0.0

    def summary(self) -> str:
        """e.g. `12 done, 8 to run, 1 failed (kept; --retry-failed runs it again), 3 stale (...)`."""
        parts = [f"{self.count(DONE)} done", f"{self.count(TO_RUN)} to run"]
        if self.count(FAILED):
            parts.append(f"{self.count(FAILED)} failed (kept; --retry-failed runs them again)")
        if self.stale:
            parts.append(f"{len(self.stale)} stale (of another version of the experiment: the next run moves "
                         "them to stale/)")
        return ", ".join(parts)


def plan_of(exp: Experiment, out_dir: Path, retry_failed: bool = False, fresh: bool = False) -> Plan:
    """The state of every run of exp in out_dir/<name>/, as the next run-campaign would find it
    (--fresh: every run to run, every finished one set aside)."""
    directory = campaign_folder(out_dir, exp.name)
    journal = read_journal(directory, ("status",)) if (directory / "runs").is_dir() else {}
    current = {r.run_id for r in exp.runs}
    states = {}
    for run in exp.runs:
        entry = journal.get(run.run_id)
        if fresh or entry is None:
            states[run.run_id] = TO_RUN
        elif entry.get("status") == ExitReason.COMPLETED.value:
            states[run.run_id] = DONE
        else:
            states[run.run_id] = TO_RUN if retry_failed else FAILED
    stale = sorted(journal) if fresh else sorted(set(journal) - current)
    return Plan(exp.name, directory, states, stale, {r.run_id: run_cost(r, exp) for r in exp.runs})


def run_cost(run: Run, exp: Experiment) -> float:
    """A run's communication steps, read from the design values and the experiment (no system is
    parsed per run): stop time over step, three times that with the error estimate's second pass."""
    master = {**exp.data.get("master", {}), **{k.partition(".")[2]: v for k, v in run.values.items()
                                                 if k.startswith("master.")}}
    step = master.get("step", 0.01)
    span = master.get("stop_time", 10.0) - master.get("start_time", 0.0)
    steps = span / step if isinstance(step, (int, float)) and step > 0 else 0.0
    return steps * (3.0 if master.get("error_estimate", "none") == "richardson" else 1.0)
