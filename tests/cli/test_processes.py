"""The `windquad` command line as a user runs it: a real process, real files."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.metrics import compute_metrics
from windquad_cosim.paths import project_root

REPO_ROOT = project_root()
STRAIGHT = REPO_ROOT / "experiments" / "straight_line.toml"


@pytest.fixture(scope="module", autouse=True)
def project_fmus(built_fmus):
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]


@pytest.mark.slow
def test_simulate_prints_the_summary_of_the_series_it_writes(tmp_path):
    out = tmp_path / "line.parquet"
    run = windquad("simulate", STRAIGHT, "--stop-time", 25, "--algorithm", "jacobi", "--out", out)
    assert run.returncode == 0, run.stderr
    assert "straight_line: completed" in run.stdout and "(jacobi, step 0.01 s)" in run.stdout
    df = pd.read_parquet(out)
    assert df.time.iloc[-1] == 25.0 and len(df) == 25 / 0.05 + 1
    m = compute_metrics(df)
    final, rms = map(float, re.search(r"final (\S+) m, RMS (\S+) m", run.stdout).groups())
    assert final == pytest.approx(m["final_pos_error"], rel=1e-3)
    assert rms == pytest.approx(m["rms_pos_error"], rel=1e-3)


@pytest.mark.slow
def test_a_diverged_run_exits_non_zero_with_the_reason():
    run = windquad("simulate", STRAIGHT, "--stop-time", 20, "--set", "master.divergence_limit=100.0")
    assert run.returncode == 1
    assert re.search(r"straight_line: diverged: \|plant\.x\| = [\d.]+ > 100 at t=8.33 s", run.stdout)


@pytest.mark.slow
def test_bad_input_gets_a_clear_error_and_no_traceback():
    bad_set = windquad("simulate", STRAIGHT, "--set", "controllerK_p_x")
    assert bad_set.returncode == 2 and "is not comp.param=value" in bad_set.stderr
    typo = windquad("simulate", STRAIGHT, "--set", "controller.K_px=2")
    assert typo.returncode == 1 and "did you mean 'K_p_x'?" in typo.stderr
    assert re.fullmatch(r"Error: \S*straight_line\.toml: component 'controller' .*\n", typo.stderr)  # one line
    assert "Traceback" not in bad_set.stderr + typo.stderr


@pytest.mark.slow
def test_check_interface_exit_status(tmp_path):
    ok = windquad("check-interface", REPO_ROOT / "build" / "fmus" / "fmi2" / "controller.fmu")
    assert ok.returncode == 0 and "compatible with the controller role" in ok.stdout
    wrong = windquad("check-interface", REPO_ROOT / "build" / "fmus" / "fmi2" / "plant.fmu", "--role", "controller")
    assert wrong.returncode == 1 and "missing required output 'psi_d' [rad]" in wrong.stdout


SINUSOID = REPO_ROOT / "experiments" / "paper_sinusoid.toml"


@pytest.mark.slow
def test_simulate_refuses_to_drop_a_design_and_runs_the_point_asked_for(tmp_path):
    dropped = windquad("simulate", SINUSOID, "--stop-time", 2)
    assert dropped.returncode == 2 and "has a [design] of" in dropped.stderr and "--point N" in dropped.stderr
    listing = windquad("run-campaign", SINUSOID, "--dry-run")
    assert listing.returncode == 0
    out = tmp_path / "p1.parquet"
    one = windquad("simulate", SINUSOID, "--point", 1, "--stop-time", 2, "--out", out)
    assert one.returncode == 0, one.stderr
    from windquad_cosim.campaign.experiment import load_experiment
    point = load_experiment(SINUSOID, {"master.stop_time": 2.0}).runs[1]
    df = pd.read_parquet(out)
    for key, value in point.values.items():  # the design's values were honoured, not dropped
        comp, var = key.split(".")
        if comp == "wind" and var in ("a_x", "a_y") and value:
            assert df["wind.wind_x" if var == "a_x" else "wind.wind_y"].std() > 0
    beyond = windquad("simulate", SINUSOID, "--point", 999)
    assert beyond.returncode == 2 and "design points (0 to" in beyond.stderr


@pytest.mark.parametrize("args, expected", [
    (("--run-timeout", "0"), "expected a positive, finite number"),
    (("--run-timeout", "-5"), "expected a positive, finite number"),
    (("--run-timeout", "nan"), "expected a positive, finite number"),
    (("--run-memory", "lots"), "is not a size"),
    (("--run-memory", "10"), "expected at least 1M"),
    (("--workers", "0"), "0 is not in the range x>=1"),
    (("--scheduler", "tcp://127.0.0.1:8786"), "only used with --executor dask"),
])
@pytest.mark.slow
def test_campaign_bounds_are_checked_before_anything_runs(tmp_path, args, expected):
    run = windquad("run-campaign", SINUSOID, *args, "--out-dir", tmp_path)
    assert run.returncode == 2 and expected in run.stderr, run.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_at_fmus_means_the_systems_fmi_version_in_every_command(tmp_path, built_fmus):
    from windquad_cosim.campaign.experiment import load_experiment
    from windquad_cosim.master.system.description import load_system
    from windquad_cosim.paths import built_fmu

    for model in ("plant", "wind", "reference", "controller", "controller_pid"):
        built_fmus[(model, "3.0")]
    path = tmp_path / "fmi3.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[system]\nfmi_version = "3.0"\n')
    over = {"controller.fmu": "@fmus/controller_pid"}
    want = built_fmu("controller_pid", "3.0")
    assert load_system(path, over).components["controller"].fmu == want            # the Python API
    assert load_experiment(path, over).runs[0].spec.components["controller"].fmu == want  # simulate, run-campaign
    missing = windquad("simulate", path, "--set", "controller.fmu=@fmus/no_such_model", "--stop-time", 1)
    dry = windquad("run-campaign", path, "--set", "controller.fmu=@fmus/no_such_model", "--dry-run")
    for run in (missing, dry):  # and they fail the same way when the build is missing
        assert run.returncode == 1 and "fmi3/no_such_model.fmu does not exist" in run.stderr, run.stderr


@pytest.mark.slow
def test_an_fmu_that_kills_its_process_is_named_with_the_signal(tmp_path):
    from windquad_cosim.fmubuild.build import build_fmu

    faulty = build_fmu(REPO_ROOT / "tests" / "fmus" / "faulty", "2.0", REPO_ROOT / "build" / "test-fmus")
    path = tmp_path / "crash.toml"
    path.write_text(f'connections = []\n[components.f]\nfmu = "{faulty}"\n[components.f.parameters]\nmode = 1\n'
                    'fault_time = 0.05\n[master]\nstep = 0.01\nstop_time = 0.2\n[record]\nvariables = ["f.y"]\n')
    run = windquad("simulate", path)
    assert run.returncode == 1
    assert re.search(r"died \(signal SIGSEGV\) in component 'f': doStep at t=0.05 s", run.stderr), run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.slow
def test_a_python_fmu_that_raises_shows_its_exception_and_exits_cleanly(tmp_path, built_fmus):
    from windquad_cosim.fmubuild.python_fmus import build_python_fmu, python_fmus_dir

    pytest.importorskip("pythonfmu")
    old = "    def do_step(self, current_time, step_size):\n"
    text = (python_fmus_dir() / "controller_py.py").read_text()
    assert old in text
    script = tmp_path / "controller_raises.py"
    script.write_text(text.replace(old, old + "        if current_time >= 0.5:\n"
                                   "            raise ValueError('the law blew up')\n"))
    fmu = build_python_fmu(script, tmp_path / "out")
    run = windquad("simulate", STRAIGHT, "--set", f"controller.fmu={fmu}", "--stop-time", 2)
    assert run.returncode == 1, run.stderr
    assert "fmi2DoStep returned fatal at t=0.5 s" in run.stderr and "the law blew up" in run.stderr
    assert "Traceback" not in run.stderr and "Segmentation" not in run.stderr


@pytest.mark.slow
def test_a_recording_that_cannot_fit_is_refused_before_the_first_step():
    run = windquad("simulate", STRAIGHT, "--stop-time", "1e12")
    assert run.returncode == 1 and "raise record.interval" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.slow
def test_an_output_that_cannot_be_written_is_refused_before_simulating(tmp_path):
    import os

    locked = Path("/proc/sys")  # not writable, not even by root (CI runs as root: chmod proves nothing)
    assert not os.access(locked, os.W_OK)
    run = windquad("simulate", STRAIGHT, "--out", locked / "x.parquet")
    assert run.returncode == 2 and "cannot be written" in run.stderr and "simulated" not in run.stdout
    report = windquad("report", locked)
    assert report.returncode == 2 and "is not writable" in report.stderr
    missing = windquad("simulate", STRAIGHT, "--out", tmp_path / "no" / "such" / "x.parquet")
    assert missing.returncode == 2 and "does not exist" in missing.stderr


@pytest.mark.slow
def test_a_master_setting_nothing_set_is_said_with_its_default(tmp_path):
    """An SSP without a DefaultExperiment stopTime, or a system without [master]: the defaults are
    used, and simulate says which and how to set them."""
    from tests.support.cli_run import windquad
    from windquad_cosim.paths import built_fmu

    path = tmp_path / "bare.toml"
    path.write_text(f'connections = []\n[components.w]\nfmu = "{built_fmu("wind")}"\n'
                    '[master]\nstep = 0.05\n[record]\nvariables = ["w.wind_x"]\n')
    proc = windquad("simulate", path, "--out", tmp_path / "s.parquet")
    assert proc.returncode == 0, proc.stderr
    assert f"note: master.stop_time is not set in {path}: the default 10 s is used" in proc.stderr
    assert "master.step is not set" not in proc.stderr
    proc = windquad("simulate", path, "--set", "master.stop_time=1", "--out", tmp_path / "s.parquet")
    assert "stop_time is not set" not in proc.stderr


@pytest.mark.slow
def test_an_adaptive_run_says_the_master_settings_nothing_set_too(tmp_path):
    """master.step_control = "adaptive" takes its own path through simulate: the default
    stop time it runs to is said there as well."""
    from tests.support.cli_run import windquad
    from windquad_cosim.paths import built_fmu

    path = tmp_path / "adaptive.toml"
    path.write_text(f'connections = []\n[components.w]\nfmu = "{built_fmu("wind")}"\n'
                    '[master]\nstep = 0.05\nstep_control = "adaptive"\nerror_variables = ["w.wind_x"]\n'
                    '[record]\nvariables = ["w.wind_x"]\n')
    proc = windquad("simulate", path)
    assert proc.returncode == 0, proc.stderr
    assert f"note: master.stop_time is not set in {path}: the default 10 s is used" in proc.stderr
    assert "master.step is not set" not in proc.stderr
