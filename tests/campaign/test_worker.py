"""What a campaign worker does per run to be fast, and that none of it changes a
result (issue #14): metrics straight from the Arrow recording, the interface check
made once per structure (with the FMUs it checked held to their sha256), instances
reused across runs of different array sizes, and worker processes that cannot
start stopping the campaign with the reason instead of failing every run."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.support.anytype_fmu import build_anytype
from tests.support.builds import write_system
from windquad_cosim.campaign import executors, run_task, thread_supervisors
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.metrics import METRIC_NAMES, compute_metrics
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign, task_of
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.fmi.component import InstancePool
from windquad_cosim.master.system.description import load_system, parse_system
from windquad_cosim.paths import fmu_build_dir, project_root

ROOT = project_root()
LINE = ROOT / "experiments" / "straight_line.toml"


def _experiment(tmp_path: Path, extra: str = "", name: str = "w") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'extends = "{LINE}"\n[campaign]\nname = "{name}"\n[master]\nstop_time = 2.0\n'
                    '[design]\nmethod = "grid"\n[design.values]\n"wind.w0_x" = [0.0, 1.0, 2.0]\n' + extra)
    return path


def _same(a: dict, b: dict) -> bool:
    return all((math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in METRIC_NAMES)


def test_metrics_from_arrow_equal_metrics_from_pandas(tmp_path):
    spec = parse_system(load_experiment(_experiment(tmp_path)).runs[1].data, "test")
    with Simulation(spec) as sim:
        sim.run()
        table = sim.table()
    assert _same(compute_metrics(table), compute_metrics(table.to_pandas()))
    # a Boolean, an integer and a column with nulls come out as pandas makes them (NaN for null)
    extra = table.append_column("autopilot.tilt_limited", pa.array([i % 3 == 0 for i in range(table.num_rows)]))
    extra = extra.append_column("autopilot.rotor_limited", pa.array([i % 2 for i in range(table.num_rows)]))
    nulls = [None if i % 5 == 0 else 1.0 for i in range(table.num_rows)]
    extra = extra.append_column("plant.z", pa.array(nulls, pa.float64()))
    a, b = compute_metrics(extra), compute_metrics(extra.to_pandas())
    assert _same(a, b) and not math.isnan(a["tilt_limited_fraction"]) and math.isnan(a["max_altitude_deviation"])


def test_metrics_from_arrow_take_a_large_integer_flag_as_pandas_does(tmp_path):
    """An FMI 3.0 Int64 flag is a float64 in the metrics, rounded as pandas rounds it: Arrow's
    safe cast refuses an integer above 2**53, which would fail a completed run's metrics."""
    spec = parse_system(load_experiment(_experiment(tmp_path)).runs[0].data, "test")
    with Simulation(spec) as sim:
        sim.run()
        table = sim.table()
    flags = [2**53 + 1 if i % 4 == 0 else 0 for i in range(table.num_rows)]
    extra = table.append_column("autopilot.rotor_limited", pa.array(flags, pa.int64()))
    extra = extra.append_column("autopilot.tilt_limited", pa.array(flags, pa.uint64()))
    a, b = compute_metrics(extra), compute_metrics(extra.to_pandas())
    assert _same(a, b) and a["rotor_limited_fraction"] == a["tilt_limited_fraction"] > 0


def test_the_interface_check_is_made_once_per_structure(tmp_path):
    exp = load_experiment(_experiment(tmp_path))
    tasks = [task_of(r, exp, tmp_path) for r in exp.runs]
    assert len({t.check_key for t in tasks}) == 1 and tasks[0].check_key
    run_task._REPORTS.clear()
    first = run_task.checked_report(parse_system(tasks[0].data, "t"), tasks[0])
    assert run_task.checked_report(parse_system(tasks[2].data, "t"), tasks[2]) is first
    # another structure (another stop time) is checked on its own
    changed = _experiment(tmp_path, name="changed")
    changed.write_text(changed.read_text().replace("stop_time = 2.0", "stop_time = 3.0"))
    third = task_of(load_experiment(changed).runs[0], load_experiment(changed), tmp_path)
    assert third.check_key != tasks[0].check_key
    assert run_task.checked_report(parse_system(third.data, "t"), third) is not first


def test_a_structural_design_key_checks_every_run_in_full(tmp_path):
    exp = load_experiment(_experiment(tmp_path, '"controller.fmu" = ["@fmus/controller", "@fmus/controller_pid"]\n'))
    keys = {task_of(r, exp, tmp_path).check_key for r in exp.runs}
    assert len(keys) == 2 and "" not in keys  # one structure per FMU, each checked by its first run


