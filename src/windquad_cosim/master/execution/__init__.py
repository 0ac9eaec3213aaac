"""Running a system: the execution (owns time and the components' life cycle), the algorithms
(Jacobi, Gauss-Seidel), the step controls the execution takes (fixed, adaptive, or the
caller's own), the observers that record, the error estimate's second pass and the
provenance a recording carries.

`windquad_cosim.master.run(spec, settings)` (run.py) is the one entry every caller uses; the
Simulation class underneath is for the master's own tests and the benchmarks that time its parts.

(The room is not called `run/`: the package attribute `master.run` is the entry function.)

May import: the fmi and system rooms, the native kernel, the ground floor."""

from .adaptive import AdaptiveRun, AdaptiveStep
from .observers import Observer, Recorder, grid_times
from .provenance import (
    NO_UNIT,
    PREFIX,
    RUN_ID_FIELD,
    SETTINGS,
    UNIT_NOTE,
    describe_columns,
    effective_values,
    package_versions,
    read_provenance,
    setting_field,
    setting_values,
    typed_value,
    variable_field,
    with_field_metadata,
)
from .richardson import Estimate, series_column
from .run import STEP_CONTROLS, RunOutcome, RunSettings, run
from .simulation import Manipulator, ScheduledSet, Simulation
from .step_control import FixedStep, StepControl, Stepped

__all__ = [
    "STEP_CONTROLS", "AdaptiveRun", "AdaptiveStep", "Estimate", "FixedStep", "StepControl", "Stepped", "RunOutcome",
    "RunSettings", "run", "series_column", "NO_UNIT", "PREFIX", "RUN_ID_FIELD", "SETTINGS", "UNIT_NOTE",
    "Manipulator", "Observer", "Recorder", "ScheduledSet", "Simulation", "describe_columns", "effective_values",
    "grid_times", "package_versions", "read_provenance", "setting_field", "setting_values", "typed_value",
    "variable_field", "with_field_metadata",
]
