"""The three alternative controllers (fmus/models/controller_pid, _nominal, _dob):
standard conformance, the controller role contract, each outer law against hand
computations, the shared heading loop against tests/controller_law.py (the
transcription of the paper controller, docs/model.md section 4), and closed loops with
the project master on the straight line of paper figs. 5-8 (docs/model.md section 5)."""

from __future__ import annotations

import math
import random

import fmpy
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from tests.support.controller_law import ControllerLaw
from tests.support.fmu_driver import FmuDriver
from windquad_cosim.campaign.roles import check_interface
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.system.description import load_system
from windquad_cosim.paths import project_root

REPO_ROOT = project_root()
ALT = ("controller_pid", "controller_nominal", "controller_dob")
IDENTIFIERS = {m: "windquad_" + m for m in ALT}
HEADING_OUTPUTS = ("v_q", "tau_psi", "psi_d", "e_r", "s_x", "s_y")
OUTPUTS = {"controller_pid": HEADING_OUTPUTS + ("w_hat_x", "w_hat_y"),
           "controller_nominal": HEADING_OUTPUTS,
           "controller_dob": HEADING_OUTPUTS + ("w_hat_x", "w_hat_y")}
H = 0.01  # communication step of docs/model.md section 5


@pytest.fixture(params=ALT)
def model(request) -> str:
    return request.param


@pytest.fixture
def path(built_fmus, model, fmi_version):
    return built_fmus[(model, fmi_version)]


def open_driver(built_fmus, model, fmi_version) -> FmuDriver:
    return FmuDriver(built_fmus[(model, fmi_version)])


def outputs(d: FmuDriver, names) -> dict:
    return {n: d.get(n) for n in names}


def start(d: FmuDriver, params: dict, names, t0: float = 0.0, **inputs) -> dict:
    """Reset, set parameters and initial inputs, return the outputs of
    initialization mode; the FMU is left in step mode."""
    d.fmu.reset()
    d.logs.clear()
    d.set(**params, **inputs)
    d.enter_init(t0)
    init = outputs(d, names)
    d.exit_init()
    return init


def step(d: FmuDriver, names, h: float = H, **inputs) -> dict:
    d.set(**inputs)
    d.step(h)
    return outputs(d, names)


def u_of(out: dict) -> tuple[float, float]:
    """The outer-loop vector back from v_q = |u| and psi_d = atan2(u_y, u_x)."""
    return out["v_q"] * math.cos(out["psi_d"]), out["v_q"] * math.sin(out["psi_d"])


# -- conformance and contract ------------------------------------------------

@pytest.mark.slow
def test_fmpy_validate_finds_no_problem(path):
    assert validate_fmu(str(path)) == []


def test_simulates_alone_with_fmpy(path):
    result = fmpy.simulate_fmu(str(path), stop_time=2.0, step_size=0.01, output_interval=0.5)
    assert len(result) == 5
    assert all(math.isfinite(v) for row in result for v in row)


def test_meets_the_controller_contract(path):
    assert check_interface(path, "controller") == []


def test_identifier_discrete_outputs_without_feedthrough(path, model):
    md = read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == IDENTIFIERS[model]
    outs = {o.variable.name: o for o in md.outputs}
    assert set(outs) == set(OUTPUTS[model])
    for name, o in outs.items():
        assert o.variable.variability == "discrete", name
        assert o.dependencies == [], f"{name} depends on inputs (feedthrough)"
    has_w_hat = "w_hat_x" in outs
    assert has_w_hat == (model != "controller_nominal")


@pytest.mark.slow
def test_tokens_are_unique_across_controllers(built_fmus, fmi_version):
    tokens = {m: read_model_description(str(built_fmus[(m, fmi_version)])).guid for m in (*ALT, "controller")}
    assert len(set(tokens.values())) == len(tokens), tokens


def test_every_controller_compiles_the_one_shared_heading_loop(built_fmus, fmi_version):
    """The heading loop and sampling live once, in fmus/shared/heading.c; every
    controller FMU carries that file among its sources and builds it."""
    import zipfile

    shared = (REPO_ROOT / "fmus" / "shared" / "heading.c").read_bytes()
    for model in (*ALT, "controller"):
        with zipfile.ZipFile(built_fmus[(model, fmi_version)]) as zf:
            assert zf.read("sources/heading.c") == shared
            listed = zf.read("modelDescription.xml" if fmi_version == "2.0" else "sources/buildDescription.xml")
            assert b"heading.c" in listed


