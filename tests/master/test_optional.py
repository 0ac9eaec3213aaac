"""Optional connections (master/system/optional.py): "a.y -> b.u?" connects when the FMU has the end,
is dropped and said when it does not, and without "?" a missing end stays an error. On the
project's 6-DOF wiring, whose `autopilot.saturated -> controller.saturated?` lets every
controller fly the full vehicle, with the real FMUs."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master.execution.provenance import read_provenance
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.system.checks import check_report
from windquad_cosim.master.system.description import load_system
from windquad_cosim.paths import project_root

SYSTEMS = project_root() / "experiments" / "systems"
SIXDOF = SYSTEMS / "windquad_6dof.toml"
OPTIONAL = "autopilot.saturated -> controller.saturated?"
DROPPED = (f"optional connection {OPTIONAL} dropped: component 'controller' (controller_nominal.fmu) has no "
           "variable 'saturated'")
NOMINAL = {"controller.fmu": "@fmus/controller_nominal"}


def _variant(tmp_path: Path, edit, stop: float = 0.5, record: str | None = None) -> Path:
    """The 6-DOF wiring with its text edited, as a file of its own (its base by absolute path)."""
    text = edit(SIXDOF.read_text()).replace('extends = "windquad.toml"', f'extends = "{SYSTEMS / "windquad.toml"}"')
    text = text.replace("[master]\n", f"[master]\nstop_time = {stop}\n", 1)
    if record:
        text = text[: text.index("[record]")] + f"[record]\ninterval = 0.05\nvariables = {record}\n"
    out = tmp_path / "variant.toml"
    out.write_text(text)
    return out


def _nominal(text: str) -> str:
    return text.replace("[components.controller]\n", '[components.controller]\nfmu = "@fmus/controller_nominal"\n', 1)


def test_a_present_optional_end_is_connected(tmp_path):
    """The paper's controller has `saturated`: its input follows the autopilot's flag, which the
    wind change at 20 s of the paper's line drives to 1 (tilt limit); its start value is 0."""
    path = _variant(tmp_path, lambda t: t.replace("v_a0 = 12.0", "v_a0 = 6.0"), stop=22.0,
                    record='["autopilot.saturated", "controller.saturated?"]')
    spec = load_system(path, {"reference.V": 6.0, "wind.w1_x": -3.0, "wind.w1_y": 2.0})
    with Simulation(spec) as sim:
        assert sim.notes == [] and any(str(c) == OPTIONAL for c in sim.spec.connections)
        table = sim.run()
    df = table.to_pandas()
    assert df["autopilot.saturated"].max() == 1.0
    assert df["controller.saturated"].max() == 1.0  # reached only through the connection
    assert b"windquad.dropped" not in table.schema.metadata


def test_an_absent_optional_end_is_dropped_and_said(tmp_path):
    spec = load_system(SIXDOF, {**NOMINAL, "master.stop_time": 0.5})
    report = check_report(spec)
    assert report.problems == [] and report.notes == [DROPPED]
    assert OPTIONAL in [str(c) for c in spec.connections]          # the file's spec keeps what it says
    assert OPTIONAL not in [str(c) for c in report.spec.connections]  # the run's leaves it out
    with Simulation(spec) as sim:
        assert sim.notes == [DROPPED]
        table = sim.run()
    assert table.schema.metadata[b"status"] == b"completed"
    assert read_provenance(table.schema)["dropped"] == [DROPPED]


@pytest.mark.slow
def test_the_cli_says_what_it_dropped(tmp_path):
    out = tmp_path / "run.parquet"
    result = windquad("simulate", SIXDOF, "--set", "controller.fmu=@fmus/controller_nominal", "--stop-time", "0.5",
                      "--out", out)
    assert result.returncode == 0, result.stderr
    assert f"note: {DROPPED}" in result.stderr
    assert read_provenance(pq.read_schema(out))["dropped"] == [DROPPED]
    check = windquad("check-interface", _variant(tmp_path, _nominal), "--role", "controller")
    assert check.returncode == 0, check.stdout
    assert f"note: {DROPPED}" in check.stdout


def test_without_question_mark_a_missing_end_is_an_error_naming_it(tmp_path):
    path = _variant(tmp_path, lambda t: t.replace("controller.saturated?", "controller.saturated"))
    spec = load_system(path, NOMINAL)
    with pytest.raises(SystemDescriptionError) as err:
        Simulation(spec)
    assert ("connection controller.saturated: component 'controller' (controller_nominal.fmu) has no variable "
            "'saturated'") in str(err.value)
    result = windquad("check-interface", _variant(tmp_path, lambda t: _nominal(t.replace("controller.saturated?",
                                                                                         "controller.saturated"))),
                      "--role", "controller")  # the same, from the command line, with no note
    assert result.returncode == 1 and "has no variable 'saturated'" in result.stdout
    assert "note:" not in result.stdout


