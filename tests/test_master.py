"""The master (windquad_cosim.master.execution) one co-simulation step at a time.

Tests use the tiny FMUs of tests/fmus (clock y = a + b*t, gain y = k*u with
feedthrough, integrator x += u*h, unit delay y = u of the last step). With
the base step H = 0.25 every value below is exact in binary floating point,
so the expected values are computed by hand in each test and compared with
== (a few with a 1e-15 tolerance where a non-dyadic factor such as 5/6
enters the master's linear extrapolation).
"""

from __future__ import annotations

import math
import re
import sys
import zipfile

import pandas as pd
import pyarrow as pa
import pytest

from conftest import MODELS
from windquad_cosim.errors import ExitReason, FmuError, SystemDescriptionError
from windquad_cosim.master import execution
from windquad_cosim.master.execution import Simulation, simulate
from windquad_cosim.master.system import load_system, merge, parse_system, read_toml
from windquad_cosim.paths import project_root

REPO_ROOT = project_root()
H = 0.25
EXACT = dict(rel=0.0, abs=1e-15)


def master(algorithm="gauss-seidel", extrapolation="zoh", step=H, stop_time=2.0, **more) -> dict:
    return {"step": step, "stop_time": stop_time, "algorithm": algorithm, "extrapolation": extrapolation, **more}


def open_sim(make_system, components, connections, version, record=None, **settings) -> Simulation:
    path = make_system(components, connections, version, master=master(**settings), record=record)
    return Simulation(load_system(path))


def after_each_step(sim: Simulation, names: list[str], steps: int) -> list[list[float]]:
    """Step `steps` times (step() initialises first if need be); the values of
    names after each step."""
    rows = []
    for _ in range(steps):
        sim.step()
        rows.append([sim.get(n) for n in names])
    return rows


CLOCK_INTEGRATOR = {"clock": {"model": "clock"}, "integ": {"model": "integrator"}}


# -- exchange semantics: Jacobi vs Gauss-Seidel, zoh vs linear ---------------

@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("extrapolation", ["zoh", "linear"])
def test_clock_into_integrator(make_system, fmi_version, algorithm, extrapolation):
    """clock y = t into x' = u over N steps of H.

    zoh, Jacobi: the integrator gets the clock's value at t (both step from
      the same outputs): x_N = sum_{n<N} (n H) H = H^2 N(N-1)/2; after one step 0.
    zoh, Gauss-Seidel (clock ordered first): the clock has already stepped to
      t + H, so the integrator holds y(t + H): x_N = H^2 N(N+1)/2; after one step H^2.
      The two differ by exactly one step of the clock (N H^2).
    linear, Gauss-Seidel: the input is the clock's value at the middle of the
      step, interpolated through its outputs at t and t + H, so the ramp is
      integrated exactly: x_N = (N H)^2 / 2 from the first step on.
    linear, Jacobi: extrapolated through the outputs at t - H and t to the
      midpoint, also exact - except on the first step, where the clock has only
      one output yet and the value is held (zoh): x_N = (N H)^2/2 - (H/2) H.
    """
    n_steps = 8
    with open_sim(make_system, CLOCK_INTEGRATOR, ["clock.y -> integ.u"], fmi_version,
                  algorithm=algorithm, extrapolation=extrapolation) as sim:
        assert sim.order == ["clock", "integ"]
        xs = [x for [x] in after_each_step(sim, ["integ.x"], n_steps)]
        assert sim.time == n_steps * H and sim.get("clock.y") == n_steps * H
    if extrapolation == "zoh" and algorithm == "jacobi":
        expected = [H * H * n * (n - 1) / 2 for n in range(1, n_steps + 1)]
        assert xs[0] == 0.0
    elif extrapolation == "zoh":
        expected = [H * H * n * (n + 1) / 2 for n in range(1, n_steps + 1)]
        assert xs[0] == H * H
    elif algorithm == "gauss-seidel":
        expected = [(n * H) ** 2 / 2 for n in range(1, n_steps + 1)]
        assert xs[0] == H * H / 2
    else:
        expected = [(n * H) ** 2 / 2 - H / 2 * H for n in range(1, n_steps + 1)]
        assert xs[0] == 0.0
    assert xs == expected


def test_jacobi_and_gauss_seidel_differ_by_one_clock_step(make_system, fmi_version):
    finals = {}
    for algorithm in ("jacobi", "gauss-seidel"):
        with open_sim(make_system, CLOCK_INTEGRATOR, ["clock.y -> integ.u"], fmi_version,
                      algorithm=algorithm) as sim:
            finals[algorithm] = after_each_step(sim, ["integ.x"], 8)[-1][0]
    # GS integrates y at t + H where Jacobi integrates y at t: 8 steps of H * H more
    assert finals["gauss-seidel"] - finals["jacobi"] == 8 * H * H


