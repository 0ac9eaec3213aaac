"""The co-simulation (the four C FMUs under the default master: Gauss-Seidel, zoh, the mid-step
controller) against the independent continuous-time reference (study/monolithic.py) on cases
beyond the paper's two scenarios: every reference shape, an off-axis line, each switch off,
bidirectional flight, an airspeed lag, a gust, both saturations active, a heading far from the
path, non-zero initial states. tests/study/test_monolithic.py covers the paper's scenarios.

Why these tolerances. At h = 1 ms over 30 s the mid-step controller is second order, and the
measured maximum position difference is 2e-6 .. 2e-4 m (1.3 to 1.9 mm where a large initial turn
or the torque saturation makes the constant large); each case's tolerance is about twice its
measured value, so a defect of order h (one step of delay, a wrong branch for a sample, a
missing term: C h = 1 to 10 cm at 1 ms) or any O(1) disagreement fails. Where the wind varies in
time (gust, sinusoid Delta_W, a static change between grid points) the difference is first order
instead, and it is the co-simulation's, not a defect: the plant holds its wind input over each
communication step (docs/model.md section 1), an error of w' h^2 / 2 per step. With the wind held
on the same grid in the reference the remainder is second order again (gust: 1.3e-4 m at 4 ms,
3.4e-5 m at 2 ms, measured when this test was written)."""

from __future__ import annotations

import math
import random

import numpy as np
import pandas as pd
import pytest

from windquad_cosim.master import RunSettings, Simulation, load_system, run
from windquad_cosim.paths import project_root
from windquad_cosim.study.monolithic import ClosedLoop, reference_for_spec, resolve_parameters, simulate_reference

STRAIGHT = project_root() / "experiments" / "straight_line.toml"
STOP = 30.0
H = 0.001

