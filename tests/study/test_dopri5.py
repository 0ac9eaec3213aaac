"""The monolithic reference's integrator (windquad_cosim.study.dopri5): exact solutions, the
tolerance it promises, outputs on the requested times, a clear failure, and scipy's solve_ivp
(DOP853, an independent implementation of a different pair) on the closed loop itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from windquad_cosim.errors import MonolithicError
from windquad_cosim.study.dopri5 import B4, B5, A, C, IntegrationError, integrate
from windquad_cosim.study.monolithic import simulate_reference


def test_the_tableau_is_consistent():
    """Each stage's weights sum to its node, both solutions' weights sum to 1: a mistyped
    coefficient breaks one of these (the order tests below catch the rest)."""
    for c, row in zip(C, A):
        assert sum(row) == pytest.approx(c, abs=1e-15)
    assert sum(B5) == pytest.approx(1.0, abs=1e-15) and sum(B4) == pytest.approx(1.0, abs=1e-15)
    # the fifth-order conditions sum b_i c_i^k = 1/(k+1), k = 1..4
    for k in range(1, 5):
        assert sum(b * c ** k for b, c in zip(B5, C)) == pytest.approx(1 / (k + 1), abs=1e-14)


def test_a_harmonic_oscillator_is_solved_to_the_tolerance_at_every_requested_time():
    times = np.array([0.0, 0.3, 0.3, 1.0, 2.5, 7.0, 10.0])
    at, end, evaluations = integrate(lambda t, y: (y[1], -y[0]), 0.0, 10.0, [1.0, 0.0], times)
    exact = np.column_stack([np.cos(times), -np.sin(times)])
    assert np.abs(at - exact).max() < 1e-8
    assert np.allclose(end, [math.cos(10.0), -math.sin(10.0)], atol=1e-8, rtol=0)
    assert at[0].tolist() == [1.0, 0.0]  # the start time is the initial state itself
    assert at[1].tolist() == at[2].tolist()  # a repeated time has the same state
    assert evaluations < 5000


def test_the_error_follows_the_tolerance():
    """y' = -2 t y^2, y(0) = 1: y = 1 / (1 + t^2). The global error stays within a small
    multiple of the tolerance, and each tighter tolerance gives a smaller error."""
    times = np.linspace(0.0, 5.0, 11)
    errors = []
    for tol in (1e-6, 1e-8, 1e-10):
        at, _, _ = integrate(lambda t, y: (-2.0 * t * y[0] ** 2,), 0.0, 5.0, [1.0], times, rtol=tol, atol=tol)
        errors.append(np.abs(at[:, 0] - 1.0 / (1.0 + times ** 2)).max())
        assert errors[-1] < 20 * tol
    assert errors[0] > errors[1] > errors[2]


def test_a_solution_that_blows_up_is_a_clear_error():
    """y' = y^2, y(0) = 1 is 1 / (1 - t): no integrator passes t = 1."""
    with pytest.raises(IntegrationError, match="step size underflow|steps"):
        integrate(lambda t, y: (y[0] ** 2,), 0.0, 2.0, [1.0], np.array([2.0]))


def test_a_solution_that_slides_on_a_discontinuity_fails_naming_where_it_stalled(monkeypatch):
    """y' = -sign(y) from 1 reaches 0 at t = 1 and slides there (no ODE solution goes on): the step
    collapses and the error names t = 1, not only the span asked for (the closed loop does this when
    the bidirectional flip chatters). MAX_STEPS lowered so that the test takes milliseconds."""
    import windquad_cosim.study.dopri5 as dopri5

    monkeypatch.setattr(dopri5, "MAX_STEPS", 5000)
    with pytest.raises(IntegrationError, match=r"stalled at t = 1\.0000") as info:
        integrate(lambda t, y: (-math.copysign(1.0, y[0]),), 0.0, 3.0, [1.0], np.array([3.0]))
    assert "between t = 0.0 and 3.0" in str(info.value)


def test_the_closed_loop_agrees_with_scipys_dop853():
    """The paper's scenario with sliding, over the wind change at 20 s, sampled at the
    recording grid: the two integrators agree far below any co-simulation difference
    (>= 5e-3 m at the study's finest step)."""
    pytest.importorskip("scipy", reason="scipy is in the dev extra; this compares the built-in integrator with it")
    times = np.arange(0, 1501) * 0.02
    ours = simulate_reference({}, 30.0, times)
    theirs = simulate_reference({}, 30.0, times, method="DOP853")
    for a, b in (("plant.x", "plant.y"), ("controller.w_hat_x", "controller.w_hat_y")):
        assert np.hypot(ours[a] - theirs[a], ours[b] - theirs[b]).max() < 1e-8


def test_an_unknown_method_without_scipy_names_the_built_in_one(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "scipy.integrate", None)  # as when scipy is not installed
    with pytest.raises(MonolithicError, match="built-in method is 'dopri5'"):
        simulate_reference({}, 1.0, np.linspace(0, 1, 3), method="LSODA")


@pytest.mark.parametrize("t0, t1, times", [(0.0, 1.0, [0.5, 1.5]), (0.0, 1.0, [-0.1]), (1.0, 1.0, [1.0]),
                                           (0.0, 1.0, [[0.5]])])
def test_times_outside_the_span_or_an_empty_span_are_refused(t0, t1, times):
    with pytest.raises(ValueError, match=r"t1 > t0 and 1-D times inside \[t0, t1\]"):
        integrate(lambda t, y: (-y[0],), t0, t1, [1.0], np.array(times))
