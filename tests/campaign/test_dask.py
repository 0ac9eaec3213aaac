"""A real Dask cluster: `dask scheduler` and `dask worker` as separate processes
on 127.0.0.1, a campaign through --scheduler, compared with the local executor;
then a worker process killed mid-campaign: its runs are rescheduled or recorded,
never lost."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from windquad_cosim.campaign.executors import batch_size
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.paths import project_root

pytest.importorskip("distributed")

EXPERIMENTS = project_root() / "experiments"
BIN = Path(sys.executable).parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(args: list[str], log: Path) -> subprocess.Popen:
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    return subprocess.Popen([str(BIN / "dask"), *args], stdout=log.open("w"), stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


@pytest.fixture
def cluster(tmp_path):
    """(address, worker processes): a scheduler and two single-threaded workers without nannies."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [start(["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                   tmp_path / "scheduler.log")]
    workers = [start(["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                      "--local-directory", str(tmp_path / f"w{i}")], tmp_path / f"worker{i}.log") for i in range(2)]
    procs += workers
    from distributed import Client

    deadline = time.monotonic() + 60
    with Client(address, timeout=30) as client:
        while len(client.scheduler_info()["workers"]) < 2:
            assert time.monotonic() < deadline, (tmp_path / "worker0.log").read_text()
            time.sleep(0.2)
    yield address, workers
    for proc in reversed(procs):
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)


def experiment(tmp_path: Path, samples: int, stop_time: float) -> Path:
    path = tmp_path / "exp.toml"
    path.write_text(f'extends = "{EXPERIMENTS / "straight_line.toml"}"\n[campaign]\nname = "onc"\n'
                    f'[master]\nstop_time = {stop_time}\n[design]\nmethod = "lhs"\nsamples = {samples}\nseed = 2\n'
                    '[design.ranges]\n"wind.w0_x" = [-2.0, 2.0]\n')
    return path


def runs(directory: Path) -> pd.DataFrame:
    return pd.read_parquet(directory / "runs.parquet").sort_values("run_id").reset_index(drop=True)


def test_a_batch_keeps_the_schedulers_share_small():
    assert batch_size(10, 2) == 2 and batch_size(100_000, 200) == 32 and batch_size(1, 400) == 1


@pytest.mark.slow
def test_a_real_cluster_gives_the_local_runs_and_loses_none_to_a_killed_worker(tmp_path, cluster):
    address, workers = cluster
    exp = load_experiment(experiment(tmp_path, 6, 2.0))
    local = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "local", workers=2, progress=False))
    remote = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "remote", workers=2, executor="dask",
                                               scheduler=address, progress=False))
    a, b = runs(local.directory), runs(remote.directory)
    assert list(a.run_id) == list(b.run_id) == sorted(r.run_id for r in exp.runs)
    assert (b.status == "completed").all()
    metrics = [c for c in a.columns if c.startswith(("rms_", "max_", "final_"))]
    assert metrics and a[metrics].equals(b[metrics])

    # kill one worker process once the first runs are in: its batch runs again on the other
    exp = load_experiment(experiment(tmp_path, 24, 10.0))
    seen = []

    def on_result(result):
        seen.append(result["run_id"])
        if len(seen) == 2:
            os.killpg(workers[0].pid, signal.SIGKILL)

    result = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "killed", workers=2, executor="dask",
                                               scheduler=address, progress=False), on_result=on_result)
    assert workers[0].wait(10) is not None
    table = runs(result.directory)
    assert sorted(table.run_id) == sorted(r.run_id for r in exp.runs)  # every run recorded
    assert set(table.status) <= {"completed", "crashed"}
    assert (table.status == "completed").sum() >= 1
    journal = {p.stem for p in (result.directory / "runs").glob("*.json")}
    assert journal == {r.run_id for r in exp.runs}


@pytest.mark.slow
def test_a_local_cluster_beside_another_on_the_default_port_says_nothing_of_ports(tmp_path, built_fmus):
    """Dask's scheduler serves HTTP on 8787 by default and warns when it is taken (another
    campaign's cluster, the user's own dashboard): the campaign's cluster takes a free port."""
    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    except OSError:
        pass  # taken already: the case itself
    try:
        proc = subprocess.run([str(BIN / "windquad"), "run-campaign", str(experiment(tmp_path, 2, 0.5)),
                               "--executor", "dask", "--workers", "1", "--out-dir", str(tmp_path / "out")],
                              capture_output=True, text=True, timeout=240)
    finally:
        holder.close()
    assert proc.returncode == 0, proc.stderr
    assert "already in use" not in proc.stderr and "Warning" not in proc.stderr, proc.stderr
    assert len(runs(tmp_path / "out" / "onc")) == 2