# (id, parameters, tolerance on max |zeta_cosim - zeta_ref| at h = 1 ms [m]; measured value in the comment)
SECOND_ORDER = [
    ("line_off_axis", {"reference.chi": 2.0}, 4e-3),  # 1.9e-3 (a 2 rad turn at the start)
    ("line_backwards_offset", {"reference.chi": -2.5, "reference.x0": 3.0, "reference.y0": -2.0}, 1.5e-4),  # 6.7e-5
    ("circle", {"reference.shape": 2, "reference.R": 40.0}, 4e-5),  # 1.5e-5
    ("circle_offset", {"reference.shape": 2, "reference.R": 25.0, "reference.x0": -5.0, "reference.y0": 4.0,
                       "reference.V": 9.0}, 6e-5),  # 2.5e-5
    ("figure_eight", {"reference.shape": 3, "reference.R": 60.0}, 5e-5),  # 2.2e-5
    ("figure_eight_offset", {"reference.shape": 3, "reference.R": 40.0, "reference.x0": 6.0, "reference.y0": -3.0,
                             "reference.V": 10.0}, 1.6e-4),  # 7.9e-5
    ("adaptive_off", {"controller.adaptive": False, "controller.w_hat_x0": 1.0, "controller.w_hat_y0": -1.5},
     6e-5),  # 2.4e-5
    ("sliding_off", {"controller.sliding": False}, 1e-5),  # 2.5e-6
    ("heading_ff_off", {"controller.heading_ff": False}, 1e-4),  # 4.6e-5
    ("heading_ddff_off", {"controller.heading_ddff": False}, 3.5e-4),  # 1.6e-4
    ("bidirectional_line_behind", {"controller.bidirectional": True, "reference.chi": math.pi}, 3e-5),  # 1.1e-5
    ("bidirectional_heading_reversed", {"controller.bidirectional": True, "plant.psi0": 3.0}, 5e-5),  # 2.2e-5
    ("bidirectional_start_ahead", {"controller.bidirectional": True, "plant.x0": 20.0, "plant.y0": 3.0},
     5e-5),  # 2.1e-5: flies back to the path backwards, turns round on the way
    ("bidirectional_figure_eight", {"controller.bidirectional": True, "reference.shape": 3, "reference.R": 30.0,
                                    "reference.V": 8.0, "plant.psi0": 3.0}, 4e-4),  # 1.8e-4: backwards all the way
    ("airspeed_lag", {"plant.T_v": 0.5, "plant.v_a0": 3.0}, 5e-5),  # 1.9e-5
    ("airspeed_lag_backwards", {"plant.T_v": 0.3, "plant.v_a0": -2.0, "controller.bidirectional": True,
                                "reference.chi": 3.0}, 1e-4),  # 4.0e-5
    ("airspeed_saturated", {"plant.v_max": 14.0, "wind.w0_x": -4.0, "wind.w0_y": 3.0, "wind.w1_x": -5.0},
     2e-5),  # 8.0e-6
    ("torque_saturated", {"plant.tau_max": 8.0, "controller.tau_max": 8.0, "controller.eps": 0.5,
                          "plant.psi0": 2.0}, 3e-3),  # 1.3e-3
    ("heading_far_from_path", {"plant.psi0": 3.0}, 4e-4),  # 1.6e-4
    ("heading_turns_through_minus_pi", {"plant.psi0": -3.6}, 4e-4),  # 1.7e-4: e1 wraps, the short way down
    ("initial_rate_heading_estimate", {"plant.r0": 1.5, "plant.psi0": -0.7, "plant.x0": -3.0,
                                       "controller.w_hat_x0": 2.0, "controller.w_hat_y0": -1.0}, 6e-5),  # 2.6e-5
    ("inertia_mismatch", {"plant.I_z": 1.4, "controller.I_z": 1.0, "plant.tau_max": 30.0}, 1e-3),  # 4.8e-4
]
FIRST_ORDER = [  # the wind varies over a step, which the plant holds: C h
    ("gust", {"wind.gust_x": 4.0, "wind.gust_y": -3.0, "wind.t_g": 5.0, "wind.d_g": 2.0}, 3e-3),  # 1.4e-3
    ("sinusoid_varying_wind", {"reference.shape": 1, "wind.a_x": 1.0, "wind.a_y": 1.0}, 1e-3),  # 5.1e-4
    ("anisotropic_gains_and_wind", {"controller.K_p_x": 1.5, "controller.K_p_y": 0.7, "controller.Lambda_x": 0.8,
                                    "controller.Lambda_y": 0.3, "controller.K_s_x": 1.0, "controller.K_s_y": 3.0,
                                    "controller.phi": 0.5, "wind.a_x": 0.5, "wind.a_y": 1.5, "wind.om_x": 2.0,
                                    "wind.om_y": 0.7, "wind.ph_x": 1.0, "wind.ph_y": -0.3}, 7e-4),  # 3.5e-4
    ("wind_change_between_grid_points", {"wind.t_change": 12.3456}, 5e-3),  # 2.7e-3
]


@pytest.fixture(scope="module", autouse=True)
def project_fmus(built_fmus):
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]


def cosim(parameters: dict, step: float):
    spec = load_system(STRAIGHT, {"master.step": step, "controller.h_c": step, "master.stop_time": STOP,
                                  **parameters})
    spec.output_interval = 0.04
    outcome = run(spec, RunSettings())
    assert outcome.status.value == "completed", outcome.message
    return spec, outcome.table.to_pandas()


def position_difference(a: pd.DataFrame, b: pd.DataFrame) -> np.ndarray:
    assert len(a) == len(b) and np.allclose(a["time"], b["time"], rtol=0, atol=1e-9)
    return np.hypot(a["plant.x"] - b["plant.x"], a["plant.y"] - b["plant.y"]).to_numpy()


