"""The rigid-body `quadrotor` plant FMU (docs/vehicle.md section 1) against RotorPy's
Multirotor (docs/vehicle.md section 3): the same Hummingbird parameters, the same
rotor speed commands and winds, both held over each communication step.

RotorPy integrates with RK45 at rtol 1e-10; the FMU with RK4 at its default
h_int = 0.5 ms. What is left is the RK4 error of the 5 ms motor lag: a few
1e-6 rad/s on the rotor speeds during a step of the command, which decays with
the motor transient; through thrust and moments it moves the vehicle by about
1e-10 m and 1e-11 rad in 5 s, four orders below the target of 1e-6."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotorpy.vehicles.hummingbird_params import quad_params
from rotorpy.vehicles.multirotor import Multirotor
from scipy.spatial.transform import Rotation

from tests.support.fmu_driver import FmuDriver

M, G, K_ETA = 0.5, 9.81, 5.57e-6
HOVER = math.sqrt(M * G / (4 * K_ETA))
DT = 0.01
OUTPUTS = ("x", "y", "z", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "psi",
           "omega_1", "omega_2", "omega_3", "omega_4")


def rotorpy_vehicle() -> Multirotor:
    return Multirotor(quad_params, aero=True, enable_ground=False, control_abstraction="cmd_motor_speeds",
                      integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})


def fly(path, commands, wind, duration=5.0, **parameters):
    """Both models from hover at the origin; commands(t) and wind(t) held over
    each step of DT. Returns the FMU's outputs and RotorPy's states per step."""
    vehicle = rotorpy_vehicle()
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
             "wind": np.zeros(3), "rotor_speeds": np.full(4, HOVER)}
    fmu_rows, ref_rows = [], []

    def inputs(t):
        w = wind(t)
        return {"wind_x": w[0], "wind_y": w[1], "wind_z": w[2],
                **{f"omega_c_{i + 1}": c for i, c in enumerate(commands(t))}}

    with FmuDriver(path) as d:
        d.set(**parameters, **inputs(0.0))
        d.enter_init()
        d.exit_init()
        for k in range(int(round(duration / DT))):
            t = k * DT
            d.set(**inputs(t))
            d.step(DT)
            state["wind"] = np.asarray(wind(t), dtype=float)
            state = vehicle.step(state, {"cmd_motor_speeds": np.asarray(commands(t), dtype=float)}, DT)
            fmu_rows.append(d.values(*OUTPUTS))
            ref_rows.append({k: np.array(v) for k, v in state.items()})
    return fmu_rows, ref_rows


def differences(fmu_rows, ref_rows) -> dict[str, float]:
    """Largest difference over the run: position, velocity [m, m/s], attitude
    (angle of the relative rotation) [rad], rotor speeds [rad/s]."""
    pos = vel = att = om = 0.0
    for o, s in zip(fmu_rows, ref_rows):
        pos = max(pos, np.abs(np.array([o["x"], o["y"], o["z"]]) - s["x"]).max())
        vel = max(vel, np.abs(np.array([o["vx"], o["vy"], o["vz"]]) - s["v"]).max())
        q = Rotation.from_quat([o["qx"], o["qy"], o["qz"], o["qw"]])
        att = max(att, (q * Rotation.from_quat(s["q"]).inv()).magnitude())
        om = max(om, np.abs(np.array([o[f"omega_{i}"] for i in range(1, 5)]) - s["rotor_speeds"]).max())
    return {"position": pos, "velocity": vel, "attitude": att, "rotor speeds": om}


def hover(t):
    return (HOVER,) * 4


def rotor_steps(t):
    """Each rotor stepped on its own, opposite rotors in turn (so the vehicle
    tilts and rights itself), then a collective step."""
    c = np.full(4, HOVER)
    for i, start in enumerate((0.5, 1.0, 0.6, 1.1)):
        if start <= t < start + 0.1:
            c[i] += 10.0
    if 2.0 <= t < 3.0:
        c += 15.0
    return c


def rotor_sines(t):
    return HOVER + 3.0 * np.sin(np.array([2.0, 2.5, 3.0, 3.5]) * t + np.arange(4))


def yaw_manoeuvre(t):
    """Spin up about z and back: the reaction torques alone, more than half a turn."""
    d = 60.0 if t < 1.5 else (-60.0 if t < 3.0 else 0.0)
    return HOVER + np.array([d, -d, d, -d])


def still(t):
    return (0.0, 0.0, 0.0)


def constant(t):
    return (3.0, -2.0, 1.0)


def varying(t):
    return (2.0 + math.sin(1.3 * t), -1.0 + 0.5 * math.cos(2.0 * t), 0.5 * math.sin(3.0 * t))


MANOEUVRES = {
    "hover-constant-wind": (hover, constant),
    "rotor-steps": (rotor_steps, still),
    "rotor-steps-constant-wind": (rotor_steps, constant),
    "rotor-sines-varying-wind": (rotor_sines, varying),
    "yaw-constant-wind": (yaw_manoeuvre, constant),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", MANOEUVRES)
def test_plant_matches_rotorpy(built_fmus, name):
    commands, wind = MANOEUVRES[name]
    diff = differences(*fly(built_fmus[("quadrotor", "2.0")], commands, wind))
    assert diff["position"] <= 1e-6, diff
    assert diff["attitude"] <= 1e-6, diff
    assert diff["velocity"] <= 1e-6, diff
    assert diff["rotor speeds"] <= 1e-4, diff  # RK4 on the 5 ms motor lag at h_int = 0.5 ms (module docstring)


@pytest.mark.slow
def test_fmi3_build_matches_rotorpy_too(built_fmus):
    diff = differences(*fly(built_fmus[("quadrotor", "3.0")], rotor_sines, varying, duration=2.0))
    assert diff["position"] <= 1e-6 and diff["attitude"] <= 1e-6, diff


@pytest.mark.slow
def test_rotor_speed_error_is_the_motor_lag_integration(built_fmus):
    """The only visible difference shrinks as h_int^4: it is RK4's, not the model's."""
    coarse = differences(*fly(built_fmus[("quadrotor", "2.0")], rotor_steps, still, duration=2.5))
    fine = differences(*fly(built_fmus[("quadrotor", "2.0")], rotor_steps, still, duration=2.5, h_int=0.0001))
    assert fine["rotor speeds"] < coarse["rotor speeds"] / 100
    assert fine["position"] < 1e-10


def test_hover_trim_holds_still_for_ten_seconds(built_fmus):
    with FmuDriver(built_fmus[("quadrotor", "2.0")]) as d:
        d.initialize()
        speeds = [d.get(f"omega_{i}") for i in range(1, 5)]
        assert speeds == pytest.approx([HOVER] * 4, rel=1e-15)
        assert [d.get(f"omega_c_{i}") for i in range(1, 5)] == pytest.approx([HOVER] * 4, rel=1e-15)
        for _ in range(1000):
            d.step(DT)
        drift = max(abs(d.get(n)) for n in ("x", "y", "z"))
        assert drift < 1e-9
        assert max(abs(d.get(n)) for n in ("phi", "theta", "psi")) < 1e-12


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_trimmed_start_at_speed_flies_straight_and_level(built_fmus, version):
    """A non-zero initial velocity starts the vehicle trimmed: the rotor speeds
    it reports, commanded back, hold the velocity against the drags."""
    with FmuDriver(built_fmus[("quadrotor", version)]) as d:
        d.set(vx0=8.0, vy0=-3.0, psi0=0.4, wind_x=2.0, wind_y=1.0, wind_z=0.5)
        d.enter_init()
        d.exit_init()
        trim = [d.get(f"omega_{i}") for i in range(1, 5)]
        assert trim[0] == trim[1] == trim[2] == trim[3] > HOVER  # drag needs more than hover thrust
        pitch, roll = d.get("theta"), d.get("phi")
        assert pitch > 0.05 and abs(d.get("psi") - 0.4) < 1e-15
        d.set(**{f"omega_c_{i}": trim[i - 1] for i in range(1, 5)})
        for _ in range(100):
            d.step(DT)
        assert d.get("x") == pytest.approx(8.0, abs=1e-9)
        assert d.get("y") == pytest.approx(-3.0, abs=1e-9)
        assert abs(d.get("z")) < 1e-9
        assert d.get("theta") == pytest.approx(pitch, abs=1e-9) and d.get("phi") == pytest.approx(roll, abs=1e-9)


@pytest.mark.slow
def test_heading_outputs_follow_the_yaw_continuously(built_fmus):
    """psi is the unwrapped ZYX yaw, r its rate; v_a the airspeed along the heading."""
    rows, refs = fly(built_fmus[("quadrotor", "2.0")], yaw_manoeuvre, constant)
    yaw = np.unwrap([Rotation.from_quat(s["q"]).as_euler("ZYX")[0] for s in refs])
    psi = np.array([o["psi"] for o in rows])
    assert psi.max() > math.pi  # more than half a turn, and no jump of 2 pi
    assert np.abs(psi - yaw).max() < 1e-8
    with FmuDriver(built_fmus[("quadrotor", "2.0")]) as d:
        d.initialize(vx0=5.0, psi0=0.3, wind_x=1.0)
        assert d.get("v_a") == pytest.approx(4.0 * math.cos(0.3), rel=1e-12)
        assert (d.get("va_x"), d.get("va_y"), d.get("va_z")) == pytest.approx((4.0, 0.0, 0.0), abs=1e-15)


def test_impossible_trim_is_refused_with_a_message(built_fmus):
    from fmpy.fmi1 import FMICallException

    with FmuDriver(built_fmus[("quadrotor", "2.0")]) as d:
        d.set(vx0=60.0)
        d.enter_init()
        with pytest.raises(FMICallException):
            d.exit_init()
        assert any("no trim" in m for m in d.error_messages())
