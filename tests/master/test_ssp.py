"""SSP in and out: export validates against the SSP XSD, TOML -> SSP -> load gives the
same resolved system, run ids and results, experiments and campaigns extend an SSP,
SSPs in the shapes other tools write them are read, and malformed ones get clear
errors (never tracebacks)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from lxml import etree

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.cli.main import main
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.ssp.xml import schema_problems
from windquad_cosim.master.system.description import load_system
from windquad_cosim.paths import built_fmu, project_root

EXPERIMENTS = project_root() / "experiments"
STRAIGHT = EXPERIMENTS / "straight_line.toml"
SHORT = {"master.stop_time": 2.0}


def invoke(*args) -> object:
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="windquad")


@pytest.fixture(scope="module")
def line(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp") / "line.ssp"
    result = invoke("export-ssp", STRAIGHT, "-o", out)
    assert result.exit_code == 0, result.output
    return out


def final(spec) -> dict:
    with Simulation(spec) as sim:
        table = sim.run()
    return {c: table[c].to_pylist() for c in table.column_names}


# -- export ---------------------------------------------------------------------------------
def test_export_validates_against_the_ssp_schema_and_fmpy_reads_it(line):
    from fmpy.ssp.ssd import read_ssd

    with zipfile.ZipFile(line) as z:
        names = set(z.namelist())
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    assert {"SystemStructure.ssd", "resources/plant.fmu", "resources/wind.fmu", "resources/reference.fmu",
            "resources/controller.fmu"} <= names
    assert schema_problems(root, "SystemStructureDescription", "SystemStructure.ssd") == []
    ssd = read_ssd(str(line), validate=True)  # fmpy's own reader and schema accept it too
    assert sorted(c.name for c in ssd.system.elements) == ["controller", "plant", "reference", "wind"]
    assert len(ssd.system.connections) == 14
    text = etree.tostring(root).decode()
    for piece in ('type="com.windquad.master"', 'algorithm="gauss-seidel"', 'unit="m/s2"', 'kind="parameter"',
                  'name="plant.x"', 'baseStepSize="0.01"', 'stopTime="40.0"', '<ssv:Integer value="0"/>'):
        assert piece in text, piece


def test_round_trip_gives_the_same_system_run_ids_and_results(tmp_path):
    sets = ["--set", "controller.step_multiple=2", "--set", "master.algorithm=jacobi", "--set",
            "master.order=['wind', 'reference', 'controller', 'plant']", "--set", "master.stop_time=3.0",
            "--set", "controller.K_s_x=1.5", "--set", "master.extrapolation=linear"]
    out = tmp_path / "rt.ssp"
    assert invoke("export-ssp", STRAIGHT, "-o", out, *sets).exit_code == 0
    overrides = {"controller.step_multiple": 2, "master.algorithm": "jacobi", "master.stop_time": 3.0,
                 "master.order": ["wind", "reference", "controller", "plant"], "controller.K_s_x": 1.5,
                 "master.extrapolation": "linear"}
    a = load_experiment(STRAIGHT, overrides).runs[0]
    b = load_experiment(out).runs[0]
    assert a.run_id == b.run_id and a.fmu_sha256 == b.fmu_sha256
    for name, comp in a.spec.components.items():
        other = b.spec.components[name]
        assert (comp.parameters, comp.step_multiple, comp.fmi_version) == \
            (other.parameters, other.step_multiple, other.fmi_version)
    assert a.spec.master == b.spec.master and a.spec.connections == b.spec.connections
    assert a.spec.record == b.spec.record and a.spec.output_interval == b.spec.output_interval
    assert final(a.spec) == final(b.spec)


def test_fmi3_system_round_trips(tmp_path):
    out = tmp_path / "v3.ssp"
    toml = tmp_path / "v3.toml"
    toml.write_text(f'extends = "{STRAIGHT}"\n[system]\nfmi_version = "3.0"\n[master]\nstop_time = 1.0\n')
    assert invoke("export-ssp", toml, "-o", out).exit_code == 0
    a, b = load_experiment(toml).runs[0], load_experiment(out).runs[0]
    assert a.run_id == b.run_id
    assert {c.fmi_version for c in b.spec.components.values()} == {"3.0"}
    assert final(a.spec) == final(b.spec)


def test_simulate_and_check_interface_accept_an_archive_and_an_unpacked_ssd(line, tmp_path):
    result = invoke("simulate", line, "--algorithm", "jacobi", "--stop-time", "2")
    assert result.exit_code == 0, result.output
    assert "straight_line: completed" in result.output
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(line) as z:
        z.extractall(folder)
    result = invoke("simulate", folder / "SystemStructure.ssd", "--stop-time", "2")
    assert result.exit_code == 0, result.output
    result = invoke("check-interface", line)
    assert result.exit_code == 0 and "passes the interface check" in result.output, result.output
    result = invoke("check-interface", folder / "SystemStructure.ssd", "--role", "controller")
    assert result.exit_code == 0 and "controller compatible with its role" in result.output, result.output


def test_check_interface_of_an_ssp_lists_role_mismatches(tmp_path):
    toml = tmp_path / "swap.toml"  # a plant FMU standing where the controller should be
    toml.write_text('[components.controller]\nfmu = "@fmus/plant"\n[components.controller.parameters]\n'
                    'v_q = 0.0\ntau_psi = 0.0\nwind_x = 0.0\nwind_y = 0.0\n[master]\nstop_time = 1.0\n')
    out = tmp_path / "swap.ssp"
    assert invoke("export-ssp", toml, "-o", out).exit_code == 0
    result = invoke("check-interface", out)
    assert result.exit_code == 1
    assert "component 'controller' in the controller role: missing required output 'psi_d'" in result.output
    assert "'v_q' is an input; the controller contract needs an output" in result.output


@pytest.mark.slow
def test_export_is_byte_reproducible(line, tmp_path):
    """The same system gives the same archive, whenever it is written: no entry carries a clock
    time or a file's time (each entry's time is the fixed 1980-01-01)."""
    import time

    time.sleep(2.1)  # a zip's clock has two-second steps
    again = tmp_path / "again.ssp"
    assert invoke("export-ssp", STRAIGHT, "-o", again).exit_code == 0
    assert again.read_bytes() == line.read_bytes()
    with zipfile.ZipFile(again) as z:
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_export_refuses_a_connection_to_a_variable_the_fmu_lacks(tmp_path):
    from windquad_cosim.master.ssp.write import write_ssp
    spec = load_system(STRAIGHT)
    spec.components["controller"].fmu = built_fmu("plant", "2.0")
    with pytest.raises(SystemDescriptionError, match="controller.x_d: plant.fmu has no connector 'x_d'"):
        write_ssp(spec, tmp_path / "bad.ssp")
    assert not (tmp_path / "bad.ssp").exists()


def test_experiment_extends_an_ssp_with_a_design_and_overrides(line, tmp_path):
    body = """
