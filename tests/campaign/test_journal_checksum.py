"""Each line of a metrics-only journal carries its checksum (campaign/journal_lines.py): a line
changed on disk is found on resume and its run runs again (the Ishigami test FMU, real runs)."""

from __future__ import annotations

import json
import re

import pyarrow.parquet as pq
import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.journal_lines import CHECKSUM, read_lines
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign

from .test_metrics_only import experiment, ishigami

RUNS = 6


def _campaign(tmp_path, fmu):
    return run_campaign(load_experiment(experiment(tmp_path, fmu, RUNS)),
                        CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))


def _journal(directory):
    (path,) = (directory / "runs").glob("journal-*.jsonl")
    return path


def test_a_journal_line_changed_on_disk_fails_its_checksum_and_its_run_runs_again(tmp_path, ishigami_fmu, capsys):
    directory = _campaign(tmp_path, ishigami_fmu).directory
    path = _journal(directory)
    lines = path.read_text().splitlines(keepends=True)
    assert all(json.loads(line)[CHECKSUM] for line in lines)
    # one digit of one run's metric changed: still a JSON object with a run id and a status
    victim = json.loads(lines[2])["run_id"]
    changed = re.sub(r'("final\(f\.y\)":-?\d+\.\d)(\d)', lambda m: m[1] + str((int(m[2]) + 1) % 10), lines[2], count=1)
    assert changed != lines[2] and json.loads(changed)["run_id"] == victim
    lines[2] = changed
    path.write_text("".join(lines))
    capsys.readouterr()
    again = _campaign(tmp_path, ishigami_fmu)
    assert again.ran == 1 and again.counts == {"completed": RUNS}
    said = capsys.readouterr().err
    assert "1 journal lines are damaged" in said and f"{path.name}:3" in said
    row = next(r for r in pq.read_table(directory / "runs.parquet").to_pylist() if r["run_id"] == victim)
    assert row["final(f.y)"] == pytest.approx(ishigami(row["f.x1"], row["f.x2"]), abs=1e-12)  # measured anew
    # the damaged line stays (append-only) but its run's new line wins: nothing more runs, nothing is said
    assert _campaign(tmp_path, ishigami_fmu).ran == 0
    assert "damaged" not in capsys.readouterr().err


def test_a_line_without_its_checksum_among_checksummed_lines_runs_again(tmp_path, ishigami_fmu):
    directory = _campaign(tmp_path, ishigami_fmu).directory
    path = _journal(directory)
    lines = path.read_text().splitlines(keepends=True)
    entry = json.loads(lines[0])
    entry.pop(CHECKSUM)
    lines[0] = json.dumps(entry, sort_keys=True, separators=(",", ":")) + "\n"
    path.write_text("".join(lines))
    assert _campaign(tmp_path, ishigami_fmu).ran == 1


def test_a_journal_written_before_the_checksums_is_read_as_it_is(tmp_path, ishigami_fmu):
    directory = _campaign(tmp_path, ishigami_fmu).directory
    path = _journal(directory)
    entries = [json.loads(line) for line in path.read_text().splitlines()]
    path.write_text("".join(json.dumps({k: v for k, v in e.items() if k != CHECKSUM}, sort_keys=True,
                                       separators=(",", ":")) + "\n" for e in entries))
    assert len(list(read_lines(directory / "runs"))) == RUNS
    assert _campaign(tmp_path, ishigami_fmu).ran == 0
