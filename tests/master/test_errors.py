"""Failures during a run: an FMU error names the component, the call, the time
and the FMU's log; discard, divergence (a limit, infinity, also during
initialisation) and an FMU asking to terminate end the run with their reason.

Tests use the tiny FMUs of tests/fmus (clock y = a + b*t, gain y = k*u with
feedthrough, integrator x += u*h, unit delay y = u of the last step)."""

from __future__ import annotations

import math
import sys
import warnings

import pyarrow as pa
import pytest

from tests.support.master_helpers import H, master, open_sim
from windquad_cosim.errors import ExitReason, FmuError
from windquad_cosim.master import run
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.system.description import load_system
from windquad_cosim.paths import project_root

REPO_ROOT = project_root()


def test_fmu_error_names_component_call_time_and_log(make_system, fmi_version):
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator", "parameters": {"fail_at": 0.5}}}
    path = make_system(comps, ["clock.y -> integ.u"], fmi_version, master=master())
    call = "fmi2DoStep" if fmi_version == "2.0" else "fmi3DoStep"
    with Simulation(load_system(path)) as sim:
        sim.initialize()
        assert sim.step() and sim.step()
        with pytest.raises(FmuError) as info:
            sim.step()
        assert sim.step_index == 2  # the failed step did not count
    err = info.value
    assert (err.component, err.call, err.time, err.status) == ("integ", call, 0.5, "error")
    text = str(err)
    assert text.startswith(f"integ: {call} returned error at t=0.5 s")
    assert "injected failure at t=0.5 (fail_at=0.5)" in text
    # master.run reports the same as an ERROR exit instead of raising
    outcome = run(load_system(path))
    table, reason, message = outcome.table, outcome.status, outcome.message
    assert reason is ExitReason.ERROR and message == text
    assert isinstance(table, pa.Table)


def test_refused_set_is_reported_at_the_current_time(make_system, fmi_version):
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator", "parameters": {"u": 1.0}}}
    with open_sim(make_system, comps, [], fmi_version) as sim:
        sim.step()
        sim.step()
        with pytest.raises(FmuError) as info:
            sim.set("integ.u", math.inf)
    assert (info.value.component, info.value.call, info.value.time) == ("integ", "set u=inf", 0.5)
    assert '"u" = inf is not a finite number' in str(info.value)


def test_discard_ends_the_run(make_system, fmi_version):
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator", "parameters": {"discard_at": 0.5}}}
    path = make_system(comps, ["clock.y -> integ.u"], fmi_version, master=master(),
                       record={"interval": H, "variables": ["integ.x"]})
    with Simulation(load_system(path)) as sim:
        table = sim.run()
        assert sim.exit_reason is ExitReason.DISCARDED
        assert sim.step_index == 2
        assert sim.exit_message.startswith("integ: doStep returned discard at t=0.5 s")
        assert "injected discard at t=0.5" in sim.exit_message
    assert table.column("time").to_pylist() == [0.0, H, 2 * H]
    assert table.schema.metadata[b"status"] == b"discarded"
    assert run(load_system(path)).status is ExitReason.DISCARDED


def test_value_past_the_divergence_limit(make_system, fmi_version):
    comps = {"clock": {"model": "clock", "parameters": {"b": 1e9}}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version) as sim:
        sim.initialize()
        assert sim.step() is False
        assert sim.exit_reason is ExitReason.DIVERGED
        assert sim.exit_message == "|clock.y| = 2.5e+08 > 1e+06 at t=0.25 s"
        assert sim.step() is False


def test_divergence_limit_setting(make_system, fmi_version):
    comps = {"clock": {"model": "clock", "parameters": {"b": 4.0}}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version, divergence_limit=5.0) as sim:
        sim.run()
        # clock.y = 4 t passes 5 at t = 1.5 (y = 6); integ.x = 4 H^2 (1+2+3+4+5+6) = 5.25 also
        # exceeds it then, but the message names the first on the bus in the master's order
        assert sim.exit_reason is ExitReason.DIVERGED and sim.step_index == 6
        assert sim.exit_message == "|clock.y| = 6 > 5 at t=1.5 s"