def test_an_fmu_changed_after_the_campaign_checked_it_fails_its_runs(tmp_path):
    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_build_dir() / "fmi2", fmus)
    path = _experiment(tmp_path, f'[components.controller]\nfmu = "{fmus / "controller.fmu"}"\n')
    exp = load_experiment(path)
    time.sleep(0.01)
    shutil.copy(fmus / "controller_pid.fmu", fmus / "controller.fmu")  # rebuilt under the campaign's feet
    result = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "out", workers=1, progress=False))
    runs = pq.read_table(result.directory / "runs.parquet").to_pandas()
    assert (runs.status == "invalid").all()
    assert runs.message.str.contains("component 'controller': its FMU .*controller.fmu changed after the "
                                     "campaign checked it", regex=True).all()
    assert not list((result.directory / "timeseries").glob("*.parquet"))


def test_reused_instances_resize_their_array_ports(tmp_path):
    fmu = str(build_anytype("3.0", ROOT / "build" / "test-fmus").resolve())
    pool = InstancePool()
    rows = []
    for n in (2, 4, 3):
        spec = load_system(write_system(tmp_path / f"s{n}.toml", {"m": {"fmu": fmu, "parameters": {
            "n": n, "u": [float(i + 1) for i in range(n)]}}}, (), master={"step": 0.25, "stop_time": 0.5},
            record={"variables": ["m.y"], "interval": 0.25}))
        sim = Simulation(spec, pool=pool)
        sim.initialize()
        sim.advance()
        rows.append(sim.table())
        sim.close()
    pool.close()
    assert [t.num_columns - 2 for t in rows] == [2, 4, 3]
    assert [t[f"m.y[{n - 1}]"].to_pylist()[-1] for t, n in zip(rows, (2, 4, 3))] == [20.0, 40.0, 30.0]


