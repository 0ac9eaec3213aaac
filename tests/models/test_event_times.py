"""Event and sample times do not depend on how the importer computes its time.
ecos adds up its steps (t += h), so t = 5 s arrives as 4.999999999999938;
fmpy computes t = k h. Both must see the wind change, the gust and the
controller's samples at the same step, with outputs equal within rounding
(cosim_time_tolerance in fmus/framework/cosim.c)."""

from __future__ import annotations

import math

import pytest

from tests.support.fmu_driver import FmuDriver


def summed_times(h: float, n: int) -> list[float]:
    """The communication points of an importer that adds up its time."""
    times, t = [], 0.0
    for _ in range(n):
        times.append(t)
        t += h
    return times


def exact_times(h: float, n: int) -> list[float]:
    return [k * h for k in range(n)]


def run(path, times: list[float], h: float, outputs: tuple[str, ...], inputs=None, **params) -> list[tuple]:
    """Outputs after each doStep(t, h) for t in times; inputs(k) gives the inputs set before step k."""
    rows = []
    with FmuDriver(path) as d:
        d.initialize(**params)
        for k, t in enumerate(times):
            if inputs:
                d.set(**inputs(k))
            d.step(h, t=t)
            rows.append(tuple(d.get(name) for name in outputs))
    return rows


def first_step_with(rows: list[tuple], column: int, value: float) -> int:
    return next(k for k, row in enumerate(rows) if row[column] == value)


def assert_close(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for k, (ra, rb) in enumerate(zip(a, b)):
        assert ra == pytest.approx(rb, rel=1e-9, abs=1e-9), f"step {k}"


def test_summed_times_do_fall_short_of_the_event():
    """The premise: these sums land below t_change (else the test proves nothing)."""
    assert summed_times(0.01, 501)[-1] < 5.0
    assert summed_times(0.001, 2001)[-1] < 2.0


@pytest.mark.parametrize("h,t_change", [(0.01, 5.0), (0.001, 2.0), (0.01, 5.005)],
                         ids=["h=0.01", "h=0.001", "off-grid"])
@pytest.mark.slow
def test_wind_change_is_taken_at_the_same_step_however_the_importer_adds_time(built_fmus, fmi_version, h, t_change):
    path = built_fmus[("wind", fmi_version)]
    n = round(t_change / h) + 5
    params = {"t_change": t_change, "w0_x": 1.0, "w1_x": -3.0, "a_x": 0.5, "om_x": 2.0}
    outputs = ("static_x", "wind_x", "wind_y")
    summed = run(path, summed_times(h, n), h, outputs, **params)
    exact = run(path, exact_times(h, n), h, outputs, **params)
    expected = math.ceil(t_change / h - 1e-6) - 1  # the step that ends on (or just after) t_change
    assert first_step_with(exact, 0, -3.0) == expected
    assert first_step_with(summed, 0, -3.0) == expected
    assert_close(summed, exact)


@pytest.mark.parametrize("h", [0.01, 0.001])
def test_gust_window_is_the_same_however_the_importer_adds_time(built_fmus, fmi_version, h):
    path = built_fmus[("wind", fmi_version)]
    n = round(2.5 / h)
    params = {"gust_x": 4.0, "gust_y": -2.0, "t_g": 0.7, "d_g": 1.1}
    outputs = ("wind_x", "wind_y")
    summed = run(path, summed_times(h, n), h, outputs, **params)
    exact = run(path, exact_times(h, n), h, outputs, **params)
    assert_close(summed, exact)
    peak = max(row[0] for row in exact)
    assert peak == pytest.approx(2.5 + 4.0, abs=1e-3)  # w0_x + gust_x at t_g + d_g / 2


@pytest.mark.slow
@pytest.mark.parametrize("h", [0.01, 0.001])
def test_turbulence_samples_are_the_same_however_the_importer_adds_time(built_fmus, fmi_version, h):
    path = built_fmus[("wind", fmi_version)]
    n = round(3.0 / h)
    params = {"sigma_u": 1.0, "sigma_v": 1.0, "h_turb": 0.05}
    summed = run(path, summed_times(h, n), h, ("wind_x", "wind_y"), **params)
    exact = run(path, exact_times(h, n), h, ("wind_x", "wind_y"), **params)
    assert_close(summed, exact)


@pytest.mark.parametrize("h", [0.01, 0.001])
def test_controller_samples_at_the_same_steps_however_the_importer_adds_time(built_fmus, fmi_version, h):
    path = built_fmus[("controller", fmi_version)]
    n = round(3.0 / h)

    def inputs(k: int) -> dict:  # the same inputs at step k for both importers
        t = k * h
        return {"x": math.sin(t), "y": 0.3 * t, "psi": 0.1 * math.cos(t), "vx_d": 1.0}

    outputs = ("v_q", "tau_psi", "psi_d")
    summed = run(path, summed_times(h, n), h, outputs, inputs, h_c=0.01)
    exact = run(path, exact_times(h, n), h, outputs, inputs, h_c=0.01)
    assert_close(summed, exact)
    changes = [k for k in range(1, n) if exact[k] != exact[k - 1]]
    assert len(changes) == pytest.approx(3.0 / 0.01, abs=2)  # one sample per h_c, no more, no less
