"""Algebraic loops solved by iteration (master.coupling = "iterative", issue 24): a static loop
of two affine FMUs, a two-mass oscillator split at a massless node between two springs
(force/position feedthrough on both sides) against its analytic solution and its monolithic
model, a loop that does not converge, tear variables, and the default left as it was."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.support.anytype_fmu import build_anytype
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import ExitReason, SystemDescriptionError
from windquad_cosim.master import RunSettings, load_system, run
from windquad_cosim.master.execution.provenance import read_provenance
from windquad_cosim.master.system.checks import check_system
from windquad_cosim.master.system.tearing import algebraic_loops_torn
from windquad_cosim.paths import project_root

FOUR_THIRDS = 4.0 / 3.0


def _static(make_system, version="2.0", a=(2.0, -0.5), b=(1.0, 0.25), q=0.0, **master):
    """a: y = 2 - 0.5 u, b: y = 1 + 0.25 u, wired a.y -> b.u, b.y -> a.u (the issue's loop)."""
    return load_system(make_system(
        {"a": {"model": "affine", "parameters": {"c": a[0], "k": a[1], "q": q}},
         "b": {"model": "affine", "parameters": {"c": b[0], "k": b[1]}}},
        ["a.y -> b.u", "b.y -> a.u"], version=version,
        master={"step": 0.1, "stop_time": 1.0, **master}, record={"variables": ["a.y", "b.y", "a.u", "b.u"]}))


@pytest.mark.parametrize("method", ["fixed-point", "newton"])
def test_a_static_loop_converges_to_four_thirds_at_every_recorded_time(make_system, fmi_version, method):
    outcome = run(_static(make_system, fmi_version, coupling="iterative", coupling_method=method))
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    table = outcome.table
    assert table.num_rows == 11
    for name in ("a.y", "b.y", "a.u", "b.u"):
        assert np.max(np.abs(np.array(table[name].to_pylist()) - FOUR_THIRDS)) <= 1e-9, name


def test_a_tight_tolerance_gives_four_thirds_to_1e_12(make_system):
    outcome = run(_static(make_system, coupling="iterative", coupling_tolerance=1e-15))
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    for name in ("a.y", "b.y"):
        assert np.max(np.abs(np.array(outcome.table[name].to_pylist()) - FOUR_THIRDS)) <= 1e-12


def test_the_static_loop_is_refused_as_before_without_iteration(make_system):
    with pytest.raises(SystemDescriptionError, match="initialisation exchange did not converge"):
        run(_static(make_system))


def test_newton_solves_the_linear_loop_in_one_iteration_and_says_so(make_system):
    outcome = run(_static(make_system, coupling="iterative", coupling_method="newton"))
    stats = outcome.coupling
    assert stats.points == 11 and stats.max_iterations == 1 and stats.residual <= 1e-15
    assert outcome.loop == "python" and "master.coupling = iterative" in outcome.loop_reason
    meta = read_provenance(outcome.table.schema)
    assert meta["coupling"]["max_iterations"] == 1 and meta["settings"]["master.coupling"] == "iterative"
    assert meta["settings"]["master.coupling_method"] == "newton"
    assert any("solved at every communication point" in n for n in outcome.notes)
    assert not any(w.startswith("algebraic loop") for w in outcome.warnings)


def test_a_loop_with_gain_above_one_does_not_converge_by_fixed_point_and_says_where(make_system):
    # a.y = 2 - 8 u: the loop gain is -8 * 0.25 = -2
    outcome = run(_static(make_system, a=(2.0, -8.0), coupling="iterative"))
    assert outcome.status is ExitReason.NOT_CONVERGED
    assert "algebraic loop through a.u, a.y, b.u, b.y (tear a.u) did not converge at t=0 s (initialisation)" \
        in outcome.message
    assert "residual" in outcome.message and "coupling_method" in outcome.message
    assert outcome.table.num_rows == 0


def test_relaxation_makes_fixed_point_converge_where_the_loop_gain_is_two(make_system):
    # u <- (1 - w) u + w g(u) has gain 1 - w (1 + 2) = 0.1 with w = 0.3; the solution: a.y = -2, b.y = 1/2
    outcome = run(_static(make_system, a=(2.0, -8.0), coupling="iterative", coupling_relaxation=0.3))
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    assert abs(outcome.table["a.y"][5].as_py() + 2.0) <= 1e-9 and abs(outcome.table["b.y"][5].as_py() - 0.5) <= 1e-9
    newton = run(_static(make_system, a=(2.0, -8.0), coupling="iterative", coupling_method="newton"))
    assert newton.status is ExitReason.COMPLETED and newton.coupling.max_iterations == 1


def test_a_loop_without_a_solution_ends_not_converged_under_newton(make_system):
    # a: y = 1 + u^2, b: y = u: u = 1 + u^2 has no real root
    outcome = run(_static(make_system, a=(1.0, 0.0), b=(0.0, 1.0), q=1.0, coupling="iterative",
                          coupling_method="newton", coupling_max_iterations=30))
    assert outcome.status is ExitReason.NOT_CONVERGED
    assert "did not converge at t=0 s" in outcome.message and "iterations of newton" in outcome.message


def test_a_slowly_converging_loop_is_said(make_system):
    # gain -0.5: about 33 fixed-point iterations to 1e-10
    outcome = run(_static(make_system, a=(2.0, -2.0), coupling="iterative"))
    assert outcome.status is ExitReason.COMPLETED
    assert outcome.coupling.max_iterations >= 20
    assert any("converged slowly" in w for w in outcome.warnings)
    quick = run(_static(make_system, coupling="iterative"))
    assert not any("converged slowly" in w for w in quick.warnings)


def test_tears_are_chosen_from_the_dependency_graph_or_named(make_system):
    spec = _static(make_system, coupling="iterative")
    _, fmus = check_system(spec)
    loops, problems = algebraic_loops_torn(spec, fmus)
    assert problems == [] and [lp.tears for lp in loops] == [("a.u",)]
    spec.master.tear = ["b.u"]
    loops, problems = algebraic_loops_torn(spec, fmus)
    assert problems == [] and [lp.tears for lp in loops] == [("b.u",)]
    outcome = run(spec)
    assert outcome.status is ExitReason.COMPLETED
    assert abs(outcome.table["a.y"][3].as_py() - FOUR_THIRDS) <= 1e-9
    spec.master.tear = ["a.y"]
    with pytest.raises(SystemDescriptionError, match=r"master.tear: a.y is not a connected input on an algebraic "
                                                     r"loop \(inputs on loops: a.u, b.u\)"):
        run(spec)


def test_coupling_settings_are_checked_as_the_system_is_read(make_system):
    for key, value, what in (("coupling", "implicit", "master.coupling must be one of"),
                             ("coupling_method", "broyden", "master.coupling_method must be one of"),
                             ("coupling_scope", "waveform", "master.coupling_scope must be one of"),
                             ("coupling_tolerance", -1.0, "master.coupling_tolerance must be a positive number"),
                             ("coupling_max_iterations", 0, "master.coupling_max_iterations must be a positive"),
                             ("coupling_relaxation", 3.0, r"master.coupling_relaxation must be a number in \(0, 2\]"),
                             ("tear", ["nobody.u"], "master.tear must be a list of 'component.input' strings")):
        with pytest.raises(SystemDescriptionError, match=what):
            _static(make_system, **{key: value})


def test_a_system_without_a_loop_steps_bit_for_bit_as_before_and_natively(make_system):
    path = make_system({"g": {"model": "gain", "parameters": {"k": 3.0}, "step_multiple": 1},
                        "i": {"model": "integrator"}},
                       ["i.x -> g.u", "g.y -> i.u"],
                       master={"step": 0.01, "stop_time": 1.0},
                       record={"variables": ["i.x", "g.y"]})
    spec = load_system(path)
    spec.components["i"].parameters["x0"] = 1.0
    before = run(spec)
    spec.master.coupling = "iterative"
    after = run(spec)
    assert before.loop == after.loop == "native" and after.coupling is None
    for name in ("i.x", "g.y"):
        assert before.table[name].to_pylist() == after.table[name].to_pylist()
    assert "coupling" not in read_provenance(after.table.schema)


def test_master_kernel_native_is_refused_for_an_iterated_loop(make_system):
    with pytest.raises(SystemDescriptionError, match="native kernel cannot run.*master.coupling = iterative"):
        run(_static(make_system, coupling="iterative"), RunSettings(kernel="native"))


# -- the split two-mass oscillator ------------------------------------------------------

M1, M2, K1, K2, V10 = 1.0, 2.0, 1.0, 4.0, 1.0  # masses, springs to the node, mass 1's initial velocity


def analytic(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x1, x2 of two masses joined by springs K1, K2 in series (stiffness K1 K2 / (K1 + K2)),
    from rest at 0 with mass 1 at V10: the centre of mass moves uniformly, the separation
    r = x2 - x1 oscillates at w^2 = k (1/M1 + 1/M2)."""
    m, k = M1 + M2, K1 * K2 / (K1 + K2)
    w = math.sqrt(k * (1.0 / M1 + 1.0 / M2))
    centre, r = M1 * V10 / m * t, -V10 / w * np.sin(w * t)
    return centre - M2 / m * r, centre + M1 / m * r


def split_error(make_system, step: float, coupling: str, algorithm: str = "jacobi", extrapolation: str = "linear",
                method: str = "newton", scope: str = "point") -> tuple[float, object]:
    """The largest |x - x_analytic| of the two masses over 10 s, recorded every 0.1 s."""
    spec = load_system(make_system(
        {"left": {"model": "spring_mass_f", "parameters": {"m": M1, "k": K1, "v0": V10}},
         "right": {"model": "spring_mass_p", "parameters": {"m": M2, "k": K2}}},
        ["left.f -> right.f", "right.p -> left.p"],
        master={"step": step, "stop_time": 10.0, "algorithm": algorithm, "extrapolation": extrapolation,
                "coupling": coupling, "coupling_method": method, "coupling_scope": scope},
        record={"variables": ["left.x", "right.x"], "interval": 0.1}, name=f"split-{step}-{coupling}-{scope}.toml"))
    outcome = run(spec)
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    t = np.array(outcome.table["time"].to_pylist())
    x1, x2 = analytic(t)
    err = max(np.max(np.abs(np.array(outcome.table["left.x"].to_pylist()) - x1)),
              np.max(np.abs(np.array(outcome.table["right.x"].to_pylist()) - x2)))
    return float(err), outcome


def test_the_monolithic_two_mass_model_is_the_analytic_solution(make_system):
    path = make_system({"m": {"model": "two_mass", "parameters": {"m1": M1, "m2": M2, "k1": K1, "k2": K2,
                                                                  "v10": V10}}},
                       master={"step": 0.1, "stop_time": 10.0}, record={"variables": ["m.x1", "m.x2"]})
    table = run(load_system(path)).table
    x1, x2 = analytic(np.array(table["time"].to_pylist()))
    assert np.max(np.abs(np.array(table["m.x1"].to_pylist()) - x1)) <= 1e-12
    assert np.max(np.abs(np.array(table["m.x2"].to_pylist()) - x2)) <= 1e-12


def test_the_split_oscillator_is_second_order_with_iteration_and_first_order_without(make_system):
    """Jacobi with linear extrapolation: with the loop solved at each point the error falls as
    h^2; without, one value in the loop is a step old and it falls as h (docs/algebraic-loops.md)."""
    iterative = [split_error(make_system, h, "iterative")[0] for h in (0.05, 0.025, 0.0125)]
    explicit = [split_error(make_system, h, "explicit")[0] for h in (0.05, 0.025, 0.0125)]
    order_it = [math.log2(a / b) for a, b in zip(iterative, iterative[1:])]
    order_ex = [math.log2(a / b) for a, b in zip(explicit, explicit[1:])]
    assert all(1.9 <= p <= 2.1 for p in order_it), order_it
    assert all(0.9 <= p <= 1.1 for p in order_ex), order_ex
    assert iterative[-1] < explicit[-1] / 100


def test_the_split_oscillator_iterated_matches_the_monolithic_model(make_system):
    err, outcome = split_error(make_system, 0.01, "iterative")
    mono = load_system(make_system({"m": {"model": "two_mass", "parameters": {
        "m1": M1, "m2": M2, "k1": K1, "k2": K2, "v10": V10}}},
        master={"step": 0.01, "stop_time": 10.0}, record={"variables": ["m.x1", "m.x2", "m.f"], "interval": 0.1},
        name="mono.toml"))
    reference = run(mono).table
    gap = np.max(np.abs(np.array(outcome.table["left.x"].to_pylist()) - np.array(reference["m.x1"].to_pylist())))
    assert gap <= 2 * err and gap <= 1e-3
    assert outcome.coupling.max_iterations == 1  # a linear loop: one Newton iteration per point


def test_a_fixed_point_iteration_of_the_split_oscillator_takes_the_loop_gains_iterations(make_system):
    # the loop gain is -K1/K2 = -0.25: about 16 iterations to 1e-10 from a cold start, fewer after
    _, outcome = split_error(make_system, 0.05, "iterative", method="fixed-point")
    assert 8 <= outcome.coupling.max_iterations <= 20


@pytest.mark.slow
def test_the_campaign_row_carries_the_iterations_and_the_residual(tmp_path, make_system, tiny_fmus):
    system = make_system(
        {"a": {"model": "affine", "parameters": {"c": 2.0, "k": -0.5}},
         "b": {"model": "affine", "parameters": {"c": 1.0, "k": 0.25}}},
        ["a.y -> b.u", "b.y -> a.u"], master={"step": 0.1, "stop_time": 1.0, "coupling": "iterative"},
        record={"variables": ["a.y", "b.y"]})
    exp_path = tmp_path / "loop.toml"
    exp_path.write_text(f'extends = "{system}"\n[campaign]\nname = "loop"\n[design]\nmethod = "grid"\n'
                        '[design.values]\n"a.k" = [-0.5, -8.0]\n')
    exp = load_experiment(exp_path)
    run_campaign(exp, CampaignOptions(out_dir=tmp_path / "out", workers=1))
    runs = pq.read_table(next((tmp_path / "out").rglob("runs.parquet"))).to_pandas().sort_values("a.k")
    bad, good = runs.iloc[0], runs.iloc[1]
    assert good["status"] == "completed" and good["coupling_iterations_max"] >= 1
    assert good["coupling_residual"] <= 1e-10 and good["coupling_iterations"] >= good["coupling_iterations_max"]
    assert bad["status"] == "not_converged" and "did not converge at t=0 s" in bad["message"]
    assert json.loads(good["overrides"]) == {}


def test_the_windquad_system_has_no_loop_and_steps_bit_for_bit_under_iterative_coupling(built_fmus):
    line = project_root() / "experiments" / "straight_line.toml"
    explicit = load_experiment(line, {"master.stop_time": 2.0}).runs[0]
    iterative = load_experiment(line, {"master.stop_time": 2.0, "master.coupling": "iterative"}).runs[0]
    assert iterative.run_id != explicit.run_id  # another setting, another run
    assert load_experiment(line, {"master.stop_time": 2.0, "master.coupling": "explicit"}).runs[0].run_id \
        == explicit.run_id
    a, b = run(explicit.spec), run(iterative.spec)
    assert a.status is b.status is ExitReason.COMPLETED and b.coupling is None and a.loop == b.loop == "native"
    assert a.table.column_names == b.table.column_names
    for name in a.table.column_names:
        assert a.table[name].to_pylist() == b.table[name].to_pylist(), name


# -- master.coupling_scope = step: each step redone from saved FMU states -------------------

@pytest.mark.slow
def test_steps_redone_until_consistent_are_second_order_and_closer_than_the_point_iteration(make_system):
    """Inputs held at the mean of the values at both ends of the step (extrapolation = linear), found by
    redoing the step from the FMU states saved at its start: a trapezoidal coupling, order 2."""
    errors = [split_error(make_system, h, "iterative", scope="step")[0] for h in (0.05, 0.025, 0.0125)]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(1.9 <= p <= 2.1 for p in orders), orders
    point = split_error(make_system, 0.05, "iterative")[0]
    assert errors[0] < point / 2
    err, outcome = split_error(make_system, 0.05, "iterative", scope="step", method="fixed-point")
    stats = outcome.coupling
    assert stats.steps == 200 and stats.redone >= stats.step_iterations >= 200  # at least once per step
    assert 1 <= stats.max_step_iterations <= 10
    assert abs(err - errors[0]) <= 1e-8  # the same fixed point by either method
    assert json.loads(outcome.table.schema.metadata[b"windquad.coupling"])["redone"] == stats.redone


def test_the_static_loop_gives_four_thirds_with_steps_redone_too(make_system):
    outcome = run(_static(make_system, coupling="iterative", coupling_scope="step"))
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    assert np.max(np.abs(np.array(outcome.table["a.y"].to_pylist()) - FOUR_THIRDS)) <= 1e-9


def test_redoing_steps_is_refused_naming_the_fmu_that_cannot_save_its_state(tmp_path, make_system):
    fmu = str(build_anytype("2.0", tmp_path / "anytype"))
    # a.f64_out = a.f64_in + t, b.y = u / 2: the loop's solution is a.f64_in = t
    spec = load_system(make_system({"a": {"fmu": fmu}, "b": {"model": "gain", "parameters": {"k": 0.5}}},
                                   ["a.f64_out -> b.u", "b.y -> a.f64_in"],
                                   master={"step": 0.25, "stop_time": 1.0, "coupling": "iterative",
                                           "coupling_scope": "step"}, record={"variables": ["b.y"]}))
    with pytest.raises(SystemDescriptionError, match=r"component 'a': its FMU cannot get and set its state "
                                                     r"\(canGetAndSetFMUstate\): master.coupling_scope = step"):
        run(spec)
    spec.master.coupling_scope = "point"  # the point iteration needs no rollback
    outcome = run(spec)
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    assert np.allclose(outcome.table["b.y"].to_pylist(), outcome.table["time"].to_pylist(), atol=1e-9)
    multi = _static(make_system, coupling="iterative", coupling_scope="step")
    multi.components["a"].step_multiple = 2
    with pytest.raises(SystemDescriptionError, match="component 'a': step_multiple 2: master.coupling_scope = step"):
        run(multi)


def test_a_stiff_split_diverges_unless_the_step_is_redone_with_the_mean_of_both_ends(make_system):
    """k1 = 100 N/m, k2 = 400 N/m: w h = 1.1 at h = 0.1 s (docs/algebraic-loops.md)."""
    def run_with(**master):
        spec = load_system(make_system(
            {"left": {"model": "spring_mass_f", "parameters": {"m": M1, "k": 100.0, "v0": V10}},
             "right": {"model": "spring_mass_p", "parameters": {"m": M2, "k": 400.0}}},
            ["left.f -> right.f", "right.p -> left.p"],
            master={"step": 0.1, "stop_time": 20.0, "algorithm": "jacobi", **master},
            record={"variables": ["left.v", "right.v"]}, name="stiff.toml"))
        return run(spec)
    assert run_with().status is ExitReason.DIVERGED
    assert run_with(coupling="iterative", coupling_method="newton", extrapolation="linear").status \
        is ExitReason.DIVERGED
    stable = run_with(coupling="iterative", coupling_method="newton", extrapolation="linear", coupling_scope="step")
    assert stable.status is ExitReason.COMPLETED, stable.message
    assert np.max(np.abs(stable.table["left.v"].to_pylist())) <= V10 + 1e-9


def test_redoing_steps_is_refused_for_a_connection_that_is_not_a_float64_scalar(tmp_path, make_system):
    fmu = str(build_anytype("3.0", tmp_path / "anytype"))
    spec = load_system(make_system({"a": {"fmu": fmu, "fmi_version": "3.0"}, "b": {"fmu": fmu, "fmi_version": "3.0"}},
                                   ["a.i32_out -> b.i32_in"], version="3.0",
                                   master={"step": 0.25, "stop_time": 1.0, "coupling": "iterative",
                                           "coupling_scope": "step"}))
    with pytest.raises(SystemDescriptionError, match=r"connection 'a.i32_out -> b.i32_in': master.coupling_scope = "
                                                     r"step redoes steps with Float64 scalars exchanged, and "
                                                     r"a.i32_out is of type Int32"):
        run(spec)
