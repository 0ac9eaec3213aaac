"""The tune report's parameter importances (study/tune_report.py) on an Optuna study of a known
function: the same study gives the same numbers on every drawing, and the parameter that drives
the objective comes first."""

from __future__ import annotations

import pytest

from windquad_cosim.study.tune_report import importances

optuna = pytest.importorskip("optuna", reason="optuna is the tune extra (make extra-tune); the dev venv has it")


def _study():
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=4))
    study.optimize(lambda t: 5.0 * t.suggest_float("a", 0, 1) + 1.0 * t.suggest_float("b", 0, 1)
                   + 0.0 * t.suggest_float("c", 0, 1), n_trials=80)
    return study


def test_the_importances_of_one_study_are_the_same_on_every_drawing_and_find_the_driving_parameter():
    study = _study()
    first, notes = importances(study, ["y"])
    again, _ = importances(study, ["y"])
    assert not notes and first == again  # a fit seeded by nothing would differ
    imp = first["y"]
    assert sum(imp.values()) == pytest.approx(1.0)
    assert set(imp) == {"a", "b", "c"} and imp["a"] > 0.5  # the term that moves the objective most


def test_the_importances_of_a_study_without_trials_are_a_note_not_an_error():
    study = optuna.create_study()
    found, notes = importances(study, ["y"])
    assert found == {} and notes == ["importances of y: not computed (no completed trial varies a parameter)"]