def test_state_snapshot_repeats_exactly(built_fmus, model, fmi_version):
    names = OUTPUTS[model]
    with open_driver(built_fmus, model, fmi_version) as d:
        start(d, {}, names, x=0.3, y=-0.2, vx_d=12.0, psi=0.1)
        for k in range(3):
            step(d, names, x=0.3 + 0.1 * k, y=-0.2, vx_d=12.0, psi=0.1)
        state = d.fmu.getFMUState()
        t = d.time
        first = [step(d, names, x=0.5 - 0.05 * k, y=0.1 * k, vx_d=12.0, psi=0.1) for k in range(4)]
        d.fmu.setFMUState(state)
        d.time = t
        again = [step(d, names, x=0.5 - 0.05 * k, y=0.1 * k, vx_d=12.0, psi=0.1) for k in range(4)]
        d.fmu.freeFMUState(state)
    assert again == first


def test_initial_outputs_and_zero_order_hold(built_fmus, model, fmi_version):
    """Initialization mode shows sample 0 of the initial inputs; with h_c = 3 h
    the outputs change only at every third communication point."""
    names = OUTPUTS[model]
    inputs = {"x": 0.4, "y": 1.0, "psi": 0.2, "r": 0.1, "vx_d": 12.0, "vy_d": 1.0}
    with open_driver(built_fmus, model, fmi_version) as d:
        init = start(d, {}, names, **inputs)
        assert step(d, names, **inputs) == init
        start(d, {"h_c": 3 * H}, names, **inputs)
        seen = []
        for k in range(9):
            seen.append(step(d, names, **{**inputs, "x": 0.4 + 0.2 * (k + 1), "r": 0.1 * (k + 2)}))
        for k in range(9):
            if k % 3 == 0:  # a sample at t_k = k h; the held inputs are those set before this step
                if k > 0:
                    assert seen[k] != seen[k - 1]
                assert seen[k]["s_x"] == pytest.approx(0.4 + 0.2 * (k + 1), abs=1e-15)
            else:
                assert seen[k] == seen[k - 1]


# -- the shared heading loop against the paper controller's transcription ---

def random_heading_params(rng: random.Random, h: float) -> dict:
    return {
        "K_p_x": rng.uniform(0.0, 3.0), "K_p_y": rng.uniform(0.0, 3.0),
        "eps": rng.uniform(0.05, 1.0), "omega_f": rng.uniform(0.5, 60.0),
        "tau_max": rng.choice([rng.uniform(0.5, 10.0), rng.uniform(10.0, 200.0)]),
        "I_z": rng.uniform(0.1, 3.0),
        "h_c": h * rng.choice([1.0, 0.5, 1.0 / 3.0, 2.0, 3.0]),
        "heading_ff": rng.random() < 0.5, "bidirectional": rng.random() < 0.5,
    }


def random_inputs(rng: random.Random) -> dict:
    x, y = rng.uniform(-30.0, 30.0), rng.uniform(-30.0, 30.0)
    return {"x": x, "y": y, "psi": rng.uniform(-12.0, 12.0), "r": rng.uniform(-4.0, 4.0),
            "x_d": x + rng.gauss(0.0, 2.0), "y_d": y + rng.gauss(0.0, 2.0),
            "vx_d": rng.uniform(-15.0, 15.0), "vy_d": rng.uniform(-15.0, 15.0),
            "ax_d": rng.uniform(-3.0, 3.0), "ay_d": rng.uniform(-3.0, 3.0)}


def equivalent_paper_law(model: str, rng: random.Random, hp: dict) -> tuple[dict, dict, float]:
    """Parameters of the alternative model and of ControllerLaw for which the
    two laws coincide, and the tolerance (relative) they must agree to."""
    law = {**hp, "sliding": False, "K_s_x": 0.0, "K_s_y": 0.0, "discretisation": 0}  # they sample and hold
    if model == "controller_nominal":
        return hp, {**law, "adaptive": False}, 1e-12
    if model == "controller_dob":  # L = 0: d_hat frozen at its start, the paper law with a fixed W_hat
        w = (rng.uniform(-4.0, 4.0), rng.uniform(-4.0, 4.0))
        return ({**hp, "L": 0.0, "d_hat_x0": w[0], "d_hat_y0": w[1]},
                {**law, "adaptive": False, "w_hat_x0": w[0], "w_hat_y0": w[1]}, 1e-12)
    k_i = (rng.uniform(0.0, 2.0), rng.uniform(0.0, 2.0))  # PID, K_d = 0, no clamp: K_i int(S) = W_hat
    return ({**hp, "K_i_x": k_i[0], "K_i_y": k_i[1], "K_d_x": 0.0, "K_d_y": 0.0, "i_max": 1e300},
            {**law, "adaptive": True, "Lambda_x": k_i[0], "Lambda_y": k_i[1]}, 1e-9)


