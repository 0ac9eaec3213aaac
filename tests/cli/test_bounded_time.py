"""Bounded time (issue 26, item 5): rerun takes the campaign's run timeout or its own
--run-timeout, simulate has --timeout, adaptive stepping that falls to its minimum step
warns and records it per run, and SIGTERM removes a command's scratch folders. With them,
run-campaign's exit code when every run timed out (item 7)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from tests.support.cli_run import windquad
from tests.support.signals import default_sigint
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.cli.main import main
from windquad_cosim.fmubuild.build import build_fmu
from windquad_cosim.paths import project_root

# its tests share module fixtures that run campaigns: one xdist worker runs them all, so they run once
pytestmark = pytest.mark.xdist_group(__name__)

REPO = project_root()
LINE = REPO / "experiments" / "straight_line.toml"


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="windquad")


@pytest.fixture(scope="module")
def faulty_fmu() -> Path:
    return build_fmu(REPO / "tests" / "fmus" / "faulty", "2.0", REPO / "build" / "test-fmus").resolve()


def hanging_experiment(folder: Path, fmu: Path, runs: int = 2, name: str = "hangs") -> Path:
    """Runs whose FMU spins forever at t = 0.05 s (faulty mode 2)."""
    path = folder / f"{name}.toml"
    times = ", ".join(f"0.0{5 + i}" for i in range(runs))
    path.write_text(f'connections = []\n[campaign]\nname = "{name}"\n[components.f]\nfmu = "{fmu}"\n'
                    '[components.f.parameters]\nmode = 2\n[master]\nstep = 0.01\nstop_time = 0.2\n'
                    '[record]\ninterval = 0.01\nvariables = ["f.y"]\n'
                    f'[design]\nmethod = "grid"\n[design.values]\n"f.fault_time" = [{times}]\n')
    return path


@pytest.fixture(scope="module")
def timed_out(tmp_path_factory, faulty_fmu) -> Path:
    """A campaign whose every run timed out after 2 s (through the command: its exit code is item 7's)."""
    tmp = tmp_path_factory.mktemp("timeout")
    result = invoke("run-campaign", hanging_experiment(tmp, faulty_fmu), "--out-dir", tmp / "results",
                    "--workers", "1", "--run-timeout", "2", "--no-report")
    assert result.exit_code == 1, result.output
    assert "none of the 2 runs completed (2 timeout)" in result.output
    return tmp / "results" / "hangs"


@pytest.mark.slow
def test_run_campaign_exits_1_when_every_run_timed_out(timed_out):
    statuses = pq.read_table(timed_out / "runs.parquet").column("status").to_pylist()
    assert statuses == ["timeout", "timeout"]


@pytest.mark.slow
def test_rerun_of_a_run_that_timed_out_stops_at_the_campaigns_run_timeout(timed_out, tmp_path):
    rid = pq.read_table(timed_out / "runs.parquet").column("run_id")[0].as_py()
    t = time.monotonic()
    result = invoke("rerun", timed_out, rid, "--out", tmp_path / "again.parquet")
    took = time.monotonic() - t
    assert result.exit_code == 1, result.output
    assert "Error:" in result.output and "run timeout of 2 s" in result.output
    assert took < 60, took


@pytest.mark.slow
def test_rerun_takes_its_own_run_timeout_before_the_campaigns(timed_out, tmp_path):
    rid = pq.read_table(timed_out / "runs.parquet").column("run_id")[1].as_py()
    result = invoke("rerun", timed_out, rid, "--run-timeout", "0.5", "--out", tmp_path / "again.parquet")
    assert result.exit_code == 1 and "run timeout of 0.5 s" in result.output, result.output


def test_simulate_stops_at_its_timeout(tmp_path, faulty_fmu):
    exp = hanging_experiment(tmp_path, faulty_fmu, runs=1)
    t = time.monotonic()
    result = invoke("simulate", exp, "--timeout", "1")
    assert result.exit_code == 1, result.output
    assert "Error:" in result.output and "time limit of 1 s" in result.output
    assert time.monotonic() - t < 60


@pytest.mark.slow
def test_adaptive_stepping_at_its_minimum_step_warns_and_records_it_per_run(tmp_path, built_fmus):
    sets = {"master.stop_time": 0.0002, "master.step": 0.0002, "record.interval": 0.0002,
            "master.step_control": "adaptive", "master.tolerance": 1e-300}
    # each run walks its 0.2 ms at the minimum step, 2^16 steps (seconds): one campaign run and one simulate
    exp = tmp_path / "floor.toml"
    exp.write_text(f'extends = "{LINE}"\n[campaign]\nname = "floor"\n[master]\nstop_time = 0.0002\nstep = 0.0002\n'
                   'step_control = "adaptive"\ntolerance = 1e-300\n[record]\ninterval = 0.0002\n')
    result = run_campaign(load_experiment(exp), CampaignOptions(out_dir=tmp_path / "r", workers=1, progress=False))
    rows = pq.read_table(result.directory / "runs.parquet").to_pylist()
    assert len(rows) == 1 and rows[0]["status"] == "completed"
    assert rows[0]["adaptive_at_minimum"] > 0
    assert "accepted at the minimum step" in rows[0]["message"] and "master.tolerance = 1e-300" in rows[0]["message"]
    said = windquad("simulate", LINE, *[a for k, v in sets.items() for a in ("--set", f"{k}={v}")])
    assert said.returncode == 0 and "warning: adaptive step:" in said.stderr, said.stderr  # (a real process:
    # simulate runs in a forked child, whose stderr a CliRunner does not capture)


def _scratch(tmp: Path, pid: int) -> list[Path]:
    return sorted(tmp.glob(f"windquad-{pid}-*"))


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("command", ["simulate", "rerun", "run-campaign"])
def test_a_signalled_command_removes_its_scratch_folders(tmp_path, faulty_fmu, timed_out, command, how):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    rid = pq.read_table(timed_out / "runs.parquet").column("run_id")[0].as_py()
    args = {"simulate": ["simulate", hanging_experiment(tmp_path, faulty_fmu, runs=1, name="hang_one")],
            "rerun": ["rerun", timed_out, rid, "--run-timeout", "300", "--out", tmp_path / "x.parquet"],
            "run-campaign": ["run-campaign", hanging_experiment(tmp_path, faulty_fmu, runs=2, name="many"), "--out-dir",
                             tmp_path / "r", "--workers", "1", "--no-report"]}[command]
    proc = subprocess.Popen([sys.executable, "-m", "windquad_cosim", *map(str, args)], cwd=REPO,
                            env={**os.environ, "TMPDIR": str(scratch)}, preexec_fn=default_sigint,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not _scratch(scratch, proc.pid) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    assert _scratch(scratch, proc.pid), f"no scratch folder appeared: {proc.communicate()}"
    time.sleep(1.0 if command == "simulate" else 3.0)  # into the run (a worker: started and extracting)
    proc.send_signal(how)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode in (130, 143), (proc.returncode, out, err)
    assert "Traceback" not in err, err
    time.sleep(0.5)
    assert list(scratch.iterdir()) == [], list(scratch.iterdir())


@pytest.mark.slow
def test_a_worker_whose_fmu_closes_every_descriptor_prints_no_traceback_and_its_run_is_crashed(tmp_path,
                                                                                               faulty_fmu):
    path = hanging_experiment(tmp_path, faulty_fmu, name="fds").read_text().replace("mode = 2", "mode = 5")
    (tmp_path / "fds.toml").write_text(path)
    done = windquad("run-campaign", tmp_path / "fds.toml", "--out-dir", tmp_path / "r", "--workers", "1",
                    "--no-report")
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 1 and "none of the 2 runs completed (2 crashed)" in done.stderr
    rows = pq.read_table(tmp_path / "r" / "fds" / "runs.parquet").to_pylist()
    assert all(r["status"] == "crashed" and "pipe to the campaign was closed" in r["message"] for r in rows)
