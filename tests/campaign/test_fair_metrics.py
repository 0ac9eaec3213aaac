"""Metrics fair to every controller (campaign/metrics.py NEEDS, metric_notes): a
metric that needs an output the controller does not give is NaN with the reason in
runs.parquet's notes and in the report; a wind estimate constant over the whole run
counts as none."""

from __future__ import annotations

import math

import pyarrow.parquet as pq
import pytest

from windquad_cosim.campaign.controllers import controller_setting
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.metrics import METRIC_NAMES, NEEDS, NEEDS_ESTIMATE, SAMPLED, compute_metrics, metric_notes
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.fmubuild.python_fmus import python_fmus_dir
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.paths import project_root

STRAIGHT_LINE = project_root() / "experiments" / "straight_line.toml"
ESTIMATES = ("final_wind_estimate_error", "rms_wind_estimate_error", "final_wind_estimate_static_error",
             "rms_wind_estimate_static_error")


def test_every_metric_declares_what_it_needs():
    assert set(NEEDS) == set(METRIC_NAMES)
    assert set(NEEDS_ESTIMATE) == set(ESTIMATES)


@pytest.fixture(scope="module")
def paper_series():
    exp = load_experiment(STRAIGHT_LINE, {"master.stop_time": 8.0})
    with Simulation(exp.runs[0].spec) as sim:
        return sim.run().to_pandas()


def test_a_metric_without_a_column_it_needs_is_nan_and_its_note_names_the_column(paper_series):
    full = compute_metrics(paper_series)
    measured = [m for m in METRIC_NAMES if not math.isnan(full[m])]
    assert "rms_wind_estimate_error" in measured and "rms_heading_error" in measured
    for metric in measured:
        for column in NEEDS[metric]:
            # a metric the controller also reports from every sample: those columns go too
            less = paper_series.drop(columns=[c for c in (column, *SAMPLED.get(metric, ())) if c in paper_series])
            metrics = compute_metrics(less)
            assert math.isnan(metrics[metric]), (metric, column)
            notes = metric_notes(less, metrics)
            clause = next(c for c in notes.split("; ") if metric in c.rpartition(": ")[2].split(", "))
            assert column in clause, (metric, column, notes)


def test_a_wind_estimate_constant_over_the_run_counts_as_none(paper_series):
    flat = paper_series.assign(**{"controller.w_hat_x": 3.5, "controller.w_hat_y": 0.0})
    metrics = compute_metrics(flat)
    assert all(math.isnan(metrics[m]) for m in ESTIMATES)
    assert not math.isnan(metrics["rms_pos_error"])
    assert "stays (3.5, 0) over the whole run: counted as no estimate" in metric_notes(flat, metrics)
    moved = flat.copy()
    moved.loc[moved.index[-1], "controller.w_hat_x"] = 3.6  # one sample off: an estimate, measured
    assert not math.isnan(compute_metrics(moved)["rms_wind_estimate_error"])


def _campaign(tmp_path, controller) -> tuple[list[dict], str]:
    exp = load_experiment(STRAIGHT_LINE, {"master.stop_time": 8.0}, controller)
    result = run_campaign(exp, CampaignOptions(out_dir=tmp_path, workers=1, progress=False))
    assert result.counts == {"completed": 1}
    from windquad_cosim.study.report import write_report

    md, _ = write_report(result.directory)
    return pq.read_table(result.directory / "runs.parquet").to_pylist(), md.read_text()


@pytest.mark.slow
def test_the_nominal_controller_gets_nan_wind_estimate_metrics_with_the_reason_in_runs_parquet_and_report(tmp_path):
    rows, report = _campaign(tmp_path, controller_setting("@fmus/controller_nominal"))
    row = rows[0]
    assert all(math.isnan(row[m]) for m in ESTIMATES)
    assert not math.isnan(row["rms_pos_error"])
    assert "no controller.w_hat_x, controller.w_hat_y recorded (an output the controller does not have)" \
        in row["notes"]
    assert "rms_wind_estimate_error" in row["notes"]
    assert "no controller.w_hat_x, controller.w_hat_y recorded" in report


