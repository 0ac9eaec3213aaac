"""The step control: the algorithm the execution takes to advance an initialised Simulation
to its stop time, as libcosim's execution takes its algorithm (fixed-step or ECCO). One loop
(run.py) serves every step control: it initialises, hands the Simulation to the control's
`advance`, and closes it.

    StepControl  what every step control is: subclass it and define `advance`
    Stepped      what an `advance` reports when the Simulation's own account is not the run's
    FixedStep    master.step_control = "fixed": Simulation.advance, on the native kernel when
                 it can run the plan

The adaptive step (step doubling with rollback) is AdaptiveStep in adaptive.py. A step
control's settings are written into the run's master table (`settings()`), so the
provenance a recording carries names the control that made it and its settings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

import pyarrow as pa

from ...errors import ExitReason

if TYPE_CHECKING:
    from ..system.description import MasterSettings, SystemSpec
    from .simulation import Simulation


@dataclass
class Stepped:
    """How a step control's run ended, when it keeps its own account (the adaptive step
    records itself, from a Simulation made with record=False)."""

    status: ExitReason
    message: str = ""
    table: pa.Table | None = None             # the recording; None: the Simulation's
    warnings: list[str] = field(default_factory=list)
    adaptive: Any = None                      # an adaptive run's AdaptiveRun: its accepted and rejected steps


class StepControl:
    """What advances an initialised Simulation to its stop time.

    `advance(sim, progress)` steps sim (sim.advance(), sim.step(), or its algorithm and
    FMU states, as the adaptive step does) and returns None when the Simulation's exit
    reason and recording are the run's, else a Stepped. The class attributes say what the
    execution does around it."""

    name = "custom"   # what master.step_control records for it
    records = True    # False: the Simulation is made without recording; advance returns the table
    no_estimate = ""  # why master.error_estimate does not apply to it ("": the estimate's second pass runs)
    loop_reason = ""  # why it steps in a Python loop of its own ("": the Simulation says which loop ran)

    @classmethod
    def of(cls, master: "MasterSettings") -> "StepControl":
        """This control with the master table's settings (master.step_control names it)."""
        return cls()

    def settings(self) -> dict[str, Any]:
        """The master table's entries this control stands for (written into the run's spec)."""
        return {"step_control": self.name}

    def problems(self, spec: "SystemSpec", fmus: dict) -> list[str]:
        """Why this system cannot be stepped by this control (empty: it can), checked once its
        FMUs are read, before the Simulation is initialised."""
        return []

    def advance(self, sim: "Simulation", progress: Callable[[int, int], None] | None = None) -> Stepped | None:
        raise NotImplementedError(f"{type(self).__name__}.advance")


class FixedStep(StepControl):
    """master.step_control = "fixed": every communication step master.step, on the native kernel
    when it can run the plan (Simulation.advance says which loop ran, and why)."""

    name = "fixed"

    def advance(self, sim: "Simulation", progress: Callable[[int, int], None] | None = None) -> None:
        sim.advance(progress=progress)
