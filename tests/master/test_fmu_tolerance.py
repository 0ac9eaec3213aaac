"""The FMU's own tolerance: fmi2SetupExperiment and fmi3EnterInitializationMode
get the relative tolerance the FMU's DefaultExperiment declares, as fmpy gives
it; a component's relative_tolerance overrides it (a number, or "none"); the run's
provenance records it. tests/fmus/tolerant integrates more finely the smaller
the tolerance it is given, and reports it (tolerance_used)."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest

from tests.support.builds import TEST_FMU_DIR, TEST_MODELS_DIR
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.fmubuild.build import build_fmu
from windquad_cosim.master import parse_system, run
from windquad_cosim.master.execution.provenance import read_provenance


@pytest.fixture(scope="module")
def tolerant():
    return {v: str(build_fmu(TEST_MODELS_DIR / "tolerant", v, TEST_FMU_DIR).resolve()) for v in ("1.0", "2.0", "3.0")}


def _run(fmu: str, **component):
    spec = parse_system({"components": {"t": {"fmu": fmu, **component}}, "master": {"step": 0.1, "stop_time": 1.0},
                         "record": {"variables": ["t.x", "t.tolerance_used"]}}, "tolerance")
    return run(spec).table


def _agree(ours, theirs) -> None:
    # fmpy steps by h = t[k+1] - t[k], one ulp off 0.1 at times, and the FMU divides h into sub-steps:
    # rounding apart, the same; a tolerance the FMU did not get changes x by 1e-5 or more
    np.testing.assert_allclose(ours, theirs, rtol=1e-14, atol=0)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_the_declared_tolerance_reaches_the_fmu_as_fmpy_gives_it(tolerant, version):
    table = _run(tolerant[version])
    assert set(table.column("t.tolerance_used").to_pylist()) == {1e-4}
    theirs = fmpy.simulate_fmu(tolerant[version], stop_time=1.0, output_interval=0.1, output=["x"])
    _agree(table.column("t.x").to_numpy(), theirs["x"])
    fmus = read_provenance(table.schema)["fmus"]
    assert fmus["t"]["relative_tolerance"] == 1e-4


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_components_relative_tolerance_overrides_the_declared_one(tolerant, version):
    table = _run(tolerant[version], relative_tolerance=1e-6)
    assert set(table.column("t.tolerance_used").to_pylist()) == {1e-6}
    theirs = fmpy.simulate_fmu(tolerant[version], stop_time=1.0, output_interval=0.1, output=["x"],
                               relative_tolerance=1e-6)
    _agree(table.column("t.x").to_numpy(), theirs["x"])
    default = _run(tolerant[version]).column("t.x").to_pylist()[-1]
    finer = table.column("t.x").to_pylist()[-1]
    assert abs(finer - np.exp(-1.0)) < abs(default - np.exp(-1.0))  # the result depends on it
    assert read_provenance(table.schema)["fmus"]["t"]["relative_tolerance"] == 1e-6


def test_relative_tolerance_none_gives_the_fmu_no_tolerance(tolerant):
    table = _run(tolerant["2.0"], relative_tolerance="none")
    assert set(table.column("t.tolerance_used").to_pylist()) == {0.0}
    assert table.column("t.x").to_pylist()[-1] == pytest.approx(0.9 ** 10)  # one Euler step per doStep
    assert read_provenance(table.schema)["fmus"]["t"]["relative_tolerance"] is None


def test_fmi1_has_no_tolerance_to_give(tolerant):
    table = _run(tolerant["1.0"])
    assert set(table.column("t.tolerance_used").to_pylist()) == {0.0}
    assert read_provenance(table.schema)["fmus"]["t"]["relative_tolerance"] is None


@pytest.mark.parametrize("bad", [0.0, -1e-6, "tight", True])
def test_a_bad_relative_tolerance_is_refused_naming_the_component(tolerant, bad):
    with pytest.raises(SystemDescriptionError, match="component 't': relative_tolerance must be a positive number"):
        _run(tolerant["2.0"], relative_tolerance=bad)


def test_relative_tolerance_round_trips_through_an_ssp(tolerant, tmp_path):
    from windquad_cosim.master.ssp.write import write_ssp
    from windquad_cosim.master.system import load_system

    for setting in (1e-6, "none"):
        spec = parse_system({"components": {"t": {"fmu": tolerant["2.0"], "relative_tolerance": setting}},
                             "master": {"step": 0.1, "stop_time": 1.0},
                             "record": {"variables": ["t.tolerance_used"]}}, "tolerance")
        again = load_system(write_ssp(spec, tmp_path / f"t{setting}.ssp"))
        assert again.components["t"].relative_tolerance == setting
        assert set(run(again).table.column("t.tolerance_used").to_pylist()) == {1e-6 if setting != "none" else 0.0}


def test_a_relative_tolerance_given_to_an_fmi1_component_is_refused_not_ignored(tolerant):
    # FMI 1.0 co-simulation has no tolerance argument: a number set for it could not reach the FMU
    with pytest.raises(SystemDescriptionError) as err:
        _run(tolerant["1.0"], relative_tolerance=1e-6)
    assert err.value.problems == ["component 't': relative_tolerance = 1e-06: tolerant.fmu is FMI 1.0, whose "
                                  "co-simulation has no tolerance argument (leave it out, or \"none\")"]
    assert set(_run(tolerant["1.0"], relative_tolerance="none").column("t.tolerance_used").to_pylist()) == {0.0}
