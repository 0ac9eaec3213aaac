"""Metrics-only campaigns ([campaign] series = false): no series files, the journal as a
few JSON Lines files, resume and rerun from them (the Ishigami test FMU, real runs)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.journal_lines import LINES_PER_FILE
from windquad_cosim.campaign.rerun import rerun
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign


def experiment(tmp_path: Path, fmu: Path, samples: int, extra: str = '"final(f.y)"') -> Path:
    path = tmp_path / "mo.toml"
    path.write_text(f"""connections = []
[campaign]
name = "mo"
series = false
[master]
step = 1.0
stop_time = 1.0
[record]
variables = ["f.y"]
[components.f]
fmu = "{fmu}"
[design]
method = "lhs"
samples = {samples}
[design.ranges]
"f.x1" = [-3.0, 3.0]
"f.x2" = [-3.0, 3.0]
[metrics]
extra = [{extra}]
""")
    return path


def ishigami(x1: float, x2: float, x3: float = 0.0) -> float:
    return math.sin(x1) + 7.0 * math.sin(x2) ** 2 + 0.1 * x3 ** 4 * math.sin(x1)


def files(directory: Path) -> list[Path]:
    return [p for p in directory.rglob("*") if p.is_file()]


@pytest.mark.slow
def test_a_metrics_only_campaign_writes_no_series_and_a_few_journal_files_and_resumes(tmp_path, ishigami_fmu):
    runs = LINES_PER_FILE + 500
    options = CampaignOptions(out_dir=tmp_path / "res", workers=2, progress=False)
    result = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, runs)), options)
    directory = result.directory
    assert result.counts == {"completed": runs}
    assert not list((directory / "timeseries").iterdir())
    journals = sorted((directory / "runs").glob("journal-*.jsonl"))
    assert len(journals) == 2 and not list((directory / "runs").glob("*.json"))
    assert len(files(directory)) <= 8  # runs.parquet, manifest, lock, two journal files
    table = pq.read_table(directory / "runs.parquet").to_pylist()
    assert len(table) == runs
    for row in table[:50]:
        assert row["final(f.y)"] == pytest.approx(ishigami(row["f.x1"], row["f.x2"]), abs=1e-12)
    again = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, runs)), options)
    assert (again.ran, again.skipped) == (0, runs)
    # a kill mid-line leaves a torn last line: that run is not done and runs again, the others stay done
    last = journals[-1]
    text = last.read_text()
    last.write_text(text[:-20])
    torn = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, runs)), options)
    assert torn.ran == 1 and torn.counts == {"completed": runs}


@pytest.mark.slow
def test_changed_metrics_of_a_metrics_only_campaign_run_the_runs_again(tmp_path, ishigami_fmu):
    options = CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False)
    run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 6)), options)
    again = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 6, '"final(f.y)", "max(f.y)"')),
                         options)
    assert again.ran == 6  # nothing to measure again from: the runs run again
    rows = pq.read_table(again.directory / "runs.parquet").to_pylist()
    assert all(r["max(f.y)"] == pytest.approx(r["final(f.y)"], abs=1e-12) for r in rows)


@pytest.mark.slow
def test_a_metrics_only_run_is_rerun_from_its_journal_line_and_the_manifest(tmp_path, ishigami_fmu):
    result = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 3)),
                          CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    row = pq.read_table(result.directory / "runs.parquet").to_pylist()[1]
    line = [json.loads(x) for p in (result.directory / "runs").glob("*.jsonl") for x in p.read_text().splitlines()]
    assert all("system" not in e and set(e["values"]) == {"f.x1", "f.x2"} for e in line)
    again = rerun(result.directory, row["run_id"], tmp_path / "again.parquet")
    y = pq.read_table(tmp_path / "again.parquet")["f.y"].to_pylist()
    assert again.status == "completed" and y[-1] == pytest.approx(row["final(f.y)"], abs=1e-15)


def test_runs_parquet_written_in_slices_equals_the_table_of_one_pass(tmp_path, ishigami_fmu, monkeypatch):
    from windquad_cosim.campaign import runner

    result = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 7)),
                          CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    whole = pq.read_table(result.directory / "runs.parquet")
    monkeypatch.setattr(runner, "ROWS_PER_SLICE", 3)
    again = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 7)),
                         CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    sliced = pq.read_table(again.directory / "runs.parquet")
    assert sliced.schema == whole.schema  # the types and every column's unit and description
    pd.testing.assert_frame_equal(sliced.to_pandas(), whole.to_pandas())  # (NaN equal to NaN)


@pytest.mark.slow
def test_a_resume_with_nothing_to_do_leaves_an_up_to_date_runs_table_alone_and_a_changed_one_is_written(
        tmp_path, ishigami_fmu):
    options = CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False)
    result = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 4)), options)
    table = result.directory / "runs.parquet"
    written = table.stat().st_mtime_ns
    assert run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 4)), options).ran == 0
    assert table.stat().st_mtime_ns == written  # the same runs, the same experiment: not made again
    # another [metrics] list (the runs run again) or a --set (other runs) writes it
    run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 4, '"final(f.y)", "min(f.y)"')), options)
    assert table.stat().st_mtime_ns > written and "min(f.y)" in pq.read_schema(table).names


def test_fresh_sets_a_metrics_only_journal_aside_and_runs_every_run_again(tmp_path, ishigami_fmu, capsys):
    options = CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False)
    first = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 4)), options)
    capsys.readouterr()
    options.fresh = True
    again = run_campaign(load_experiment(experiment(tmp_path, ishigami_fmu, 4)), options)
    assert again.ran == 4 and "--fresh: 4 earlier runs moved to" in capsys.readouterr().err
    assert len(list((first.directory / "stale").rglob("journal-*.jsonl"))) == 1  # kept aside, not deleted
    assert len(list((first.directory / "runs").glob("journal-*.jsonl"))) == 1  # the new run's
