"""A hostile review of `windquad benchmark`: a controller given twice (or two of one name),
two scenarios of one name, or a [short] without stop_time would have merged rows in the
tables, shared one campaign folder, or ended in a traceback after every run; they are
refused (or said) before any run."""

from __future__ import annotations

import re
import shutil

import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.benchmark import read_benchmark
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.paths import built_fmu, project_root

BENCHMARK = project_root() / "experiments" / "controller_benchmark.toml"


@pytest.mark.slow
def test_a_controller_given_twice_is_refused_before_any_run_naming_both(tmp_path):
    out = windquad("benchmark", BENCHMARK, "--short", "--out-dir", tmp_path, "--controller", "@fmus/controller_py",
                   "--scenario", "line_static")
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert "controller controller_py is given more than once (@fmus/controller_py, @fmus/controller_py)" in out.stderr
    assert not any(tmp_path.iterdir())  # nothing ran


@pytest.mark.slow
def test_two_controllers_of_one_name_from_different_files_are_refused(tmp_path):
    copy = shutil.copy(built_fmu("controller_pid"), tmp_path / "controller_pid.fmu")
    out = windquad("benchmark", BENCHMARK, "--short", "--out-dir", tmp_path / "out", "--controller", copy,
                   "--scenario", "line_static")
    assert out.returncode != 0 and f"(@fmus/controller_pid, {copy})" in out.stderr


def bench(tmp_path, more: str):
    path = tmp_path / "b.toml"
    path.write_text(f'[benchmark]\nname = "b"\ncontrollers = ["@fmus/controller"]\nseeds = 1\n'
                    f'plants = {{ kinematic = "{project_root() / "experiments" / "benchmark" / "kinematic.toml"}" }}\n'
                    f'{more}')
    return path


def test_two_scenarios_of_one_name_are_refused_as_they_would_share_a_campaign_folder(tmp_path):
    path = bench(tmp_path, '[[scenario]]\nname = "a"\n[[scenario]]\nname = "a"\n')
    with pytest.raises(SystemDescriptionError, match="scenario a: named twice"):
        read_benchmark(path)


@pytest.mark.parametrize("short, says", [("stop_time = -1.0", "short.stop_time must be a positive number"),
                                         ('stop_time = "12"', "short.stop_time must be a positive number")])
def test_a_short_stop_time_that_is_no_positive_number_is_refused(tmp_path, short, says):
    path = bench(tmp_path, f'[short]\n{short}\n[[scenario]]\nname = "a"\n')
    with pytest.raises(SystemDescriptionError, match=says):
        read_benchmark(path)


def test_a_plant_that_is_no_path_is_refused_naming_it(tmp_path):
    path = tmp_path / "b.toml"
    path.write_text('[benchmark]\ncontrollers = ["@fmus/controller"]\nplants = { kinematic = 3 }\n'
                    '[[scenario]]\nname = "a"\n')
    with pytest.raises(SystemDescriptionError, match=r"benchmark\.plants\.kinematic = 3: expected the path"):
        read_benchmark(path)


@pytest.mark.slow
def test_a_short_form_without_stop_time_writes_its_report_saying_the_experiments_stop_time(tmp_path):
    path = bench(tmp_path, '[short]\nseeds = 1\n[[scenario]]\nname = "a"\n[scenario.set]\n'
                           '"master.stop_time" = 0.5\n')
    out = windquad("benchmark", path, "--short", "--out-dir", tmp_path / "out", "--workers", "1")
    assert out.returncode == 0, out.stderr
    assert "its experiment's stop_time" in (tmp_path / "out" / "b_short" / "benchmark.md").read_text()


@pytest.mark.parametrize("short, says", [
    ('plants = ["kinematc"]', "short.plants: 'kinematc' is not a plant of benchmark.plants (kinematic)"),
    ('plants = "kinematic"', "short.plants must be a list of plant names"),
    ("set = 5", "short.set must be a table of comp.param = value, got 5"),
    ("seeds = -1", "short.seeds must be a positive integer, got -1"),
    ('seeds = "3"', "short.seeds must be a positive integer, got '3'"),
])
def test_a_short_form_with_a_bad_plant_set_or_seeds_is_refused_naming_the_key(tmp_path, short, says):
    path = bench(tmp_path, f'[short]\nstop_time = 2.0\n{short}\n[[scenario]]\nname = "a"\n')
    with pytest.raises(SystemDescriptionError, match=re.escape(says)):
        read_benchmark(path)


@pytest.mark.slow
def test_the_runs_of_a_broken_controller_are_listed_with_why_they_did_not_complete(tmp_path):
    """`benchmark --controller my_ctrl.py` with sample() renamed away: each of its runs is said with
    the FMU's own error, not only "see the campaigns' runs.parquet"."""
    source = (project_root() / "fmus" / "python" / "controller_py.py").read_text()
    assert "def sample(" in source
    (tmp_path / "my_ctrl.py").write_text(source.replace("def sample(", "def sample_renamed("))
    path = bench(tmp_path, '[short]\nseeds = 1\nstop_time = 0.5\n[[scenario]]\nname = "a"\n')
    out = windquad("benchmark", path, "--short", "--out-dir", tmp_path / "out", "--workers", "1",
                   "--controller", tmp_path / "my_ctrl.py")
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    assert "1 runs did not complete" in out.stderr
    lines = [line for line in out.stdout.splitlines() if " error: " in line]
    assert len(lines) == 1 and "controller: fmi2ExitInitializationMode returned fatal" in lines[0], out.stdout
    assert "no attribute 'sample'" in out.stdout
