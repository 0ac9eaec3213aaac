"""Campaigns end to end: real worker processes, a real Dask LocalCluster, real
Parquet read back with pandas and pyarrow."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.dataset as ds
import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.run_task import RunTask, execute_run
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.fmubuild.build import build_fmu
from windquad_cosim.master.fmi.component import InstancePool
from windquad_cosim.paths import project_root

REPO_ROOT = project_root()
EXPERIMENTS = REPO_ROOT / "experiments"
TIMING = ["wall_time_s", "setup_s", "init_s", "step_s", "write_s", "reused"]  # differ between executors


@pytest.fixture(scope="module", autouse=True)
def project_fmus():
    from windquad_cosim.fmubuild.build import build_all
    from windquad_cosim.paths import fmu_build_dir, models_dir

    build_all(sorted(p for p in models_dir().iterdir() if (p / "model.toml").exists()), fmu_build_dir())


def experiment(tmp_path: Path, body: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'extends = "{EXPERIMENTS / "straight_line.toml"}"\n' + body)
    return path


SMALL = """
[campaign]
name = "small"
[master]
stop_time = 2.0
[design]
method = "grid"
[design.values]
"controller.K_s_x" = [0.0, 2.0]
"controller.sliding" = [false, true]
[design.links]
"controller.K_s_y" = "controller.K_s_x"
"""


def read_runs(directory: Path) -> pd.DataFrame:
    return pd.read_parquet(directory / "runs.parquet").sort_values("index").reset_index(drop=True)


@pytest.mark.slow
def test_dry_run_lists_runs_without_running(tmp_path):
    path = experiment(tmp_path, SMALL)
    out = subprocess.run([sys.executable, "-m", "windquad_cosim", "run-campaign", str(path), "--dry-run",
                          "--out-dir", str(tmp_path / "res")], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "small: 4 runs" in out.stdout and "controller.K_s_x" in out.stdout
    assert not (tmp_path / "res").exists()


@pytest.mark.slow
def test_local_campaign_outputs_and_resume(tmp_path):
    exp = load_experiment(experiment(tmp_path, SMALL))
    assert len({r.run_id for r in exp.runs}) == 4
    result = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", workers=2, progress=False))
    runs = read_runs(result.directory)
    assert list(runs.status) == ["completed"] * 4
    assert {"controller.K_s_x", "controller.sliding", "controller.K_s_y", "rms_pos_error",
            "controller.fmu_sha256"} <= set(runs.columns)
    assert (runs["controller.K_s_y"] == runs["controller.K_s_x"]).all()
    # the sliding term changes tracking only where K_s > 0
    by = runs.set_index(["controller.K_s_x", "controller.sliding"]).rms_pos_error
    assert by[(0.0, False)] == by[(0.0, True)] and by[(2.0, True)] != by[(2.0, False)]
    # the timeseries dataset: one table with a run_id column, filters work
    series = pd.read_parquet(result.directory / "timeseries")
    assert set(series.run_id.astype(str)) == set(runs.run_id) and "plant.x" in series.columns
    one = runs.run_id[0]
    filtered = ds.dataset(result.directory / "timeseries", format="parquet").to_table(
        filter=ds.field("run_id") == one)
    assert filtered.num_rows == 41 and set(filtered.column("run_id").to_pylist()) == {one}
    manifest = json.loads((result.directory / "manifest.json").read_text())
    assert manifest["counts"] == {"completed": 4} and manifest["swept"][:2] == ["controller.K_s_x",
                                                                                 "controller.sliding"]
    assert set(manifest["fmus"]) == {"plant", "wind", "reference", "controller"}
    # the same command again runs nothing
    again = run_campaign(load_experiment(experiment(tmp_path, SMALL)),
                         CampaignOptions(out_dir=tmp_path / "res", workers=2, progress=False))
    assert (again.ran, again.skipped) == (0, 4)
    fresh = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False, fresh=True))
    assert fresh.ran == 4
    pd.testing.assert_frame_equal(read_runs(fresh.directory).drop(columns=TIMING), runs.drop(columns=TIMING))


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_runs(tmp_path):
    exp = load_experiment(experiment(tmp_path, SMALL))
    local = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "local", workers=2, progress=False))
    dask = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "dask", workers=2, executor="dask",
                                             progress=False))
    a, b = read_runs(local.directory), read_runs(dask.directory)
    assert list(b.status) == ["completed"] * 4
    pd.testing.assert_frame_equal(a.drop(columns=TIMING), b.drop(columns=TIMING))
    sa = pd.read_parquet(local.directory / "timeseries").sort_values(["run_id", "time"]).reset_index(drop=True)
    sb = pd.read_parquet(dask.directory / "timeseries").sort_values(["run_id", "time"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(sa, sb)


def test_reused_instances_give_the_same_run_as_fresh_ones(tmp_path):
    exp = load_experiment(experiment(tmp_path, SMALL))
    a, b = exp.runs[0], exp.runs[3]

    def task(run, tag):
        return RunTask(run_id=run.run_id, index=run.index, data=run.data, source="test",
                       timeseries=str(tmp_path / tag / f"{run.run_id}.parquet"))

    pool = InstancePool()
    first = execute_run(task(a, "1"), pool)
    execute_run(task(b, "2"), pool)
    third = execute_run(task(a, "3"), pool)   # the same instances, reset twice
    fresh = execute_run(task(a, "4"), None)
    pool.close()
    for key in ("rms_pos_error", "max_heading_rate", "final_wind_estimate_error"):
        assert first[key] == third[key] == fresh[key]
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "1" / f"{a.run_id}.parquet"),
                                  pd.read_parquet(tmp_path / "3" / f"{a.run_id}.parquet"))


@pytest.fixture(scope="module")
def faulty_fmu() -> Path:
    return build_fmu(REPO_ROOT / "tests" / "fmus" / "faulty", "2.0", REPO_ROOT / "build" / "test-fmus").resolve()


@pytest.mark.slow
def test_segfault_and_hang_are_isolated(tmp_path, faulty_fmu):
    path = tmp_path / "faulty.toml"
    path.write_text(f"""
