"""The monolithic reference (windquad_cosim.study.monolithic) on its own, the
co-simulation against it, and the observed order of convergence in the step
(windquad_cosim.study.accuracy).

Why the tolerances are multiples of the step h. The reference integrates the
continuous closed loop to ~1e-9 m. The co-simulation's controller samples at
h_c = h and holds its outputs (ZOH), integrates W_hat by forward Euler and
feeds its command filter a staircase; the master's coupling shifts inputs by at
most one step; the plant's RK4 error (h_int = 1 ms, fourth order) is below
1e-10 m. All of it is a first-order perturbation of a stable closed loop, so
the difference is C h + O(h^2), and the theoretical order is 1 for every
algorithm and extrapolation (linear extrapolation leaves the controller's
discrete, always-held outputs alone, so it cannot raise the order).

C is a property of the scenario, measured with the step-size study
(experiments/step_size_study.toml, h = 0.04 .. 0.0005 s, C within 1 % over the
whole range): on the straight line (30 s, wind change at 20 s) max |d zeta|/h
= 11.3 m/s for Gauss-Seidel and 12.7 m/s for Jacobi, the largest one second
after the wind change; W_hat's max/h = 9.0 to 10.1 m/s^2. On the sinusoid with
sliding (phi = 0.2) max |d zeta|/h = 20.2 m/s. The tolerances below allow
1.6 to 2 times these constants: tight enough that a bug of order h (e.g. one
more step of delay in the wrong place) or any O(1) disagreement fails, loose
enough that the O(h^2) remainder never does. Most of C (about 85 % on the straight
line) comes from the command filter's psi_d'': it pairs the new psi_d sample
with the filter state propagated under the previous one, a bias of about
omega_f^2 h psi_d'/2 held over the step (with heading_ff off C drops to 0.84 m/s)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from windquad_cosim.errors import MonolithicError
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.system.description import load_system
from windquad_cosim.paths import project_root
from windquad_cosim.study.accuracy import fit_order, observed_orders, step_errors
from windquad_cosim.study.monolithic import default_parameters, recording_times, reference_for_spec, simulate_reference

REPO_ROOT = project_root()
STRAIGHT = REPO_ROOT / "experiments" / "straight_line.toml"
# the sample-and-hold controller with the topological Gauss-Seidel order (the wind before the plant):
# the first-order tests below are of that law (controller.discretisation = 0, kept as an option)
OLD = {"controller.discretisation": 0, "master.order": []}
SINUSOID = {"reference.shape": 1, "wind.a_x": 1.0, "wind.a_y": 1.0, "controller.sliding": True,
            "controller.phi": 0.2}


@pytest.fixture(scope="module", autouse=True)
def project_fmus(built_fmus):
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]


def cosim(overrides: dict, step: float, algorithm: str = "gauss-seidel", extrapolation: str = "zoh",
          interval: float = 0.04):
    spec = load_system(STRAIGHT, {"controller.sliding": False, "master.step": step, "controller.h_c": step,
                                  "master.algorithm": algorithm, "master.extrapolation": extrapolation,
                                  **overrides})
    spec.output_interval = interval
    with Simulation(spec) as sim:
        table = sim.run()
        assert sim.exit_reason.value == "completed", sim.exit_message
    return spec, table.to_pandas()


def position_difference(a: pd.DataFrame, b: pd.DataFrame) -> np.ndarray:
    assert len(a) == len(b) and np.allclose(a["time"], b["time"], rtol=0, atol=1e-9)
    return np.hypot(a["plant.x"] - b["plant.x"], a["plant.y"] - b["plant.y"]).to_numpy()


def w_hat_difference(a: pd.DataFrame, b: pd.DataFrame) -> np.ndarray:
    return np.hypot(a["controller.w_hat_x"] - b["controller.w_hat_x"],
                    a["controller.w_hat_y"] - b["controller.w_hat_y"]).to_numpy()


# -- the reference on its own -------------------------------------------------------


def test_defaults_are_the_model_toml_start_values():
    p = default_parameters()
    assert p["controller.omega_f"] == 20.0 and p["controller.eps"] == 0.25 and p["controller.phi"] == 0.2
    assert p["plant.y0"] == 1.0 and p["plant.tau_max"] == 50.0 and p["wind.t_change"] == 20.0
    assert p["wind.w1_x"] == -3.0 and p["reference.V"] == 12.0 and p["reference.shape"] == 0
    assert p["controller.adaptive"] is True and p["controller.bidirectional"] is False


@pytest.mark.parametrize("params, match", [
    ({"wind.sigma_u": 1.0}, "turbulence"),
    ({"wind.sigma_v": 0.5}, "turbulence"),
    ({"controller.sliding": True, "controller.phi": 0.0}, "phi > 0"),
    ({"controller.K_p": 1.0}, "unknown parameters"),
])
def test_refuses_what_it_cannot_reproduce(params, match):
    with pytest.raises(MonolithicError, match=match):
        simulate_reference(params, 1.0, np.linspace(0, 1, 11))


def test_phi_zero_is_fine_without_sliding():
    out = simulate_reference({"controller.sliding": False, "controller.phi": 0.0}, 1.0, np.linspace(0, 1, 5))
    assert np.all(np.isfinite(out["plant.x"]))


@pytest.mark.slow
def test_reference_is_converged_and_solver_independent():
    """The built-in Dormand-Prince 5(4) at 1e-10 against scipy's Radau (implicit) at 1e-9 over the
    wind change: far below any co-simulation difference (>= 5e-3 m at the finest step of the study)."""
    times = np.arange(0, 626) * 0.04
    a = simulate_reference({}, 25.0, times)
    b = simulate_reference({}, 25.0, times, method="Radau", rtol=1e-9, atol=1e-9)
    assert position_difference(a, b).max() < 1e-7
    assert w_hat_difference(a, b).max() < 1e-7


def test_reference_columns_and_initial_values():
    out = simulate_reference({}, 2.0, np.array([0.0, 1.0, 2.0]))
    assert out.loc[0, "plant.x"] == 0.0 and out.loc[0, "plant.y"] == 1.0
    assert out.loc[0, "controller.s_y"] == 1.0 and out.loc[0, "controller.w_hat_x"] == 0.0
    # the FMU defaults have sliding on: u(0) = (12, -1 - K_s tanh(1/phi)), v_q = |u|
    assert out.loc[0, "controller.v_q"] == pytest.approx(math.hypot(12.0, -1.0 - 2.0 * math.tanh(5.0)))
    for name in ("plant.psi", "plant.r", "reference.x_d", "wind.wind_x", "controller.tau_psi",
                 "controller.psi_d", "controller.w_hat_y", "controller.s_x", "plant.vx", "wind.static_x"):
        assert name in out.columns
    assert out.loc[2, "reference.x_d"] == pytest.approx(24.0)


def test_static_wind_is_estimated_exactly():
    """docs/model.md section 7: adaptation without sliding estimates a static wind
    exactly, before and after the drastic change."""
    times = np.array([19.96, 40.0])
    out = simulate_reference({"controller.sliding": False}, 40.0, times)
    assert out.loc[0, "controller.w_hat_x"] == pytest.approx(2.5, abs=1e-3)
    assert out.loc[0, "controller.w_hat_y"] == pytest.approx(-2.0, abs=1e-3)
    assert out.loc[1, "controller.w_hat_x"] == pytest.approx(-3.0, abs=1e-3)
    assert out.loc[1, "controller.w_hat_y"] == pytest.approx(2.0, abs=1e-3)
    assert abs(out.loc[1, "controller.s_x"]) < 1e-3 and abs(out.loc[1, "controller.s_y"]) < 1e-3


def test_reference_for_spec_refuses_a_swapped_controller():
    spec = load_system(STRAIGHT, {"controller.fmu": "@fmus/controller_pid"})
    with pytest.raises(MonolithicError, match="controller_pid"):
        reference_for_spec(spec)


def test_recording_grid_is_the_recorders():
    spec = load_system(STRAIGHT, {"master.step": 0.005, "master.stop_time": 2.0})
    spec.output_interval = 0.04
    times = recording_times(spec)
    assert len(times) == 51 and times[0] == 0.0 and times[-1] == pytest.approx(2.0)
    with Simulation(spec) as sim:
        recorded = sim.run().to_pandas()["time"].to_numpy()
    assert np.array_equal(times, recorded)


# -- the co-simulation against it ---------------------------------------------------


@pytest.mark.parametrize("algorithm, constant", [("gauss-seidel", 11.3), ("jacobi", 12.7)])
def test_straight_line_agrees_to_first_order(algorithm, constant):
    """Adaptive only (figs. 5-8), h = 1 ms, 25 s (the wind changes at 20 s). Tolerance 20 m/s * h on the
    position (measured C = 11.3 / 12.7 m/s) and 15 m/s^2 * h on W_hat (measured
    9.0 / 10.1)."""
    h = 0.001
    spec, run = cosim({"master.stop_time": 25.0, **OLD}, h, algorithm)
    ref = reference_for_spec(spec)
    d = position_difference(run, ref)
    assert d.max() < 20.0 * h
    assert d.max() > 0.5 * constant * h  # the first-order term is really there: the reference is not the co-sim
    assert w_hat_difference(run, ref).max() < 15.0 * h
    # the difference belongs to the transients and decays with them: just before
    # the change (20 s after the start transient) it is a hundredth of the peak
    assert d[np.searchsorted(run["time"].to_numpy(), 19.96 - 1e-9)] < 0.1 * h


@pytest.mark.slow
def test_sinusoid_with_sliding_agrees_to_first_order():
    """The paper's second scenario (figs. 9-12) with adaptive + sliding (phi = 0.2),
    h = 1 ms, 25 s. Tolerance 35 m/s * h on the position (measured C = 20.2 m/s)
    and 25 m/s^2 * h on W_hat."""
    h = 0.001
    spec, run = cosim({"master.stop_time": 25.0, **SINUSOID, **OLD}, h)
    ref = reference_for_spec(spec)
    d = position_difference(run, ref)
    assert d.max() < 35.0 * h
    assert w_hat_difference(run, ref).max() < 25.0 * h


# -- a small step-size study ----------------------------------------------------------


STUDY = """
[campaign]
name = "small_study"
[master]
stop_time = 12.0
order = []
[record]
interval = 0.04
[components.wind.parameters]
t_change = 8.0
[components.controller.parameters]
sliding = false
discretisation = 0
[design]
method = "grid"
[design.values]
"master.step" = [0.02, 0.01, 0.005, 0.0025]
"master.algorithm" = ["gauss-seidel", "jacobi"]
"master.extrapolation" = ["zoh"]
[design.links]
"controller.h_c" = "master.step"
"""


@pytest.mark.slow
def test_small_step_size_study_is_first_order(tmp_path):
    """Steps 0.02 .. 0.0025 s on a 12 s straight line with the wind change at
    8 s, Gauss-Seidel and Jacobi with zoh: the observed order (least squares and
    every local order) lies in [0.8, 1.3] around the theoretical 1 of a
    sampled-and-held controller; the whole accuracy pipeline (campaign ->
    step_errors -> orders -> `accuracy` command) runs on the way."""
    from windquad_cosim.campaign.experiment import load_experiment
    from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
    from windquad_cosim.cli.main import main

    path = tmp_path / "study.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n' + STUDY)
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "results", workers=2,
                                                                 progress=False))
    assert result.counts == {"completed": 8}
    errors = step_errors(result.directory)
    assert len(errors) == 8 and errors["max_pos_diff"].notna().all()
    orders = observed_orders(errors)
    assert set(orders["master.algorithm"]) == {"gauss-seidel", "jacobi"}
    for _, row in orders.iterrows():
        assert row["steps"] == 4
        assert 0.8 <= row["order_max_pos"] <= 1.3, row.to_dict()
        assert 0.8 <= row["order_rms_pos"] <= 1.3, row.to_dict()
        assert 0.8 <= row["order_max_w_hat"] <= 1.3, row.to_dict()
        assert all(0.8 <= p <= 1.3 for p in row["local_orders_max_pos"]), row.to_dict()
    # same scenario for every run: the reference was computed once and the
    # differences are genuinely of the co-simulation (a few cm at 20 ms)
    assert errors["max_pos_diff"].max() < 20.0 * 0.02

    out = CliRunner().invoke(main, ["accuracy", str(result.directory), "-v"])  # the tables under -v
    assert out.exit_code == 0, out.output
    assert "order_max_pos" in out.output and "gauss-seidel" in out.output
    md = (result.directory / "accuracy.md").read_text()
    assert "Observed order" in md and "accuracy.png" in md
    # a sample-and-hold study: no adaptive comparison (it would take the step to microseconds), said
    assert "## Adaptive step against fixed step" in md and "Not measured" in md
    assert (result.directory / "accuracy.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- the mid-step controller (discretisation = 1, the default) --------------------------


def test_mid_step_controller_is_second_order_under_gauss_seidel_zoh():
    """The default master and controller on the straight line (adaptive only, 25 s, the wind
    change at 20 s): the law held at mid-step is the midpoint rule, so the error falls as h^2."""
    errors = []
    steps = (0.02, 0.01, 0.005)
    for h in steps:
        spec, run = cosim({"master.stop_time": 25.0}, h)
        errors.append(position_difference(run, reference_for_spec(spec)).max())
    p, _, local = fit_order(steps, errors)
    assert 1.8 <= p <= 2.6 and all(1.7 <= q <= 2.7 for q in local), (errors, p, local)
    assert errors[1] < 0.005  # 10 ms: well below the sample-and-hold law's 11 cm


@pytest.mark.parametrize("overrides, stop", [({"controller.sliding": True}, 40.0),
                                             ({**SINUSOID, "controller.sliding": True}, 60.0)],
                         ids=["straight_line", "sinusoid"])
@pytest.mark.slow
def test_paper_scenarios_at_10_ms_are_within_1_cm_rms_and_3_cm_max(overrides, stop):
    """Both paper scenarios (adaptive + sliding mode; the sinusoid with the varying wind) at the
    default 10 ms with the default master, against the continuous-time reference."""
    spec, run = cosim({"master.stop_time": stop, **overrides}, 0.01)
    d = position_difference(run, reference_for_spec(spec))
    assert np.sqrt(np.mean(d ** 2)) < 0.01 and d.max() < 0.03
    old_spec, old = cosim({"master.stop_time": stop, **overrides, **OLD}, 0.01)  # before: 2.6 cm, 19-21 cm
    d_old = position_difference(old, reference_for_spec(old_spec))
    assert np.sqrt(np.mean(d_old ** 2)) > 0.02 and d_old.max() > 0.15


def test_fit_order_recovers_a_known_power():
    h = np.array([0.04, 0.02, 0.01, 0.005])
    p, c, local = fit_order(h, 3.0 * h ** 1.5)
    assert p == pytest.approx(1.5) and c == pytest.approx(3.0)
    assert local == pytest.approx([1.5, 1.5, 1.5])
    p, c, local = fit_order([0.01], [1.0])
    assert math.isnan(p) and local == []
