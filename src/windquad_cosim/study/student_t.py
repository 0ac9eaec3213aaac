"""Student's t quantile for the confidence intervals of the controller benchmark, so that
the runtime needs no scipy (tests/study/test_student_t.py checks it against scipy.stats.t).

The distribution function through the regularized incomplete beta function, for t >= 0:
F(t) = 1 - I_x(df/2, 1/2) / 2 with x = df / (df + t^2) (Abramowitz and Stegun 26.7.1,
26.5.27); I_x by its continued fraction (DLMF 8.17.22, evaluated by Lentz's method), and
the quantile by bisection on that tail (above LARGE_DF degrees of freedom, the expansion
about the normal quantile)."""

from __future__ import annotations

import math

TINY = 1e-300
# Above this many degrees of freedom the quantile is the normal one with the Cornish-Fisher terms in
# 1/df and 1/df^2 (Abramowitz and Stegun 26.7.5; the next term is below 1e-14 there)
LARGE_DF = 1e5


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


def incomplete_beta(a: float, b: float, x: float, y: float | None = None) -> float:
    """The regularized incomplete beta function I_x(a, b), a, b > 0, 0 <= x <= 1; y = 1 - x
    when the caller has it more exactly than 1 - x gives (x near 1)."""
    y = 1.0 - x if y is None else y
    if x <= 0.0:
        return 0.0
    if y <= 0.0:
        return 1.0
    if x > (a + 1) / (a + b + 2):  # the fraction converges fast below this point: use the symmetry
        return 1.0 - incomplete_beta(b, a, y, x)
    log_front = a * math.log(x) + b * math.log(y) - (math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b))
    return math.exp(log_front) / a * _continued_fraction(a, b, x)


def upper_tail(t: float, df: float) -> float:
    """P(T > t), t >= 0, for Student's t with df degrees of freedom."""
    if t == 0.0:
        return 0.5
    q = df / t / t  # df / t^2 without overflowing t^2
    x, y = (1.0, 0.0) if math.isinf(q) else (q / (1.0 + q), 1.0 / (1.0 + q))  # df / (df + t^2) and 1 - that
    return 0.5 * incomplete_beta(df / 2, 0.5, x, y)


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
    if df > LARGE_DF:  # log B(df/2, 1/2) loses digits to cancellation there: the normal, corrected
        z = _bisect(lambda v: 0.5 * math.erfc(v / math.sqrt(2.0)), tail)
        return sign * (z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2))
    return sign * _bisect(lambda v: upper_tail(v, df), tail)


def _bisect(upper, tail: float) -> float:
    """The v >= 0 with upper(v) = tail, for a decreasing upper tail function."""
    low, high = 0.0, 1.0
    while upper(high) > tail:
        if math.isinf(high):
            return math.inf  # beyond the largest float (df far below 1, p near 0 or 1)
        low, high = high, 2.0 * high
    for _ in range(2100):  # enough halvings to resolve any float bracket
        mid = 0.5 * (low + high)
        if mid in (low, high):
            break
        low, high = (mid, high) if upper(mid) > tail else (low, mid)
    return 0.5 * (low + high)
