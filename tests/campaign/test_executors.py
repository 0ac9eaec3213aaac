"""The executors behind one interface (campaign/executors.py): what `results` gives back for
the tasks it is handed, what closing it does to the runs in flight, and which executor the
options choose. Real FMUs in real supervised worker processes."""

from __future__ import annotations

import multiprocessing as mp
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from windquad_cosim.campaign import thread_supervisors
from windquad_cosim.campaign.executors import LocalExecutor, open_executor
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, task_of
from windquad_cosim.errors import CampaignError
from windquad_cosim.paths import project_root

LINE = project_root() / "experiments" / "straight_line.toml"


def _tasks(tmp_path: Path, stop_times: list[float]):
    path = tmp_path / "exp.toml"
    path.write_text(f'extends = "{LINE}"\n[campaign]\nname = "ex"\n[master]\nstop_time = 2.0\n'
                    '[design]\nmethod = "zip"\n[design.values]\n'
                    f'"master.stop_time" = {stop_times}\n"wind.w0_x" = {[float(i) for i in range(len(stop_times))]}\n')
    exp = load_experiment(path)
    (tmp_path / "timeseries").mkdir()
    return [task_of(r, exp, tmp_path) for r in exp.runs]


@pytest.mark.slow
def test_the_local_executor_gives_one_record_per_task_and_leaves_no_worker_behind(tmp_path, built_fmus):
    tasks = _tasks(tmp_path, [1.0, 1.5, 2.0])
    before = len(thread_supervisors._all)
    records = list(LocalExecutor(workers=2).results(tasks))
    assert sorted(r.run_id for r in records) == sorted(t.run_id for t in tasks)
    assert [r.status for r in records] == ["completed"] * 3, [r.message for r in records]
    ends = {r.run_id: pq.read_table(t.timeseries)["time"][-1].as_py()
            for r in records for t in tasks if t.run_id == r.run_id}
    assert sorted(ends.values()) == pytest.approx([1.0, 1.5, 2.0])  # each task ran its own system
    assert len(thread_supervisors._all) == before and not mp.active_children()


@pytest.mark.slow
def test_closing_the_results_stops_the_runs_in_flight(tmp_path, built_fmus):
    tasks = _tasks(tmp_path, [0.5, 8000.0])  # the second would take minutes
    results = LocalExecutor(workers=2).results(tasks)
    first = next(results)
    assert first.run_id == tasks[0].run_id and first.status == "completed"
    t0 = time.monotonic()
    results.close()
    assert time.monotonic() - t0 < 10
    assert not mp.active_children()  # the long run's worker was killed, not waited for
    assert not Path(tasks[1].timeseries).exists()


@pytest.mark.slow
def test_the_options_choose_the_executor_and_an_unreachable_scheduler_fails_at_once():
    local = open_executor(CampaignOptions(workers=3, run_timeout=7.0, run_memory=1 << 30))
    assert isinstance(local, LocalExecutor)
    assert (local.workers, local.run_timeout, local.run_memory) == (3, 7.0, 1 << 30)
    pytest.importorskip("distributed")
    t0 = time.monotonic()
    with pytest.raises(CampaignError, match="--scheduler tcp://127.0.0.1:9: no Dask scheduler answered"):
        open_executor(CampaignOptions(executor="dask", scheduler="tcp://127.0.0.1:9"))
    assert time.monotonic() - t0 < 20
