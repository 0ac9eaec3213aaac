"""A metrics-only run records only what its metrics read (campaign/metric_record.py), and
measures the same numbers as the run that writes its whole series: real FMUs, real campaigns."""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow.parquet as pq

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.metric_record import metric_columns, metrics_spec
from windquad_cosim.campaign.metrics import ESTIMATE_NAMES, METRIC_NAMES
from windquad_cosim.campaign.runner import CampaignOptions, read_journal, run_campaign
from windquad_cosim.master import parse_system
from windquad_cosim.paths import project_root

EXPERIMENTS = project_root() / "experiments"
EXTRA = ["final(plant.vx)", "max(wind.wind_x, 1)"]  # columns no quadrotor metric reads


def _experiment(tmp_path: Path, base: str, series: bool, body: str) -> Path:
    path = tmp_path / f"{'series' if series else 'metrics_only'}.toml"
    path.write_text(f'extends = "{EXPERIMENTS / base}"\n[campaign]\nname = "point"\nseries = {str(series).lower()}\n'
                    f'[metrics]\nextra = {EXTRA!r}\n'.replace("'", '"') + body)
    return path


def _both(tmp_path: Path, base: str, body: str) -> tuple[dict, dict, Path]:
    """The journal entries of the same design run writing its series and metrics-only."""
    out = []
    for series in (True, False):
        exp = load_experiment(_experiment(tmp_path, base, series, body))
        result = run_campaign(exp, CampaignOptions(out_dir=tmp_path / f"res-{series}", workers=1, progress=False))
        assert result.counts == {"completed": len(exp.runs)}
        out.append((read_journal(result.directory), result.directory))
    (whole, directory), (metrics_only, _) = out
    assert set(whole) == set(metrics_only)  # the same runs: the ids do not depend on series
    return whole, metrics_only, directory


def _identical(a, b) -> bool:
    """Bit for bit, NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _check_same_metrics(whole: dict, metrics_only: dict, directory: Path) -> None:
    names = (*METRIC_NAMES, *ESTIMATE_NAMES, *EXTRA, "notes")
    for run_id, entry in whole.items():
        other = metrics_only[run_id]
        differ = [n for n in names if not _identical(entry.get(n), other.get(n))]
        assert not differ, f"{run_id}: {differ}"
        columns = pq.read_schema(directory / "timeseries" / f"{run_id}.parquet").names
        assert entry["recorded_columns"] == len(columns) - 1  # the series file adds run_id
        assert other["recorded_columns"] < entry["recorded_columns"]
    assert any(not math.isnan(e["final(plant.vx)"]) for e in metrics_only.values())


def test_a_metrics_only_run_of_the_standard_wiring_records_fewer_columns_and_measures_the_same_bits(tmp_path):
    body = ('[master]\nstop_time = 6.0\nerror_estimate = "richardson"\n'
            '[design]\nmethod = "grid"\n[design.values]\n"wind.w0_y" = [0.0, 2.0]\n')
    whole, metrics_only, directory = _both(tmp_path, "straight_line.toml", body)
    _check_same_metrics(whole, metrics_only, directory)
    entry = next(iter(metrics_only.values()))
    assert not math.isnan(entry["cosim_err_pos_max"])  # the estimate's columns kept


def test_a_metrics_only_run_of_the_vehicle_and_its_twin_measures_the_same_bits(tmp_path):
    body = ('[master]\nstop_time = 6.0\n'
            '[design]\nmethod = "grid"\n[design.values]\n"controller.adaptive" = [false, true]\n'
            '[design.links]\n"kinematic_controller.adaptive" = "controller.adaptive"\n')
    whole, metrics_only, directory = _both(tmp_path, "vehicle_line.toml", body)
    _check_same_metrics(whole, metrics_only, directory)
    entry = next(iter(metrics_only.values()))
    assert not math.isnan(entry["max_tilt"]) and not math.isnan(entry["kinematic_rms_pos_error_ss"])


def test_the_recording_of_a_metrics_only_run_keeps_the_extra_variables_and_drops_the_unread_ones():
    spec = parse_system(load_experiment(EXPERIMENTS / "straight_line.toml").runs[0].data, "straight_line")
    kept = {str(e) for e in metrics_spec(spec, {"extra": ["mean(plant.vx)"]}).record}
    recorded = {str(e) for e in spec.record}
    assert "plant.vx" in kept and "plant.vy" in recorded - kept
    assert kept == recorded & metric_columns({"extra": ["mean(plant.vx)"]})
    assert {str(e) for e in spec.record} == recorded  # the spec given is unchanged