def test_discrete_outputs_are_held_not_extrapolated(make_system, fmi_version):
    """clock -> delay -> integ, Gauss-Seidel with linear extrapolation. The
    delay (its only output discrete: sampled) steps first and gets the clock's
    (continuous) value at the middle of the step, extrapolated through the
    clock's outputs at t - H and t: (n + 1/2) H from step 1 on (0 on step 0,
    no history yet). Its output is discrete, so the integrator holds exactly
    that value rather than extrapolating through the delay's last two outputs
    (which would give n H + H/4 from step 2 on)."""
    comps = {"clock": {"model": "clock"}, "delay": {"model": "delay"}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> delay.u", "delay.y -> integ.u"], fmi_version,
                  extrapolation="linear") as sim:
        assert sim.order == ["delay", "clock", "integ"]  # sampled components first
        rows = after_each_step(sim, ["delay.y", "integ.x"], 8)
    held = [0.0] + [(n + 0.5) * H for n in range(1, 8)]
    assert [d for d, _ in rows] == held
    x, expected = 0.0, []
    for d in held:
        x += d * H
        expected.append(x)
    assert [x for _, x in rows] == expected


# -- delays in chains and loops ------------------------------------------------

@pytest.mark.parametrize("algorithm,order", [("jacobi", []), ("gauss-seidel", []),
                                             ("gauss-seidel", ["clock", "d1", "d2"])])
def test_delay_chain(make_system, fmi_version, algorithm, order):
    """clock -> d1 -> d2 (unit delays, y0 = -1). After step n the time is
    T = (n + 1) H.
    Jacobi: every connection adds one step, so d1 = clock(T - H) and
      d2 = clock(T - 2H) (-1, the y0 of d1, while that lies before the start).
    Gauss-Seidel, derived order: d1's only connected output is discrete (it is
      sampled), so it steps first and samples the clock at t: d1 = clock(T - H),
      its own unit delay; d2 steps after it and holds d1's new output, so it
      adds nothing: d2 = d1.
    Gauss-Seidel, order fixed sources first: each delay holds what its
      predecessor has just produced at T, so neither adds a step: d1 = d2 = T."""
    comps = {"clock": {"model": "clock"},
             "d1": {"model": "delay", "parameters": {"y0": -1.0}},
             "d2": {"model": "delay", "parameters": {"y0": -1.0}}}
    settings = {"order": order} if order else {}
    with open_sim(make_system, comps, ["clock.y -> d1.u", "d1.y -> d2.u"], fmi_version,
                  algorithm=algorithm, **settings) as sim:
        sim.initialize()
        assert [sim.get("d1.y"), sim.get("d2.y")] == [-1.0, -1.0]
        rows = after_each_step(sim, ["d1.y", "d2.y"], 6)
    if algorithm == "jacobi":
        assert sim.order == ["clock", "d1", "d2"]  # by name: Jacobi does not depend on it
        assert rows == [[n * H, (n - 1) * H if n >= 1 else -1.0] for n in range(6)]
    elif not order:
        assert sim.order == ["d1", "clock", "d2"]
        assert rows == [[n * H, n * H] for n in range(6)]
    else:
        assert sim.order == order
        assert rows == [[(n + 1) * H, (n + 1) * H] for n in range(6)]


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_delay_gain_loop(make_system, fmi_version, algorithm):
    """delay (y0 = 1) -> amp (k = 2) -> delay. The initial outputs are
    delay 1, amp 2. Gauss-Seidel breaks the loop before the delay (its only
    output is discrete), so amp sees the delay's new output in the same step:
    the loop doubles every step, delay = 2^n after step n, the one step of the
    delay itself. Jacobi adds a step on the feedthrough connection too:
    d_{n+1} = a_n, a_{n+1} = 2 d_n, the loop doubles every second step."""
    comps = {"amp": {"model": "gain"}, "delay": {"model": "delay", "parameters": {"y0": 1.0}}}
    with open_sim(make_system, comps, ["delay.y -> amp.u", "amp.y -> delay.u"], fmi_version,
                  algorithm=algorithm) as sim:
        sim.initialize()
        assert [sim.get("delay.y"), sim.get("amp.y")] == [1.0, 2.0]
        rows = after_each_step(sim, ["delay.y", "amp.y"], 6)
    if algorithm == "gauss-seidel":
        assert sim.order == ["delay", "amp"]  # not alphabetical: broken before the sampled component
        assert rows == [[2.0 ** n, 2.0 ** (n + 1)] for n in range(1, 7)]
    else:
        d, a, expected = 1.0, 2.0, []
        for _ in range(6):
            d, a = a, 2.0 * d
            expected.append([d, a])
        assert expected[:4] == [[2.0, 2.0], [2.0, 4.0], [4.0, 4.0], [4.0, 8.0]]
        assert rows == expected