@pytest.mark.slow
def test_a_controller_whose_estimate_stays_at_zero_gets_nan_wind_estimate_metrics_with_the_reason(tmp_path):
    # the template with no adaptation: its w_hat outputs stay 0 all run
    text = (python_fmus_dir() / "controller_py.py").read_text().replace('("Lambda", 0.5,', '("Lambda", 0.0,')
    source = tmp_path / "src" / "no_estimate.py"
    source.parent.mkdir()
    source.write_text(text)
    rows, report = _campaign(tmp_path / "out", controller_setting(source))
    row = rows[0]
    assert all(math.isnan(row[m]) for m in ESTIMATES)
    assert "wind estimate controller.w_hat_x, w_hat_y stays (0, 0) over the whole run: counted as no estimate" \
        in row["notes"]
    assert "counted as no estimate" in report


def test_a_run_that_ends_inside_the_transient_says_so_for_the_after_transient_metrics(paper_series):
    early = paper_series[paper_series["time"] < 4.0]
    metrics = compute_metrics(early)
    notes = metric_notes(early, metrics)
    assert math.isnan(metrics["rms_pos_error_ss"]) and not math.isnan(metrics["rms_pos_error"])
    clause = next(c for c in notes.split("; ") if "rms_pos_error_ss" in c)
    assert clause.startswith("the run ends before the transient (5 s, [metrics] transient) is over")


@pytest.mark.slow
def test_run_campaign_says_why_a_shown_metric_is_nan(tmp_path):
    from tests.support.cli_run import windquad

    out = windquad("run-campaign", STRAIGHT_LINE, "--controller", "@fmus/controller_nominal", "--set",
                   "master.stop_time=6", "--out-dir", tmp_path, "--no-report", "-v")  # the run table under -v
    assert out.returncode == 0, out.stderr
    assert "  nan rms_wind_estimate_error: no controller.w_hat_x, controller.w_hat_y recorded (an output the " \
           "controller does not have)" in out.stdout


@pytest.mark.slow
def test_following_the_templates_note_on_optional_outputs_gives_a_controller_without_an_estimate(tmp_path):
    text = (python_fmus_dir() / "controller_py.py").read_text()
    head = text[:text.index("It fills the controller role")]
    assert "OPTIONAL OUTPUTS" in head and "w_hat_x, w_hat_y" in head and "delete" in head.lower()
    # do what it says: both w_hat entries out of OUTPUTS, and the line that sets them
    lines = [line for line in text.splitlines(keepends=True)
             if not line.lstrip().startswith(('("w_hat_x"', '("w_hat_y"', "self.w_hat_x, self.w_hat_y ="))]
    source = tmp_path / "src" / "no_w_hat.py"
    source.parent.mkdir()
    source.write_text("".join(lines))
    rows, report = _campaign(tmp_path / "out", controller_setting(source))
    assert all(math.isnan(rows[0][m]) for m in ESTIMATES)
    assert "no controller.w_hat_x, controller.w_hat_y recorded" in rows[0]["notes"]


@pytest.mark.slow
def test_a_controller_without_tau_max_has_its_saturation_counted_against_the_plants_and_said(tmp_path):
    """saturation_fraction counts |tau_psi| at the controller's tau_max; a controller without one
    (the template with its limit written into the law) is measured against the plant's actuator
    limit, plant.tau_max, and the run's notes say so."""
    text = (python_fmus_dir() / "controller_py.py").read_text()
    assert '    ("tau_max", 50.0, "N.m", "Yaw torque saturation"),\n' in text and "self.tau_max" in text
    source = tmp_path / "src" / "own_limit.py"
    source.parent.mkdir()
    source.write_text(text.replace('    ("tau_max", 50.0, "N.m", "Yaw torque saturation"),\n', "")
                      .replace("self.tau_max", "3.0"))
    rows, _ = _campaign(tmp_path / "out", controller_setting(source))
    assert "the controller has no tau_max: saturation_fraction counts against plant.tau_max = 50 N.m" \
        in rows[0]["notes"]
    assert rows[0]["saturation_fraction"] == 0.0  # |tau_psi| <= 3 N.m never reaches the plant's 50
    stock, _ = _campaign(tmp_path / "stock", controller_setting(python_fmus_dir() / "controller_py.py"))
    assert "tau_max" not in stock[0]["notes"]
