"""What a campaign keeps in memory of each finished run (campaign/kept_entries.py) makes the same
runs.parquet as the whole journal entries (the Ishigami test FMU, real runs)."""

from __future__ import annotations

import pandas as pd
import pyarrow.parquet as pq

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.kept_entries import KeptFields
from windquad_cosim.campaign.runner import CampaignOptions, kept_keys, read_journal, run_campaign, write_runs_table

from .test_metrics_only import experiment


def test_the_kept_fields_of_each_run_make_the_same_runs_table_as_the_whole_journal(tmp_path, ishigami_fmu):
    path = experiment(tmp_path, ishigami_fmu, 5)
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    exp, whole = load_experiment(path), read_journal(result.directory)
    fields = KeptFields(kept_keys(exp))
    kept = {run_id: fields.keep(entry) for run_id, entry in whole.items()}
    assert all(len(kept[k]) < len(whole[k]) for k in whole)  # values, metric settings, timings left out
    from_whole = write_runs_table(exp, result.directory, whole)
    from_kept = write_runs_table(exp, result.directory, kept)
    assert from_kept.schema == from_whole.schema
    pd.testing.assert_frame_equal(from_kept.to_pandas(), from_whole.to_pandas())
    pd.testing.assert_frame_equal(pq.read_table(result.directory / "runs.parquet").to_pandas(), from_kept.to_pandas())


def test_a_kept_entry_reads_as_the_entry_it_keeps_and_shares_equal_texts():
    fields = KeptFields(("status", "notes", "overrides", "rms(f.y)"))
    notes = ["".join(["n"] * 50) for _ in range(2)]  # equal texts, two objects (as two unpickled entries)
    assert notes[0] is not notes[1]
    a = fields.keep({"run_id": "a", "status": "completed", "notes": notes[0], "overrides": {"x": 1}, "other": 3})
    b = fields.keep({"run_id": "b", "status": "completed", "notes": notes[1], "overrides": {"x": 1}})
    assert dict(a) == {"run_id": "a", "status": "completed", "notes": notes[0], "overrides": {"x": 1}}
    assert a.get("rms(f.y)", "absent") == "absent" and "other" not in a and a["status"] == "completed"
    assert a["notes"] is b["notes"] and a["overrides"] is b["overrides"]  # one object for equal ones
