"""A hostile review of metrics-only campaigns' line journal (runs/journal-*.jsonl): a line of
bytes that are no UTF-8, a line whose run_id or status is no text, a line whose metric is no
number, and a line of another campaign are not finished runs; the run they name runs again
(they were a UnicodeDecodeError, a TypeError, or a ValueError when runs.parquet was written)."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.campaign.test_metrics_only import experiment as metrics_only_experiment
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign

RUNS = 6


def experiment(tmp_path: Path, fmu: Path) -> Path:
    return metrics_only_experiment(tmp_path, fmu, RUNS)


def campaign(tmp_path: Path, fmu: Path):
    options = CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False)
    return run_campaign(load_experiment(experiment(tmp_path, fmu)), options)


def lines(directory: Path) -> tuple[Path, list[dict]]:
    (journal,) = sorted((directory / "runs").glob("journal-*.jsonl"))
    return journal, [json.loads(line) for line in journal.read_text().splitlines()]


def rewrite(journal: Path, entries: list, raw_first: bytes | None = None) -> None:
    body = b"".join(json.dumps(e).encode() + b"\n" for e in entries)
    journal.write_bytes((raw_first or b"") + body)


@pytest.mark.parametrize("damage", ["not utf-8", "run_id a number", "status missing", "metric text",
                                    "metric a table"])
@pytest.mark.slow
def test_a_damaged_journal_line_is_no_finished_run_and_that_run_runs_again(tmp_path, ishigami_fmu, damage):
    first = campaign(tmp_path, ishigami_fmu)
    journal, entries = lines(first.directory)
    victim = dict(entries[0])
    raw = None
    if damage == "not utf-8":
        raw = b'{"run_id": "' + victim["run_id"].encode() + b'", "status": "completed", "x": "\xff\xfe"}\n'
        rest = entries[1:]
    else:
        if damage == "run_id a number":
            victim["run_id"] = 5
        elif damage == "status missing":
            victim.pop("status")
        elif damage == "metric text":
            victim["final(f.y)"] = "fast"
        else:
            victim["rms_pos_error"] = {"a": 1}
        rest = [victim, *entries[1:]]
    rewrite(journal, rest, raw)
    again = campaign(tmp_path, ishigami_fmu)
    assert again.ran == 1 and again.counts == {"completed": RUNS}
    rows = {r["run_id"]: r for r in pq.read_table(again.directory / "runs.parquet").to_pylist()}
    assert isinstance(rows[entries[0]["run_id"]]["final(f.y)"], float)
    assert rows[entries[0]["run_id"]]["final(f.y)"] == pytest.approx(entries[0]["final(f.y)"], abs=1e-12)


def test_a_line_of_another_campaign_is_left_out_of_this_ones_table(tmp_path, ishigami_fmu):
    first = campaign(tmp_path, ishigami_fmu)
    journal, entries = lines(first.directory)
    foreign = {**entries[0], "run_id": "0123456789abcdef", "final(f.y)": 99.0}
    rewrite(journal, [*entries, foreign])
    again = campaign(tmp_path, ishigami_fmu)
    assert again.ran == 0
    ids = pq.read_table(again.directory / "runs.parquet", columns=["run_id"]).column("run_id").to_pylist()
    assert len(ids) == RUNS and "0123456789abcdef" not in ids
