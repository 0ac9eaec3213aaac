"""Names as modelling tools write them. In FMI 1.0 and 2.0 a variable name is
an opaque string (`p_Crane.e[1]`, `der(x)`, spaces and quotes): a name the FMU
has whole is that variable; only a name it does not have is read as an element
of an FMI 3.0 array. tests/fmus/names declares such names (fmi_name)."""

from __future__ import annotations

import pandas as pd
import pytest

from tests.support.builds import TEST_FMU_DIR, TEST_MODELS_DIR
from windquad_cosim.errors import ExitReason, SystemDescriptionError
from windquad_cosim.fmubuild.build import build_fmu
from windquad_cosim.master import run
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.system.description import load_system

GAIN = "gain \"k\" of 'Act'"


@pytest.fixture(scope="module")
def names_fmus() -> dict[str, str]:
    """'n1.0' -> the names FMU built as FMI 1.0, 'i1.0' -> the integrator, ..."""
    return {f"{m[0]}{v}": str(build_fmu(TEST_MODELS_DIR / m, v, TEST_FMU_DIR).resolve())
            for v in ("1.0", "2.0", "3.0") for m in ("names", "integrator")}


def _names(names_fmus, version):
    return names_fmus[f"n{version}"]


def _toml(tmp_path, names_fmu, integrator_fmu) -> str:
    path = tmp_path / "names.toml"
    path.write_text(f'''
connections = ["n.Act_Limits[1] -> i.u"]
[master]
step = 0.5
stop_time = 2.0
[record]
variables = ["n.Act_Limits[1]", "n.der(x)", "i.x"]
[components.n]
fmu = "{names_fmu}"
[components.n.parameters]
"p_Crane.e[1]" = 2.0
"p_Crane.e[2]" = 0.5
"gain \\"k\\" of 'Act'" = 3.0
[components.i]
fmu = "{integrator_fmu}"
''')
    return str(path)


@pytest.mark.parametrize("version", ["1.0", "2.0"])
def test_a_scalar_named_like_an_element_is_connected_set_and_recorded(tmp_path, names_fmus, version):
    spec = load_system(_toml(tmp_path, _names(names_fmus, version), names_fmus[f"i{version}"]))
    outcome = run(spec)
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    df = outcome.table.to_pandas()
    assert list(df.columns) == ["time", "step", "n.Act_Limits[1]", "n.der(x)", "i.x"]
    assert set(df["n.Act_Limits[1]"]) == {7.5} and set(df["n.der(x)"]) == {1.5}
    assert df["i.x"].iloc[-1] == pytest.approx(15.0)
    fields = outcome.table.schema.field("n.der(x)").metadata
    assert b"u1 - u2" in fields[b"description"]


def test_a_whole_name_is_read_and_set_after_initialisation(tmp_path, names_fmus):
    spec = load_system(_toml(tmp_path, _names(names_fmus, "2.0"), names_fmus["i2.0"]))
    spec.connections.clear()
    with Simulation(spec) as sim:
        sim.initialize()
        sim.set("n.p_Crane.e[2]", 1.0)  # an unconnected input, by its whole name
        sim.step()
        assert sim.get("n.Act_Limits[1]") == 9.0 and sim.get(f"n.{GAIN}") == 3.0


def test_a_missing_name_is_one_problem_naming_the_whole_name(tmp_path, names_fmus):
    spec = load_system(_toml(tmp_path, _names(names_fmus, "2.0"), names_fmus["i2.0"]))
    spec.record[:] = [type(spec.record[0])("n", "Act_Limits[2]")]
    with pytest.raises(SystemDescriptionError) as err:
        run(spec)
    assert err.value.problems == ["recorded variable n.Act_Limits[2]: component 'n' (names.fmu) has no variable "
                                  "'Act_Limits' (did you mean 'Act_Limits[1]'?)"]


def test_element_indexing_still_reads_an_fmi3_array(tmp_path, names_fmus):
    # the FMI 3.0 build has the same scalar names: they stay whole names there too
    spec = load_system(_toml(tmp_path, _names(names_fmus, "3.0"), names_fmus["i3.0"]))
    df = run(spec).table.to_pandas()
    assert set(df["n.Act_Limits[1]"]) == {7.5}


@pytest.mark.slow
def test_a_campaign_sweeps_a_parameter_with_quotes_and_spaces_in_its_name(tmp_path, names_fmus):
    from windquad_cosim.campaign.experiment import load_experiment
    from windquad_cosim.campaign.runner import CampaignOptions, run_campaign

    system = _toml(tmp_path, _names(names_fmus, "2.0"), names_fmus["i2.0"])
    exp = tmp_path / "exp.toml"
    exp.write_text(f'extends = "{system}"\n[campaign]\nname = "names"\n[design]\nmethod = "grid"\n'
                   '[design.values]\n"n.gain \\"k\\" of \'Act\'" = [1.0, 2.0]\n"n.p_Crane.e[1]" = [0.0, 1.0]\n')
    result = run_campaign(load_experiment(exp), CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    runs = pd.read_parquet(result.directory / "runs.parquet")
    assert list(runs.status) == ["completed"] * 4
    assert {f"n.{GAIN}", "n.p_Crane.e[1]"} <= set(runs.columns)
    series = pd.read_parquet(result.directory / "timeseries")
    final = series.groupby("run_id")["n.Act_Limits[1]"].last()
    expected = {rid: k * (e1 + 0.5) for rid, k, e1 in zip(runs.run_id, runs[f"n.{GAIN}"], runs["n.p_Crane.e[1]"])}
    assert {str(r): v for r, v in final.items()} == pytest.approx({str(r): v for r, v in expected.items()})
