"""The wind FMU against closed forms and the Dryden statistics, one doStep at a
time (docs/model.md sections 2 and 6; paper eqs. 11-13)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.support import fmu_driver
from tests.support.fmu_driver import FmuDriver

# docs/model.md section 5, straight-line scenario (the FMU's start values)
W0 = (2.5, -2.0)
W1 = (-3.0, 2.0)
T_CHANGE = 20.0
OM = (1.0, 1.3)
PH = (0.0, 0.5)
NO_MEAN_WIND = dict(w0_x=0.0, w0_y=0.0, w1_x=0.0, w1_y=0.0)


@pytest.fixture
def path(built_fmus, fmi_version):
    return built_fmus[("wind", fmi_version)]


@pytest.fixture
def wind(path):
    with FmuDriver(path) as d:
        yield d


def xy(d: FmuDriver) -> tuple[float, float]:
    return d.get("wind_x"), d.get("wind_y")


def record(d: FmuDriver, n: int, h: float) -> list[tuple[float, float]]:
    out = []
    for _ in range(n):
        d.step(h)
        out.append(xy(d))
    return out


def run_alone(path, n: int, h: float = 0.01, **params) -> list[tuple[float, float]]:
    with FmuDriver(path) as d:
        d.initialize(**params)
        return record(d, n, h)


# -- static wind W_o and its change ------------------------------------------

def test_static_wind_before_the_change(wind):
    wind.initialize()
    assert xy(wind) == W0
    assert wind.get("wind_z") == 0.0
    wind.step(7.5)
    wind.step(12.49)
    assert xy(wind) == W0


@pytest.mark.parametrize("steps, expected", [((19.999999,), W0), ((20.0,), W1), ((10.0, 10.0), W1),
                                             ((20.000001,), W1), ((25.0,), W1)])
def test_the_drastic_change_at_t_change(wind, steps, expected):
    wind.initialize()
    for h in steps:
        wind.step(h)
    assert xy(wind) == expected


def test_initial_outputs_are_the_wind_at_the_start_time(wind):
    wind.initialize(start_time=25.0, a_x=1.0, a_y=0.5)
    assert wind.get("wind_x") == pytest.approx(W1[0] + 1.0 * math.sin(OM[0] * 25.0 + PH[0]), abs=1e-14)
    assert wind.get("wind_y") == pytest.approx(W1[1] + 0.5 * math.sin(OM[1] * 25.0 + PH[1]), abs=1e-14)


# -- fast time-varying Delta_W (paper eq. 13) --------------------------------

def test_sinusoid_is_exact(wind):
    a = (1.0, 0.7)
    wind.initialize(a_x=a[0], a_y=a[1])
    assert wind.get("wind_y") == pytest.approx(W0[1] + a[1] * math.sin(PH[1]), abs=1e-12)
    for n in (3, 37, 180):
        for _ in range(n):
            wind.step(0.01)
        t = wind.time
        assert wind.get("wind_x") == pytest.approx(W0[0] + a[0] * math.sin(OM[0] * t + PH[0]), abs=1e-12)
        assert wind.get("wind_y") == pytest.approx(W0[1] + a[1] * math.sin(OM[1] * t + PH[1]), abs=1e-12)
    wind.step(25.0 - wind.time)  # past the change the sinusoid rides on w1
    t = wind.time
    assert wind.get("wind_x") == pytest.approx(W1[0] + a[0] * math.sin(OM[0] * t + PH[0]), abs=1e-12)


# -- 1-cosine gust -----------------------------------------------------------

@pytest.mark.parametrize("t, fraction", [(1.0, 0.0), (2.0, 0.0), (2.2, 0.5), (2.4, 1.0), (2.6, 0.5),
                                         (2.8, 0.0), (2.9, 0.0), (30.0, 0.0)])
def test_one_minus_cosine_gust(wind, t, fraction):
    """Gust A/2 (1 - cos(2 pi (t - t_g)/d_g)) from t_g = 2 for d_g = 0.8: zero at its
    start, A/2 at a quarter, the peak A in the middle, zero at and after its end."""
    A = (3.0, -1.5)
    wind.initialize(gust_x=A[0], gust_y=A[1], t_g=2.0, d_g=0.8)
    wind.step(t)
    base = W0 if t < T_CHANGE else W1
    assert wind.get("wind_x") == pytest.approx(base[0] + fraction * A[0], abs=1e-12)
    assert wind.get("wind_y") == pytest.approx(base[1] + fraction * A[1], abs=1e-12)
    if fraction == 0.0 and t != 2.8:  # outside the gust, or exactly at its start: no rounding at all
        assert xy(wind) == base


# -- turbulence off, and per axis ------------------------------------------------

def test_turbulence_off_is_exactly_deterministic(wind):
    a = (0.8, 1.1)
    wind.initialize(a_x=a[0], a_y=a[1], sigma_u=0.0, sigma_v=0.0)
    for _ in range(300):
        wind.step(0.01)
        t = wind.time
        assert xy(wind) == (W0[0] + a[0] * math.sin(OM[0] * t + PH[0]), W0[1] + a[1] * math.sin(OM[1] * t + PH[1]))


@pytest.mark.parametrize("axis_on", ["sigma_u", "sigma_v"])
def test_one_axis_of_turbulence_leaves_the_other_exact(wind, axis_on):
    wind.initialize(**{axis_on: 2.0}, L_u=1.2, L_v=1.2)
    values = record(wind, 100, 0.01)
    noisy, quiet = (0, 1) if axis_on == "sigma_u" else (1, 0)
    assert all(v[quiet] == W0[quiet] for v in values)
    assert len({v[noisy] for v in values}) == 100


@pytest.mark.parametrize("name, value", [("d_g", 0.0), ("h_turb", 0.0), ("L_u", 0.0), ("L_v", -1.0),
                                         ("V_turb", 0.0), ("sigma_u", -0.1), ("sigma_v", -0.1), ("a_x", -1.0),
                                         ("seed", -1)])
def test_out_of_range_parameters_are_refused(wind, name, value):
    with pytest.raises(fmu_driver.FMICallException):
        wind.set(**{name: value})
    assert any(name in m and "minimum" in m for m in wind.error_messages())


# -- the random stream: reproducible, seeded, per instance ---------------------

TURB = dict(sigma_u=1.5, sigma_v=2.0, L_u=1.2, L_v=2.4, **NO_MEAN_WIND)


def test_same_seed_gives_the_identical_stream(path):
    assert run_alone(path, 500, seed=7, **TURB) == run_alone(path, 500, seed=7, **TURB)


def test_another_seed_gives_another_stream(path):
    a = np.array(run_alone(path, 500, seed=7, **TURB))
    b = np.array(run_alone(path, 500, seed=8, **TURB))
    assert np.all(a != b)
    c = np.array(run_alone(path, 500, seed=0, **TURB))  # seed 0 is a valid stream too
    assert np.all(c != a) and np.all(np.isfinite(c))


def test_two_instances_interleaved_do_not_interfere(path, monkeypatch):
    """Both instances load the same extracted binary, so any global state in the
    library would be shared between them; each must still give its solo stream."""
    n = 300
    alone = {s: run_alone(path, n, seed=s, **TURB) for s in (1, 2)}
    first = FmuDriver(path, instance_name="first")
    monkeypatch.setattr(fmu_driver, "extract", lambda *args, **kwargs: first._dir)
    second = FmuDriver(path, instance_name="second")
    try:
        first.initialize(seed=1, **TURB)
        second.initialize(seed=2, **TURB)
        together = {1: [], 2: []}
        for _ in range(n):
            for seed, d in ((1, first), (2, second)):
                d.step(0.01)
                together[seed].append(xy(d))
    finally:
        second.close()
        first.close()
    assert together == alone


def test_repeated_initialization_restarts_from_the_seed(path):
    """model_initialize may run several times in initialization mode; the stream
    after exitInitializationMode depends only on the final parameters."""
    with FmuDriver(path) as d:
        d.set(seed=99, **TURB)
        d.enter_init()
        xy(d)  # computes outputs: seeds and draws with seed 99
        d.set(seed=3)
        xy(d)
        d.exit_init()
        values = record(d, 200, 0.01)
    assert values == run_alone(path, 200, seed=3, **TURB)


def test_fmu_state_captures_the_random_stream(wind):
    wind.initialize(seed=5, **TURB)
    record(wind, 50, 0.01)
    state = wind.fmu.getFMUState()
    t = wind.time
    first = record(wind, 100, 0.01)
    wind.fmu.setFMUState(state)
    wind.time = t
    assert record(wind, 100, 0.01) == first


def test_turbulence_is_held_between_samples(path):
    """h_turb = 50 ms under 10 ms steps: each sample holds for five steps, and the
    samples are those of a run stepping 50 ms at a time."""
    params = dict(TURB, h_turb=0.05, seed=11)
    runs = {}
    for h, n in ((0.01, 200), (0.05, 40)):
        with FmuDriver(path) as d:
            d.initialize(**params)
            runs[h] = [xy(d)] + record(d, n, h)  # runs[h][i] is at t = i h
    samples = runs[0.05]  # sample k holds on [0.05 k, 0.05 (k + 1))
    assert [runs[0.01][i] for i in range(201)] == [samples[i // 5] for i in range(201)]
    assert len(set(samples)) == 41


# -- Dryden statistics -------------------------------------------------------------

def _autocorrelation(rho_pos: np.ndarray) -> np.ndarray:
    """Two-sided rho_k, k = -K..K, from rho_0..rho_K."""
    return np.concatenate([rho_pos[:0:-1], rho_pos])


def standard_errors(rho_pos: np.ndarray, n: int) -> tuple[float, float, float]:
    """Large-sample standard errors of a Gaussian process' sample mean (in units of
    sigma), sample standard deviation (relative) and lag-1 autocorrelation, from its
    theoretical autocorrelation (Bartlett 1946; Box & Jenkins, Time Series Analysis,
    eq. 2.1.13):
        Var(mean) = sigma^2/N sum_k rho_k,   Var(s^2)/sigma^4 = 2/N sum_k rho_k^2,
        Var(r_1) = 1/N sum_k (rho_{k+1}^2 + rho_{k-1} rho_{k+1} - 4 rho_1 rho_k rho_{k+1} + 2 rho_1^2 rho_k^2)."""
    rho = _autocorrelation(rho_pos)
    r1 = rho_pos[1]
    plus = np.append(rho[1:], 0.0)    # rho_{k+1}
    minus = np.insert(rho[:-1], 0, 0.0)  # rho_{k-1}
    se_mean = math.sqrt(rho.sum() / n)
    se_std = math.sqrt(np.sum(rho ** 2) / (2 * n))  # s/sigma = sqrt(s^2/sigma^2): half the relative error
    se_r1 = math.sqrt(np.sum(plus ** 2 + minus * plus - 4 * r1 * rho * plus + 2 * r1 ** 2 * rho ** 2) / n)
    return se_mean, se_std, se_r1


def lag1(x: np.ndarray) -> float:
    d = x - x.mean()
    return float(np.dot(d[:-1], d[1:]) / np.dot(d, d))


def test_bartlett_errors_reduce_to_the_ar1_textbook_case():
    a, n = 0.9, 1000
    se_mean, se_std, se_r1 = standard_errors(a ** np.arange(400), n)
    assert se_r1 == pytest.approx(math.sqrt((1 - a * a) / n), rel=1e-9)
    assert se_mean == pytest.approx(math.sqrt((1 + a) / (1 - a) / n), rel=1e-9)
    assert se_std == pytest.approx(math.sqrt((1 + a * a) / (1 - a * a) / (2 * n)), rel=1e-9)


def test_dryden_starts_stationary(wind):
    """u[0] ~ N(0, sigma_u^2) and x[0] ~ N(0, P): over 4000 seeds (reset between
    them) the initial outputs have standard deviation sigma. The draws are
    independent, so SE(s/sigma) = 1/sqrt(2 N) = 1.1 %; the tolerance is 5 SE. A
    filter started at 0 fails by 100 %, one started with P = I by far more."""
    n, sigma_u, sigma_v = 4000, 1.5, 2.0
    w = np.empty((n, 2))
    for seed in range(n):
        wind.fmu.reset()
        wind.initialize(seed=seed, sigma_u=sigma_u, sigma_v=sigma_v, **NO_MEAN_WIND)  # default tau = 16.7 s
        w[seed] = xy(wind)
    se = 1 / math.sqrt(2 * n)
    assert w[:, 0].std() / sigma_u == pytest.approx(1.0, abs=5 * se)
    assert w[:, 1].std() / sigma_v == pytest.approx(1.0, abs=5 * se)
    assert abs(w[:, 0].mean()) < 5 * sigma_u / math.sqrt(n) and abs(w[:, 1].mean()) < 5 * sigma_v / math.sqrt(n)


@pytest.mark.slow
def test_dryden_standard_deviation_and_autocorrelation(path):
    """200 000 samples of T = 10 ms, one doStep each, with tau_u = 0.1 s and
    tau_v = 0.05 s (20 000 and 40 000 correlation times; T/tau_v = 0.2 makes the
    lateral test sensitive to the discretisation, e.g. dropping the off-diagonal of
    Q moves sigma by 5 %). Tolerances are 5 standard errors from Bartlett's
    formulas with the theoretical autocorrelation, which accounts for the
    correlation between samples: SE(s/sigma) = 0.5 % (x) and 0.3 % (y), SE(r_1) =
    1e-3 and 1.5e-3. A filter fed unit-variance noise without the sqrt(1 - a^2)
    scaling (docs/model.md section 6) misses sigma by a factor 2.3."""
    n, T, V = 200_000, 0.01, 12.0
    sigma_u, sigma_v, L_u, L_v = 1.5, 2.0, 1.2, 0.6
    tau_u, tau_v = L_u / V, L_v / V
    with FmuDriver(path) as d:
        d.initialize(sigma_u=sigma_u, sigma_v=sigma_v, L_u=L_u, L_v=L_v, V_turb=V, h_turb=T, seed=2024,
                     **NO_MEAN_WIND)
        vr = [d._vr("wind_x"), d._vr("wind_y")]
        get = d.fmu.getReal if d.version == "2.0" else d.fmu.getFloat64
        w = np.empty((n, 2))
        for k in range(n):
            d.fmu.doStep(k * T, T)  # time from the integer counter, as a master should
            w[k] = get(vr)
    u, v = w[:, 0], w[:, 1]

    K = 5000  # lags kept: 500 tau_u and 1000 tau_v, past any visible correlation
    rho_u = math.exp(-T / tau_u) ** np.arange(K)
    # lateral: rho_k = C Phi^k P C^T / sigma^2 (C P C^T = sigma^2)
    r = T / tau_v
    Phi = math.exp(-r) * np.array([[1 + r, T], [-T / tau_v ** 2, 1 - r]])
    P = np.diag([tau_v ** 3 / 4, tau_v / 4])
    C = sigma_v * math.sqrt(tau_v) * np.array([1 / tau_v ** 2, math.sqrt(3) / tau_v])
    assert C @ P @ C == pytest.approx(sigma_v ** 2, rel=1e-12)
    rho_v = np.empty(K)
    PC = P @ C
    for k in range(K):
        rho_v[k] = C @ PC / sigma_v ** 2
        PC = Phi @ PC
    assert rho_u[-1] < 1e-200 and abs(rho_v[-1]) < 1e-100

    for x, sigma, rho, name in ((u, sigma_u, rho_u, "longitudinal"), (v, sigma_v, rho_v, "lateral")):
        se_mean, se_std, se_r1 = standard_errors(rho, n)
        assert abs(x.mean()) < 5 * se_mean * sigma, name
        assert x.std() / sigma == pytest.approx(1.0, abs=5 * se_std), name
        assert lag1(x) == pytest.approx(rho[1], abs=5 * se_r1), name
    assert rho_u[1] == pytest.approx(math.exp(-T / tau_u), rel=1e-15)
    # the two axes come from separate draws: uncorrelated (SE^2 = sum_k rho_u,k rho_v,k / N)
    cross = np.corrcoef(u, v)[0, 1]
    assert abs(cross) < 5 * math.sqrt(np.sum(_autocorrelation(rho_u) * _autocorrelation(rho_v)) / n)


# -- the vertical component (docs/vehicle.md section 1: the full vehicle sees 3-D wind) -------

def run_xyz(path, n: int, h: float = 0.01, **params) -> np.ndarray:
    with FmuDriver(path) as d:
        d.initialize(**params)
        vr = [d._vr("wind_x"), d._vr("wind_y"), d._vr("wind_z")]
        get = d.fmu.getReal if d.version == "2.0" else d.fmu.getFloat64
        out = np.empty((n, 3))
        for k in range(n):
            d.fmu.doStep(k * h, h)
            out[k] = get(vr)
    return out


def test_vertical_wind_is_zero_at_its_defaults(path):
    w = run_xyz(path, 500, a_x=1.0, gust_x=2.0, t_g=1.0, **TURB)
    assert np.all(w[:, 2] == 0.0)


def test_vertical_parameters_leave_the_horizontal_wind_bit_for_bit(path):
    """The vertical filter draws from its own stream: switching it on (and a
    vertical gust) changes nothing on x and y."""
    base = run_xyz(path, 2000, a_x=1.0, gust_x=2.0, t_g=1.0, seed=5, **TURB)
    vertical = run_xyz(path, 2000, a_x=1.0, gust_x=2.0, t_g=1.0, seed=5, sigma_w=1.0, L_w=3.0, gust_z=1.5, **TURB)
    assert np.array_equal(base[:, :2], vertical[:, :2])
    assert np.all(vertical[:, 2] != 0.0)


def test_vertical_gust_is_the_one_minus_cosine(path):
    w = run_xyz(path, 400, gust_z=-1.5, t_g=1.0, d_g=2.0, **NO_MEAN_WIND)
    t = 0.01 * np.arange(1, 401)
    inside = (t > 1.0 + 1e-9) & (t < 3.0 - 1e-9)
    expected = np.where(inside, -0.75 * (1.0 - np.cos(2.0 * math.pi * (t - 1.0) / 2.0)), 0.0)
    assert np.abs(w[:, 2] - expected).max() < 1e-12
    assert np.all(w[:, :2] == 0.0)


@pytest.mark.slow
def test_vertical_dryden_standard_deviation_and_autocorrelation(path):
    """As the lateral test above, for the vertical filter (same second-order
    form, MIL-F-8785C): 100 000 samples, tau_w = 0.05 s, 5 standard errors."""
    n, T, V, sigma_w, L_w = 100_000, 0.01, 12.0, 0.8, 0.6
    tau = L_w / V
    w = run_xyz(path, n, T, sigma_w=sigma_w, L_w=L_w, V_turb=V, h_turb=T, seed=99, sigma_v=2.0, L_v=0.6,
                **NO_MEAN_WIND)
    z = w[:, 2]
    r = T / tau
    Phi = math.exp(-r) * np.array([[1 + r, T], [-T / tau ** 2, 1 - r]])
    P = np.diag([tau ** 3 / 4, tau / 4])
    C = sigma_w * math.sqrt(tau) * np.array([1 / tau ** 2, math.sqrt(3) / tau])
    rho = np.empty(3000)
    PC = P @ C
    for k in range(len(rho)):
        rho[k] = C @ PC / sigma_w ** 2
        PC = Phi @ PC
    se_mean, se_std, se_r1 = standard_errors(rho, n)
    assert abs(z.mean()) < 5 * se_mean * sigma_w
    assert z.std() / sigma_w == pytest.approx(1.0, abs=5 * se_std)
    assert lag1(z) == pytest.approx(rho[1], abs=5 * se_r1)
    # its own stream: uncorrelated with the lateral filter of the same time constant
    assert abs(np.corrcoef(w[:, 1], z)[0, 1]) < 5 * math.sqrt(np.sum(_autocorrelation(rho) ** 2) / n)
