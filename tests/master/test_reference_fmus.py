"""The Modelica Reference-FMUs, built from their sources (never part of this
repository): set WINDQUAD_REFERENCE_FMUS to a folder holding fmi2/ and fmi3/
with the built FMUs (cmake -DFMI_VERSION=2|3 ... && make install, the install
prefixes named fmi2 and fmi3). Skipped when it is not set.

fmi1/ holds their FMI 1.0 co-simulation build, from a release before their
1.0 build was removed (Reference-FMUs #682; v0.0.39 builds it:
cmake -DFMI_VERSION=1 -DFMI_TYPE=CS -DCMAKE_INSTALL_PREFIX=<ROOT>/fmi1)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.support.builds import write_system
from windquad_cosim.errors import ExitReason, SystemDescriptionError
from windquad_cosim.master import load_system
from windquad_cosim.master import run as run_system

ROOT = os.environ.get("WINDQUAD_REFERENCE_FMUS")
pytestmark = pytest.mark.skipif(not ROOT, reason="WINDQUAD_REFERENCE_FMUS is not set")


def fmu(version: str, name: str) -> str:
    path = Path(ROOT) / f"fmi{version[0]}" / f"{name}.fmu"
    if not path.is_file():
        pytest.skip(f"{path} not built")
    return str(path)


def run(tmp_path, components, record, stop=10.0, step=0.1):
    path = write_system(tmp_path / "s.toml", components, [], master={"step": step, "stop_time": stop},
                        record={"variables": record, "interval": step})
    outcome = run_system(load_system(path))
    return outcome.table, outcome.status, outcome.message


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_feedthrough_runs_on_its_start_values(tmp_path, version):
    table, reason, _ = run(tmp_path, {"m": {"fmu": fmu(version, "Feedthrough")}},
                           ["m.Int32_output", "m.String_output", "m.Enumeration_output"], stop=1.0)
    assert reason is ExitReason.COMPLETED
    assert set(table["m.String_output"].to_pylist()) == {"Set me!"}


def test_statespace_arrays(tmp_path):
    table, reason, _ = run(tmp_path, {"m": {"fmu": fmu("3.0", "StateSpace"), "parameters": {"u": [1.0, 2.0, 4.0]}}},
                           ["m.y"], stop=1.0)
    assert reason is ExitReason.COMPLETED and table.column_names == ["time", "step", "m.y[0]", "m.y[1]", "m.y[2]"]


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_stair_terminates_with_its_final_row(tmp_path, version):
    table, reason, message = run(tmp_path, {"m": {"fmu": fmu(version, "Stair")}}, ["m.counter"])
    assert reason is ExitReason.TERMINATED and "at t=9 s" in message
    assert abs(table["time"].to_pylist()[-1] - 9.0) < 1e-9 and table["m.counter"].to_pylist()[-1] == 10


def test_clocks_is_refused_by_name(tmp_path):
    with pytest.raises(SystemDescriptionError, match="scheduled execution only"):
        run(tmp_path, {"m": {"fmu": fmu("3.0", "Clocks")}}, [])


@pytest.mark.parametrize("name", ["BouncingBall", "Dahlquist", "Feedthrough", "Resource", "Stair", "VanDerPol"])
def test_fmi1_reference_fmus_agree_with_fmpy_simulate_fmu_exactly(tmp_path, name):
    import fmpy
    import numpy as np

    path = fmu("1.0", name)
    md = fmpy.read_model_description(path)
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type != "String"]
    stop, step = float(md.defaultExperiment.stopTime), 0.01  # FMI 1.0 declares no step size
    table, reason, message = run(tmp_path, {"m": {"fmu": path}}, [f"m.{o}" for o in outputs], stop=stop, step=step)
    assert reason is ExitReason.COMPLETED, message
    theirs = fmpy.simulate_fmu(path, stop_time=stop, output_interval=step, output=outputs)
    for o in outputs:
        np.testing.assert_array_equal(table[f"m.{o}"].to_numpy(), theirs[o], err_msg=o)


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_a_state_output_given_its_start_value_runs_as_fmpy_simulate_fmu_with_start_values(tmp_path, version):
    # BouncingBall's h is an output with initial = exact (in 1.0: with a start value): the initial height
    from fmpy import simulate_fmu

    path = fmu(version, "BouncingBall")
    table, reason, _ = run(tmp_path, {"b": {"fmu": path, "parameters": {"h": 2.0}}}, ["b.h"], stop=1.0)
    theirs = simulate_fmu(path, start_values={"h": 2.0}, stop_time=1.0, output_interval=0.1, output=["h"])
    assert reason is ExitReason.COMPLETED and table["b.h"].to_pylist()[0] == 2.0
    assert table["b.h"].to_pylist() == pytest.approx(list(theirs["h"]), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_an_enumeration_mapping_of_their_items_with_spaces_maps_option_1_to_option_2(tmp_path, version):
    path = write_system(tmp_path / "s.toml", {"a": {"fmu": fmu(version, "Feedthrough"),
                                                    "parameters": {"Enumeration_input": 1}},
                                              "b": {"fmu": fmu(version, "Feedthrough")}},
                        ['a.Enumeration_output -> b.Enumeration_input | enum "Option 1"="Option 2"'],
                        master={"step": 0.5, "stop_time": 1.0}, record={"variables": ["b.Enumeration_output"]})
    outcome = run_system(load_system(path))
    assert outcome.status is ExitReason.COMPLETED
    assert outcome.table["b.Enumeration_output"].to_pylist() == [2, 2, 2]
