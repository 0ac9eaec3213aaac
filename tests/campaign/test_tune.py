"""`windquad tune`: an Optuna study over a real campaign (the standard wiring's FMUs),
its SQLite storage read back, resumed to exactly the asked number of trials."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import tomllib
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from windquad_cosim.campaign.runner import CampaignOptions
from windquad_cosim.campaign.tune import load_tune, open_study, tune
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.paths import project_root

STRAIGHT = project_root() / "experiments" / "straight_line.toml"


@pytest.fixture(scope="module", autouse=True)
def project_fmus():
    from windquad_cosim.fmubuild.build import build_all
    from windquad_cosim.paths import fmu_build_dir, models_dir

    build_all(sorted(p for p in models_dir().iterdir() if (p / "model.toml").exists()), fmu_build_dir())


def experiment(tmp_path: Path, tune_table: str, name: str = "tune_line", more: str = "") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f"""extends = "{STRAIGHT}"
[campaign]
name = "{name}"
[master]
stop_time = 4.0
{more}
[tune]
{tune_table}
""")
    return path


TWO_GAINS = """objective = "rms_pos_error"
trials = 3
seed = 2
[tune.parameters]
"controller.K_p_x" = [0.2, 4.0]
"controller.K_s_x" = {low = 0.1, high = 10.0, log = true}
[tune.links]
"controller.K_p_y" = "controller.K_p_x"
"controller.K_s_y" = "controller.K_s_x"
"""


def windquad(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "windquad_cosim", *map(str, args)], capture_output=True, text=True)


@pytest.mark.slow
def test_tune_of_two_gains_is_no_worse_than_the_defaults_writes_best_toml_and_resumes_to_exactly_the_trials(
        tmp_path):
    path = experiment(tmp_path, TWO_GAINS)
    first = windquad("tune", path, "--out-dir", tmp_path / "res", "--workers", "2", "--no-report")
    assert first.returncode == 0, first.stderr
    directory = tmp_path / "res" / "tune_line"
    # a real SQLite database holding Optuna's tables and the three trials
    with sqlite3.connect(directory / "tune.db") as db:
        assert db.execute("select count(*) from trials where state = 'COMPLETE'").fetchone() == (3,)
    again = windquad("tune", path, "--out-dir", tmp_path / "res", "--workers", "2", "--trials", "5")
    assert again.returncode == 0, again.stderr
    assert again.stdout.count("trial ") >= 2 and "5 trials finished, 2 ran now" in again.stdout
    study = open_study(directory, "tune_line")
    assert [t.state.name for t in study.trials] == ["COMPLETE"] * 5
    defaults = study.trials[0]
    assert defaults.user_attrs["defaults"] and defaults.params == {"controller.K_p_x": 1.0, "controller.K_s_x": 2.0}
    assert study.best_value <= defaults.value
    # every run is an ordinary campaign run with its trial
    runs = pq.read_table(directory / "runs.parquet").to_pylist()
    assert sorted(r["trial"] for r in runs) == [0, 1, 2, 3, 4]
    for r in runs:
        assert r["controller.K_p_y"] == r["controller.K_p_x"] == study.trials[r["trial"]].params["controller.K_p_x"]
        assert r["rms_pos_error"] == pytest.approx(study.trials[r["trial"]].value, rel=1e-12)
    best = tomllib.loads((directory / "best.toml").read_text())
    assert best["controller"]["fmu"] == "@fmus/controller"
    assert best["controller"]["parameters"]["K_p_x"] == study.best_params["controller.K_p_x"]
    assert best["controller"]["parameters"]["K_s_y"] == study.best_params["controller.K_s_x"]
    # the best values as --set give the best objective again, in an ordinary run-campaign
    sets = [a for k, v in best["controller"]["parameters"].items() for a in ("--set", f"controller.{k}={v!r}")]
    check = tmp_path / "check.toml"
    check.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "check"\n[master]\nstop_time = 4.0\n')
    out = windquad("run-campaign", check, "--out-dir", tmp_path / "res", "--workers", "1", "--no-report", *sets)
    assert out.returncode == 0, out.stderr
    assert pq.read_table(tmp_path / "res" / "check" / "runs.parquet")["rms_pos_error"][0].as_py() == \
        pytest.approx(study.best_value, rel=1e-12)
    assert "## Tuning" in (directory / "report.md").read_text()


@pytest.mark.slow
def test_a_trial_left_running_by_a_killed_invocation_is_run_again_and_the_total_stays_exact(tmp_path):
    path = experiment(tmp_path, TWO_GAINS.replace("trials = 3", "trials = 2"))
    options = CampaignOptions(out_dir=tmp_path / "res", workers=2, progress=False)
    tune(path, None, options, trials=1, say=lambda _: None)
    directory = tmp_path / "res" / "tune_line"
    _, spec = load_tune(path)
    study = open_study(directory, "tune_line", spec)
    orphan = study.ask()  # as an invocation killed mid-batch leaves it: asked, never told
    for p in spec.parameters.values():
        p.suggest(orphan)
    result = tune(path, None, options, trials=2, say=lambda _: None)
    study = open_study(directory, "tune_line")
    assert (result.trials, result.ran) == (2, 1)
    assert [t.state.name for t in study.trials] == ["COMPLETE", "COMPLETE"]
    assert study.trials[1].params == orphan.params
    assert pq.read_metadata(directory / "runs.parquet").num_rows == 2


@pytest.mark.slow
def test_several_objectives_give_a_pareto_set_of_settings_files(tmp_path):
    table = """objective = ["rms_pos_error", "rms_tau_psi"]