@pytest.mark.parametrize("edit, message", [
    # "?" forgives only absence: an optional end that exists is checked like any other
    (lambda t: t.replace('"plant.x -> controller.x",', '"plant.x -> controller.x",\n    "controller.v_q -> plant.x?",'),
     "connection controller.v_q -> plant.x?: the target plant.x is an output, not an input (output-to-output)"),
    # an unknown component is a typo, not an absent variable
    (lambda t: t.replace("controller.saturated?", "controler.saturated?"),
     "connection controler.saturated: no component 'controler' (did you mean 'controller'?)"),
    # also on the end without "?", when the optional end is absent (the connection is not dropped)
    (lambda t: t.replace("autopilot.saturated -> controller.saturated?", "autopilt.saturated -> controller.saturated?"),
     "connection autopilt.saturated: no component 'autopilt' (did you mean 'autopilot'?)"),
])
def test_question_mark_does_not_hide_other_faults(tmp_path, edit, message):
    problems = check_report(load_system(_variant(tmp_path, edit), NOMINAL)).problems
    assert message in problems, problems


def test_a_parameter_the_swapped_controller_lacks_stays_an_error():
    spec = load_system(SIXDOF, {"controller.fmu": "@fmus/controller_py", "controller.freeze_on_saturation": True})
    problems = check_report(spec).problems
    assert any(p.startswith("component 'controller' parameter freeze_on_saturation: controller_py.fmu has no "
                            "variable 'freeze_on_saturation'") for p in problems), problems


@pytest.mark.slow
@pytest.mark.parametrize("controller, present", [("@fmus/controller", True), ("@fmus/controller_nominal", False)])
def test_optional_connections_round_trip_through_ssp(tmp_path, controller, present):
    out = tmp_path / "sixdof.ssp"
    result = windquad("export-ssp", SIXDOF, "-o", out, "--set", f"controller.fmu={controller}",
                      "--set", "master.stop_time=0.5")
    assert result.returncode == 0, result.stderr
    ssd = zipfile.ZipFile(out).read("SystemStructure.ssd").decode()
    assert f'<wq:OptionalConnection name="{OPTIONAL.replace(">", "&gt;")}"/>' in ssd
    assert ('endConnector="saturated"' in ssd) is present  # an SSP connection only where both ends exist
    a = load_experiment(SIXDOF, {"controller.fmu": controller, "master.stop_time": 0.5}).runs[0]
    b = load_experiment(out).runs[0]
    assert sorted(map(str, b.spec.connections)) == sorted(map(str, a.spec.connections))  # "?" included
    assert a.run_id == b.run_id
    assert check_report(b.spec).notes == ([] if present else [DROPPED])
    check = windquad("check-interface", out, "--role", "controller")
    assert check.returncode == 0, check.stdout
    assert (f"note: {DROPPED}" in check.stdout) is not present


@pytest.mark.slow
def test_an_ssp_annotation_cannot_add_a_connection_its_ssd_lacks(tmp_path):
    """An optional connection whose ends both exist must be an SSP connection too: otherwise
    other SSP tools would run a different system."""
    out = tmp_path / "sixdof.ssp"
    assert windquad("export-ssp", SIXDOF, "-o", out, "--set", "master.stop_time=0.5").returncode == 0
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(out) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                start = text.index('<ssd:Connection startElement="autopilot" startConnector="saturated"')
                data = (text[:start] + text[text.index("/>", start) + 2:]).encode()
            dst.writestr(item, data)
    with pytest.raises(SystemDescriptionError, match="not among the SSD's connections"):
        load_system(bad)


def test_a_question_mark_without_a_variable_is_listed_with_the_other_problems(tmp_path):
    """'controller.?' is one problem of the file, naming its connection; the file's other
    problems are listed with it, not hidden behind it."""
    path = _variant(tmp_path, lambda t: t.replace("controller.saturated?", "controller.?")
                    .replace('"plant.x -> controller.x",', '"plant.x -> controller.x",\n    "plant.y controller.y",'))
    with pytest.raises(SystemDescriptionError) as err:
        load_system(path)
    problems = err.value.problems
    assert any(p.startswith("connection 'autopilot.saturated -> controller.?': 'controller.?' is not of the form "
                            "component.variable") for p in problems), problems
    assert any("'plant.y controller.y' is not of the form" in p for p in problems), problems
