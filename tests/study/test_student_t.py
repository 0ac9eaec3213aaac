"""Student's t quantile of the controller benchmark's intervals (windquad_cosim.study.student_t)
against scipy.stats.t, and the incomplete beta function behind it against scipy.special."""

from __future__ import annotations

import numpy as np
import pytest

from windquad_cosim.study import student_t

scipy = pytest.importorskip("scipy", reason="scipy is in the dev extra; these compare with it")


@pytest.mark.parametrize("df", [1, 2, 3, 4, 5, 9, 19, 29, 99, 1000, 2.5, 0.3])
def test_the_quantile_is_scipys(df):
    from scipy.stats import t

    for p in (0.5, 0.6, 0.9, 0.95, 0.975, 0.995, 0.9999, 0.025, 1e-5):
        assert student_t.quantile(p, df) == pytest.approx(t.ppf(p, df), rel=1e-12, abs=1e-13)


@pytest.mark.parametrize("df", [5e4, 2e5, 1e7, 1e12])
def test_the_quantile_keeps_its_digits_at_many_degrees_of_freedom(df):
    """There log B(df/2, 1/2) cancels: the expansion about the normal quantile takes over."""
    from scipy.stats import t

    for p in (0.6, 0.975, 0.999999, 1e-9):
        assert student_t.quantile(p, df) == pytest.approx(t.ppf(p, df), rel=1e-10)


def test_the_incomplete_beta_function_is_scipys():
    from scipy.special import betainc

    for a in (0.5, 1.0, 2.5, 10.0, 50.0):
        for b in (0.5, 1.0, 3.0, 20.0):
            for x in np.linspace(0.0, 1.0, 23):
                assert student_t.incomplete_beta(a, b, x) == pytest.approx(betainc(a, b, x), abs=1e-14)


def test_the_95_percent_quantile_of_two_seeds_is_the_textbook_12_706():
    assert student_t.quantile(0.975, 1) == pytest.approx(12.7062047, abs=1e-6)
    assert student_t.cdf(student_t.quantile(0.975, 9), 9) == pytest.approx(0.975, abs=1e-14)


@pytest.mark.parametrize("p, df", [(0.0, 3), (1.0, 3), (0.5, 0), (float("nan"), 3)])
def test_a_quantile_outside_the_distribution_is_refused(p, df):
    with pytest.raises(ValueError, match="0 < p < 1 and df > 0"):
        student_t.quantile(p, df)
