"""The adaptive communication step (master/execution/adaptive.py): step doubling with FMU state
rollback, the controller's tunable h_c following the step."""

from __future__ import annotations

import numpy as np
import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.errors import FmuError, SystemDescriptionError
from windquad_cosim.master import run
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.paths import project_root
from windquad_cosim.study.accuracy import differences
from windquad_cosim.study.monolithic import reference_for_spec

LINE = project_root() / "experiments" / "straight_line.toml"


def _spec(**sets):
    return load_experiment(LINE, {"master.stop_time": 25.0, "master.step_control": "adaptive", **sets}).runs[0].spec


@pytest.mark.slow
def test_the_adaptive_step_keeps_the_error_within_the_tolerance_and_varies_the_step(built_fmus):
    spec = _spec(**{"master.tolerance": 1e-3})
    outcome = run(spec)
    assert outcome.status.value == "completed", outcome.message
    steps_taken = outcome.adaptive
    table = steps_taken.table.to_pandas()
    assert np.allclose(np.diff(table["time"]), 0.05) and table["time"].iloc[-1] == pytest.approx(25.0)
    d = differences(table, reference_for_spec(spec))
    assert d["max_pos_diff"] < 1e-3
    steps = np.array([h for _, h in steps_taken.steps])
    assert steps.max() == pytest.approx(0.05) and steps.min() < 0.005  # large in the cruise, small at t = 20 s
    assert abs(sum(steps) - 25.0) < 1e-9 and steps_taken.calls >= 3 * len(steps)
    tight = run(_spec(**{"master.tolerance": 1e-4})).adaptive
    assert tight.calls > steps_taken.calls  # a tighter tolerance costs more steps


def test_what_the_adaptive_step_needs_is_checked(built_fmus):
    with pytest.raises(SystemDescriptionError, match="extrapolation = zoh"):
        run(_spec(**{"master.extrapolation": "linear"}))
    with pytest.raises(SystemDescriptionError, match="tunable"):
        run(_spec(**{"controller.fmu": "@fmus/controller_pid"}))
    with pytest.raises(SystemDescriptionError, match="step_control"):
        load_experiment(LINE, {"master.step_control": "sometimes"})


def test_the_controller_takes_a_new_h_c_only_at_a_sample(built_fmus):
    spec = load_experiment(LINE, {"master.stop_time": 1.0, "controller.h_c": 0.02}).runs[0].spec
    with Simulation(spec) as sim:
        sim.initialize()
        sim.step()
        sim.step()
        sim.set("controller.h_c", 0.01)  # at t = 0.02, a sample instant: a new grid from there
        sim.step()
        sim.step()
        sim.set("controller.h_c", 0.02)  # at 0.04, a sample of the 0.01 grid: samples at 0.04, 0.06, ...
        sim.step()
        sim.set("controller.h_c", 0.01)  # at 0.05, between two samples
        with pytest.raises(FmuError, match="between two samples"):
            sim.step()
