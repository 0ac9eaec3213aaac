"""The bare package runs a system; a command that needs an extra (pandas, matplotlib: the study
extra) says which, instead of a traceback; what `make run-campaign` runs needs no scipy."""

from __future__ import annotations

import subprocess
import sys

import pytest

from windquad_cosim.paths import project_root

ROOT = project_root()
# the study extra made absent, as when not installed
def _block(*packages: str) -> str:
    """Code that makes `packages` absent: importing any of them raises ModuleNotFoundError."""
    return ("import sys\n"
            "class Absent:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            f"        if name.partition('.')[0] in {packages!r}:\n"
            "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
            "sys.meta_path.insert(0, Absent())\n")


BLOCK = _block("pandas", "matplotlib")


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


def test_the_reference_the_benchmark_intervals_and_the_designs_of_the_runtime_need_no_scipy(tmp_path):
    """The runtime venv has no scipy (pyproject's run extra): the monolithic reference, the
    benchmark's t intervals and the lhs design run without it; a sobol design names the extra."""
    code = _block("scipy") + (
        "import numpy as np\n"
        "from windquad_cosim.study.monolithic import simulate_reference\n"
        "from windquad_cosim.study.benchmark import interval\n"
        "from windquad_cosim.campaign.experiment import expand_design\n"
        "out = simulate_reference({}, 2.0, np.linspace(0, 2, 5))\n"
        "assert np.isfinite(out['plant.x']).all() and out['plant.x'].iloc[-1] > 20\n"
        "mean, half, n = interval(np.array([1.0, 2.0, 3.0]))\n"
        # two degrees of freedom have a closed form: t = (2p - 1) sqrt(2 / (4 p (1 - p)))
        "assert n == 3 and abs(half - 0.95 * (2 / 0.0975) ** 0.5 / 3 ** 0.5) < 1e-12, half\n"
        "problems = []\n"
        "points, keys = expand_design({'method': 'lhs', 'samples': 4, 'ranges': {'wind.w0_x': [0, 1]}}, problems)\n"
        "assert len(points) == 4 and not problems, problems\n"
        "try:\n"
        "    expand_design({'method': 'sobol', 'samples': 4, 'ranges': {'wind.w0_x': [0, 1]}}, [])\n"
        "except ModuleNotFoundError as exc:\n"
        "    print('absent:', exc.name)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "absent: scipy" in proc.stdout
    from windquad_cosim.cli.main import EXTRAS

    assert EXTRAS["scipy"] == "tune"  # the error names `make extra-tune`, which installs scipy