def test_sequences_agree_with_the_paper_law_reduced_to_this_one(built_fmus, model, fmi_version):
    names = OUTPUTS[model]
    rng = random.Random({"controller_pid": 1, "controller_nominal": 2, "controller_dob": 3}[model])
    with open_driver(built_fmus, model, fmi_version) as d:
        for case in range(8):
            h = rng.choice([0.01, 0.004])
            hp = random_heading_params(rng, h)
            mine, theirs, tol = equivalent_paper_law(model, rng, hp)
            t0 = 0.0 if case % 2 == 0 else 3.0
            inputs = random_inputs(rng)
            law = ControllerLaw(**theirs)
            pairs = [(start(d, mine, names, t0, **inputs), law.initialize(t0, **inputs))]
            t = t0
            for n in range(60):
                for name in inputs:
                    inputs[name] += rng.gauss(0.0, 0.05)
                if n % 20 == 19:
                    inputs["psi"] += rng.uniform(-4.0, 4.0)
                pairs.append((step(d, names, h, **inputs), law.do_step(t, h, **inputs)))
                t += h
            for n, (got, want) in enumerate(pairs):
                for name in names:
                    assert got[name] == pytest.approx(want[name], rel=tol, abs=tol), \
                        f"case {case} sample {n} {name}"


# -- nominal: u = -K_p S + v_d --------------------------------------------------

def test_nominal_law_by_hand(built_fmus, fmi_version):
    names = OUTPUTS["controller_nominal"]
    with open_driver(built_fmus, "controller_nominal", fmi_version) as d:
        params = {"K_p_x": 1.5, "K_p_y": 0.7}
        inputs = {"x": 10.3, "y": 3.8, "x_d": 10.0, "y_d": 5.0, "vx_d": 12.0, "vy_d": -1.0}
        s = (10.3 - 10.0, 3.8 - 5.0)  # the same doubles the FMU forms
        init = start(d, params, names, **inputs)
        ux, uy = -1.5 * s[0] + 12.0, -0.7 * s[1] + -1.0
        assert init["v_q"] == pytest.approx(math.hypot(ux, uy), rel=1e-15)
        assert init["psi_d"] == math.atan2(uy, ux)
        assert (init["s_x"], init["s_y"]) == s
        # the error stays: no integral action whatever the number of samples
        for _ in range(50):
            out = step(d, names, **inputs)
        assert out == init
        # straight ahead on the reference: the heading loop is at rest
        assert start(d, {}, names, vx_d=12.0) == {"v_q": 12.0, "tau_psi": 0.0, "psi_d": 0.0, "e_r": 0.0,
                                                 "s_x": 0.0, "s_y": 0.0}


# -- PID: integral, filtered derivative, anti-windup ---------------------------------

def test_pid_integral_after_steps_with_constant_error(built_fmus, fmi_version):
    names = OUTPUTS["controller_pid"]
    with open_driver(built_fmus, "controller_pid", fmi_version) as d:
        s = (0.4, -0.25)
        inputs = {"x": s[0], "y": s[1], "vx_d": 12.0}
        init = start(d, {}, names, **inputs)
        assert (init["w_hat_x"], init["w_hat_y"]) == (0.0, 0.0)
        for n in range(1, 21):
            out = step(d, names, **inputs)
            # sample n-1 is the latest; n-1 forward-Euler steps of I' = S precede it
            k = n - 1
            for i, w in enumerate(("w_hat_x", "w_hat_y")):
                assert out[w] == pytest.approx(0.25 * k * H * s[i], rel=1e-12, abs=1e-16)
            ux = 12.0 - 1.0 * s[0] - 0.25 * k * H * s[0]  # D = 0: the error is constant
            uy = -1.0 * s[1] - 0.25 * k * H * s[1]
            assert out["v_q"] == pytest.approx(math.hypot(ux, uy), rel=1e-13)
            assert out["psi_d"] == pytest.approx(math.atan2(uy, ux), rel=1e-12)


