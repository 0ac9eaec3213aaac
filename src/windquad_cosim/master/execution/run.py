"""`master.run(spec, settings)`: the one way a system is run, whoever asks (the CLI, a campaign
worker, the studies).

The execution takes its step control as an object, as libcosim's takes its algorithm
(step_control.py): FixedStep (Simulation.advance, in the native kernel when it can run the
plan), AdaptiveStep (step doubling with rollback, adaptive.py), or one of the caller's own.
`RunSettings.step_control` names it, or leaves it to master.step_control (`STEP_CONTROLS`
builds it from the master table's settings). One loop serves them all. The error estimate's
second pass (richardson.py) is a run of the refined system through this same function, with
the same step control, so it steps on the native kernel like the first.

Call sequence:
    outcome = run(spec)                                  # the system's own master table decides
    outcome = run(spec, RunSettings(error_estimate="richardson"), pool=pool)
    outcome = run(spec, RunSettings(step_control=AdaptiveStep(tolerance=1e-4, error_variables=["plant.x"])))
    outcome.status, outcome.message, outcome.table, outcome.estimate, outcome.timings

A system that cannot run (its interface check fails) raises SystemDescriptionError before any
FMU is instantiated; everything that happens once it runs (an FMU error, divergence, a stop
asked by an FMU) is in the outcome's status and message."""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import pyarrow as pa

from ...errors import ExitReason, FmuError, SystemDescriptionError
from ..fmi.component import InstancePool
from .adaptive import AdaptiveRun, AdaptiveStep
from .coupling import CouplingStats
from .richardson import Estimate, pointwise, refined_spec, with_series
from .simulation import Simulation
from .step_control import FixedStep, StepControl

MEASURED = (ExitReason.COMPLETED, ExitReason.TERMINATED)  # runs whose recording is a result

if TYPE_CHECKING:
    from ..system.checks import CheckReport
    from ..system.description import MasterSettings, SystemSpec

# master.step_control -> the step control it names, built from the master table's settings
STEP_CONTROLS: dict[str, Callable[["MasterSettings"], StepControl]] = {
    "fixed": FixedStep.of, "adaptive": AdaptiveStep.of}


@dataclass(frozen=True)
class RunSettings:
    """How one run is run. A field left None keeps what the system's master table says
    (the value used is recorded in the run's provenance either way)."""

    step_control: StepControl | str | None = None  # a StepControl, or "fixed" | "adaptive" (the master's settings)
    error_estimate: str | None = None    # "none" | "richardson"
    kernel: str | None = None            # "auto" | "native" | "python"
    record: bool = True                  # False: no recording (the benchmarks, a metrics-free run)
    progress: Callable[[int, int], None] | None = None  # (steps done, steps in all), every 1000 steps

    def control(self, spec: "SystemSpec") -> StepControl:
        """The step control this run takes: the one named, or the one master.step_control names."""
        choice = spec.master.step_control if self.step_control is None else self.step_control
        if isinstance(choice, StepControl):
            return choice
        if choice not in STEP_CONTROLS:
            raise SystemDescriptionError([f"RunSettings.step_control {choice!r}: expected one of "
                                          f"{', '.join(STEP_CONTROLS)} or a StepControl object"], spec.source)
        return STEP_CONTROLS[choice](spec.master)

    def applied(self, spec: "SystemSpec", control: StepControl) -> "SystemSpec":
        """The spec with these settings in its master table, the step control's among them (a copy
        when one changes): the provenance of the run then records what ran."""
        wanted = {**control.settings(), "error_estimate": self.error_estimate, "kernel": self.kernel}
        changes = {k: v for k, v in wanted.items() if v is not None and getattr(spec.master, k) != v}
        if not changes:
            return spec
        spec = copy.copy(spec)
        spec.master = copy.copy(spec.master)
        for k, v in changes.items():
            setattr(spec.master, k, v)
        return spec


@dataclass
class RunOutcome:
    """What one run did: how it ended, its recording, its error estimate and what it cost."""

    status: ExitReason
    message: str = ""
    table: pa.Table | None = None          # None when nothing was recorded
    estimate: Estimate | None = None       # with master.error_estimate = "richardson" on a measured run
    estimate_note: str = ""                # why there is no estimate although one was asked
    timings: dict[str, float] = field(default_factory=dict)  # setup_s, init_s, step_s, estimate_s
    loop: str = ""                         # the stepping loop: "native" or "python"
    loop_reason: str = ""                  # why the Python loop ran
    warnings: list[str] = field(default_factory=list)  # unit-less connections, algebraic loops
    notes: list[str] = field(default_factory=list)     # optional connections dropped
    reused: bool = False                   # every instance came from the pool (reset, not loaded)
    adaptive: AdaptiveRun | None = None    # the accepted and rejected steps of an adaptive run
    steps: int = 0                         # base steps taken (fixed step control)
    error: FmuError | None = None          # the FMU error that ended it (status error), to raise again
    coupling: CouplingStats | None = None  # master.coupling = iterative on a system with a loop: its iterations