connections = []
[campaign]
name = "faulty"
[components.f]
fmu = "{faulty_fmu}"
[master]
step = 0.01
stop_time = 0.2
[record]
interval = 0.01
variables = ["f.y"]
[design]
method = "zip"
[design.values]
"f.mode" = [0, 1, 0, 2, 0]
"f.fault_time" = [0.05, 0.05, 0.06, 0.05, 0.07]
""")
    exp = load_experiment(path)
    result = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", workers=1, run_timeout=3.0,
                                               progress=False))
    runs = read_runs(result.directory)
    assert list(runs.status) == ["completed", "crashed", "completed", "timeout", "completed"]
    assert "SIGSEGV" in runs.message[1]
    assert "run timeout of 3 s" in runs.message[3]
    series = pd.read_parquet(result.directory / "timeseries")
    assert set(series.run_id.astype(str)) == set(runs.run_id[runs.status == "completed"])


@pytest.mark.slow
def test_killed_campaign_loses_nothing_and_resumes(tmp_path):
    body = """
[campaign]
name = "killed"
[master]
stop_time = 20.0
[design]
method = "lhs"
samples = 24
seed = 3
[design.ranges]
"wind.w0_x" = [0.0, 4.0]
"""
    path = experiment(tmp_path, body)
    out = tmp_path / "res"
    cmd = [sys.executable, "-m", "windquad_cosim", "run-campaign", str(path), "--workers", "1",
           "--out-dir", str(out), "--no-report"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    journal = out / "killed" / "runs"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(journal.glob("*.json"))) < 3:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = len(list(journal.glob("*.json")))
    assert 3 <= before < 24, "the campaign must be killed mid-way"
    # every file left behind is readable
    pd.read_parquet(out / "killed" / "runs.parquet")
    pd.read_parquet(out / "killed" / "timeseries")
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert f"{24 - before} ran now" in again.stdout or f"{24 - before + 1} ran now" in again.stdout
    runs = pd.read_parquet(out / "killed" / "runs.parquet")
    assert len(runs) == 24 and runs.run_id.is_unique and (runs.status == "completed").all()
    series = pd.read_parquet(out / "killed" / "timeseries")
    counts = series.groupby(series.run_id.astype(str)).size()
    assert set(counts.index) == set(runs.run_id) and counts.nunique() == 1


@pytest.mark.parametrize("body,expected", [
    ('[design]\nmethod = "grid"\n[design.values]\n"controller.K_sx" = [1.0]\n',
     "has no variable 'K_sx' (did you mean 'K_s_x'?)"),
    ('[design]\nmethod = "grid"\n[design.values]\n"controller.sliding" = [1.5]\n',
     "controller.sliding = 1.5: expected true or false (Boolean)"),
    ('[design]\nmethod = "grid"\n', "the design is empty"),
    ('[design]\nmethod = "grid"\n[design.values]\n"controller.K_s_x" = []\n', "must be a non-empty list"),
    ('[components.controller]\nfmu = "no/such/controller.fmu"\n', "controller.fmu does not exist"),
    ('[design]\nmethod = "lhs"\nsamples = 4\n[design.ranges]\n"wind.a_x" = [2.0, 1.0]\n',
     "low 2.0 is greater than high 1.0"),
    ('[design]\nmethod = "grid"\n[design.values]\n"wind.a_x" = [-1.0]\n', "wind.a_x = -1.0 is below its minimum"),
    ('[design]\nmethod = "grid"\n[design.values]\n"contrller.K_s_x" = [1.0]\n',
     "no component 'contrller' (did you mean 'controller'?)"),
    ('[metrics]\ntransiet = 3.0\n', "unknown key 'metrics.transiet' (did you mean 'transient'?)"),
])
def test_bad_experiment_is_rejected_before_any_run(tmp_path, body, expected):
    path = experiment(tmp_path, body)
    with pytest.raises(SystemDescriptionError) as info:
        load_experiment(path)
    assert expected in str(info.value)
    assert str(path) in str(info.value)


def test_run_ids_are_content_hashes(tmp_path):
    a = load_experiment(experiment(tmp_path, SMALL))
    b = load_experiment(experiment(tmp_path, SMALL, "copy.toml"))
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs]
    c = load_experiment(experiment(tmp_path, SMALL), {"plant.y0": 2.0})
    assert not {r.run_id for r in a.runs} & {r.run_id for r in c.runs}
    d = load_experiment(experiment(tmp_path, SMALL), {"master.step": 0.005})
    assert not {r.run_id for r in a.runs} & {r.run_id for r in d.runs}


def test_samplers_and_replicates(tmp_path):
    body = """
