"""Every key of a system or experiment file is honoured or refused: the declared
schema (master/system/schema.py, campaign/experiment.py), and a property-based test that
random mutations of the project's own files are accepted and run, or refused with
the project's error naming the place, never a traceback."""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import fields
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from windquad_cosim.campaign.experiment import EXPERIMENT, load_experiment
from windquad_cosim.campaign.metrics import MetricSettings
from windquad_cosim.errors import WindquadError
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.system.description import MasterSettings, load_system
from windquad_cosim.master.system.schema import MASTER
from windquad_cosim.paths import project_root

REPO_ROOT = project_root()

EXPERIMENTS = REPO_ROOT / "experiments"


def write(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'extends = "{EXPERIMENTS / "systems" / "windquad.toml"}"\n' + text)
    return path


@pytest.mark.parametrize("text, expected", [
    ("[desing]\nmethod = 'grid'\n", "unknown key 'desing' (did you mean 'design'?)"),
    ("[masterr]\nstep = 0.01\n", "unknown key 'masterr' (did you mean 'master'?)"),
    ("conections = []\n", "unknown key 'conections' (did you mean 'connections'?)"),
    ("[record]\nintervall = 0.1\n", "unknown key 'record.intervall' (did you mean 'interval'?)"),
    ("[master]\nstpe = 0.1\n", "unknown key 'master.stpe' (did you mean 'step'?)"),
    ("[components.plant]\nfmuu = 'x'\n", "unknown key 'components.plant.fmuu' (did you mean 'fmu'?)"),
    ("[design]\nmethod = 'grid'\n[design.valuez]\n", "unknown key 'design.valuez' (did you mean 'values'?)"),
    ("components = 5\n", "components must be a table of components, got 5"),
    ("record = { variables = 5 }\n", "record.variables must be a list of 'comp.variable' strings, got 5"),
    ('connections = "a.x -> b.u"\n', "connections must be a list of 'comp.output -> comp.input' strings"),
    ("[master]\nstep = 'fast'\n", "master.step must be a number, got 'fast'"),
    ("[master]\nstep = true\n", "master.step must be a number, got True"),
    ("[components.wind.parameters]\nw0_x = { a = 1 }\n", "components.wind.parameters.w0_x must be a number, boolean"),
    ("[campaign]\nname = 5\n", "campaign.name must be a string, got 5"),
])
def test_every_unknown_key_and_wrong_type_is_refused_by_its_place(tmp_path, text, expected):
    with pytest.raises(WindquadError) as info:
        load_experiment(write(tmp_path, text))
    assert expected in str(info.value)
    assert str(tmp_path / "exp.toml") in str(info.value), "the message names the file"


def test_extends_must_name_a_toml_file(tmp_path):
    for value, expected in (("5", "extends must be a string, got 5"), (f'"{tmp_path}"', "is a directory"),
                            ('"nope.toml"', "does not exist")):
        path = tmp_path / "e.toml"
        path.write_text(f"extends = {value}\n")
        with pytest.raises(WindquadError, match=expected):
            load_experiment(path)


def test_a_system_file_refuses_an_experiment_table(tmp_path):
    path = write(tmp_path, "[design]\nmethod = 'grid'\n")
    with pytest.raises(WindquadError, match="'design' belongs to an experiment"):
        load_system(path)


def test_the_schema_lists_every_setting_of_the_master_and_the_metrics():
    """The declared schema cannot drift from the dataclasses it guards."""
    assert set(MASTER.fields) == {f.name for f in fields(MasterSettings)}
    assert set(EXPERIMENT.fields["metrics"].fields) == {f.name for f in fields(MetricSettings)}


@pytest.mark.slow
def test_every_project_file_conforms():
    import tomllib

    from windquad_cosim.campaign.benchmark import benchmark_entries, read_benchmark

    for path in sorted(EXPERIMENTS.rglob("*.toml")):
        if "benchmark" in tomllib.loads(path.read_text()):  # a benchmark: every campaign of it an experiment
            benchmark_entries(read_benchmark(path))
        else:
            load_experiment(path)


# -- property-based: random mutations of the project's own files --------------------------

BASES = [EXPERIMENTS / "straight_line.toml", EXPERIMENTS / "paper_sinusoid.toml",
         EXPERIMENTS / "robustness_gust.toml"]
JUNK = st.one_of(st.integers(-2**70, 2**70), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
                 st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=3),
                 st.dictionaries(st.text(min_size=1, max_size=4), st.integers(), max_size=2))


def _paths(data, prefix=()):
    for key, value in data.items():
        yield prefix + (key,)
        if isinstance(value, dict):
            yield from _paths(value, prefix + (key,))


@st.composite
def mutated(draw):
    base = draw(st.sampled_from(BASES))
    data = tomllib.loads(base.read_text())
    data["extends"] = str((base.parent / data["extends"]).resolve())
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(data))
        target = draw(st.sampled_from(paths))
        parent = data
        for key in target[:-1]:
            parent = parent[key]
        kind = draw(st.sampled_from(["drop", "retype", "unknown", "number"]))
        if kind == "drop":
            del parent[target[-1]]
        elif kind == "retype":
            parent[target[-1]] = draw(JUNK)
        elif kind == "unknown":
            parent[target[-1] + draw(st.sampled_from(["x", "_", "s"]))] = draw(JUNK)
        else:
            parent[target[-1]] = draw(st.sampled_from([0, -1, 1e308, -1e-300, 2**63, 1e-9, 7]))
    return data


def _toml(data, prefix="") -> str:
    import json
    scalars, tables = [], []
    for key, value in data.items():
        name = json.dumps(str(key))
        if isinstance(value, dict):
            tables.append((prefix + name, value))
        else:
            scalars.append(f"{name} = {_value(value)}")
    out = ([f"[{prefix[:-1]}]"] if prefix else []) + scalars
    for name, value in tables:
        out.append(_toml(value, name + "."))
    return "\n".join(out)


def _value(v) -> str:
    import json
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v) if -2**63 <= v < 2**63 else json.dumps(str(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=mutated())
def test_a_mutated_file_runs_or_is_refused_by_its_place(tmp_path, data):
    path = tmp_path / "mutant.toml"
    path.write_text(_toml(data))
    try:
        exp = load_experiment(path)
    except WindquadError as exc:
        assert str(path) in str(exc) or "mutant" in str(exc) or "component" in str(exc) or "design" in str(exc), \
            f"the message names no place: {exc}"
        return
    spec = copy.deepcopy(exp.runs[0].spec)
    try:
        with Simulation(spec) as sim:  # a few steps: accepted means it runs
            sim.initialize()
            for _ in range(5):
                if not sim.step():
                    break
    except WindquadError:
        pass  # refused by the FMU with the project's error: a message, not a traceback
