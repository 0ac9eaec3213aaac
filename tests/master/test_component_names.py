"""Component names as SSP tools write them: any string. An endpoint quotes a
name that is not an identifier ('"Thrust Allocation".F1c', master/system/names.py)
in connections, --set, [record], design keys and the recorded columns; a name
never becomes part of a path. And a component whose FMU cannot run is one
problem, reported before anything that would follow from it."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
import zipfile

import pandas as pd
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master import run
from windquad_cosim.master.ssp.write import write_ssp
from windquad_cosim.master.system import (
    endpoint_text,
    load_system,
    parse_system,
    split_assignment,
    split_connection,
    split_endpoint,
)

ODD = ["Thrust Allocation", "../../x", "a/b", 'q"u\\ote', "a.b", "-> x", "x=1"]

# printable names (XML attributes and TOML strings carry them): letters, digits, punctuation, symbols, spaces
NAME = st.text(st.characters(whitelist_categories=("L", "N", "P", "S", "Zs")), min_size=1, max_size=12)
VARIABLE = st.text(st.characters(whitelist_categories=("L", "N", "P", "S", "Zs")), min_size=1, max_size=12)


def _toml_string(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)  # a JSON string of printable text is a TOML basic string


@pytest.mark.slow
@given(NAME, VARIABLE)
@settings(max_examples=500)
def test_any_component_and_variable_name_round_trip_through_an_endpoint(component, variable):
    text = endpoint_text(component, variable)
    assert split_endpoint(text) == (component, variable)
    if variable == variable.strip():  # (a connection and --set strip the spaces around their parts)
        if "->" not in variable:
            assert split_connection(f"{text} -> {text}") == (text, text)
        if "=" not in variable:
            assert split_assignment(f"{text}=2.5") == (text, "2.5")
    # in TOML, as a connection and as a table key
    doc = tomllib.loads(f"connections = [{_toml_string(text + ' -> ' + text)}]\n"
                        f"[components.{_toml_string(component)}]\nfmu = \"x\"\n")
    assert list(doc["components"]) == [component]
    assert doc["connections"] == [f"{text} -> {text}"]


@pytest.fixture(scope="module")
def gain_and_integrator(tiny_fmus):
    return str(tiny_fmus[("gain", "2.0")]), str(tiny_fmus[("integrator", "2.0")])


def _system(gain: str, integrator: str, source: str, target: str) -> dict:
    return {"components": {source: {"fmu": gain, "parameters": {"k": 3.0, "u": 2.0}}, target: {"fmu": integrator}},
            "connections": [f"{endpoint_text(source, 'y')} -> {endpoint_text(target, 'u')}"],
            "master": {"step": 0.5, "stop_time": 1.0},
            "record": {"variables": [endpoint_text(source, "y"), endpoint_text(target, "x")]}}


@given(NAME, NAME)
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_any_component_names_run_through_the_system_the_ssp_and_the_recording(
        tmp_path_factory, gain_and_integrator, source, target):
    if source == target:
        return
    tmp = tmp_path_factory.mktemp("names")
    spec = parse_system(_system(*gain_and_integrator, source, target), "names")
    via_ssp = load_system(write_ssp(spec, tmp / "names.ssp"))
    assert set(via_ssp.components) == {source, target}
    for s in (spec, via_ssp):
        table = run(s).table
        assert table.column_names == ["time", "step", endpoint_text(source, "y"), endpoint_text(target, "x")]
        pq.write_table(table, tmp / "series.parquet")
        back = pq.read_table(tmp / "series.parquet")
        assert back.column(endpoint_text(target, "x")).to_pylist() == [0.0, 3.0, 6.0]
    assert sorted(p.name for p in tmp.iterdir()) == ["names.ssp", "series.parquet"]  # no name made a path


def test_a_component_with_a_space_in_a_toml_system_connects_sets_and_records(tmp_path, gain_and_integrator):
    gain, integrator = gain_and_integrator
    path = tmp_path / "s.toml"
    path.write_text(f'''connections = ['"Thrust Allocation".y -> "../../x".u']
[master]
step = 0.5
stop_time = 1.0
[record]
variables = ['"Thrust Allocation".y', '"../../x".x']
[components."Thrust Allocation"]
fmu = "{gain}"
[components."Thrust Allocation".parameters]
u = 2.0
[components."../../x"]
fmu = "{integrator}"
''')
    spec = load_system(path, {'"Thrust Allocation".k': 5.0})  # --set's form
    df = run(spec).table.to_pandas()
    assert list(df.columns) == ["time", "step", '"Thrust Allocation".y', '"../../x".x']
    assert df['"../../x".x'].iloc[-1] == 10.0
    assert not (tmp_path.parent.parent / "x").exists()


@pytest.mark.slow
def test_the_cli_sets_a_quoted_component_and_writes_its_column(tmp_path, gain_and_integrator):
    gain, integrator = gain_and_integrator
    spec = _system(gain, integrator, "Thrust Allocation", "a=b")
    path = tmp_path / "s.toml"
    path.write_text(f'''connections = [{_toml_string(spec["connections"][0])}]
[master]
step = 0.5
stop_time = 1.0
[record]
variables = {json.dumps(spec["record"]["variables"])}
[components."Thrust Allocation"]
fmu = "{gain}"
[components."a=b"]
fmu = "{integrator}"
''')
    out = tmp_path / "out.parquet"
    done = subprocess.run([sys.executable, "-m", "windquad_cosim", "simulate", str(path), "--set",
                           '"Thrust Allocation".u=4', "--set", '"a=b".x0=1', "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    df = pd.read_parquet(out)
    assert df['"a=b".x'].tolist() == [1.0, 5.0, 9.0]


@pytest.mark.slow
def test_a_campaign_sweeps_a_parameter_of_a_quoted_component(tmp_path, gain_and_integrator):
    from windquad_cosim.campaign.experiment import load_experiment
    from windquad_cosim.campaign.runner import CampaignOptions, run_campaign

    gain, integrator = gain_and_integrator
    exp = tmp_path / "exp.toml"
    exp.write_text(f'''connections = ['"Thrust Allocation".y -> i.u']
[campaign]
name = "quoted"
[master]
step = 0.5
stop_time = 1.0
[record]
variables = ['i.x']
[components."Thrust Allocation"]
fmu = "{gain}"
[components."Thrust Allocation".parameters]
u = 1.0
[components.i]
fmu = "{integrator}"
[design]
method = "grid"
[design.values]
'"Thrust Allocation".k' = [1.0, 3.0]
''')
    result = run_campaign(load_experiment(exp), CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    runs = pd.read_parquet(result.directory / "runs.parquet").sort_values('"Thrust Allocation".k')
    assert list(runs.status) == ["completed"] * 2
    assert '"Thrust Allocation".fmu_sha256' in runs.columns
    series = pd.read_parquet(result.directory / "timeseries")
    final = series.groupby("run_id")["i.x"].last()
    assert [final[r] for r in runs.run_id] == [1.0, 3.0]


# -- root causes first ---------------------------------------------------------------------------

def test_an_fmu_that_cannot_run_is_one_problem_not_a_cascade(tmp_path, gain_and_integrator):
    gain, integrator = gain_and_integrator
    spec = parse_system(_system(gain, integrator, "Thrust Allocation", "i"), "root")
    ssp = write_ssp(spec, tmp_path / "root.ssp")
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename.endswith("gain.fmu"):  # the same FMU, declaring an FMI version nobody runs
                inner = tmp_path / "inner.fmu"
                inner.write_bytes(data)
                with zipfile.ZipFile(inner) as z:
                    md = z.read("modelDescription.xml").replace(b'fmiVersion="2.0"', b'fmiVersion="4.0"')
                    files = {i.filename: z.read(i) for i in z.infolist() if i.filename != "modelDescription.xml"}
                with zipfile.ZipFile(inner, "w") as z:
                    z.writestr("modelDescription.xml", md)
                    for name, body in files.items():
                        z.writestr(name, body)
                data = inner.read_bytes()
            dst.writestr(item, data)
    with pytest.raises(SystemDescriptionError) as err:
        load_system(broken)
    problems = err.value.problems
    assert len(problems) == 1, problems
    assert problems[0].startswith("component 'Thrust Allocation': ") and "fmiVersion '4.0' is not supported" \
        in problems[0]


def test_an_unknown_component_in_a_connection_is_one_problem(gain_and_integrator):
    gain, integrator = gain_and_integrator
    data = _system(gain, integrator, "g", "i")
    data["connections"] = ["missing.y -> i.u"]
    with pytest.raises(SystemDescriptionError) as err:
        run(parse_system(data, "typo"))
    assert err.value.problems == ["connection missing.y: no component 'missing'"]


def test_an_unknown_component_named_by_many_connections_is_one_problem(gain_and_integrator):
    gain, integrator = gain_and_integrator
    data = _system(gain, integrator, "g", "i")
    data["connections"] = [f'"Thrust Allocation".y{k} -> i.u' for k in range(30)]
    data["record"]["variables"].append('"Thrust Allocation".y0')
    with pytest.raises(SystemDescriptionError) as err:
        run(parse_system(data, "typo"))
    unknown = [p for p in err.value.problems if "no component" in p]
    assert unknown == ["connection \"Thrust Allocation\".y0: no component 'Thrust Allocation'"]
