"""Atomic writes (campaign/results_io.py) from several processes into one folder, as a campaign's
workers and its main process write series and the journal side by side."""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path

from windquad_cosim.campaign.results_io import tidy_tmp, write_json_atomic


def _writer(folder: str, who: int, count: int) -> None:
    for i in range(count):
        write_json_atomic({"who": who, "i": i}, Path(folder) / f"{who}-{i}.json")


def test_writers_in_one_folder_at_once_all_succeed(tmp_path):
    """A write that removed the shared .tmp folder when it was done pulled it from under another
    process between its mkdir and its temporary file: a campaign run ended as an error
    (FileExistsError, 1 in 8 campaigns of 320 runs)."""
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(str(tmp_path), who, 1000)) for who in range(3)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0, 0]
    assert len(list(tmp_path.glob("*.json"))) == 3 * 1000


def test_a_command_writing_outside_a_campaign_leaves_no_tmp_folder_but_one_that_was_there(tmp_path):
    mine, theirs = tmp_path / "mine", tmp_path / "theirs"
    (theirs / ".tmp").mkdir(parents=True)  # another command's, maybe in use
    with tidy_tmp(mine / "a.json", theirs / "b.json"):
        write_json_atomic({}, mine / "a.json")
        write_json_atomic({}, theirs / "b.json")
    assert sorted(p.name for p in mine.iterdir()) == ["a.json"]
    assert (theirs / ".tmp").is_dir()
