"""The step control as an object the execution takes (master/execution/step_control.py): a
caller's own control is used, in the one loop that serves the fixed and adaptive steps, by the
error estimate's second pass too; an AdaptiveStep given as an object runs as the master table's
would, and its settings are what the recording's provenance says."""

from __future__ import annotations

import numpy as np
import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.errors import ExitReason, SystemDescriptionError
from windquad_cosim.master import AdaptiveStep, FixedStep, RunSettings, StepControl, Stepped, run
from windquad_cosim.master.execution import read_provenance
from windquad_cosim.paths import project_root

LINE = project_root() / "experiments" / "straight_line.toml"


def _spec(**sets):
    return load_experiment(LINE, {"master.stop_time": 1.0, **sets}).runs[0].spec


class StepByStep(StepControl):
    """A caller's own control: every base step through Simulation.step, counted per pass."""

    name = "step-by-step"

    def __init__(self) -> None:
        self.passes: list[int] = []

    def advance(self, sim, progress=None):
        steps, more = 0, True
        while more:  # step() is False once the step it took was the last
            more = sim.step()
            steps += 1
        self.passes.append(steps)
        return None  # the Simulation's exit reason and recording are the run's


class HalfWay(StepControl):
    """A control that keeps its own account: it stops at half the run and says why."""

    name = "half-way"

    def advance(self, sim, progress=None):
        for _ in range(50):
            sim.step()
        return Stepped(ExitReason.TERMINATED, "stopped half-way by the control")


def test_a_step_control_of_the_callers_own_is_taken_used_and_recorded(built_fmus):
    control = StepByStep()
    own = run(_spec(), RunSettings(step_control=control))
    assert own.status is ExitReason.COMPLETED, own.message
    assert control.passes == [100] and own.steps == 100  # 1 s at 10 ms, every step by its advance
    assert own.loop == "python" and own.loop_reason == ""  # it stepped in Python, and nothing says otherwise
    assert read_provenance(own.table.schema)["settings"]["master.step_control"] == "step-by-step"
    native = run(_spec())  # the fixed step, on the native kernel: the same numbers
    assert native.loop == "native"
    assert own.table.column_names == native.table.column_names and own.table.num_rows == 21
    for name in own.table.column_names:
        assert np.array_equal(own.table[name].to_numpy(), native.table[name].to_numpy()), name


def test_a_control_that_keeps_its_own_account_ends_the_run_as_it_says(built_fmus):
    outcome = run(_spec(), RunSettings(step_control=HalfWay()))
    assert outcome.status is ExitReason.TERMINATED and outcome.message == "stopped half-way by the control"
    assert outcome.steps == 50
    assert outcome.table is not None and outcome.table["time"][-1].as_py() == pytest.approx(0.5)


def test_the_error_estimates_second_pass_takes_the_same_step_control(built_fmus):
    control = StepByStep()
    outcome = run(_spec(), RunSettings(step_control=control, error_estimate="richardson"))
    assert control.passes == [100, 200]  # the plain run, then the half-step pass through master.run
    assert outcome.estimate is not None and outcome.timings["estimate_s"] > 0


def test_an_adaptive_step_given_as_an_object_runs_as_the_master_tables_and_is_recorded(built_fmus):
    sets = {"master.stop_time": 5.0, "master.tolerance": 1e-3, "master.error_variables": ["plant.x", "plant.y"],
            "master.step_parameters": ["controller.h_c"]}
    from_table = run(_spec(**sets, **{"master.step_control": "adaptive"}))
    control = AdaptiveStep(tolerance=1e-3, error_variables=["plant.x", "plant.y"], step_parameters=["controller.h_c"])
    given = run(_spec(**{"master.stop_time": 5.0}), RunSettings(step_control=control))
    assert given.status is ExitReason.COMPLETED, given.message
    assert given.adaptive.steps == from_table.adaptive.steps and given.adaptive.calls == from_table.adaptive.calls
    assert given.table.equals(from_table.table)
    settings = read_provenance(given.table.schema)["settings"]
    assert settings["master.step_control"] == "adaptive"
    assert settings["master.error_variables"] == ["plant.x", "plant.y"]
    assert given.loop_reason.startswith("master.step_control = adaptive")


def test_a_step_control_that_is_neither_named_nor_an_object_is_refused_by_name(built_fmus):
    with pytest.raises(SystemDescriptionError, match="RunSettings.step_control 'sometimes': expected one of "
                                                     "fixed, adaptive or a StepControl object"):
        run(_spec(), RunSettings(step_control="sometimes"))
    assert isinstance(RunSettings().control(_spec()), FixedStep)