# -- initialisation ------------------------------------------------------------

@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_initial_outputs_propagate_through_feedthrough(make_system, fmi_version, algorithm):
    """clock (a = 3) -> gain (k = 2) -> gain (k = 5): right after initialize(),
    before any step, the outputs are 3, 6, 30. The names sort against the flow
    (a_out, b_mid, c_src), so Jacobi's alphabetical pass needs three rounds."""
    comps = {"a_out": {"model": "gain", "parameters": {"k": 5.0}},
             "b_mid": {"model": "gain"},
             "c_src": {"model": "clock", "parameters": {"a": 3.0}}}
    with open_sim(make_system, comps, ["c_src.y -> b_mid.u", "b_mid.y -> a_out.u"], fmi_version,
                  algorithm=algorithm) as sim:
        sim.initialize()
        assert sim.step_index == 0 and sim.time == 0.0
        assert [sim.get("c_src.y"), sim.get("b_mid.y"), sim.get("a_out.y")] == [3.0, 6.0, 30.0]
        # the FMUs agree with the master's copy of the outputs
        assert sim.components["a_out"].get("y") == 30.0 and sim.components["a_out"].get("u") == 6.0


# -- multi-rate ----------------------------------------------------------------

@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_slow_component_holds_its_outputs(make_system, fmi_version, algorithm):
    """A clock with step_multiple 3 steps at base steps 0, 3, 6, 9 over 3H and
    holds y = 3H (k + 1) in between; the integrator (every base step) sees the
    held value. Gauss-Seidel: at step n it sees the clock's output after the
    clock's latest step, 3H (n // 3 + 1). Jacobi: the value from before the step,
    so one base step later (0 on step 0)."""
    comps = {"clock": {"model": "clock", "step_multiple": 3}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version, algorithm=algorithm,
                  stop_time=3.0) as sim:
        rows = after_each_step(sim, ["clock.y", "integ.x"], 12)
        assert sim.components["clock"].time == 9 * H  # its last doStep began at base step 9
        assert sim.exit_reason is ExitReason.COMPLETED
    clock = [3 * H * (n // 3 + 1) for n in range(12)]
    assert [c for c, _ in rows] == clock
    held = clock if algorithm == "gauss-seidel" else [0.0] + clock[:-1]
    x, expected = 0.0, []
    for u in held:
        x += u * H
        expected.append(x)
    assert [x for _, x in rows] == expected


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_slow_source_linear_gives_fast_consumer_the_midpoint(make_system, fmi_version, algorithm):
    """Linear extrapolation across rates: the slow clock's last two outputs
    (3H apart) are inter- or extrapolated to the middle of the fast step, so
    the ramp is integrated exactly ((12 H)^2 / 2), except Jacobi's first step
    (no history yet: held at 0, missing (H/2) H)."""
    comps = {"clock": {"model": "clock", "step_multiple": 3}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version, algorithm=algorithm,
                  extrapolation="linear", stop_time=3.0) as sim:
        rows = after_each_step(sim, ["integ.x"], 12)
    exact = [(n * H) ** 2 / 2 for n in range(1, 13)]
    if algorithm == "jacobi":
        exact = [0.0] + [x - H / 2 * H for x in exact[1:]]
    assert [x for [x] in rows] == pytest.approx(exact, **EXACT)


def test_slow_consumer_holds_its_input_over_its_step(make_system, fmi_version):
    """An integrator with step_multiple 3 takes one input per 3H: the fast
    clock's value after base steps 0, 3, 6 (Gauss-Seidel), x += u * 3H; its
    output does not change between its steps."""
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator", "step_multiple": 3}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version, stop_time=2.25) as sim:
        rows = after_each_step(sim, ["integ.x"], 9)
    a, b, c = H * 3 * H, H * 3 * H + 4 * H * 3 * H, H * 3 * H + 4 * H * 3 * H + 7 * H * 3 * H
    assert [x for [x] in rows] == [a, a, a, b, b, b, c, c, c]


# -- the windquad system, FMI 2.0 against 3.0 ------------------------------------

def windquad_spec(built_fmus, version: str, per_component: dict[str, str] | None = None,
                  algorithm: str = "gauss-seidel"):
    for model in MODELS:
        for v in {version, *(per_component or {}).values()}:
            built_fmus[(model, v)]  # build into build/fmus, where "@fmus/..." points
    path = REPO_ROOT / "experiments" / "straight_line.toml"
    over = {"system": {"fmi_version": version}, "master": {"stop_time": 2.0, "algorithm": algorithm},
            "components": {c: {"fmi_version": v} for c, v in (per_component or {}).items()}}
    return parse_system(merge(read_toml(path), over), str(path))


@pytest.fixture(scope="module")
def windquad_fmi2_table(built_fmus):
    table, reason, message, _ = simulate(windquad_spec(built_fmus, "2.0"))
    assert reason is ExitReason.COMPLETED, message
    return table


def test_windquad_fmi2_and_fmi3_trajectories_are_identical(built_fmus, windquad_fmi2_table):
    spec3 = windquad_spec(built_fmus, "3.0")
    assert all(c.fmu.parent.name == "fmi3" for c in spec3.components.values())
    table3, reason, message, _ = simulate(spec3)
    assert reason is ExitReason.COMPLETED, message
    df2, df3 = windquad_fmi2_table.to_pandas(), table3.to_pandas()
    assert len(df2) == 41 and df2["time"].iloc[-1] == 2.0
    assert df2["plant.x"].iloc[-1] > 10.0  # it flew: about 12 m/s along +x
    pd.testing.assert_frame_equal(df2, df3, check_exact=True)


def test_windquad_mixed_versions_match(built_fmus, windquad_fmi2_table):
    mixed = {"plant": "3.0", "controller": "3.0"}
    spec = windquad_spec(built_fmus, "2.0", mixed)
    with Simulation(spec) as sim:
        sim.initialize()
        assert {n: c.version for n, c in sim.components.items()} == \
            {"plant": "3.0", "controller": "3.0", "wind": "2.0", "reference": "2.0"}
        table = sim.run()
        assert sim.exit_reason is ExitReason.COMPLETED
    pd.testing.assert_frame_equal(windquad_fmi2_table.to_pandas(), table.to_pandas(), check_exact=True)


def test_windquad_load_system_with_overrides(built_fmus, windquad_fmi2_table):
    """The ordinary path (load_system + overrides) runs the same system."""
    for model in MODELS:
        built_fmus[(model, "2.0")]
    spec = load_system(REPO_ROOT / "experiments" / "straight_line.toml", {"master.stop_time": 2.0})
    with Simulation(spec) as sim:
        sim.initialize()
        assert sim.get("plant.x") == 0.0 and sim.get("plant.y") == 1.0  # x0, y0
        assert sim.step() and sim.time == 0.01 and sim.step_index == 1
        table = sim.run()
    pd.testing.assert_frame_equal(windquad_fmi2_table.to_pandas(), table.to_pandas(), check_exact=True)


# -- the Simulation API ---------------------------------------------------------

def test_simulation_api(make_system, fmi_version):
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator", "parameters": {"u": 1.0}},
             "amp": {"model": "gain"}}
    path = make_system(comps, ["clock.y -> amp.u"], fmi_version, master=master(stop_time=2.0),
                       record={"interval": 0.5, "variables": ["clock.y", "integ.x", "amp.y"]})
    sim = Simulation(load_system(path))
    assert sim.components == {}  # the check ran, nothing instantiated yet
    sim.initialize()
    with pytest.raises(RuntimeError):
        sim.initialize()
    assert (sim.step_index, sim.time, sim.get("integ.x")) == (0, 0.0, 0.0)
    assert sim.get("integ.x0") == 0.0 and sim.get("amp.k") == 2.0  # not exchanged: read from the FMU

    assert sim.step() is True
    assert (sim.step_index, sim.time) == (1, H)
    assert sim.get("integ.x") == 1.0 * H and sim.get("clock.y") == H and sim.get("amp.y") == 2 * H

    sim.set("integ.u", 3.0)  # unconnected input: takes effect on the next step
    sim.step()
    assert (sim.step_index, sim.time) == (2, 2 * H)
    assert sim.get("integ.x") == 1.0 * H + 3.0 * H
    with pytest.raises(SystemDescriptionError, match="driven by a connection"):
        sim.set("amp.u", 1.0)
    with pytest.raises(SystemDescriptionError, match="no variable 'nope'"):
        sim.get("integ.nope")

    table = sim.run()  # continues from step 2 to the stop time
    assert isinstance(table, pa.Table)
    assert sim.exit_reason is ExitReason.COMPLETED and sim.step_index == 8
    assert sim.step() is False  # ended: no further step
    df = table.to_pandas()
    assert list(df.columns) == ["time", "clock.y", "integ.x", "amp.y"]
    assert df["time"].tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert df["clock.y"].tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert df["amp.y"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    # u = 1 over [0, H), then 3: x = H + 3 (t - H)
    assert df["integ.x"].tolist() == [0.0, 1.0, 2.5, 4.0, 5.5]
    assert table.schema.metadata[b"status"] == b"completed"

    comps_left = list(sim.components.values())
    sim.close()
    sim.close()  # idempotent
    assert sim.components == {} and all(c._handle is None for c in comps_left)


def test_set_before_initialize_is_a_start_value(make_system, fmi_version):
    with open_sim(make_system, CLOCK_INTEGRATOR, ["clock.y -> integ.u"], fmi_version) as sim:
        sim.set("integ.x0", 10.0)
        sim.set("clock.b", 2.0)
        sim.initialize()
        assert sim.get("integ.x") == 10.0
        sim.step()
        assert sim.get("clock.y") == 2 * H and sim.get("integ.x") == 10.0 + 2 * H * H


def test_run_on_the_output_interval_grid(make_system, fmi_version):
    """Non-dyadic step: times are start + k * (interval/step) * step, as the master counts them."""
    path = make_system(CLOCK_INTEGRATOR, ["clock.y -> integ.u"], fmi_version,
                       master=master(step=0.1, stop_time=1.2),
                       record={"interval": 0.3, "variables": ["clock.y", "integ.x"]})
    with Simulation(load_system(path)) as sim:
        df = sim.run().to_pandas()
    assert list(df.columns) == ["time", "clock.y", "integ.x"]
    assert df["time"].tolist() == [k * 3 * 0.1 for k in range(5)]
    assert df["time"].tolist() == pytest.approx([0.0, 0.3, 0.6, 0.9, 1.2], **EXACT)
    # after a step from t = n * 0.1 (the master's count) the clock's time is t + 0.1
    assert df["clock.y"].tolist() == [0.0] + [(3 * k - 1) * 0.1 + 0.1 for k in range(1, 5)]


def spy(calls: list, name: str, fn):
    def call(*args, **kwargs):
        calls.append(name)
        return fn(*args, **kwargs)
    return call


def test_close_frees_everything_when_a_step_fails(make_system, fmi_version):
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator", "parameters": {"fail_at": 0.5}},
             "amp": {"model": "gain"}}
    path = make_system(comps, ["clock.y -> integ.u", "clock.y -> amp.u"], fmi_version, master=master())
    with Simulation(load_system(path)) as sim:
        sim.initialize()
        instances = list(sim.components.values())
        assert len(instances) == 3 and all(c._handle is not None for c in instances)
        terminated = []
        for c in instances:
            c.slave.terminate = spy(terminated, c.name, c.slave.terminate)
        with pytest.raises(FmuError):
            sim.run()
        assert sim.exit_reason is ExitReason.ERROR
    assert sim.components == {} and all(c._handle is None for c in instances)
    # the failed FMU was only freed (FMI allows no terminate after an error); the others were terminated first
    assert sorted(terminated) == ["amp", "clock"]
    assert [c.name for c in instances if c.failed] == ["integ"]


# -- failures during a run --------------------------------------------------------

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
    # simulate() reports the same as an ERROR exit instead of raising
    table, reason, message, _ = simulate(load_system(path))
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
    assert simulate(load_system(path))[1] is ExitReason.DISCARDED


def test_value_past_the_divergence_limit(make_system, fmi_version):
    comps = {"clock": {"model": "clock", "parameters": {"b": 1e9}}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version) as sim:
        sim.initialize()
        assert sim.step() is False
        assert sim.exit_reason is ExitReason.DIVERGED
        assert sim.exit_message == "diverged: |clock.y| = 2.5e+08 > 1e+06 at t=0.25 s"
        assert sim.step() is False


def test_divergence_limit_setting(make_system, fmi_version):
    comps = {"clock": {"model": "clock", "parameters": {"b": 4.0}}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version, divergence_limit=5.0) as sim:
        sim.run()
        # clock.y = 4 t passes 5 at t = 1.5 (y = 6); integ.x = 4 H^2 (1+2+3+4+5+6) = 5.25 also
        # exceeds it then, but the message names the first on the bus in the master's order
        assert sim.exit_reason is ExitReason.DIVERGED and sim.step_index == 6
        assert sim.exit_message == "diverged: |clock.y| = 6 > 5 at t=1.5 s"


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
            assert sim.exit_message == "diverged: clock.y = inf at t=1 s"
        else:
            assert sim.step_index == 0  # the step did not complete
            setter = "fmi2SetReal" if fmi_version == "2.0" else "fmi3SetFloat64"
            assert sim.exit_message == (f"diverged: clock.y = inf at t=1 s; then integ: {setter} returned error at "
                                        f't=0 s; the FMU logged: [error] {setter}: "u" = inf is not a finite number')
    assert table.schema.metadata[b"status"] == b"diverged"
    assert simulate(load_system(sim.spec.source))[1] is ExitReason.DIVERGED


# -- bad system descriptions ------------------------------------------------------

@pytest.fixture
def no_instances(monkeypatch):
    """Fail the test if the master instantiates (let alone steps) any FMU."""
    def refuse(*args, **kwargs):
        raise AssertionError("an FMU was instantiated for a system that should have been refused")
    monkeypatch.setattr(execution, "Component", refuse)


def refused(path) -> list[str]:
    """The problems of a system that must be refused before any FMU runs."""
    return refusal(path).problems


def refusal(path) -> SystemDescriptionError:
    spec = load_system(path)
    with pytest.raises(SystemDescriptionError) as info:
        Simulation(spec)
    assert str(info.value).startswith(f"{path}: ")  # names the file
    return info.value


def one_problem(path) -> str:
    problems = refused(path)
    assert len(problems) == 1, problems
    return problems[0]


GOOD = {"clock": {"model": "clock"}, "integ": {"model": "integrator"}}


def test_good_system_passes_the_check(make_system, no_instances):
    from windquad_cosim.master.checks import check_system
    problems, fmus = check_system(load_system(make_system(GOOD, ["clock.y -> integ.u"])))
    assert problems == [] and set(fmus) == {"clock", "integ"}


def test_unknown_component(make_system, no_instances):
    problems = refused(make_system(GOOD, ["clok.y -> integ.u"], master=master()))
    assert "connection clok.y: no component 'clok' (did you mean 'clock'?)" in problems


def test_unknown_variable_suggests_the_right_one(make_system, no_instances):
    problems = refused(make_system(GOOD, ["clock.y -> integ.uu"], master=master()))
    assert any("component 'integ' (integrator.fmu) has no variable 'uu' (did you mean 'u'?)" in p
               for p in problems), problems
    # integ.u is then not connected: said too, in the same error
    assert any(p.startswith("input integ.u is neither connected nor given a value") for p in problems)


def test_unknown_parameter_suggests_the_right_one(make_system, no_instances):
    comps = {**GOOD, "integ": {"model": "integrator", "parameters": {"fail_a": 1.0}}}
    text = one_problem(make_system(comps, ["clock.y -> integ.u"], master=master()))
    assert text == "component 'integ' parameter fail_a: integrator.fmu has no variable 'fail_a' " \
                   "(did you mean 'fail_at'?)"


def test_output_to_output(make_system, no_instances):
    comps = {**GOOD, "integ2": {"model": "integrator", "parameters": {"u": 0.0}}}
    text = one_problem(make_system(comps, ["clock.y -> integ.u", "integ.x -> integ2.x"], master=master()))
    assert text == "connection integ.x -> integ2.x: the target integ2.x is an output, not an input (output-to-output)"


def test_unconnected_input_without_value(make_system, no_instances):
    text = one_problem(make_system(GOOD, [], master=master()))
    assert text.startswith("input integ.u is neither connected nor given a value")
    assert "[components.integ.parameters]" in text


def test_input_driven_twice(make_system, no_instances):
    comps = {**GOOD, "clock2": {"model": "clock"}}
    text = one_problem(make_system(comps, ["clock.y -> integ.u", "clock2.y -> integ.u"], master=master()))
    assert text == "input integ.u is driven twice: by clock.y and by clock2.y"


def test_step_must_divide_the_stop_time(make_system, no_instances):
    text = one_problem(make_system(GOOD, ["clock.y -> integ.u"], master=master(step=0.3, stop_time=1.0)))
    assert text.startswith("master.step 0.3 s does not divide the simulated time 1.0 s")


def test_missing_fmu_file(make_system, tmp_path, no_instances):
    comps = {**GOOD, "integ": {"fmu": tmp_path / "nowhere" / "integrator.fmu"}}
    text = one_problem(make_system(comps, ["clock.y -> integ.u"], master=master()))
    assert text == f"component 'integ': FMU file {tmp_path / 'nowhere' / 'integrator.fmu'} does not exist"


def model_exchange_only(fmu, out):
    """A copy of a built FMU whose modelDescription.xml declares ModelExchange
    instead of CoSimulation (only the attributes both kinds share are kept)."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                xml = data.decode()
                xml, n = re.subn(r"<CoSimulation\s+modelIdentifier=\"([^\"]+)\"[^>]*?(/?)>",
                                 r'<ModelExchange modelIdentifier="\1"\2>', xml)
                assert n == 1
                xml = xml.replace("</CoSimulation>", "</ModelExchange>")
                assert "CoSimulation" not in xml
                data = xml.encode()
            dst.writestr(item, data)
    return out


def test_model_exchange_only_fmu(make_system, tiny_fmus, fmi_version, tmp_path, no_instances):
    from fmpy import read_model_description
    me = model_exchange_only(tiny_fmus[("integrator", fmi_version)], tmp_path / "integrator_me.fmu")
    md = read_model_description(str(me))
    assert md.modelExchange is not None and md.coSimulation is None
    comps = {"clock": {"model": "clock"}, "integ": {"fmu": me}}
    text = one_problem(make_system(comps, ["clock.y -> integ.u"], fmi_version, master=master()))
    assert text == f"component 'integ': {me} is a model-exchange-only FMU; windquad needs co-simulation FMUs"


def test_unit_mismatch(make_system, no_instances):
    comps = {**GOOD, "integ2": {"model": "integrator"}}
    text = one_problem(make_system(comps, ["clock.y -> integ.u", "integ.x -> integ2.u"], master=master()))
    assert text == "connection integ.x -> integ2.u: unit 'm.s' of integ.x does not match 'm' of integ2.u"


def test_every_problem_is_listed_at_once(make_system, tmp_path, no_instances):
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator"},
             "integ2": {"model": "integrator", "parameters": {"x00": 1.0}},
             "ghost": {"fmu": tmp_path / "ghost.fmu"}}
    connections = ["clok.y -> integ.u",          # unknown component
                   "integ2.x -> integ.x",        # output to output
                   "clock.y -> integ2.u",
                   "integ.x -> integ2.u"]        # driven twice, and unit mismatch
    path = make_system(comps, connections, master=master(step=0.3, stop_time=1.0))
    error = refusal(path)
    problems = error.problems
    expected = [
        f"component 'ghost': FMU file {tmp_path / 'ghost.fmu'} does not exist",
        "connection clok.y: no component 'clok' (did you mean 'clock'?)",
        "connection integ2.x -> integ.x: the target integ.x is an output, not an input (output-to-output)",
        "connection integ.x -> integ2.u: unit 'm.s' of integ.x does not match 'm' of integ2.u",
        "input integ2.u is driven twice: by clock.y and by integ.x",
        "component 'integ2' parameter x00: integrator.fmu has no variable 'x00' (did you mean 'x0'?)",
    ]
    for e in expected:
        assert e in problems, (e, problems)
    # integ.u's connection is broken at its source, which is reported; integ.u is not also "unconnected"
    assert not any(p.startswith("input integ.u is neither connected") for p in problems)
    assert any(p.startswith("master.step 0.3 s does not divide") for p in problems)
    assert len(problems) == len(expected) + 1
    assert str(error).startswith(f"{path}: {len(problems)} problems:\n  - ")


def test_a_manipulator_writes_an_input_at_its_time(make_system, fmi_version):
    """ScheduledSet changes an unconnected input once the time reaches `at`; the
    observers see the effect from the following step on."""
    from windquad_cosim.master.execution import ScheduledSet

    comps = {"integ": {"model": "integrator", "parameters": {"u": 1.0}}}
    path = make_system(comps, [], fmi_version, master=master(stop_time=1.0),
                       record={"interval": H, "variables": ["integ.x"]})
    with Simulation(load_system(path), manipulators=[ScheduledSet(at=0.5, target="integ.u", value=3.0)]) as sim:
        df = sim.run().to_pandas()
    # x' = 1 over [0, 0.5), 3 over [0.5, 1): exact on the step grid
    assert df["integ.x"].tolist() == [0.0, 0.25, 0.5, 1.25, 2.0]


# -- found in review ------------------------------------------------------------

def test_run_continues_a_run_that_stopped_earlier(make_system, fmi_version):
    comps = {"clock": {"model": "clock"}, "integ": {"model": "integrator"}}
    with open_sim(make_system, comps, ["clock.y -> integ.u"], fmi_version) as sim:
        sim.run(1.0)
        assert sim.time == 1.0 and sim.exit_reason is ExitReason.COMPLETED
        sim.run(2.0)
        assert sim.time == 2.0 and sim.exit_reason is ExitReason.COMPLETED
        assert sim.get("integ.x") == 0.25 * 0.25 * 8 * 9 / 2  # Gauss-Seidel, the clock first: h^2 N(N+1)/2
        with pytest.raises(SystemDescriptionError, match="past master.stop_time 2.0"):
            sim.run(3.0)


def test_a_refused_set_before_initialise_leaves_the_system_as_it_was(make_system, fmi_version):
    comps = {"integ": {"model": "integrator", "parameters": {"u": 1.0}}}
    with open_sim(make_system, comps, [], fmi_version) as sim:
        with pytest.raises(SystemDescriptionError, match="has no variable 'nosuch'"):
            sim.set("integ.nosuch", 1.0)
        assert sim.spec.components["integ"].parameters == {"u": 1.0}
        sim.set("integ.x0", 2.0)  # still usable
        sim.initialize()
        assert sim.get("integ.x") == 2.0
        with pytest.raises(SystemDescriptionError, match=r"integ.u = 'abc': expected a number"):
            sim.set("integ.u", "abc")  # the caller's error, named, not an FMU failure
        assert not sim.components["integ"].failed


def test_overrides_go_through_the_check(make_system):
    comps = {"integ": {"model": "integrator", "parameters": {"u": 1.0}}}
    path = make_system(comps, [], "2.0", master=master())
    for key, value, message in (("master.extrapolation", "Linear", "master.extrapolation 'Linear' is not one of"),
                                ("integ.step_multiple", 0, "step_multiple must be a positive integer"),
                                ("master.step", 0.0, "master.step must be positive"),
                                ("master.divergence_limit", "abc", "master.divergence_limit must be a number")):
        with pytest.raises(SystemDescriptionError, match=re.escape(message)):
            Simulation(load_system(path, {key: value}))


def test_the_final_state_is_always_recorded(make_system):
    comps = {"integ": {"model": "integrator", "parameters": {"u": 1.0}}}
    path = make_system(comps, [], "2.0", master=master(stop_time=2.0),
                       record={"interval": 0.75, "variables": ["integ.x"]})
    with pytest.raises(SystemDescriptionError, match="record.interval 0.75 s does not divide the simulated time"):
        Simulation(load_system(path))


def test_an_fmu_without_a_binary_for_this_platform_is_refused_before_loading(make_system, tiny_fmus, tmp_path):
    import zipfile

    src = tiny_fmus[("clock", "2.0")]
    bare = tmp_path / "clock_source_only.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bare, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item))
    path = make_system({"clock": {"fmu": bare}}, [], "2.0", master=master())
    with pytest.raises(SystemDescriptionError, match="clock_source_only.fmu has no binary for this platform"):
        Simulation(load_system(path))


def test_a_loop_is_broken_on_the_loop_not_downstream_of_it(make_system):
    """b <-> g1 is a loop; a_sink only listens to g1 and must come after it."""
    comps = {"a_sink": {"model": "gain"}, "b": {"model": "delay"}, "g1": {"model": "gain"}}
    connections = ["b.y -> g1.u", "g1.y -> b.u", "g1.y -> a_sink.u"]
    with open_sim(make_system, comps, connections, "2.0") as sim:
        order = sim.order
    assert order.index("g1") < order.index("a_sink")


def test_infinity_passed_on_during_initialisation_diverges(make_system, fmi_version):
    comps = {"clock": {"model": "clock", "parameters": {"a": 1e300}},
             "g1": {"model": "gain", "parameters": {"k": 1e300}}, "g2": {"model": "gain"}}
    path = make_system(comps, ["clock.y -> g1.u", "g1.y -> g2.u"], fmi_version, master=master(),
                       record={"interval": H, "variables": ["g2.y"]})
    table, reason, message, _ = simulate(load_system(path))
    assert reason is ExitReason.DIVERGED and message.startswith("diverged: |clock.y| = 1e+300 > 1e+06 at t=0 s")
    assert "then g2: " in message and "is not a finite number" in message  # g1.y = inf, refused by g2
    assert table.schema.metadata[b"status"] == b"diverged"


def test_fmu_messages_reach_their_own_component(tiny_fmus):
    """fmpy's logger proxy has one logger per process; the component layer routes
    each FMI 2.0 message to the instance that wrote it."""
    from windquad_cosim.master.component import Component, unpack

    fmu = unpack(tiny_fmus[("integrator", "2.0")])
    first, second = Component("first", fmu), Component("second", fmu)
    try:
        with pytest.raises(FmuError) as info:
            first.set({"x0": math.nan})
        assert info.value.component == "first" and any('"x0" = nan' in m for m in info.value.messages)
        assert second.messages == []
    finally:
        first.free()
        second.free()


def test_an_fmu_asking_to_terminate_ends_the_run(tmp_path, fmi_version):
    from windquad_cosim.fmubuild.build import build_fmu

    faulty = build_fmu(REPO_ROOT / "tests" / "fmus" / "faulty", fmi_version, REPO_ROOT / "build" / "test-fmus")
    path = tmp_path / "t.toml"
    path.write_text(f'connections = []\n[components.f]\nfmu = "{faulty.resolve()}"\n[components.f.parameters]\n'
                    'mode = 3\nfault_time = 0.5\n[master]\nstep = 0.25\nstop_time = 2.0\n')
    with Simulation(load_system(path)) as sim:
        sim.run()
        if fmi_version == "3.0":  # terminateSimulation
            assert sim.exit_reason is ExitReason.TERMINATED and "at t=0.75 s" in sim.exit_message
        else:  # FMI 2.0 signals it by discard (fmi2GetBooleanStatus(fmi2Terminated) tells why)
            assert sim.exit_reason is ExitReason.DISCARDED and "at t=0.5 s" in sim.exit_message
        assert sim.time == 0.75 if fmi_version == "3.0" else sim.time == 0.5
