"""The `windquad` command line as a user runs it: a real process, real files."""

from __future__ import annotations

import re
import subprocess
import sys

import pandas as pd
import pytest

from windquad_cosim.campaign.metrics import compute_metrics
from windquad_cosim.paths import project_root

REPO_ROOT = project_root()
STRAIGHT = REPO_ROOT / "experiments" / "straight_line.toml"


@pytest.fixture(scope="module", autouse=True)
def project_fmus(built_fmus):
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]


def windquad(*args, cwd=REPO_ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "windquad_cosim", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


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


def test_a_diverged_run_exits_non_zero_with_the_reason():
    run = windquad("simulate", STRAIGHT, "--stop-time", 20, "--set", "master.divergence_limit=100.0")
    assert run.returncode == 1
    assert re.search(r"straight_line: diverged: \|plant\.x\| = [\d.]+ > 100 at t=8.33 s", run.stdout)


def test_bad_input_gets_a_clear_error_and_no_traceback():
    bad_set = windquad("simulate", STRAIGHT, "--set", "controllerK_p_x")
    assert bad_set.returncode == 2 and "is not comp.param=value" in bad_set.stderr
    typo = windquad("simulate", STRAIGHT, "--set", "controller.K_px=2")
    assert typo.returncode == 1 and "did you mean 'K_p_x'?" in typo.stderr
    assert re.fullmatch(r"Error: \S*straight_line\.toml: component 'controller' .*\n", typo.stderr)  # one line
    assert "Traceback" not in bad_set.stderr + typo.stderr


def test_check_interface_exit_status(tmp_path):
    ok = windquad("check-interface", REPO_ROOT / "build" / "fmus" / "fmi2" / "controller.fmu")
    assert ok.returncode == 0 and "compatible with the controller role" in ok.stdout
    wrong = windquad("check-interface", REPO_ROOT / "build" / "fmus" / "fmi2" / "plant.fmu", "--role", "controller")
    assert wrong.returncode == 1 and "missing required output 'psi_d' [rad]" in wrong.stdout
