"""The bare package runs a system; a command that needs an extra (pandas, matplotlib, scipy:
the study extra) says which, instead of a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

from windquad_cosim.paths import project_root

ROOT = project_root()
# the study extra made absent: importing any of its packages raises ModuleNotFoundError, as when not installed
BLOCK = ("import sys\n"
         "class Absent:\n"
         "    def find_spec(self, name, path=None, target=None):\n"
         "        if name.partition('.')[0] in ('pandas', 'matplotlib', 'scipy'):\n"
         "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
         "sys.meta_path.insert(0, Absent())\n")


def _windquad_without_study(*args: str) -> subprocess.CompletedProcess:
    code = BLOCK + f"sys.argv = ['windquad', *{list(args)!r}]; from windquad_cosim.cli.main import run; run()"
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_simulate_runs_without_the_study_extra(built_fmus, tmp_path):
    out = tmp_path / "line.parquet"
    proc = _windquad_without_study("simulate", "experiments/straight_line.toml", "--stop-time", "1",
                                   "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "tracking error: final" in proc.stdout and out.is_file()


@pytest.mark.slow
def test_a_command_that_needs_the_study_extra_names_it(built_fmus, tmp_path):
    folder = tmp_path / "r"
    proc = _windquad_without_study("run-campaign", "experiments/straight_line.toml", "--set", "master.stop_time=1",
                                   "--out-dir", str(folder), "--workers", "1")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert "from the 'study' extra, which is not installed: `make extra-study` in the repository" in proc.stderr


def test_make_extra_of_a_name_pyproject_has_not_fails_listing_the_extras_and_installs_nothing():
    import os
    import shutil

    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    env = {k: v for k, v in os.environ.items() if not k.startswith("MAKE")}
    # -o: the venv's stamp is taken as made (a test never reinstalls the suite's own venv)
    proc = subprocess.run(["make", "-s", "-o", ".venv/.runtime", "extra-bogus"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "pyproject.toml has no extra named bogus; its extras: study, python, tune" in proc.stderr
    assert "installing" not in proc.stdout
