"""The capability flags an FMU of another tool declares are honoured: one that cannot take a
varying communication step (canHandleVariableCommunicationStepSize = false, as fixed-step
exports declare) is refused by the adaptive step control, naming the component and the flag,
and still runs on the fixed grid; FMI 1.0's flags are read from its Capabilities element
(fmpy leaves them at their defaults)."""

from __future__ import annotations

import zipfile

import pytest

from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.fmubuild.build import build_fmu
from windquad_cosim.master import RunSettings, parse_system, run
from windquad_cosim.master.fmi import capability, unpack
from windquad_cosim.paths import project_root


def with_flag(source, out, flag: str, value: str):
    """A copy of a project-built FMU whose modelDescription sets the co-simulation flag."""
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                for old in (f'{flag}="true"', f'{flag}="false"'):
                    text = text.replace(old, f'{flag}="{value}"')
                if f'{flag}="{value}"' not in text:
                    text = text.replace('<CoSimulation modelIdentifier="wqtest_gain"',
                                        f'<CoSimulation modelIdentifier="wqtest_gain" {flag}="{value}"', 1)
                data = text.encode()
            dst.writestr(info, data)
    return out


def gain(tmp_path, tiny_fmus, version: str):
    if version == "1.0":
        return build_fmu(project_root() / "tests" / "fmus" / "gain", "1.0", tmp_path / "build")
    return tiny_fmus[("gain", version)]


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_the_flags_are_read_in_every_fmi_version(tmp_path, tiny_fmus, version):
    source = gain(tmp_path, tiny_fmus, version)
    assert capability(unpack(source), "canHandleVariableCommunicationStepSize") is True
    fixed = with_flag(source, tmp_path / "fixed.fmu", "canHandleVariableCommunicationStepSize", "false")
    assert capability(unpack(fixed), "canHandleVariableCommunicationStepSize") is False
    once = with_flag(source, tmp_path / "once.fmu", "canBeInstantiatedOnlyOncePerProcess", "true")
    assert capability(unpack(once), "canBeInstantiatedOnlyOncePerProcess") is True


def adaptive_system(fmu, step_control: str) -> dict:
    return {"components": {"g": {"fmu": str(fmu), "parameters": {"k": 2.0, "u": 1.0}}}, "connections": [],
            "master": {"step": 0.25, "stop_time": 1.0, "step_control": step_control, "error_variables": ["g.y"]},
            "record": {"variables": ["g.y"], "interval": 0.25}}


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_an_fmu_that_needs_one_step_size_is_refused_by_the_adaptive_step_and_runs_fixed(tmp_path, tiny_fmus,
                                                                                        version):
    fixed = with_flag(tiny_fmus[("gain", version)], tmp_path / "fixed_step.fmu",
                      "canHandleVariableCommunicationStepSize", "false")
    with pytest.raises(SystemDescriptionError) as err:
        run(parse_system(adaptive_system(fixed, "adaptive"), "t.toml"), RunSettings())
    assert ("component 'g': fixed_step.fmu declares canHandleVariableCommunicationStepSize = false: it needs "
            "one communication step size, which the adaptive step control varies") in err.value.problems
    outcome = run(parse_system(adaptive_system(fixed, "fixed"), "t.toml"))
    assert outcome.table.column("g.y").to_pylist() == [2.0] * 5


def test_two_components_of_an_fmi1_fmu_instantiable_once_per_process_are_refused(tmp_path, tiny_fmus):
    once = with_flag(gain(tmp_path, tiny_fmus, "1.0"), tmp_path / "once1.fmu",
                     "canBeInstantiatedOnlyOncePerProcess", "true")
    data = {"components": {"a": {"fmu": str(once)}, "b": {"fmu": str(once)}}, "connections": [],
            "master": {"step": 0.5, "stop_time": 1.0}, "record": {"variables": []}}
    with pytest.raises(SystemDescriptionError, match="components 'a', 'b': once1.fmu declares "
                                                     "canBeInstantiatedOnlyOncePerProcess = true"):
        run(parse_system(data, "t.toml"))