trials = 4
sampler = "nsga2"
[tune.parameters]
"controller.K_p_x" = [0.2, 4.0]
"controller.phi" = [0.05, 1.0]
"""
    path = experiment(tmp_path, table, name="tune_pareto", more='[design]\nmethod = "grid"\n[design.values]\n'
                                                                 '"wind.w0_y" = [0.0, 3.0]\n')
    result = tune(path, None, CampaignOptions(out_dir=tmp_path / "res", workers=2, progress=False), say=lambda _: None)
    assert result.trials == 4 and result.best
    files = sorted((result.directory / "pareto").glob("trial_*.toml"))
    assert [f.name for f in files] == sorted(f"trial_{b['number']}.toml" for b in result.best)
    runs = pq.read_table(result.directory / "runs.parquet").to_pylist()
    assert len(runs) == 4 * 2 and {r["condition"] for r in runs} == {0, 1}
    study = open_study(result.directory, "tune_pareto")
    for b in result.best:  # each objective is the max over the two conditions
        mine = [r for r in runs if r["trial"] == b["number"]]
        assert b["values"] == pytest.approx([max(r["rms_pos_error"] for r in mine),
                                             max(r["rms_tau_psi"] for r in mine)], rel=1e-12)
    assert len(study.directions) == 2


@pytest.mark.parametrize("table, expected", [
    ('objective = "rms_pos_eror"\n[tune.parameters]\n"controller.K_p_x" = [0.2, 4.0]',
     "'rms_pos_eror' is not a metric"),
    ('objective = "rms_pos_error"\nsampler = "grid"\n[tune.parameters]\n"controller.K_p_x" = [0.2, 4.0]',
     "tune.sampler 'grid'"),
    ('objective = "rms_pos_error"\n[tune.parameters]\n"controller.K_p_x" = [4.0, 0.2]', "must be below high"),
    ('objective = "rms_pos_error"\n[tune.parameters]\n"controller.K_p_x" = {low = 0.0, high = 1.0, log = true}',
     "a log scale needs low > 0"),
    ('objective = "rms_pos_error"\nconstraints = ["saturation < lots"]\n[tune.parameters]\n'
     '"controller.K_p_x" = [0.2, 4.0]', "expected 'metric <= number'"),
    ('objective = "rms_pos_error"\n[tune.parameters]\n"controler.K_p_x" = [0.2, 4.0]', "no component 'controler'"),
])
def test_bad_tune_tables_are_refused_naming_the_key(tmp_path, table, expected):
    path = experiment(tmp_path, table)
    with pytest.raises(SystemDescriptionError, match="tune_line.toml") as err:
        tune(path, None, CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False), say=lambda _: None)
    assert expected in str(err.value)
    assert not (tmp_path / "res").exists()  # refused before any study or run


@pytest.mark.slow
def test_a_tune_where_no_trial_meets_its_constraints_exits_1_without_best_toml(tmp_path):
    table = TWO_GAINS.replace("trials = 3", "trials = 2\nconstraints = [\"rms_pos_error <= 0.0\"]")
    out = windquad("tune", experiment(tmp_path, table, name="tune_none"), "--out-dir", tmp_path / "res",
                   "--workers", 1)
    assert out.returncode == 1, out.stderr
    assert "no trial met every constraint and completed: no best.toml" in out.stdout and "Traceback" not in out.stderr
    assert not (tmp_path / "res" / "tune_none" / "best.toml").exists()
    assert (tmp_path / "res" / "tune_none" / "report.html").is_file()  # drawn all the same, to look at why
