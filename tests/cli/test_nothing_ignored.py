"""Nothing silently ignored, no wrong message (issue 26, item 7): each point of the issue
refused with its reason or done, with the exit code the help gives. (The duplicate
ssv:Parameter is in test_bounded_inputs.py, run-campaign's exit code when every run timed
out in test_bounded_time.py.)"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.support.cli_run import invoke, windquad
from tests.support.damaged_folders import small_campaign_of
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.paths import project_root

REPO = project_root()
LINE = REPO / "experiments" / "straight_line.toml"



@pytest.fixture(scope="module")
def campaign(tmp_path_factory, built_fmus) -> Path:
    return small_campaign_of(tmp_path_factory, built_fmus, "ignored")


@pytest.mark.slow
def test_an_error_estimate_asked_of_an_adaptive_run_is_answered_with_a_note(built_fmus):
    done = windquad("simulate", LINE, "--stop-time", "0.5", "--set", "master.step_control=\"adaptive\"",
                    "--error-estimate")
    assert done.returncode == 0, done.stderr
    assert "warning: error estimate: an adaptive run has no error estimate" in done.stderr


@pytest.mark.slow
def test_export_runs_empty_is_refused_not_every_run(campaign, tmp_path):
    for empty in ("", ",", " , "):
        result = invoke("export", campaign, "--runs", empty, "--out", tmp_path / "x")
        assert result.exit_code == 2 and "an empty run id" in result.output, result.output
    assert not (tmp_path / "x").exists()


def test_columns_kind_bogus_is_a_usage_error_naming_the_kinds(campaign):
    result = invoke("columns", campaign, "--kind", "bogus")
    assert result.exit_code == 2 and "'bogus' is not one of" in result.output and "metric" in result.output
    assert invoke("columns", campaign, "--kind", "metric").exit_code == 0


@pytest.mark.parametrize("text", ["plant.x?? -> controller.x", "plant.x -> controller.x??",
                                  "plant.x?y -> controller.x"])
def test_a_connection_with_a_doubled_or_inner_question_mark_is_refused(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(f'extends = "{LINE}"\nconnections = ["{text}"]\n')
    with pytest.raises(SystemDescriptionError, match=r"a variable name has no '\?'"):
        load_experiment(path)


def _doubled(tmp_path: Path, design: str = "") -> Path:
    path = tmp_path / "doubled.toml"
    base = (REPO / "experiments" / "systems" / "windquad.toml").read_text()
    assert '"wind.wind_x -> plant.wind_x",' in base
    path.write_text(f'extends = "{LINE}"\n' + base.split("connections = [", 1)[0]
                    + "connections = [" + base.split("connections = [", 1)[1].replace(
                        '"wind.wind_x -> plant.wind_x",',
                        '"wind.wind_x -> plant.wind_x", "wind.wind_y -> plant.wind_x",')
                    + design)
    return path


def test_a_doubled_driver_is_told_once_per_run_never_more_runs_than_there_are(tmp_path, built_fmus):
    result = invoke("simulate", _doubled(tmp_path))
    assert result.exit_code == 1 and "driven twice" in result.output, result.output
    assert "of 1)" not in result.output
    design = '\n[design]\nmethod = "grid"\n[design.values]\n"wind.w0_x" = [0.0, 1.0, 2.0]\n'
    with pytest.raises(SystemDescriptionError) as refused:
        load_experiment(_doubled(tmp_path, design))
    text = str(refused.value)
    assert "driven twice" in text and "(4 of 3)" not in text and len(text) < 2000, text


def test_an_experiment_file_with_a_name_that_is_not_plain_still_simulates(tmp_path, built_fmus):
    folder = tmp_path / "ünï cødé"
    folder.mkdir()
    path = folder / "ëxp.toml"
    path.write_text(f'extends = "{LINE}"\n[master]\nstop_time = 0.2\n')
    result = invoke("simulate", path)
    assert result.exit_code == 0, result.output
    assert load_experiment(path).name == "_xp"
    named = folder / "named.toml"
    named.write_text(f'extends = "{LINE}"\n[campaign]\nname = "ëxp"\n')
    with pytest.raises(Exception, match="is not a plain name"):  # a name given in [campaign] is the user's
        load_experiment(named)


def test_a_component_of_fmi_version_1_without_its_build_is_told_how_to_build_it(tmp_path):
    path = tmp_path / "fmi1.toml"
    path.write_text(f'extends = "{LINE}"\n[components.plant]\nfmi_version = "1.0"\n')
    out = tmp_path / "build"
    env_dir = {"WINDQUAD_FMU_DIR": str(out)}  # a build folder without FMI 1.0 builds
    with pytest.MonkeyPatch.context() as mp:
        for k, v in env_dir.items():
            mp.setenv(k, v)
        with pytest.raises(SystemDescriptionError) as refused:
            load_experiment(path)
    text = str(refused.value)
    assert "fmi1/plant.fmu does not exist (the project's FMUs for FMI 1.0: python -m windquad_cosim.fmubuild " \
           "--fmi-version 1.0)" in text


def test_every_command_of_the_help_exits_as_the_help_says_on_a_folder_that_is_no_campaign(tmp_path):
    (tmp_path / "empty").mkdir()
    for command in ("report", "export", "plot", "rerun"):
        args = [command, tmp_path / "empty"] + (["abc"] if command == "rerun" else [])
        result = invoke(*args)
        assert result.exit_code == 2 and "is it a campaign's results folder?" in result.output, result.output
    shutil.rmtree(tmp_path / "empty")
