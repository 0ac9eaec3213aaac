"""A hostile review of `windquad tune`: a [tune] table or a tune.db that would have ended in a
traceback (or written into a foreign database) is refused naming the file and the key."""

from __future__ import annotations

import sqlite3

import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.tune import open_study
from windquad_cosim.campaign.tune_spec import read_tune
from windquad_cosim.errors import CampaignError
from windquad_cosim.paths import project_root

STRAIGHT = project_root() / "experiments" / "straight_line.toml"
ONE_GAIN = {"objective": "rms_pos_error", "parameters": {"controller.K_p_x": [0.2, 4.0]}}


@pytest.mark.parametrize("text", ["rms_pos_error <= ...", "rms_pos_error >= e", "rms_pos_error <= +-"])
def test_a_constraint_bound_that_is_no_number_is_a_problem_naming_it_not_a_traceback(text):
    problems: list[str] = []
    assert read_tune({**ONE_GAIN, "constraints": [text]}, problems) is None
    assert len(problems) == 1 and text in problems[0] and "is not a number" in problems[0]


@pytest.mark.parametrize("seed", [-1, 2**40])
def test_a_seed_outside_the_samplers_range_is_a_problem_of_tune_seed(seed):
    problems: list[str] = []
    assert read_tune({**ONE_GAIN, "seed": seed}, problems) is None
    assert problems == [f"tune.seed = {seed}: expected a whole number in [0, {2**31})"]


def spec():
    return read_tune(dict(ONE_GAIN), [])


def test_a_tune_db_that_is_not_a_database_is_refused_naming_it(tmp_path):
    (tmp_path / "tune.db").write_bytes(b"\x00garbage" * 600)
    with pytest.raises(CampaignError, match=r"tune\.db: not an SQLite database.*--fresh"):
        open_study(tmp_path, "x", spec())


def test_a_foreign_sqlite_tune_db_is_refused_and_left_as_it_was(tmp_path):
    path = tmp_path / "tune.db"
    with sqlite3.connect(path) as db:
        db.execute("create table measurements(t real)")
    before = path.read_bytes()
    with pytest.raises(CampaignError, match=r"not an Optuna study \(tables measurements\)"):
        open_study(tmp_path, "x", spec())
    assert path.read_bytes() == before


@pytest.mark.slow
def test_a_tune_db_with_optunas_table_names_but_not_its_columns_is_refused_naming_it(tmp_path):
    with sqlite3.connect(tmp_path / "tune.db") as db:
        db.execute("create table studies(x)")
        db.execute("create table trials(x)")
    with pytest.raises(CampaignError, match=r"tune\.db: not a readable Optuna study"):
        open_study(tmp_path, "x", spec())


@pytest.mark.slow
def test_tune_on_a_damaged_tune_db_says_error_with_the_file_not_a_traceback(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "t"\n[master]\nstop_time = 0.5\n'
                    '[tune]\nobjective = "rms_pos_error"\ntrials = 1\n[tune.parameters]\n'
                    '"controller.K_p_x" = [0.2, 4.0]\n')
    (tmp_path / "res" / "t").mkdir(parents=True)
    (tmp_path / "res" / "t" / "tune.db").write_bytes(b"not sqlite" * 100)
    out = windquad("tune", path, "--out-dir", tmp_path / "res", "--workers", "1", "--no-report")
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert "Error:" in out.stderr and "tune.db: not an SQLite database" in out.stderr


def test_a_seed_parameter_the_system_lacks_is_refused_before_any_trial_not_after_the_study(tmp_path):
    from windquad_cosim.campaign.tune import load_tune
    from windquad_cosim.errors import SystemDescriptionError

    path = tmp_path / "t.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "t"\n[tune]\nobjective = "rms_pos_error"\n'
                    'heldout_seeds = [7]\nseed_parameter = "wind.sed"\n[tune.parameters]\n'
                    '"controller.K_p_x" = [0.2, 4.0]\n')
    with pytest.raises(SystemDescriptionError, match=r"tune\.seed_parameter.*sed"):
        load_tune(path)


def test_a_link_to_a_tuned_key_whose_range_is_wrong_says_only_the_range():
    """The key is in tune.parameters; "is not a key of tune.parameters" was a second, false problem."""
    problems: list[str] = []
    raw = {"objective": "rms_pos_error", "parameters": {"controller.K_p_x": [4.0, 0.2]},
           "links": {"controller.K_p_y": "controller.K_p_x"}}
    assert read_tune(raw, problems) is None
    assert problems == ['tune.parameters."controller.K_p_x": low 4.0 must be below high 0.2, both finite']
