"""The co-simulation master, generic over FMUs: nothing here knows the quadrotor.

    from windquad_cosim.master import load_system, run
    outcome = run(load_system("experiments/systems/windquad.toml"))

Its rooms, each behind the face of its `__init__` (other layers import only these faces and this
package: an import-linter contract in pyproject.toml holds it):

    fmi/        the component layer over fmpy: instances, FMI types, archive checks, crash isolation
    system/     system descriptions (TOML, SSP through ssp/), schema, interface check, ordering,
                optional connections
    ssp/        SSP read and write
    execution/  master.run, the Simulation, algorithms, fixed and adaptive step control, observers,
                the error estimate, provenance
    kernel/     the native stepping loop, fed the plan the execution builds

May import: `windquad_cosim.errors`, `windquad_cosim.paths`, `windquad_cosim.scratch`, fmpy, numpy,
pyarrow. Never the campaign, study, bench or cli layers, nor `fmubuild`."""

from .execution import (
    AdaptiveRun,
    AdaptiveStep,
    Estimate,
    FixedStep,
    Manipulator,
    Observer,
    Recorder,
    RunOutcome,
    RunSettings,
    ScheduledSet,
    Simulation,
    StepControl,
    Stepped,
    run,
)
from .execution.algorithm import Algorithm, GaussSeidel, Jacobi
from .system import ComponentSpec, Connection, MasterSettings, SystemSpec, load_system, parse_system

__all__ = [
    "AdaptiveRun", "AdaptiveStep", "Algorithm", "ComponentSpec", "Connection", "Estimate", "FixedStep",
    "GaussSeidel", "Jacobi", "Manipulator", "MasterSettings", "Observer", "Recorder", "RunOutcome", "RunSettings",
    "ScheduledSet", "Simulation", "StepControl", "Stepped", "SystemSpec", "load_system", "parse_system", "run",
]
