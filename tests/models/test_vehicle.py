"""The full vehicle (docs/vehicle.md sections 2 and 6): the autopilot alone, and the
paper's controller flying the rigid-body quadrotor through it
(experiments/systems/windquad_6dof.toml)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.support.fmu_driver import FmuDriver
from windquad_cosim.master import Simulation, load_system
from windquad_cosim.paths import project_root

HOVER = math.sqrt(0.5 * 9.81 / (4 * 5.57e-6))


def test_autopilot_commands_the_hover_trim_at_rest(built_fmus, fmi_version):
    """Level, at rest, at z_d, v_q = 0: the four hover speeds, nothing saturated."""
    with FmuDriver(built_fmus[("autopilot", fmi_version)]) as d:
        d.initialize()
        assert [d.get(f"omega_c_{i}") for i in range(1, 5)] == pytest.approx([HOVER] * 4, rel=1e-12)
        assert d.get("saturated") == 0.0 and d.get("tilt_d") == pytest.approx(0.0, abs=1e-12)


def test_autopilot_cuts_the_yaw_moment_before_a_rotor_leaves_its_range(built_fmus):
    with FmuDriver(built_fmus[("autopilot", "2.0")]) as d:
        d.initialize(tau_psi=0.5)  # four times the yaw authority at hover
        speeds = [d.get(f"omega_c_{i}") for i in range(1, 5)]
        assert d.get("rotor_limited") == 1.0 and d.get("saturated") == 1.0
        assert 0.0 < d.get("yaw_moment") < 0.5
        assert min(speeds) == pytest.approx(0.0, abs=1e-6)
        thrust = 5.57e-6 * sum(s * s for s in speeds)
        assert thrust == pytest.approx(0.5 * 9.81, rel=1e-9)  # the collective is kept


def test_autopilot_limits_the_tilt(built_fmus):
    with FmuDriver(built_fmus[("autopilot", "2.0")]) as d:
        d.initialize(v_q=30.0, v_max=40.0)
        assert d.get("tilt_limited") == 1.0 and d.get("tilt_d") == pytest.approx(math.radians(50.0), rel=1e-12)


def vehicle_run(overrides: dict):
    spec = load_system(project_root() / "experiments" / "vehicle_straight_line.toml", overrides)
    with Simulation(spec) as sim:
        sim.initialize()
        return sim.run().to_pandas()


@pytest.mark.slow
def test_plant_and_autopilot_hover_in_still_air_without_moving(built_fmus):
    """The autopilot's trim is the plant's: v_q = 0, tau_psi = 0, 10 s of 2 ms
    steps, and the vehicle stays where it started. (With the paper's controller
    in the loop a standing reference makes u = 0, where psi_d = atan2(u) is
    undefined: the heading then chases rounding noise, a property of the law.)"""
    plant_out = ("z", "vz", "qx", "qy", "qz", "qw", "p_b", "q_b", "r_b", "r",
                 "omega_1", "omega_2", "omega_3", "omega_4", "va_x", "va_y", "va_z")
    with FmuDriver(built_fmus[("quadrotor", "2.0")], "plant") as plant, \
            FmuDriver(built_fmus[("autopilot", "2.0")], "autopilot") as ap:
        plant.initialize(z0=2.0, psi0=0.7)
        ap.initialize(z_d=2.0, **plant.values(*plant_out))
        for _ in range(5000):
            ap.set(**plant.values(*plant_out))
            ap.step(0.002)
            plant.set(**{f"omega_c_{i}": ap.get(f"omega_c_{i}") for i in range(1, 5)})
            plant.step(0.002)
        assert abs(plant.get("x")) < 1e-9 and abs(plant.get("y")) < 1e-9 and abs(plant.get("z") - 2.0) < 1e-9
        assert plant.get("psi") == pytest.approx(0.7, abs=1e-12)


@pytest.mark.slow
def test_autopilot_holds_altitude_on_the_paper_line_inside_the_envelope():
    """The paper's line and winds (static change at 20 s) at V = 6 m/s (airspeed
    up to 9.2 m/s, inside the envelope): altitude within 5 cm throughout, and
    the paper's controller still tracks the line after the transients."""
    df = vehicle_run({})
    assert np.abs(df["plant.z"]).max() < 0.05
    e = np.hypot(df["plant.x"] - df["reference.x_d"], df["plant.y"] - df["reference.y_d"])
    assert e[df["time"] >= 35.0].max() < 1.0
