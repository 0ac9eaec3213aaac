"""Student's t quantile for the confidence intervals of the controller benchmark, so that
the runtime needs no scipy (tests/study/test_student_t.py checks it against scipy.stats.t).

The distribution function through the regularized incomplete beta function, for t >= 0:
F(t) = 1 - I_x(df/2, 1/2) / 2 with x = df / (df + t^2) (Abramowitz and Stegun 26.7.1,
26.5.27); I_x by its continued fraction (DLMF 8.17.22, evaluated by Lentz's method), and
the quantile by bisection on F."""

from __future__ import annotations

import math

TINY = 1e-300


def _continued_fraction(a: float, b: float, x: float) -> float:
    """1 / (1 + d1 / (1 + d2 / (1 + ...))), the continued fraction of I_x(a, b) (DLMF
    8.17.22), by the modified Lentz method on 1 + d1 / (1 + d2 / ...)."""
    f, c, d = 1.0, 1.0, 0.0
    for n in range(1, 10_000):
        m = n // 2
        if n % 2:
            term = -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))
        else:
            term = m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m))
        d = 1.0 + term * d
        d = 1.0 / (d if abs(d) > TINY else TINY)
        c = 1.0 + term / c
        c = c if abs(c) > TINY else TINY
        f *= c * d
        if abs(c * d - 1.0) < 1e-16:
            break
    return 1.0 / f


def incomplete_beta(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b), a, b > 0, 0 <= x <= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    if x > (a + 1) / (a + b + 2):  # the fraction converges fast below this point: use the symmetry
        return 1.0 - incomplete_beta(b, a, 1.0 - x)
    log_front = a * math.log(x) + b * math.log1p(-x) - (math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b))
    return math.exp(log_front) / a * _continued_fraction(a, b, x)


def upper_tail(t: float, df: float) -> float:
    """P(T > t), t >= 0, for Student's t with df degrees of freedom."""
    return 0.5 * incomplete_beta(df / 2, 0.5, df / (df + t * t))


def cdf(t: float, df: float) -> float:
    """P(T <= t) for Student's t with df degrees of freedom."""
    tail = upper_tail(abs(t), df)
    return 1.0 - tail if t >= 0 else tail


def quantile(p: float, df: float) -> float:
    """The t with P(T <= t) = p, 0 < p < 1, df > 0."""
    if not 0.0 < p < 1.0 or not df > 0:
        raise ValueError(f"quantile needs 0 < p < 1 and df > 0, got p = {p}, df = {df}")
    # bisect on the smaller tail, p or 1 - p (exact for p >= 0.5): near 0 and 1 it keeps its digits
    sign, tail = (-1.0, p) if p < 0.5 else (1.0, 1.0 - p)
    low, high = 0.0, 1.0
    while upper_tail(high, df) > tail:
        low, high = high, 2.0 * high
    for _ in range(200):
        mid = 0.5 * (low + high)
        if mid in (low, high):
            break
        low, high = (mid, high) if upper_tail(mid, df) > tail else (low, mid)
    return sign * 0.5 * (low + high)
