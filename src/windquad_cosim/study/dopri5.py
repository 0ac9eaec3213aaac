"""Dormand-Prince 5(4): the explicit embedded Runge-Kutta pair, with step-size control,
that integrates the monolithic reference. Written here so that the runtime needs no
scipy; tests/study/test_dopri5.py checks it against scipy's solve_ivp.

Sources (published formulae, no code):
- the pair RK5(4)7M: J. R. Dormand and P. J. Prince, "A family of embedded Runge-Kutta
  formulae", J. Comput. Appl. Math. 6 (1980) 19-26, Table 2;
- the error norm, the step-size controller and the starting step: E. Hairer,
  S. P. Norsett and G. Wanner, Solving Ordinary Differential Equations I, 2nd ed.,
  Springer 1993, section II.4.

Every step ends on the next requested output time, so outputs need no interpolation:
they are the integrator's own states."""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
A = ((),
     (1 / 5,),
     (3 / 40, 9 / 40),
     (44 / 45, -56 / 15, 32 / 9),
     (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
     (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
     (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84))
B5 = A[6] + (0.0,)  # the fifth-order weights (the last stage is FSAL: f at the new point)
B4 = (5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40)
E = tuple(b - bs for b, bs in zip(B5, B4))  # y5 - y4 = h * sum E_i k_i
A_MATRIX = np.array([list(row) + [0.0] * (7 - len(row)) for row in A])  # A as a 7 x 7 lower triangle
E_ROW = np.array(E)

SAFETY, FAC_MIN, FAC_MAX = 0.9, 0.2, 10.0
MAX_STEPS = 2_000_000

Rhs = Callable[..., Sequence[float]]


class IntegrationError(RuntimeError):
    """The integrator could not meet the tolerance (step size underflow or too many steps)."""


def _norm(v: np.ndarray, scale: np.ndarray) -> float:
    return math.sqrt(float(np.mean((v / scale) ** 2)))


def _first_step(f: Rhs, t0: float, y0: np.ndarray, f0: np.ndarray, span: float, rtol: float, atol: float,
                args: tuple) -> float:
    """Hairer, Norsett and Wanner's starting step (II.4), for an order-5 method."""
    scale = atol + rtol * np.abs(y0)
    d0, d1 = _norm(y0, scale), _norm(f0, scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, span)
    f1 = np.asarray(f(t0 + h0, y0 + h0 * f0, *args), dtype=float)
    d2 = _norm(f1 - f0, scale) / h0
    h1 = max(1e-6, h0 * 1e-3) if max(d1, d2) <= 1e-15 else (0.01 / max(d1, d2)) ** (1 / 5)
    return min(100 * h0, h1, span)


def integrate(f: Rhs, t0: float, t1: float, y0, times: np.ndarray, rtol: float = 1e-10, atol: float = 1e-10,
              args: tuple = ()) -> tuple[np.ndarray, np.ndarray, int]:
    """Integrate y' = f(t, y, *args) from t0 to t1 > t0.

    Returns (the states at `times`, a non-decreasing array inside [t0, t1], one row
    each; the state at t1; the number of right-hand-side evaluations)."""
    times = np.asarray(times, dtype=float)
    if not t1 > t0 or times.ndim != 1 or (times.size and not (times.min() >= t0 and times.max() <= t1)):
        raise ValueError(f"integrate needs t1 > t0 and 1-D times inside [t0, t1]: t0 = {t0}, t1 = {t1}, "
                         f"times in [{times.min() if times.size else None}, {times.max() if times.size else None}]")
    y = np.array(y0, dtype=float)
    out = np.empty((times.size, y.size))
    t = float(t0)
    k = np.empty((7, y.size))  # the stages' slopes; k[0] is f at the step's start (FSAL: the last k[6])
    k[0] = f(t, y, *args)
    evaluations = 1
    h = _first_step(f, t, y, k[0].copy(), t1 - t0, rtol, atol, args)
    evaluations += 1
    targets = [float(x) for x in np.unique(np.append(times[times > t], t1)) if x <= t1]
    out[times == t] = y
    steps, rejected_last = 0, False
    for target in targets:
        while t < target:
            clamped = h >= target - t
            step = target - t if clamped else h
            with np.errstate(all="ignore"):  # a step into an overflow is rejected below, not warned about
                for i in range(1, 7):
                    yi = y + step * (A_MATRIX[i, :i] @ k[:i])
                    k[i] = f(t + C[i] * step, yi, *args)
                y_new = yi  # stage 7 is evaluated at the fifth-order solution (FSAL)
                err = _norm(step * (E_ROW @ k), atol + rtol * np.maximum(np.abs(y), np.abs(y_new)))
            evaluations += 6
            if not math.isfinite(err):
                err = math.inf
            factor = SAFETY * err ** -0.2 if err > 0 else FAC_MAX
            steps += 1
            if steps > MAX_STEPS:
                raise IntegrationError(f"more than {MAX_STEPS:,} steps between t = {t0} and {t1}, stalled at "
                                       f"t = {t:.10g} with steps of {step:.3g} s: the right-hand side switches "
                                       "there faster than any step resolves (a solution sliding along a "
                                       "discontinuity has no ODE solution to follow)")
            if err <= 1.0:
                t = target if clamped else t + step
                y = y_new
                k[0] = k[6]
                grown = step * min(FAC_MAX if not rejected_last else 1.0, max(FAC_MIN, factor))
                h = max(h, grown) if clamped else grown  # a step cut short to land on a target says little
                rejected_last = False
            else:
                h = step * max(FAC_MIN, factor)
                rejected_last = True
                if h < 1e-14 * max(1.0, abs(t)):
                    raise IntegrationError(f"step size underflow at t = {t}: the tolerance rtol = {rtol}, "
                                           f"atol = {atol} cannot be met")
        out[times == target] = y
    return out, y, evaluations
