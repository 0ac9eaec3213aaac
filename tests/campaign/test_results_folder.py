"""The one door to a campaign's results folder (campaign/results_folder.py), and what
issue 26's items 1-3 protect: no command writes into a campaign's own files but the
campaign (1), a swapped or damaged series is never served under a run's id (2), and a
journal metric edited by hand is measured again on resume, and said (3)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.support.cli_run import invoke
from tests.support.damaged_folders import (
    STRAIGHT,
    copy_of,
    series_files,
    small_campaign_file,
    small_campaign_of,
    swapped_series,
)
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.results_folder import ResultsFolder, check_output
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import ResultsError


@pytest.fixture(scope="module")
def campaign(tmp_path_factory, built_fmus) -> Path:
    return small_campaign_of(tmp_path_factory, built_fmus, "folder")


@pytest.fixture
def folder(campaign, tmp_path) -> Path:
    return copy_of(campaign, tmp_path)


@pytest.mark.slow
def test_the_results_folder_serves_a_runs_series_only_when_it_is_that_runs(folder):
    rf = ResultsFolder.open(folder)
    ids = rf.run_ids()
    assert len(ids) == 3 and rf.journal_ids() == set(ids)
    table = rf.series(ids[0])
    assert set(table.column("run_id").to_pylist()) == {ids[0]}
    swapped_series(folder)  # the first two series files by name: run ids[0]'s only when it sorts first
    swapped = series_files(folder)[0].stem
    with pytest.raises(ResultsError, match="footer's sha256 is not the one the journal"):
        ResultsFolder.open(folder).series(swapped)


def test_an_empty_run_id_is_refused_not_taken_as_every_run(folder):
    with pytest.raises(ResultsError, match="empty run id"):
        ResultsFolder.open(folder).resolve([""])


# ----------------------------------------------------------------------------- 1. data loss

def test_export_into_the_campaigns_own_folder_is_refused_and_destroys_nothing(folder):
    before = {p: p.read_bytes() for p in [folder / "runs.parquet", *series_files(folder)]}
    rid = ResultsFolder.open(folder).run_ids()[0]
    for out in (folder, folder / "timeseries", folder / "runs"):
        result = invoke("export", folder, "--format", "parquet", "--out", out, "--runs", rid)
        assert result.exit_code == 1, result.output
        assert "Error:" in result.output and "only its campaign writes" in result.output
    assert {p: p.read_bytes() for p in before} == before
    assert pq.read_table(folder / "runs.parquet").num_rows == 3


def test_export_into_its_default_folder_and_again_over_its_own_export_is_allowed(folder):
    for _ in range(2):  # the second time over export/parquet/runs.parquet: an export's, not the campaign's
        result = invoke("export", folder, "--format", "parquet")
        assert result.exit_code == 0, result.output
    assert pq.read_table(folder / "export" / "parquet" / "runs.parquet").num_rows == 3


def test_no_output_may_land_on_a_campaigns_own_files(folder, tmp_path):
    for target in (folder / "runs.parquet", folder / "manifest.json", folder / "timeseries" / "x.parquet",
                   folder / "runs" / "x.json", folder):
        with pytest.raises(ResultsError, match="only its campaign writes"):
            check_output(target, "test")
    for target in (folder / "plots" / "a.png", folder / "export" / "csv", tmp_path / "elsewhere.csv"):
        check_output(target, "test")


def test_no_command_writes_its_output_over_a_campaigns_own_files(folder):
    rid = ResultsFolder.open(folder).run_ids()[0]
    before = (folder / "runs.parquet").read_bytes()
    for args in (["simulate", STRAIGHT, "--stop-time", "0.1", "--out", folder / "runs.parquet"],
                 ["simulate", STRAIGHT, "--stop-time", "0.1", "--out", folder / "timeseries" / f"{rid}.parquet"],
                 ["plot", folder, rid, "--out", folder / "timeseries" / "x.png"],
                 ["compare", folder, folder, "--out", folder / "runs" / "x.png"],
                 ["export-ssp", STRAIGHT, "-o", folder / "timeseries" / "x.ssp"]):
        result = invoke(*args)
        assert result.exit_code == 1 and "only its campaign writes" in result.output, (args, result.output)
    assert (folder / "runs.parquet").read_bytes() == before
    assert sorted(p.name for p in (folder / "timeseries").iterdir()) == sorted(
        f"{r}.parquet" for r in ResultsFolder.open(folder).run_ids())


# ----------------------------------------------------------------------------- 2. wrong data under a run's id

@pytest.mark.parametrize("command", ["export", "plot", "compare", "rerun"])
def test_a_swapped_series_is_never_served_under_the_other_runs_id(folder, tmp_path, command):
    swapped_series(folder)
    rid = series_files(folder)[0].stem
    args = {"export": ["export", folder, "--runs", rid, "--out", tmp_path / "x"],
            "plot": ["plot", folder, rid, "--out", tmp_path / "x.png"],
            "compare": ["compare", f"{folder}:{rid}", f"{folder}:{series_files(folder)[2].stem}",
                        "--out", tmp_path / "x.png"],
            "rerun": ["rerun", folder, rid, "--out", tmp_path / "x.parquet"]}[command]
    result = invoke(*args)
    assert result.exit_code == 1, result.output
    assert "Error:" in result.output and "is not the file its run wrote" in result.output
    assert not (tmp_path / "x").exists() and not (tmp_path / "x.png").exists()


def test_a_row_edited_after_the_campaign_is_refused_by_the_commands_that_serve_it(folder, tmp_path):
    table = pq.read_table(folder / "runs.parquet")
    i = table.column_names.index("rms_pos_error")
    values = table.column(i).to_pylist()
    import pyarrow as pa
    pq.write_table(table.set_column(i, "rms_pos_error", pa.array([0.0] * len(values))), folder / "runs.parquet")
    result = invoke("export", folder, "--out", tmp_path / "x")
    assert result.exit_code == 1 and "differs from its journal" in result.output, result.output


# ----------------------------------------------------------------------------- 3. wrong metric

def test_a_journal_metric_edited_by_hand_is_measured_again_on_resume_and_said(campaign, tmp_path, capsys):
    folder = copy_of(campaign, tmp_path / "results")
    journal = sorted((folder / "runs").glob("*.json"))[0]
    entry = json.loads(journal.read_text())
    truth = entry["rms_pos_error"]
    assert truth > 0
    entry["rms_pos_error"] = 0.0
    journal.write_text(json.dumps(entry))
    exp = load_experiment(small_campaign_file(tmp_path, "small"))
    capsys.readouterr()
    result = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "results", workers=1, progress=False))
    assert result.ran == 0
    said = capsys.readouterr().err
    assert "do not match their series, measured again" in said and journal.stem in said and "rms_pos_error" in said
    row = [r for r in pq.read_table(folder / "runs.parquet").to_pylist() if r["run_id"] == journal.stem][0]
    assert row["rms_pos_error"] == truth and not math.isnan(truth)
    assert json.loads(journal.read_text())["rms_pos_error"] == truth
    capsys.readouterr()
    run_campaign(exp, CampaignOptions(out_dir=tmp_path / "results", workers=1, progress=False))
    assert "measured again" not in capsys.readouterr().err  # sealed again: nothing to say the second time


@pytest.mark.slow
def test_a_byte_changed_in_a_series_data_is_never_served_and_a_verified_resume_runs_it_again(campaign, tmp_path,
                                                                                            capsys):
    folder = copy_of(campaign, tmp_path / "results")
    path = series_files(folder)[0]
    data = bytearray(path.read_bytes())
    data[len(data) // 8] ^= 0xFF  # in a data page: the footer stays whole, and pyarrow reads it without a word
    path.write_bytes(bytes(data))
    pq.read_table(path)
    result = invoke("export", folder, "--out", tmp_path / "x")
    assert result.exit_code == 1 and "a byte of its data changed" in result.output, result.output
    exp = load_experiment(small_campaign_file(tmp_path, "small"))
    options = dict(out_dir=tmp_path / "results", workers=1, progress=False)
    assert run_campaign(exp, CampaignOptions(**options)).ran == 0  # the footer alone: not seen
    capsys.readouterr()
    assert run_campaign(exp, CampaignOptions(**options, verify=True)).ran == 1
    assert "lost or damaged their series and run again: " + path.stem in capsys.readouterr().err
    assert ResultsFolder.open(folder).series(path.stem).num_rows > 0


def test_a_runs_table_whose_text_is_not_utf8_is_refused_naming_it(campaign, tmp_path):
    """Parquet reads a flipped byte in a string column without a word; the value then failed as a
    UnicodeDecodeError in whichever command took it (export, found by the damaged-folders test)."""
    import pyarrow as pa

    folder = copy_of(campaign, tmp_path)
    table = pq.read_table(folder / "runs.parquet")
    text = "not utf-8".encode()
    bad = pa.Array.from_buffers(pa.string(), table.num_rows, [None, pa.py_buffer(
        b"".join(i.to_bytes(4, "little") for i in [0] + [len(text)] * table.num_rows)),
        pa.py_buffer(b"\x93" + text[1:])])
    pq.write_table(table.set_column(table.column_names.index("message"), "message", bad), folder / "runs.parquet")
    with pytest.raises(ResultsError, match=r"runs\.parquet.*Invalid UTF8"):
        ResultsFolder(folder).runs()
