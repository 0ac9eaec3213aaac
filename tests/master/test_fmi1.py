"""FMI 1.0 co-simulation: FMUs the framework builds as 1.0 (fmus/framework/fmi1.c,
fmubuild.description.fmi1_model_description) run in the master through fmpy's
FMU1Slave, alone (agreeing with fmpy's simulate_fmu exactly), in the windquad
system, in an SSP and in a campaign."""

from __future__ import annotations

import ctypes

import fmpy
import numpy as np
import pandas as pd
import pytest

from tests.support.builds import TEST_FMU_DIR, TEST_MODELS_DIR
from windquad_cosim.errors import ExitReason
from windquad_cosim.fmubuild.build import build_fmu
from windquad_cosim.master import run
from windquad_cosim.master.execution.provenance import read_provenance
from windquad_cosim.master.fmi.component import Component, InstancePool, unpack
from windquad_cosim.master.ssp.write import write_ssp
from windquad_cosim.master.system.description import load_system, merge, parse_system, read_toml
from windquad_cosim.paths import fmu_build_dir, models_dir, project_root

STRAIGHT = project_root() / "experiments" / "straight_line.toml"
WINDQUAD = ("plant", "wind", "reference", "controller")


@pytest.fixture(scope="module")
def fmi1_tests() -> dict[str, str]:
    return {m: str(build_fmu(TEST_MODELS_DIR / m, "1.0", TEST_FMU_DIR).resolve()) for m in ("gain", "integrator")}


@pytest.fixture(scope="module")
def fmi1_windquad():
    for m in WINDQUAD:
        for v in ("1.0", "2.0"):
            build_fmu(models_dir() / m, v, fmu_build_dir())


def _spec(components: dict, connections=(), record=(), step=0.1, stop=1.0, **master):
    return parse_system({"components": components, "connections": list(connections),
                         "master": {"step": step, "stop_time": stop, **master},
                         "record": {"variables": list(record)}}, "test")


def test_a_built_fmi1_fmu_is_a_schema_valid_co_simulation_fmu(fmi1_tests):
    md = fmpy.read_model_description(fmi1_tests["integrator"], validate=True)
    assert md.fmiVersion == "1.0" and md.coSimulation.modelIdentifier == "wqtest_integrator"
    causality = {v.name: v.causality for v in md.modelVariables}
    assert causality == {"u": "input", "x": "output", "x0": "parameter", "fail_at": "parameter",
                         "discard_at": "parameter"}


@pytest.mark.parametrize("kernel", ["native", "python"])
def test_an_fmi1_integrator_agrees_with_fmpy_simulate_fmu_exactly(fmi1_tests, kernel):
    values = {"u": 0.37, "x0": 1.25}
    spec = _spec({"i": {"fmu": fmi1_tests["integrator"], "parameters": values}}, record=["i.x"], step=0.01,
                 stop=1.0, kernel=kernel)
    outcome = run(spec)
    assert outcome.status is ExitReason.COMPLETED and outcome.loop == kernel
    ours = outcome.table.column("i.x").to_numpy()
    theirs = fmpy.simulate_fmu(fmi1_tests["integrator"], stop_time=1.0, step_size=0.01, output_interval=0.01,
                               start_values=values, output=["x"])
    assert len(ours) == len(theirs) == 101
    np.testing.assert_array_equal(ours, theirs["x"])
    assert ours[-1] == pytest.approx(1.25 + 0.37)


def test_fmi1_components_connect_and_the_provenance_says_fmi1(fmi1_tests):
    spec = _spec({"g": {"fmu": fmi1_tests["gain"], "parameters": {"k": 3.0, "u": 2.0}},
                  "i": {"fmu": fmi1_tests["integrator"]}}, ["g.y -> i.u"], ["g.y", "i.x"])
    outcome = run(spec)
    df = outcome.table.to_pandas()
    assert list(df["g.y"]) == [6.0] * 11
    assert df["i.x"].iloc[-1] == pytest.approx(6.0)
    fmus = read_provenance(outcome.table.schema)["fmus"]
    assert {f["fmi_version"] for f in fmus.values()} == {"1.0"}


def test_fmi1_reused_instances_reset_through_fmiResetSlave(fmi1_tests):
    spec = _spec({"i": {"fmu": fmi1_tests["integrator"], "parameters": {"u": 1.0}}}, record=["i.x"])
    pool = InstancePool()
    try:
        first = run(spec, pool=pool).table.column("i.x").to_pylist()
        again = run(spec, pool=pool).table.column("i.x").to_pylist()
    finally:
        pool.close()
    assert first == again and first[-1] == pytest.approx(1.0)


def test_an_fmi1_error_names_the_component_the_call_and_the_fmus_message(fmi1_tests):
    spec = _spec({"i": {"fmu": fmi1_tests["integrator"], "parameters": {"u": 1.0, "fail_at": 0.5}}},
                 record=["i.x"])
    outcome = run(spec)
    text = outcome.message
    assert outcome.status is ExitReason.ERROR and text.startswith("i: fmiDoStep returned error at t=0.5 s")
    assert "injected failure at t=0.5" in text  # the FMU's own log reached the component


def test_an_fmi1_discard_ends_the_run_discarded(fmi1_tests):
    spec = _spec({"i": {"fmu": fmi1_tests["integrator"], "parameters": {"u": 1.0, "discard_at": 0.5}}},
                 record=["i.x"])
    outcome = run(spec)
    assert outcome.status is ExitReason.DISCARDED and "doStep returned discard" in outcome.message