@pytest.mark.slow
def test_workers_that_cannot_start_stop_the_campaign_with_the_reason(tmp_path):
    path = _experiment(tmp_path)
    head = textwrap.dedent(f"""
        from pathlib import Path
        from windquad_cosim.campaign.experiment import load_experiment
        from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
        def main():
            run_campaign(load_experiment(Path({str(path)!r})),
                         CampaignOptions(out_dir=Path({str(tmp_path / 'out')!r}), workers=2, progress=False))
    """)
    script = tmp_path / "unguarded.py"  # runs its campaign at import: every spawned worker would run it too
    script.write_text(head + "main()\n")
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and time.monotonic() - t0 < 60
    assert "WorkerStartError: a worker process could not start, 2 times" in proc.stderr
    assert 'if __name__ == "__main__":' in proc.stderr
    journal = list((tmp_path / "out" / "w" / "runs").glob("*.json"))
    assert not journal  # no run is blamed for it: they run when the script is fixed
    guarded = tmp_path / "guarded.py"
    guarded.write_text(head + "if __name__ == '__main__':\n    main()\n")
    proc = subprocess.run([sys.executable, str(guarded)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    entries = [json.loads(p.read_text()) for p in (tmp_path / "out" / "w" / "runs").glob("*.json")]
    assert len(entries) == 3 and {e["status"] for e in entries} == {"completed"}


def test_a_task_without_a_check_key_is_checked_in_full(tmp_path):
    exp = load_experiment(_experiment(tmp_path))
    task = task_of(exp.runs[0], exp, tmp_path)
    bad = dict(task.data)
    bad["components"] = {**bad["components"], "controller": {**bad["components"]["controller"],
                                                              "parameters": {"no_such": 1.0}}}
    with pytest.raises(SystemDescriptionError, match="no_such"):
        run_task.checked_report(parse_system(bad, "t"), dataclasses.replace(task, check_key="", data=bad))


def test_runs_that_share_a_check_keep_their_own_values(tmp_path):
    """The reused check is the structure's; each run flies its own values (and its own spec)."""
    exp = load_experiment(_experiment(tmp_path))
    run_task._REPORTS.clear()
    pool = InstancePool()
    try:
        rows = [run_task.execute_run(task_of(r, exp, tmp_path), pool) for r in exp.runs]
    finally:
        pool.close()
    assert [r["status"] for r in rows] == ["completed"] * 3 and len(run_task._REPORTS) == 1
    first_wind = [pq.read_table(tmp_path / "timeseries" / f"{r.run_id}.parquet")["wind.wind_x"][0].as_py()
                  for r in exp.runs]
    assert first_wind == [0.0, 1.0, 2.0]


def test_an_fmu_changed_between_runs_of_one_worker_fails_the_later_runs(tmp_path):
    """A worker that reuses its check of a structure still holds the FMU to the checked sha256:
    the error estimate's half-step pass (and an adaptive run) load the FMU file again, so a file
    rebuilt after the worker's first run would be flown under the old FMU's run id."""
    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_build_dir() / "fmi2", fmus)
    path = _experiment(tmp_path, f'[components.controller]\nfmu = "{fmus / "controller.fmu"}"\n')
    path.write_text(path.read_text().replace("stop_time = 2.0", 'stop_time = 2.0\nerror_estimate = "richardson"'))
    exp = load_experiment(path)
    tasks = [task_of(r, exp, tmp_path) for r in exp.runs]
    assert len({t.check_key for t in tasks}) == 1 and tasks[0].check_key
    run_task._REPORTS.clear()
    pool = InstancePool()
    try:
        first = run_task.execute_run(tasks[0], pool)
        time.sleep(0.01)
        shutil.copy(fmus / "controller_pid.fmu", fmus / "controller.fmu")  # rebuilt between two runs
        later = [run_task.execute_run(t, pool) for t in tasks[1:]]
    finally:
        pool.close()
        run_task._REPORTS.clear()
    assert first["status"] == "completed"
    assert [r["status"] for r in later] == ["invalid", "invalid"], later
    assert all("changed after the campaign checked it" in r["message"] for r in later)


@pytest.mark.slow
def test_a_campaign_that_ends_leaves_another_campaigns_workers_running(tmp_path):
    """Two campaigns in one process (two threads of a script): the one that ends first stops its
    own worker processes only; it killed the other's, whose run in flight was recorded `crashed`
    (or whose supervision raised)."""
    import threading

    long_path = _experiment(tmp_path, name="long")
    long_path.write_text(long_path.read_text().replace("stop_time = 2.0", "stop_time = 8000.0"))
    long_exp, short_exp = load_experiment(long_path), load_experiment(_experiment(tmp_path, name="short"))
    options = CampaignOptions(out_dir=tmp_path / "out", workers=1, progress=False)
    first, outcome = threading.Event(), {}

    def run_long() -> None:
        try:
            outcome["long"] = run_campaign(long_exp, options, on_result=lambda r: first.set())
        except BaseException as exc:  # the test reports it below
            outcome["long"] = exc

    thread = threading.Thread(target=run_long)
    thread.start()
    assert first.wait(120)  # the long campaign's second run is in flight from now on
    short = run_campaign(short_exp, options)
    thread.join(300)
    assert short.counts == {"completed": 3}
    assert getattr(outcome["long"], "counts", outcome["long"]) == {"completed": 3}


@pytest.mark.slow
def test_a_batch_whose_worker_cannot_restart_keeps_its_finished_runs(tmp_path):
    """A Dask task's batch: the run that crashed its worker is recorded, the next one cannot get a
    worker (the interpreter to spawn is gone), and the batch ends there with what it has done."""
    import multiprocessing as mp

    from windquad_cosim.campaign.records import StartFailure
    from windquad_cosim.fmubuild.build import build_fmu

    faulty = build_fmu(ROOT / "tests" / "fmus" / "faulty", "2.0", ROOT / "build" / "test-fmus").resolve()
    path = tmp_path / "faulty.toml"
    path.write_text(f'connections = []\n[campaign]\nname = "faulty"\n[components.f]\nfmu = "{faulty}"\n'
                    '[master]\nstep = 0.01\nstop_time = 0.2\n[record]\ninterval = 0.01\nvariables = ["f.y"]\n'
                    '[design]\nmethod = "zip"\n[design.values]\n"f.mode" = [0, 1, 0]\n'
                    '"f.fault_time" = [0.05, 0.05, 0.06]\n')
    exp = load_experiment(path)
    (tmp_path / "timeseries").mkdir()
    tasks = [task_of(r, exp, tmp_path) for r in exp.runs]
    thread_supervisors.thread_supervisor(None).start()  # a worker, started while the interpreter is there
    executable = mp.spawn.get_executable()
    mp.set_executable("/bin/false")
    try:
        out = executors.supervised_batch(tasks, 30.0)
    finally:
        mp.set_executable(executable)
        thread_supervisors.stop_thread_supervisor()
    assert [r.get("status") for r in out[:2]] == ["completed", "crashed"] and len(out) == 3
    assert isinstance(out[2], StartFailure) and "could not start, 2 times" in out[2].message
    assert (tmp_path / "timeseries" / f"{tasks[0].run_id}.parquet").is_file()


def test_a_resume_tells_a_whole_series_file_from_a_damaged_one(tmp_path):
    """parquet_intact (12 bytes read per file) against what pyarrow itself can read."""
    from windquad_cosim.campaign.results_io import parquet_intact

    whole = tmp_path / "whole.parquet"
    pq.write_table(pa.table({"time": [0.0, 0.5], "x": [1.0, 2.0]}), whole)
    data = whole.read_bytes()
    cases = {"truncated": data[:-1], "cut in half": data[: len(data) // 2], "empty": b"",
             "overwritten": bytes(len(data)), "footer too long": data[:-8] + (len(data)).to_bytes(4, "little")
             + b"PAR1", "another format": b"ARROW1" + data[6:]}
    assert parquet_intact(whole) and not parquet_intact(tmp_path / "missing.parquet")
    for name, content in cases.items():
        path = tmp_path / f"{name}.parquet"
        path.write_bytes(content)
        assert not parquet_intact(path), name
        if name != "another format":  # pyarrow reads the footer only: a bad head it lets pass, we rerun
            with pytest.raises((OSError, pa.ArrowException)):
                pq.read_metadata(path)  # what the cheap check stands for