[campaign]
name = "sampled"
[design]
method = "sobol"
samples = 8
seed = 5
replicates = 2
seed_parameter = "wind.seed"
[design.ranges]
"wind.a_x" = [0.0, 2.0]
"controller.K_p_x" = [0.5, 1.5]
"""
    exp = load_experiment(experiment(tmp_path, body))
    assert len(exp.runs) == 16
    xs = [r.values["wind.a_x"] for r in exp.runs]
    assert all(0.0 <= x <= 2.0 for x in xs) and len(set(xs)) == 8
    assert {r.values["wind.seed"] for r in exp.runs} == {5001, 5002}
    lhs = load_experiment(experiment(tmp_path, body.replace("sobol", "lhs")))
    # Latin hypercube: each of the 8 strata of each range holds exactly one point
    strata = sorted(int(r.values["wind.a_x"] / 2.0 * 8) for r in lhs.runs if r.replicate == 0)
    assert strata == list(range(8))


def test_set_on_a_swept_key_is_refused(tmp_path):
    with pytest.raises(SystemDescriptionError) as info:
        load_experiment(experiment(tmp_path, SMALL), {"controller.K_s_x": 1.0, "controller.K_s_y": 1.0})
    text = str(info.value)
    assert "--set controller.K_s_x: the design varies controller.K_s_x" in text
    assert "--set controller.K_s_y: the design varies controller.K_s_y" in text  # a linked key


@pytest.mark.slow
def test_metrics_settings_are_honoured_and_refreshed_on_resume(tmp_path):
    body = SMALL.replace('[design]', '[metrics]\nt_change = 1.0\nsettle_tol = 5.0\n\n[design]')
    exp = load_experiment(experiment(tmp_path, body))
    out = tmp_path / "res"
    first = read_runs(run_campaign(exp, CampaignOptions(out_dir=out, workers=1, progress=False)).directory)
    # measured from t_change = 1 s as [metrics] says (the wind FMU's 20 s lies past this 2 s run)
    assert (first.settling_time == 0.0).all()
    assert first.rms_pos_error_ss.isna().all()  # the default 5 s transient covers the whole run
    changed = load_experiment(experiment(tmp_path, body.replace("t_change = 1.0", "t_change = 1.0\ntransient = 1.0")))
    again = run_campaign(changed, CampaignOptions(out_dir=out, workers=1, progress=False))
    assert again.ran == 0  # the stored series are measured again, not simulated again
    refreshed = read_runs(again.directory)
    assert refreshed.rms_pos_error_ss.notna().all()
    assert (refreshed.rms_pos_error == first.rms_pos_error).all()


@pytest.mark.slow
def test_runs_of_another_version_are_kept_aside_not_deleted(tmp_path):
    out = tmp_path / "res"
    run_campaign(load_experiment(experiment(tmp_path, SMALL)), CampaignOptions(out_dir=out, workers=1, progress=False))
    smaller = SMALL.replace('"controller.K_s_x" = [0.0, 2.0]', '"controller.K_s_x" = [2.0]')
    result = run_campaign(load_experiment(experiment(tmp_path, smaller)),
                          CampaignOptions(out_dir=out, workers=1, progress=False))
    assert (result.ran, result.skipped) == (0, 2)
    assert len(pd.read_parquet(result.directory / "timeseries").run_id.unique()) == 2
    aside = list((result.directory / "stale").rglob("*.parquet"))
    assert len(aside) == 2 and len(list((result.directory / "stale").rglob("*.json"))) == 2


@pytest.mark.parametrize("body,expected", [
    ('[design]\nmethod = "grid"\n[design.values]\n"controller.K_s_x" = [1.0, 2.0]\n"controller.K_s_y" = [0.0, 5.0]\n'
     '[design.links]\n"controller.K_s_y" = "controller.K_s_x"\n', "controller.K_s_y is set more than once"),
    ('[design]\nmethod = "grid"\nseed = "abc"\n[design.values]\n"controller.K_s_x" = [1.0]\n',
     "design.seed must be an integer, got 'abc'"),
    ('[design]\nmethod = "grid"\nvalues = [1, 2]\n', "design.values must be a table"),
    ('[metrics]\ntransient = "x"\n', "metrics.transient must be a number, got 'x'"),
])
def test_malformed_designs_are_refused_clearly(tmp_path, body, expected):
    with pytest.raises(SystemDescriptionError) as info:
        load_experiment(experiment(tmp_path, body))
    assert expected in str(info.value)


@pytest.mark.slow
def test_a_campaign_swapping_fmus_keeps_one_schema(tmp_path):
    """The nominal controller has no wind estimate: its runs still carry the
    optional columns (NaN), so reading the dataset loses nothing, whichever file comes first."""
    body = ('[campaign]\nname = "swap"\n[master]\nstop_time = 2.0\n[design]\nmethod = "grid"\n[design.values]\n'
            '"controller.fmu" = ["@fmus/controller_nominal", "@fmus/controller"]\n')
    from windquad_cosim.fmubuild.build import build_fmu
    from windquad_cosim.paths import fmu_build_dir, models_dir
    build_fmu(models_dir() / "controller_nominal", "2.0", fmu_build_dir())
    result = run_campaign(load_experiment(experiment(tmp_path, body)),
                          CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    series = pd.read_parquet(result.directory / "timeseries")
    runs = read_runs(result.directory)
    paper = runs.run_id[runs["controller.fmu"].str.endswith("/controller.fmu")].iloc[0]
    nominal = runs.run_id[runs["controller.fmu"].str.endswith("controller_nominal.fmu")].iloc[0]
    by_run = series.groupby(series.run_id.astype(str))
    assert by_run.get_group(paper)["controller.w_hat_x"].notna().all()
    assert by_run.get_group(nominal)["controller.w_hat_x"].isna().all()


@pytest.mark.slow
def test_a_resume_reruns_a_series_whose_footer_is_damaged_or_is_another_runs(tmp_path):
    """A finished run counts as done only when its own series can be read: a byte flipped in the
    footer (the magic and the footer length intact) and another run's valid file in its place are
    both run again, and the runs table holds what each run's series says."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    exp = load_experiment(experiment(tmp_path, SMALL))
    first = run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    series = sorted((first.directory / "timeseries").glob("*.parquet"))
    flipped, swapped, donor = series[0], series[1], series[2]
    data = bytearray(flipped.read_bytes())
    footer = int.from_bytes(data[-8:-4], "little")
    data[len(data) - 8 - footer // 2] ^= 0xFF  # inside the footer's thrift
    flipped.write_bytes(bytes(data))
    try:
        pq.read_table(flipped)
        readable = True
    except (OSError, pa.ArrowException):
        readable = False
    swapped.write_bytes(donor.read_bytes())
    again = run_campaign(load_experiment(experiment(tmp_path, SMALL)),
                         CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    assert readable is False and again.ran == 2, again
    for path in (flipped, swapped):
        table = pq.read_table(path)
        assert set(table.column("run_id").to_pylist()) == {path.stem}


@pytest.mark.slow
def test_a_series_that_cannot_be_read_when_measured_again_runs_again(tmp_path, capfd):
    """[metrics] changed, so the stored series are measured again: one whose data pages are damaged
    (its footer whole) cannot be read, and its run runs again (said), not the resume ended by a bare
    'Corrupt snappy compressed data'."""
    import pyarrow.parquet as pq

    body = SMALL.replace('[design]', '[metrics]\nt_change = 1.0\n\n[design]')
    out = tmp_path / "res"
    first = run_campaign(load_experiment(experiment(tmp_path, body)),
                         CampaignOptions(out_dir=out, workers=1, progress=False))
    damaged = sorted((first.directory / "timeseries").glob("*.parquet"))[0]
    data = bytearray(damaged.read_bytes())
    for i in range(100, 400):
        data[i] ^= 0x5A
    damaged.write_bytes(bytes(data))
    capfd.readouterr()
    changed = load_experiment(experiment(tmp_path, body.replace("t_change = 1.0", "t_change = 1.0\ntransient = 1.0")))
    again = run_campaign(changed, CampaignOptions(out_dir=out, workers=1, progress=False))
    assert (again.ran, again.skipped) == (1, 3) and again.counts == {"completed": 4}
    assert damaged.stem in capfd.readouterr().err
    assert set(pq.read_table(damaged).column("run_id").to_pylist()) == {damaged.stem}
    assert read_runs(again.directory).rms_pos_error_ss.notna().all()