def test_fmi1_booleans_and_integers_are_set_and_read_as_chars_and_ints(fmi1_windquad):
    fmu = unpack(fmu_build_dir() / "fmi1" / "controller.fmu")
    kinds = {v.type for v in fmu.md.modelVariables}
    assert {"Boolean", "Integer"} <= kinds
    boolean = next(v.name for v in fmu.md.modelVariables if v.type == "Boolean" and v.causality == "parameter")
    integer = next(v.name for v in fmu.md.modelVariables if v.type == "Integer" and v.causality == "parameter")
    comp = Component("c", fmu)
    try:
        before = comp.start_values(boolean)[0]
        comp.set({boolean: not before, integer: 1})
        comp.enter_initialization(0.0, 1.0)
        comp.exit_initialization()
        assert comp.get(boolean) is (not before) and comp.get(integer) == 1
    finally:
        comp.terminate()
        comp.free()


def _windquad(version: str, algorithm: str = "gauss-seidel"):
    over = {"system": {"fmi_version": version}, "master": {"stop_time": 2.0, "algorithm": algorithm}}
    return parse_system(merge(read_toml(STRAIGHT), over), str(STRAIGHT))


def test_the_windquad_system_in_fmi1_flies_the_fmi2_trajectory(fmi1_windquad):
    one, two = run(_windquad("1.0")), run(_windquad("2.0"))
    assert one.status is two.status is ExitReason.COMPLETED and one.loop == "native"
    a, b = one.table.to_pandas(), two.table.to_pandas()
    assert a["plant.x"].iloc[-1] > 10.0
    # every step is the same; the initial row differs where a 1.0 slave's initial outputs cannot follow
    # inputs set after fmiInitializeSlave (the controller's sampled command; 2.0 re-evaluates it in
    # initialisation mode): the plant's state is the same there too
    pd.testing.assert_frame_equal(a.iloc[1:], b.iloc[1:], check_exact=True)
    for col in ("plant.x", "plant.y", "plant.psi"):
        assert a[col].iloc[0] == b[col].iloc[0]


def test_an_ssp_of_fmi1_components_runs_as_its_system(fmi1_windquad, tmp_path):
    spec = _windquad("1.0")
    ssp = write_ssp(spec, tmp_path / "windquad1.ssp")
    from_ssp = load_system(ssp)
    assert {c.fmu.name for c in from_ssp.components.values()} == {f"{m}.fmu" for m in WINDQUAD}
    a, b = run(spec).table.to_pandas(), run(from_ssp).table.to_pandas()
    for col in b.columns:
        if col in a.columns:
            np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy(), err_msg=col)


@pytest.mark.slow
def test_a_campaign_of_fmi1_fmus_gives_the_fmi2_campaigns_metrics(fmi1_windquad, tmp_path):
    from windquad_cosim.campaign.experiment import load_experiment
    from windquad_cosim.campaign.runner import CampaignOptions, run_campaign

    metrics = {}
    for v in ("1.0", "2.0"):
        path = tmp_path / f"exp{v[0]}.toml"
        path.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "fmi{v[0]}"\n[system]\nfmi_version = "{v}"\n'
                        '[master]\nstop_time = 2.0\n[design]\nmethod = "grid"\n[design.values]\n'
                        '"controller.K_s_x" = [0.0, 2.0]\n"controller.sliding" = [false, true]\n')
        result = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / v, workers=1,
                                                                     progress=False))
        runs = pd.read_parquet(result.directory / "runs.parquet").sort_values("index")
        assert list(runs.status) == ["completed"] * 4
        metrics[v] = runs.set_index(["controller.K_s_x", "controller.sliding"]).rms_pos_error
    by = metrics["1.0"]
    assert by[(2.0, True)] != by[(2.0, False)]  # the Boolean parameter reached the 1.0 controller
    np.testing.assert_allclose(metrics["1.0"].to_numpy(), metrics["2.0"].to_numpy(), rtol=1e-3)


def test_a_get_before_fmiInitializeSlave_gives_start_values_with_a_warning(fmi1_tests):
    # FMI 1.0 allows no get before fmiInitializeSlave, but importers make one (libcosim's set-up does)
    from fmpy.fmi1 import FMU1Slave

    path = fmi1_tests["integrator"]
    md = fmpy.read_model_description(path)
    slave = FMU1Slave(guid=md.guid, unzipDirectory=fmpy.extract(path), modelIdentifier="wqtest_integrator",
                      instanceName="early")
    slave.instantiate(functions=None, loggingOn=False)
    try:
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fn = slave.dll.wqtest_integrator_fmiGetReal
        values = (ctypes.c_double * 2)()
        status = fn(ctypes.c_void_p(slave.component), (ctypes.c_uint * 2)(vr["x0"], vr["x"]), 2, values)
        assert status == 1 and list(values) == [0.0, 0.0]  # fmiWarning; x0's start and an uncomputed output
        slave.setReal([vr["x0"]], [2.0])
        slave.initialize(tStart=0.0, stopTime=1.0)
        assert slave.getReal([vr["x"]]) == [2.0]  # after initialisation: computed, no warning
    finally:
        slave.terminate()
        slave.freeInstance()