def run(spec: "SystemSpec", settings: RunSettings | None = None, *, pool: InstancePool | None = None,
        report: "CheckReport | None" = None) -> RunOutcome:
    """Run spec to its stop time (see the module docstring). `pool` lends instances that are reset
    instead of loaded (a campaign worker's, across runs); `report` is an interface check already
    made of this system's structure (a campaign checks each structure once)."""
    settings = settings or RunSettings()
    control = settings.control(spec)
    spec = settings.applied(spec, control)
    m = spec.master
    sim = Simulation(spec, record=settings.record and control.records, pool=pool, report=report)
    problems = control.problems(spec, sim.fmus)
    if problems:
        sim.close()
        raise SystemDescriptionError(problems, spec.source)
    estimating = m.error_estimate != "none" and not control.no_estimate and settings.record
    own_pool = None
    if estimating and pool is None:  # the second pass resets the first pass's instances
        own_pool = sim.pool = pool = InstancePool()
    try:
        outcome = _advance(sim, settings, control)
        if estimating and outcome.status in MEASURED and outcome.table is not None:
            _estimate(spec, outcome, pool, control)
        elif m.error_estimate != "none":
            outcome.estimate_note = (control.no_estimate or ("nothing was recorded" if not settings.record
                                                             else f"the run ended {outcome.status.value}"))
    finally:
        if own_pool is not None:
            own_pool.close()
    return outcome


def _load_kernel() -> None:
    from .. import kernel

    try:
        kernel.library()
    except kernel.KernelUnavailable:
        pass  # the run says why when it takes the Python loop


def _advance(sim: Simulation, settings: RunSettings, control: StepControl) -> RunOutcome:
    """Initialise sim, advance it with the step control, close it; how it went. The one loop
    every step control runs in."""
    outcome = RunOutcome(ExitReason.COMPLETED, warnings=list(sim.warnings), notes=list(sim.notes))
    stepped = None
    try:
        sim.initialize()
        if sim.spec.master.kernel != "python":
            _load_kernel()  # once per process: its build check is set-up, not this run's stepping
        t1 = time.perf_counter()
        stepped = control.advance(sim, settings.progress)
        outcome.timings["step_s"] = time.perf_counter() - t1
        if stepped is not None:  # the control kept its own account
            outcome.status, outcome.message, outcome.table = stepped.status, stepped.message, stepped.table
            outcome.adaptive = stepped.adaptive
            outcome.warnings += stepped.warnings
        else:
            outcome.status, outcome.message = sim.exit_reason or ExitReason.COMPLETED, sim.exit_message
    except FmuError as exc:
        outcome.status, outcome.message, outcome.error = ExitReason.ERROR, str(exc), exc
    finally:
        outcome.warnings += [w for w in sim.warnings if w not in outcome.warnings]  # found instantiating
        outcome.timings.update(sim.timings)
        outcome.loop, outcome.loop_reason = sim.loop or "python", sim.loop_reason
        if control.loop_reason:  # it steps in its own Python loop: said even when it stopped on an error
            outcome.loop_reason = control.loop_reason
        outcome.reused = bool(sim.components) and all(c.resets > 0 for c in sim.components.values())
        outcome.steps = sim.step_index
        if sim.coupling is not None:
            outcome.coupling = sim.coupling.stats
            if sim.coupling.stats.slow:
                outcome.warnings.append(sim.coupling.stats.slow)
        if (stepped is None or stepped.table is None) and settings.record:
            outcome.table = sim.table()  # what was recorded before an error too (no rows: none)
        sim.close()
    return outcome


def _estimate(spec: "SystemSpec", outcome: RunOutcome, pool: InstancePool | None, control: StepControl) -> None:
    """The error estimate's second pass, at half the step, through the same path and step control
    as the first."""
    fine = run(refined_spec(spec), RunSettings(error_estimate="none", step_control=control), pool=pool)
    outcome.timings["estimate_s"] = fine.timings.get("step_s", 0.0)  # its stepping, against step_s
    if fine.status is not ExitReason.COMPLETED:
        outcome.estimate_note = f"the half-step pass ended {fine.status.value}" + \
            (f": {fine.message}" if fine.message else "")
        return
    outcome.estimate = pointwise(outcome.table, fine.table, float(spec.master.error_order))
    if spec.master.error_series:
        outcome.table = with_series(outcome.table, outcome.estimate)