@pytest.mark.parametrize("T_f", [0.05, 0.0])
def test_pid_filtered_derivative_of_a_ramp(built_fmus, fmi_version, T_f):
    """S_k = S_0 + c k h: the backward-Euler filter T D' + D = S' gives
    D_k = c (1 - b^k), b = T / (T + h), D_0 = 0 (no derivative kick)."""
    names = OUTPUTS["controller_pid"]
    c, s0, kd = 0.8, 0.1, 0.3
    params = {"K_i_x": 0.0, "K_i_y": 0.0, "K_d_x": kd, "K_d_y": kd, "T_d_f": T_f}
    b = T_f / (T_f + H)
    with open_driver(built_fmus, "controller_pid", fmi_version) as d:
        start(d, params, names, x=s0, vx_d=12.0)
        for k in range(30):
            out = step(d, names, x=s0 + c * k * H, vx_d=12.0)
            D = c * (1.0 - b**k) if k > 0 else 0.0
            ux = 12.0 - 1.0 * (s0 + c * k * H) - kd * D
            assert out["v_q"] == pytest.approx(ux, rel=1e-12), k
            assert out["psi_d"] == 0.0


def test_pid_anti_windup_clamps_the_integral(built_fmus, fmi_version):
    names = OUTPUTS["controller_pid"]
    params = {"i_max": 0.5, "K_i_x": 0.4, "K_i_y": 0.4, "K_d_x": 0.0, "K_d_y": 0.0}
    with open_driver(built_fmus, "controller_pid", fmi_version) as d:
        start(d, params, names, x=3.0, y=-3.0, vx_d=12.0)
        for _ in range(100):  # unclamped: int(S) would reach 3 m.s
            out = step(d, names, x=3.0, y=-3.0, vx_d=12.0)
        assert (out["w_hat_x"], out["w_hat_y"]) == (0.4 * 0.5, -0.4 * 0.5)
        # the error changes sign: the integral leaves the limit at once (no wound-up excess)
        step(d, names, x=-1.0, y=1.0, vx_d=12.0)
        out = step(d, names, x=-1.0, y=1.0, vx_d=12.0)
        assert out["w_hat_x"] == pytest.approx(0.4 * (0.5 - H * 1.0), rel=1e-13)
        assert out["w_hat_y"] == pytest.approx(-0.4 * (0.5 - H * 1.0), rel=1e-13)


# -- DOB: the estimate converges to a constant disturbance at rate L ---------------

def kinematic_loop(d: FmuDriver, names, disturbance, n: int, v_max: float = 25.0, vx_d: float = 12.0) -> list:
    """Sample k (k = 0..n) of the controller in the loop zeta' = sat(u) + d with
    psi = psi_d, the order of the project's Gauss-Seidel master (controller
    first): the controller samples zeta_k, then the kinematics move over one
    step with u_k held and d constant (exactly). The reference is a line along
    x at vx_d from the origin, the start zeta_0 = (0, 1) m."""
    zeta, psi = [0.0, 1.0], 0.0
    start(d, {"v_max": v_max}, names, x=zeta[0], y=zeta[1], vx_d=vx_d)
    outs = []
    for k in range(n + 1):
        out = step(d, names, x=zeta[0], y=zeta[1], x_d=vx_d * k * H, vx_d=vx_d, psi=psi)
        outs.append(out)
        ux, uy = u_of(out)
        scale = min(1.0, v_max / math.hypot(ux, uy))
        zeta = [zeta[0] + H * (scale * ux + disturbance[0]), zeta[1] + H * (scale * uy + disturbance[1])]
        psi = out["psi_d"]
    return outs


def test_dob_estimate_converges_at_the_rate_L(built_fmus, fmi_version):
    names = OUTPUTS["controller_dob"]
    dist = (2.5, -2.0)
    a = math.exp(-2.0 * H)  # default L = 2 1/s
    with open_driver(built_fmus, "controller_dob", fmi_version) as d:
        outs = kinematic_loop(d, names, dist, 600)
    # outs[n] is sample n: d_hat_n - d = a^n (d_hat_0 - d), d_hat_0 = 0
    for n in (0, 1, 2, 10, 50, 100, 300, 600):
        for i, w in enumerate(("w_hat_x", "w_hat_y")):
            assert outs[n][w] == pytest.approx(dist[i] * (1.0 - a**n), abs=1e-9), (n, w)
    # exponential at rate L: the error shrinks by exp(-L * 1 s) per second
    err = [math.hypot(o["w_hat_x"] - dist[0], o["w_hat_y"] - dist[1]) for o in outs]
    assert err[200] / err[100] == pytest.approx(math.exp(-2.0), rel=1e-6)
    # and the tracking error goes with it: S' = -K_p S + (d - d_hat)
    assert math.hypot(outs[-1]["s_x"], outs[-1]["s_y"]) < 0.05