def exercises_its_feature(case: str, parameters: dict, run_: pd.DataFrame) -> None:
    """The case really does what its name says (else its agreement proves nothing)."""
    v_q, tau = run_["controller.v_q"].to_numpy(), run_["controller.tau_psi"].to_numpy()
    if parameters.get("controller.bidirectional"):
        assert (v_q < 0).mean() > 0.5, "flies backwards most of the time"
    if case == "airspeed_saturated":
        assert (np.abs(v_q) > parameters["plant.v_max"] + 0.5).mean() > 0.2
    if case in ("torque_saturated", "inertia_mismatch"):
        limit = parameters.get("controller.tau_max", 50.0)
        assert np.any(np.abs(tau) >= limit * (1 - 1e-9)) or np.any(np.abs(tau) >= parameters["plant.tau_max"])
    if case == "adaptive_off":
        assert np.all(run_["controller.w_hat_x"] == 1.0) and np.all(run_["controller.w_hat_y"] == -1.5)
    if case == "heading_far_from_path":  # psi - atan2(u) starts beyond pi: the wrapped e1 turns it up to 2 pi
        assert run_["plant.psi"].iloc[-1] > 1.5 * math.pi
    if case == "heading_turns_through_minus_pi":
        assert run_["plant.psi"].iloc[-1] < -1.5 * math.pi


@pytest.mark.slow
@pytest.mark.parametrize("case, parameters, tolerance", SECOND_ORDER + FIRST_ORDER,
                         ids=[c[0] for c in SECOND_ORDER + FIRST_ORDER])
def test_cosimulation_at_one_millisecond_matches_the_continuous_reference(case, parameters, tolerance):
    spec, cs = cosim(parameters, H)
    exercises_its_feature(case, parameters, cs)
    ref = reference_for_spec(spec)
    d = position_difference(cs, ref)
    assert d.max() < tolerance, (case, d.max(), float(cs["time"][d.argmax()]))
    assert np.abs(cs["plant.psi"] - ref["plant.psi"]).max() < 2.0 * tolerance + 1e-4  # same turns, same branch


@pytest.mark.slow
@pytest.mark.parametrize("case, parameters, order", [
    ("circle", SECOND_ORDER[2][1], 2), ("bidirectional_start_ahead", SECOND_ORDER[12][1], 2),
    ("torque_saturated", SECOND_ORDER[17][1], 2), ("heading_far_from_path", SECOND_ORDER[18][1], 2),
    ("gust", FIRST_ORDER[0][1], 1),
], ids=["circle", "bidirectional_start_ahead", "torque_saturated", "heading_far_from_path", "gust"])
def test_the_difference_falls_with_the_order_the_discretisation_predicts(case, parameters, order):
    """Halving the step twice (4, 2, 1 ms) divides the difference by about 2^order each time:
    second order where only the controller's sampling differs, first order where the plant holds
    a time-varying wind. Local orders within +-0.45 of the prediction (measured 1.8 .. 2.3 and 1.0)."""
    errors = []
    for h in (0.004, 0.002, 0.001):
        spec, cs = cosim(parameters, h)
        errors.append(position_difference(cs, reference_for_spec(spec)).max())
    local = [math.log2(a / b) for a, b in zip(errors[:-1], errors[1:])]
    assert all(abs(p - order) < 0.45 for p in local), (case, errors, local)


# -- exact agreement where nothing is discretised ----------------------------------------