[master]
stop_time = 2.0
[components.controller.parameters]
K_p_x = 2.0
[design]
method = "grid"
[design.values]
"wind.w0_x" = [0.0, 1.0]
"""
    over_ssp = tmp_path / "over_ssp.toml"
    over_ssp.write_text(f'extends = "{line}"\n' + body)
    over_toml = tmp_path / "over_toml.toml"
    over_toml.write_text(f'extends = "{STRAIGHT}"\n' + body)
    a, b = load_experiment(over_toml), load_experiment(over_ssp)
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs] and len(a.runs) == 2
    assert b.runs[1].spec.components["wind"].parameters["w0_x"] == 1.0
    assert b.runs[0].spec.components["controller"].parameters["K_p_x"] == 2.0


@pytest.mark.slow
def test_campaign_over_an_ssp_resumed_after_a_kill_behaves_as_over_toml(tmp_path):
    ssp = tmp_path / "line20.ssp"
    assert invoke("export-ssp", STRAIGHT, "-o", ssp, "--set", "master.stop_time=20.0").exit_code == 0
    body = """
[campaign]
name = "killed"
[design]
method = "lhs"
samples = 16
seed = 3
[design.ranges]
"wind.w0_x" = [0.0, 4.0]
"""
    path = tmp_path / "exp.toml"
    path.write_text(f'extends = "{ssp.name}"\n' + body)
    twin = tmp_path / "twin.toml"
    twin.write_text(f'extends = "{STRAIGHT}"\n[master]\nstop_time = 20.0\n' + body)
    out = tmp_path / "res"
    cmd = [sys.executable, "-m", "windquad_cosim", "run-campaign", str(path), "--workers", "1",
           "--out-dir", str(out), "--no-report"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    journal = out / "killed" / "runs"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(journal.glob("*.json"))) < 3:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = len(list(journal.glob("*.json")))
    assert 3 <= before < 16, "the campaign must be killed mid-way"
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert f"{16 - before} ran now" in again.stdout or f"{16 - before + 1} ran now" in again.stdout
    runs = pd.read_parquet(out / "killed" / "runs.parquet")
    assert len(runs) == 16 and (runs.status == "completed").all()
    assert set(runs.run_id) == {r.run_id for r in load_experiment(twin).runs}


# -- SSPs in the shapes other tools write -------------------------------------------------------
SSD_NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
          'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
          'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"')
VALUES = {"reference": {"shape": ("Integer", "0"), "V": ("Real", "12.0"), "chi": ("Real", "0.0")}}


def _connectors(model: str, units: bool, geometry: bool = False) -> str:
    from windquad_cosim.master.fmi.component import unpack
    out = []
    for v in unpack(built_fmu(model, "2.0")).md.modelVariables:
        if v.causality not in ("input", "output") or v.type != "Real":
            continue
        unit = f' unit="{v.unit}"' if units and v.unit else ""
        geo = '<ssd:ConnectorGeometry x="0.0" y="0.5"/>' if geometry else ""
        out.append(f'<ssd:Connector name="{v.name}" kind="{v.causality}"><ssc:Real{unit}/>{geo}</ssd:Connector>')
    return "<ssd:Connectors>" + "".join(out) + "</ssd:Connectors>"


def _ssv(values: dict, version: str = "1.0") -> str:
    body = "".join(f'<ssv:Parameter name="{n}"><ssv:{t} value="{v}"/></ssv:Parameter>' for n, (t, v) in values.items())
    return (f'<ssv:ParameterSet version="{version}" name="initialValues" '
            f'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
            f'<ssv:Parameters>{body}</ssv:Parameters></ssv:ParameterSet>')


def _connections() -> str:
    out = []
    for text in load_system(STRAIGHT).connections:
        out.append(f'<ssd:Connection startElement="{text.source.component}" startConnector="{text.source.variable}" '
                   f'endElement="{text.target.component}" endConnector="{text.target.variable}"/>')
    return "<ssd:Connections>" + "".join(out) + "</ssd:Connections>"


def _archive(path: Path, ssd: str, files: dict[str, str] | None = None, fmus=("plant", "wind", "reference",
                                                                              "controller")) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        for name, text in (files or {}).items():
            z.writestr(name, text)
        for m in fmus:
            z.write(built_fmu(m, "2.0"), f"resources/{m}.fmu")
    return path


def libcosim_shape(tmp_path: Path) -> Path:
    """Inline parameter sets, untyped-unit connectors, the step in the OSP annotation, no stop time."""
    comps = "".join(
        f'<ssd:Component name="{m}" source="resources/{m}.fmu">{_connectors(m, False)}'
        + (f'<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>{_ssv(VALUES[m])}'
           '</ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>' if m in VALUES else "")
        + "</ssd:Component>" for m in ("plant", "wind", "reference", "controller"))
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription name="osp-like" version="1.0" '
           f'{SSD_NS} xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
           f'<ssd:System name="cse" description="libcosim style"><ssd:Elements>{comps}</ssd:Elements>'
           f'{_connections()}</ssd:System><ssd:DefaultExperiment><ssd:Annotations>'
           '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
           '<osp:FixedStepAlgorithm baseStepSize="0.01"/></osp:Algorithm></ssc:Annotation>'
           '</ssd:Annotations></ssd:DefaultExperiment></ssd:SystemStructureDescription>')
    return _archive(tmp_path / "libcosim_shape.ssp", ssd)


def ecos_shape(tmp_path: Path) -> Path:
    """Separate .ssv files under ssv/, typed connectors with units, a default experiment."""
    comps = "".join(
        f'<ssd:Component name="{m}" source="resources/{m}.fmu" type="application/x-fmu-sharedlibrary">'
        f'{_connectors(m, True)}'
        + (f'<ssd:ParameterBindings><ssd:ParameterBinding source="ssv/initialValues_{m}.ssv"/>'
           '</ssd:ParameterBindings>' if m in VALUES else "")
        + "</ssd:Component>" for m in ("plant", "wind", "reference", "controller"))
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription name="ecos-like" version="1.0" '
           f'{SSD_NS}><ssd:System name="truck"><ssd:Elements>{comps}</ssd:Elements>{_connections()}</ssd:System>'
           '<ssd:DefaultExperiment startTime="0.0" stopTime="2.0"/></ssd:SystemStructureDescription>')
    return _archive(tmp_path / "ecos_shape.ssp", ssd, {f"ssv/initialValues_{m}.ssv": _ssv(v)
                                                         for m, v in VALUES.items()})


def omsimulator_shape(tmp_path: Path, mapping: str = "") -> Path:
    """SSP version 2.0, a system-level binding to resources/*.ssv with component.parameter names,
    a renaming parameter mapping, unit definitions, geometry, OMSimulator's own annotations."""
    comps = "".join(
        f'<ssd:Component name="{m}" type="application/x-fmu-sharedlibrary" source="resources/{m}.fmu" '
        f'implementation="CoSimulation">{_connectors(m, True, geometry=True)}'
        '<ssd:ElementGeometry x1="0" y1="0" x2="10" y2="10"/></ssd:Component>'
        for m in ("plant", "wind", "reference", "controller"))
    values = {f"reference.{n}": tv for n, tv in VALUES["reference"].items()}
    values["ref_speed"] = values.pop("reference.V")
    # with a mapping only the mapped values apply (SSP section 5, ParameterBinding): the others map to themselves
    mapping = mapping or ('<ssm:ParameterMapping version="1.0"><ssm:MappingEntry source="ref_speed" '
                          'target="reference.V"/>' + "".join(f'<ssm:MappingEntry source="{n}" target="{n}"/>'
                                                             for n in values if n != "ref_speed")
                          + '</ssm:ParameterMapping>')
    units = "".join(f'<ssc:Unit name="{u}"><ssc:BaseUnit {b}/></ssc:Unit>' for u, b in (
        ("m", 'm="1"'), ("m/s", 'm="1" s="-1"'), ("m/s2", 'm="1" s="-2"'), ("rad", 'rad="1"'),
        ("rad/s", 'rad="1" s="-1"'), ("N.m", 'kg="1" m="2" s="-2"')))
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription name="oms-like" version="2.0" '
           f'{SSD_NS} xmlns:oms="https://example.invalid/oms.xsd" generationTool="OMSimulator-like">'
           '<ssd:System name="root"><ssd:ParameterBindings><ssd:ParameterBinding source="resources/root.ssv">'
           '<ssd:ParameterMapping source="resources/root.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>'
           f'<ssd:Elements>{comps}</ssd:Elements>{_connections()}<ssd:Annotations>'
           '<ssc:Annotation type="org.openmodelica"><oms:Annotations><oms:SimulationInformation>'
           '<oms:FixedStepMaster description="oms-ma" stepSize="0.01"/></oms:SimulationInformation>'
           '</oms:Annotations></ssc:Annotation></ssd:Annotations></ssd:System>'
           f'<ssd:Units>{units}</ssd:Units><ssd:DefaultExperiment startTime="0.0" stopTime="2.0">'
           '<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations>'
           '<oms:SimulationInformation resultFile="x.mat"/></oms:Annotations></ssc:Annotation></ssd:Annotations>'
           '</ssd:DefaultExperiment></ssd:SystemStructureDescription>')
    ssm = ('<?xml version="1.0"?><ssm:ParameterMapping version="2.0" '
           'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
           'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">'
           + mapping.split(">", 1)[1])
    return _archive(tmp_path / "oms_shape.ssp", ssd, {"resources/root.ssv": _ssv(values, "2.0"),
                                                       "resources/root.ssm": ssm})


@pytest.mark.parametrize("shape", [libcosim_shape, ecos_shape, omsimulator_shape], ids=lambda f: f.__name__)
def test_ssps_written_by_other_tools_are_read(tmp_path, shape):
    ssp = shape(tmp_path)
    spec = load_system(ssp, SHORT)
    toml = load_system(STRAIGHT, SHORT)
    assert spec.components["reference"].parameters == toml.components["reference"].parameters
    assert sorted(map(str, spec.connections)) == sorted(map(str, toml.connections))
    assert spec.master.step == 0.01
    assert "plant.x" in {str(e) for e in spec.record}  # no recording stated: every output
    a, b = final(spec), final(toml)
    assert a["plant.x"][-1] == b["plant.x"][-1] and a["plant.y"][-1] == b["plant.y"][-1]
    result = invoke("simulate", ssp, "--stop-time", "2")
    assert result.exit_code == 0, result.output


# -- malformed SSPs: clear errors, never tracebacks -------------------------------------------
def _rewrite(src: Path, out: Path, edit=lambda s: s, drop=(), add=None) -> Path:
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(out, "w") as w:
        for info in z.infolist():
            if info.filename in drop:
                continue
            data = z.read(info.filename)
            if info.filename == "SystemStructure.ssd":
                data = edit(data.decode()).encode()
            w.writestr(info.filename, data)
        for name, text in (add or {}).items():
            w.writestr(name, text)
    return out


NESTED = ('<ssd:Elements><ssd:System name="inner"/>', '<ssd:Elements>')
MALFORMED = {
    "no_ssd": (dict(drop={"SystemStructure.ssd"}), "has no SystemStructure.ssd"),
    "schema": (dict(edit=lambda s: s.replace('version="1.0" generationTool', 'generationTool', 1)),
               "fails the SSP 1.0 schema"),
    "bad_xml": (dict(edit=lambda s: s[:-40]), "is not well-formed XML"),
    "missing_connector": (dict(edit=lambda s: s.replace('endConnector="wind_x"', 'endConnector="wind_xx"')),
                          "component 'plant' has no connector 'wind_xx' (did you mean 'wind_x'?)"),
    "missing_fmu": (dict(drop={"resources/wind.fmu"}), "its FMU 'resources/wind.fmu' is not in the archive"),
    "nested_system": (dict(edit=lambda s: s.replace(NESTED[1], NESTED[0], 1)),
                      "a nested system (ssd:System 'inner') is not supported"),
    "signal_dictionary": (dict(edit=lambda s: s.replace(
        "</ssd:Elements>", '<ssd:SignalDictionaryReference name="bus" dictionary="d"/></ssd:Elements>', 1)),
        "a signal dictionary reference ('bus') is not supported"),
    "connection_transformation_of_the_wrong_type": (dict(edit=lambda s: s.replace(
        'endConnector="wind_x"/>', 'endConnector="wind_x"><ssc:BooleanMappingTransformation><ssc:MapEntry '
        'source="true" target="false"/></ssc:BooleanMappingTransformation></ssd:Connection>', 1)),
        "a mapping applies to Boolean values, not Real"),
    "parameter_enumeration_mapping": (dict(edit=lambda s: s.replace(
        "</ssd:ParameterValues>", '</ssd:ParameterValues><ssd:ParameterMapping><ssm:ParameterMapping '
        'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" version="1.0">'
        '<ssm:MappingEntry source="V" target="V"><ssc:EnumerationMappingTransformation><ssc:MapEntry source="a" '
        'target="b"/></ssc:EnumerationMappingTransformation></ssm:MappingEntry>'
        '</ssm:ParameterMapping></ssd:ParameterMapping>', 1)),
        "an EnumerationMappingTransformation of a parameter (SSV has no Enumeration values windquad reads) is not "
        "supported"),
    "unit_mismatch": (dict(edit=lambda s: s.replace('<ssc:Real unit="m/s2"/>', '<ssc:Real unit="m"/>', 1)),
                      "(unit conversion is not supported)"),
    "path_traversal": (dict(add={"../evil.txt": "x"}), "would be written outside the extraction folder"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_ssps_get_clear_errors(line, tmp_path, case):
    how, expected = MALFORMED[case]
    bad = _rewrite(line, tmp_path / f"{case}.ssp", **how)
    for command in (["simulate", bad], ["check-interface", bad]):
        result = invoke(*command)
        assert result.exit_code == 1, (case, result.output)
        assert "Error:" in result.output and expected in result.output, (case, result.output)
        assert "Traceback" not in result.output
    with pytest.raises(SystemDescriptionError):
        load_system(bad)


def test_not_a_zip_and_a_folder_without_ssd(tmp_path):
    bad = tmp_path / "text.ssp"
    bad.write_text("not a zip")
    result = invoke("simulate", bad)
    assert result.exit_code == 1 and "is not a readable SSP archive" in result.output
    empty = tmp_path / "SystemStructure.ssd"
    empty.write_text("<a/>")
    result = invoke("simulate", empty)
    assert result.exit_code == 1 and "not an SSD: the root element is 'a'" in result.output


def test_export_ssp_takes_simulates_master_options(tmp_path):
    out = tmp_path / "options.ssp"
    result = invoke("export-ssp", STRAIGHT, "-o", out, "--stop-time", "3", "--step", "0.02", "--algorithm", "jacobi",
                    "--extrapolation", "linear")
    assert result.exit_code == 0, result.output
    spec = load_system(out)
    m = spec.master
    assert (m.stop_time, m.step, m.algorithm, m.extrapolation) == (3.0, 0.02, "jacobi", "linear")
    assert spec.output_interval == 0.02  # record.interval moved with --step, as simulate moves it