def test_dob_is_not_wound_up_by_the_speed_limit(built_fmus, fmi_version):
    """The plant cannot reach the commanded speed (v_max = 8 m/s for a 12 m/s
    reference): the observer sees the realised command, so d_hat still
    converges to the disturbance instead of drifting away."""
    names = OUTPUTS["controller_dob"]
    dist = (-1.0, 0.5)
    with open_driver(built_fmus, "controller_dob", fmi_version) as d:
        outs = kinematic_loop(d, names, dist, 800, v_max=8.0)
    assert outs[-1]["v_q"] > 8.0  # saturated throughout: the position error keeps growing
    assert outs[-1]["w_hat_x"] == pytest.approx(dist[0], abs=1e-6)
    assert outs[-1]["w_hat_y"] == pytest.approx(dist[1], abs=1e-6)


# -- closed loop with the project master: straight line, wind change at 20 s ----------

W0, W1 = (2.5, -2.0), (-3.0, 2.0)  # docs/model.md section 5, before and after t = 20 s


def straight_line(built_fmus, model: str, fmi_version: str):
    for other in ("plant", "wind", "reference"):
        built_fmus[(other, "2.0")]  # "@fmus/..." of the experiment: make sure they are built
    spec = load_system(REPO_ROOT / "experiments" / "straight_line.toml",
                       {"controller.fmu": str(built_fmus[(model, fmi_version)]), "master.stop_time": 40.0})
    spec.components["controller"].parameters.pop("sliding", None)  # a parameter of the paper controller only
    df = Simulation(spec).run().to_pandas()
    df["err_x"] = df["plant.x"] - df["reference.x_d"]
    df["err_y"] = df["plant.y"] - df["reference.y_d"]
    return df


def at(df, t: float):
    return df.iloc[(df["time"] - t).abs().argmin()]


@pytest.mark.parametrize("ctrl", ["controller_pid", "controller_dob"])
def test_closed_loop_pid_and_dob_remove_the_wind_error(built_fmus, fmi_version, ctrl):
    df = straight_line(built_fmus, ctrl, fmi_version)
    end, before = at(df, 40.0), at(df, 19.95)
    assert end["time"] == pytest.approx(40.0)
    assert math.hypot(end["err_x"], end["err_y"]) < 0.3
    assert math.hypot(before["err_x"], before["err_y"]) < 0.3
    # the wind estimate follows the wind before and after the change
    assert (before["controller.w_hat_x"], before["controller.w_hat_y"]) == pytest.approx(W0, abs=0.05)
    assert (end["controller.w_hat_x"], end["controller.w_hat_y"]) == pytest.approx(W1, abs=0.05)
    # the change itself is a transient, not a loss of control
    assert (df["err_x"] ** 2 + df["err_y"] ** 2).max() ** 0.5 < 6.0


def test_closed_loop_nominal_keeps_the_steady_error_W_over_K_p(built_fmus, fmi_version):
    df = straight_line(built_fmus, "controller_nominal", fmi_version)
    for t, w in ((19.95, W0), (40.0, W1)):
        row = at(df, t)
        # S' = -K_p S + W, K_p = 1: S -> W / K_p
        assert (row["err_x"], row["err_y"]) == pytest.approx(w, abs=0.01)
        assert math.hypot(row["err_x"], row["err_y"]) == pytest.approx(math.hypot(*w) / 1.0, rel=2e-3)
        assert (row["controller.s_x"], row["controller.s_y"]) == pytest.approx(w, abs=0.01)
    assert df["controller.w_hat_x"].isna().all()  # optional and absent: a column of NaN (one schema per campaign)


@pytest.mark.parametrize("multiple", [1, 2, 3])
def test_dob_estimate_is_unbiased_when_a_step_holds_several_samples(built_fmus, multiple):
    """With the controller stepping over several of its samples, the later ones see
    the position held: the observer measures only at fresh positions."""
    path = built_fmus[("controller_dob", "2.0")]
    spec = load_system(REPO_ROOT / "experiments" / "straight_line.toml",
                       {"controller.fmu": str(path), "controller.step_multiple": multiple,
                        "wind.t_change": 1e6, "master.stop_time": 30.0, "master.step": 0.01})
    with Simulation(spec) as sim:
        df = sim.run().to_pandas()
    late = df[df.time >= 20.0]
    assert late["controller.w_hat_x"].mean() == pytest.approx(2.5, abs=0.01)
    assert late["controller.w_hat_y"].mean() == pytest.approx(-2.0, abs=0.01)