def test_reference_and_wind_fmus_give_the_references_closed_forms_to_rounding():
    """Every shape, random parameters (off-axis chi, offsets, negative amplitude), the static change
    off the grid and a gust inside the run: the reference and wind FMUs' outputs at every step of
    10 s equal ClosedLoop.reference / wind / static at the same t to 1e-12."""
    rng = random.Random(3)
    names = ["reference.x_d", "reference.y_d", "reference.vx_d", "reference.vy_d", "reference.ax_d",
             "reference.ay_d", "wind.wind_x", "wind.wind_y", "wind.static_x", "wind.static_y"]
    for shape in range(4):
        p = {"reference.shape": shape, "reference.V": rng.uniform(3, 15), "reference.chi": rng.uniform(-4, 4),
             "reference.A": rng.uniform(-10, 10), "reference.Om": rng.uniform(0.1, 2),
             "reference.R": rng.uniform(2, 60), "reference.x0": rng.uniform(-5, 5), "reference.y0": rng.uniform(-5, 5),
             "wind.w0_x": rng.uniform(-5, 5), "wind.w0_y": rng.uniform(-5, 5), "wind.w1_x": rng.uniform(-5, 5),
             "wind.w1_y": rng.uniform(-5, 5), "wind.t_change": round(rng.uniform(1, 9), 3),
             "wind.a_x": rng.uniform(0, 2), "wind.a_y": rng.uniform(0, 2), "wind.om_x": rng.uniform(0, 3),
             "wind.om_y": rng.uniform(0, 3), "wind.ph_x": rng.uniform(-3, 3), "wind.ph_y": rng.uniform(-3, 3),
             "wind.gust_x": rng.uniform(-5, 5), "wind.gust_y": rng.uniform(-5, 5), "wind.t_g": 2.0 + shape,
             "wind.d_g": rng.uniform(0.5, 3)}
        loop = ClosedLoop(resolve_parameters(p))
        spec = load_system(STRAIGHT, {"master.step": 0.01, "master.stop_time": 10.0, **p})
        worst, gust_seen = 0.0, 0.0
        with Simulation(spec) as sim:
            sim.initialize()
            while True:
                t = sim.time
                expected = [*loop.reference(t), *loop.wind(t), *loop.static(t)]
                got = [sim.get(name) for name in names]
                worst = max(worst, max(abs(a - b) for a, b in zip(got, expected)))
                gust_seen = max(gust_seen, abs(got[6] - got[8] - p["wind.a_x"] * math.sin(p["wind.om_x"] * t
                                                                                        + p["wind.ph_x"])))
                if not sim.step():
                    break
        assert worst < 1e-12, (shape, worst)
        assert gust_seen > 0.4 * abs(p["wind.gust_x"])  # the gust was inside the run


def test_controller_first_sample_is_the_continuous_law_exactly():
    """At t = 0 the sample-and-hold controller (discretisation 0) evaluates the continuous law on the
    initial state: random positions, headings over several turns (the branch of psi_d), rates,
    initial estimates, gains, each switch on or off, bidirectional, a small tau_max. v_q, tau_psi and
    psi_d agree with the reference's to 1e-12."""
    rng = random.Random(5)
    flipped = saturated = 0
    for trial in range(24):
        p = {"reference.shape": trial % 4, "reference.chi": rng.uniform(-4, 4), "reference.R": rng.uniform(5, 60),
             "plant.x0": rng.uniform(-20, 20), "plant.y0": rng.uniform(-20, 20), "plant.psi0": rng.uniform(-8, 8),
             "plant.r0": rng.uniform(-3, 3), "controller.w_hat_x0": rng.uniform(-5, 5),
             "controller.w_hat_y0": rng.uniform(-5, 5), "controller.bidirectional": trial % 2 == 0,
             "controller.sliding": rng.random() < 0.5, "controller.heading_ff": rng.random() < 0.7,
             "controller.heading_ddff": rng.random() < 0.7, "controller.tau_max": rng.choice([50.0, 5.0]),
             "controller.eps": rng.uniform(0.2, 1.0), "controller.phi": rng.uniform(0.05, 1),
             "controller.K_p_x": rng.uniform(0.2, 3), "controller.K_p_y": rng.uniform(0.2, 3),
             "controller.K_s_x": rng.uniform(0, 3), "controller.K_s_y": rng.uniform(0, 3),
             "controller.discretisation": 0}
        spec = load_system(STRAIGHT, {"master.step": 0.01, "master.stop_time": 0.05, **p})
        with Simulation(spec) as sim:
            sim.initialize()
            got = {name: sim.get(f"controller.{name}") for name in ("v_q", "tau_psi", "psi_d")}
        ref = simulate_reference(p, 0.01, np.array([0.0]))
        for name, value in got.items():
            assert value == pytest.approx(ref[f"controller.{name}"][0], abs=1e-12), (trial, name, p)
        flipped += got["v_q"] < 0
        saturated += abs(got["tau_psi"]) == p["controller.tau_max"]
    assert flipped >= 3 and 3 <= saturated < 24  # the flip and both sides of the saturation were met
