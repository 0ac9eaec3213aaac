"""The co-simulation error estimate (master/execution/richardson.py): a second pass at half the
step, E = (y_h - y_{h/2}) 2^p / (2^p - 1), checked against the error measured with
the monolithic reference (study/monolithic.py), and the bookkeeping around it
(settings, run ids, runs.parquet columns, the CLI)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict

import numpy as np
import pyarrow as pa
import pytest
from click.testing import CliRunner

from windquad_cosim.campaign.experiment import _normalised, load_experiment
from windquad_cosim.campaign.metrics import estimate_metrics
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master import run
from windquad_cosim.master.execution import richardson
from windquad_cosim.master.system.description import parse_system
from windquad_cosim.paths import project_root
from windquad_cosim.study.accuracy import differences
from windquad_cosim.study.monolithic import reference_for_spec

ROOT = project_root()
LINE = ROOT / "experiments" / "straight_line.toml"
NEW = ("kernel", "error_estimate", "error_order", "error_series", "step_parameters", "step_control", "tolerance",
       "error_variables", "coupling", "coupling_scope", "coupling_method", "coupling_tolerance",
       "coupling_max_iterations", "coupling_relaxation", "tear")  # the coupling's (issue 24): hashed only when on


def _old_run_id(spec, sha):
    """run_id_of as it was before the estimate's settings existed."""
    master = {k: v for k, v in asdict(spec.master).items() if k not in NEW}
    content = {
        "components": {n: {"fmu": sha[n], "values": c.parameters, "step_multiple": c.step_multiple,
                           **({"sampled": c.sampled} if c.sampled is not None else {})}
                       for n, c in sorted(spec.components.items())},
        "connections": sorted(str(c) for c in spec.connections),
        "master": master, "record": [str(e) for e in spec.record], "interval": spec.output_interval}
    return hashlib.sha256(json.dumps(_normalised(content), sort_keys=True, default=str).encode()).hexdigest()[:16]


def test_the_standard_experiments_run_id_is_unchanged_by_the_estimates_settings(built_fmus):
    exp = load_experiment(LINE)
    run = exp.runs[0]
    assert run.spec.master.step_parameters == ["controller.h_c"]  # the standard wiring names it
    assert run.run_id == _old_run_id(run.spec, run.fmu_sha256)
    on = load_experiment(LINE, {"master.error_estimate": "richardson"}).runs[0]
    assert on.run_id != run.run_id  # the estimate adds columns: another result
    p2 = load_experiment(LINE, {"master.error_estimate": "richardson", "master.error_order": 2.0}).runs[0]
    assert p2.run_id != on.run_id


def test_settings_are_checked():
    base = {"components": {"a": {"fmu": "/x/a.fmu"}}, "record": {"variables": []}}
    for master, what in (({"error_estimate": "bisection"}, "error_estimate"), ({"error_order": 0}, "error_order"),
                         ({"step_parameters": ["b.h_c"]}, "step_parameters")):
        with pytest.raises(SystemDescriptionError, match=what):
            parse_system({**base, "master": master})


def test_pointwise_is_the_difference_times_the_richardson_factor():
    t = np.array([0.0, 0.1, 0.2])
    coarse = pa.table({"time": t, "step": [0, 10, 20], "a.y": [1.0, 2.0, 4.0], "a.n": pa.array([1, 2, 3])})
    fine = pa.table({"time": t, "step": [0, 20, 40], "a.y": [1.0, 1.5, 3.0], "a.n": pa.array([1, 2, 3])})
    est = richardson.pointwise(coarse, fine, 1.0)
    assert est.ok and list(est.errors) == ["a.y"]  # an integer column is not estimated
    np.testing.assert_allclose(est.errors["a.y"], [0.0, 1.0, 2.0])
    np.testing.assert_allclose(richardson.pointwise(coarse, fine, 2.0).errors["a.y"], [0.0, 2 / 3, 4 / 3])
    assert not richardson.pointwise(coarse, fine.slice(0, 2), 1.0).ok
    series = richardson.with_series(coarse, est)
    assert series.column("cosim_err(a.y)").to_pylist() == [0.0, 1.0, 2.0]


def test_refined_spec_halves_the_step_and_the_step_parameters(built_fmus):
    spec = load_experiment(LINE, {"master.error_estimate": "richardson"}).runs[0].spec
    fine = richardson.refined_spec(spec)
    assert fine.master.step == 0.005 and fine.master.error_estimate == "none"
    assert fine.components["controller"].parameters["h_c"] == 0.005  # from the FMU's start value 0.01
    assert "h_c" not in spec.components["controller"].parameters  # the run's own spec is untouched


@pytest.mark.parametrize("step", [0.01, 0.0025])
def test_the_estimate_is_within_a_factor_of_two_of_the_measured_error_on_the_straight_line(built_fmus, step):
    """The paper's straight line (adaptive + sliding mode, 40 s) against the monolithic reference."""
    spec = load_experiment(LINE, {"master.error_estimate": "richardson", "master.step": step}).runs[0].spec
    outcome = run(spec)
    table, est = outcome.table, outcome.estimate
    assert outcome.status.value == "completed" and est.ok
    measured = differences(table.to_pandas(), reference_for_spec(spec))
    estimated = estimate_metrics(est.errors)
    for what in ("max", "rms"):
        ratio = estimated[f"cosim_err_pos_{what}"] / measured[f"{what}_pos_diff"]
        assert 0.5 <= ratio <= 2.0, (what, estimated, measured)
    assert outcome.timings["estimate_s"] > 0 and outcome.loop == "native"  # the second pass on the native kernel


@pytest.mark.slow
def test_simulate_and_run_campaign_take_error_estimate(built_fmus, tmp_path):
    from windquad_cosim.cli.main import main as cli

    result = CliRunner().invoke(cli, ["simulate", str(LINE), "--stop-time", "4", "--error-estimate"])
    assert result.exit_code == 0, result.output
    assert "estimated co-simulation error (Richardson, p = 1): position max" in result.output
    exp = tmp_path / "e.toml"
    exp.write_text(f'extends = "{LINE}"\n[campaign]\nname = "e"\n[master]\nstop_time = 2.0\n'
                   '[design]\nmethod = "grid"\n[design.values]\n"controller.sliding" = [false, true]\n')
    result = CliRunner().invoke(cli, ["run-campaign", str(exp), "--error-estimate", "--out-dir", str(tmp_path),
                                      "--workers", "1", "--no-report"])
    assert result.exit_code == 0, result.output
    import pandas as pd
    runs = pd.read_parquet(tmp_path / "e" / "runs.parquet")
    assert (runs["cosim_err_pos_max"] > 0).all() and (runs["cosim_err_pos_rms"] > 0).all()
    assert (runs["estimate_s"] > 0).all() and (runs["master.error_estimate"] == "richardson").all()
    from windquad_cosim.study.accuracy import estimate_check, in_band
    check = estimate_check(tmp_path / "e")
    assert check["max_pos_diff"].notna().all() and bool(in_band(check).all()), check.to_dict("records")


def test_bench_reports_the_estimates_cost_as_a_ratio(built_fmus):
    from windquad_cosim.bench import estimate

    r = estimate.measure(repeat=1, stop_time=1.0)
    assert r["ratio"] == r["estimate_s"] / r["step_s"] and r["estimate_s"] > 0 and r["loop"] == "native"
    # a time, not a property: which run is faster over 1 s is the machine's noise (make bench measures it)
    assert np.isfinite(r["run_ratio"]) and r["run_ratio"] > 0
    assert "**estimate_s / step_s**" in estimate.section(r, "make bench")
