"""An FMU that declares canBeInstantiatedOnlyOncePerProcess = "true" (tools write it for
models with global state): two components of a system that load its one library would be two
instances in one process, which FMI forbids and which would share that state unseen. Refused
before anything is instantiated, naming the components and the FMU; one component of it runs."""

from __future__ import annotations

import shutil
import zipfile

import pytest

from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master import parse_system, run


def once_per_process(tmp_path, tiny_fmus, version: str):
    source = tiny_fmus[("gain", version)]
    out = tmp_path / f"gain_once_{version[0]}.fmu"
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'<CoSimulation modelIdentifier="wqtest_gain"',
                                    b'<CoSimulation modelIdentifier="wqtest_gain" '
                                    b'canBeInstantiatedOnlyOncePerProcess="true"', 1)
            dst.writestr(info, data)
    return out


def system(fmus: list, record: list[str]) -> dict:
    return {"components": {f"g{i}": {"fmu": str(f), "parameters": {"k": 2.0, "u": 1.0}} for i, f in enumerate(fmus)},
            "connections": [], "master": {"step": 0.5, "stop_time": 1.0}, "record": {"variables": record}}


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_two_components_of_an_fmu_instantiable_once_per_process_are_refused(tmp_path, tiny_fmus, version):
    fmu = once_per_process(tmp_path, tiny_fmus, version)
    with pytest.raises(SystemDescriptionError) as err:
        run(parse_system(system([fmu, fmu], ["g0.y"]), "t.toml"))
    assert err.value.problems == [
        f"components 'g0', 'g1': {fmu.name} declares canBeInstantiatedOnlyOncePerProcess = true: FMI allows "
        "one instance of it per process, and these would be 2 instances of it"]


def test_one_component_of_it_runs(tmp_path, tiny_fmus):
    fmu = once_per_process(tmp_path, tiny_fmus, "2.0")
    assert run(parse_system(system([fmu], ["g0.y"]), "t.toml")).table.column("g0.y").to_pylist() == [2.0] * 3
    other = shutil.copy(fmu, tmp_path / "gain_once_copy.fmu")  # another file: another library, its own state
    assert run(parse_system(system([fmu, other], ["g1.y"]), "t.toml")).table.column("g1.y").to_pylist() == [2.0] * 3