@pytest.mark.parametrize("limit", [sys.float_info.max, math.inf], ids=["max", "inf"])
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_infinity_diverges(make_system, fmi_version, algorithm, limit):
    """y = 1e308 + 1e308 t overflows to inf at t = 1; with the largest double
    (or inf) as the limit only a non-finite value ends the run. Under Gauss-Seidel the inf reaches
    the integrator within the step and the FMU refuses it; the run still ends
    DIVERGED, naming the value (and then the refusal), not as an FMU error."""
    comps = {"clock": {"model": "clock", "parameters": {"a": 1e308, "b": 1e308}}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version, step=1.0, stop_time=4.0,
                  divergence_limit=limit, algorithm=algorithm) as sim:
        table = sim.run()
        assert sim.exit_reason is ExitReason.DIVERGED
        if algorithm == "jacobi":
            assert sim.step_index == 1
            assert sim.exit_message == "clock.y = inf at t=1 s"
        else:
            assert sim.step_index == 0  # the step did not complete
            setter = "fmi2SetReal" if fmi_version == "2.0" else "fmi3SetFloat64"
            assert sim.exit_message == (f"clock.y = inf at t=1 s; then integ: {setter} returned error at "
                                        f't=0 s; the FMU logged: [error] {setter}: "u" = inf is not a finite number')
    assert table.schema.metadata[b"status"] == b"diverged"
    assert run(load_system(sim.spec.source)).status is ExitReason.DIVERGED


def test_infinity_passed_on_during_initialisation_diverges(make_system, fmi_version):
    comps = {"clock": {"model": "clock", "parameters": {"a": 1e300}},
             "g1": {"model": "gain", "parameters": {"k": 1e300}}, "g2": {"model": "gain"}}
    path = make_system(comps, ["clock.y -> g1.u", "g1.y -> g2.u"], fmi_version, master=master(),
                       record={"interval": H, "variables": ["g2.y"]})
    outcome = run(load_system(path))
    table, reason, message = outcome.table, outcome.status, outcome.message
    assert reason is ExitReason.DIVERGED and message.startswith("|clock.y| = 1e+300 > 1e+06 at t=0 s")
    assert "then g2: " in message and "is not a finite number" in message  # g1.y = inf, refused by g2
    assert table.schema.metadata[b"status"] == b"diverged"


@pytest.mark.slow
def test_an_fmu_asking_to_terminate_ends_the_run(tmp_path, fmi_version):
    from windquad_cosim.fmubuild.build import build_fmu

    faulty = build_fmu(REPO_ROOT / "tests" / "fmus" / "faulty", fmi_version, REPO_ROOT / "build" / "test-fmus")
    path = tmp_path / "t.toml"
    path.write_text(f'connections = []\n[components.f]\nfmu = "{faulty.resolve()}"\n[components.f.parameters]\n'
                    'mode = 3\nfault_time = 0.5\n[master]\nstep = 0.25\nstop_time = 2.0\n')
    with Simulation(load_system(path)) as sim:
        sim.run()
        # FMI 3.0 says terminateSimulation; FMI 2.0 signals it by discard, and
        # fmi2GetBooleanStatus(fmi2Terminated) says why: the same end in both
        assert sim.exit_reason is ExitReason.TERMINATED and "at t=0.75 s" in sim.exit_message
        assert ("fmi3DoStep terminateSimulation" if fmi_version == "3.0" else "fmi2Terminated") in sim.exit_message
        assert sim.time == 0.75


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("kernel", ["python", "native"])
def test_infinity_under_linear_extrapolation_diverges_without_a_warning(make_system, fmi_version, kernel,
                                                                        algorithm):
    """inf - inf in the extrapolation is NaN, which the divergence check reports: numpy's
    RuntimeWarning about it would only be noise beside the run's own diverged status."""
    comps = {"clock": {"model": "clock", "parameters": {"a": 1e308, "b": 1e308}}, "integ": {"model": "integrator"}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version, step=1.0,
                      stop_time=4.0, divergence_limit=math.inf, algorithm=algorithm, extrapolation="linear",
                      kernel=kernel) as sim:
            sim.run()
            assert sim.exit_reason is ExitReason.DIVERGED and sim.loop == kernel
