"""The report refuses a damaged or foreign derived file (sensitivity.parquet, tune.json) naming it
and how to write it anew (they were a pyarrow or JSON traceback, or an AttributeError/KeyError)."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from windquad_cosim.errors import ResultsError
from windquad_cosim.study.sensitivity_report import sensitivity_section


def test_a_sensitivity_parquet_that_is_no_parquet_is_refused_naming_it_and_the_remedy(tmp_path):
    (tmp_path / "sensitivity.parquet").write_text("garbage")
    with pytest.raises(ResultsError, match=r"sensitivity\.parquet: not a readable Parquet file.*windquad "
                                           r"sensitivity .* again"):
        sensitivity_section(tmp_path)


def test_a_parquet_table_of_other_columns_is_refused_as_not_of_windquad_sensitivity(tmp_path):
    pd.DataFrame({"a": [1.0]}).to_parquet(tmp_path / "sensitivity.parquet")
    with pytest.raises(ResultsError, match=r"not a table of `windquad sensitivity` \(columns a\)"):
        sensitivity_section(tmp_path)


@pytest.mark.parametrize("text, says", [("{not json", "not readable JSON"),
                                        ("[1, 2]", "not a summary of `windquad tune`"),
                                        ('{"campaign": "t"}', "not a summary of `windquad tune` (no objectives")])
def test_a_damaged_or_foreign_tune_json_is_refused_by_the_report_naming_it(tmp_path, text, says):
    from windquad_cosim.study.tune_report import tune_section

    (tmp_path / "tune.json").write_text(text)
    with pytest.raises(ResultsError, match=r"tune\.json: " + re.escape(says) + r".*windquad tune. command again"):
        tune_section(tmp_path)


def test_the_sensitivity_figure_draws_the_tracking_errors_first_a_twins_among_them():
    from windquad_cosim.study.sensitivity_report import MAX_METRICS, figure_metrics

    metrics = [f"other_{i}" for i in range(20)] + ["rms_pos_error_ss", "kinematic_rms_pos_error_ss"]
    shown = figure_metrics(metrics)
    assert shown[:2] == ["rms_pos_error_ss", "kinematic_rms_pos_error_ss"]
    assert len(shown) == MAX_METRICS and shown[2:] == metrics[:MAX_METRICS - 2]
    assert figure_metrics(["a", "b"]) == ["a", "b"]
