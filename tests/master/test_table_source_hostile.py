"""A hostile review of `windquad table-fmu`: tables that were tracebacks, misleading errors
naming a temporary model.toml, a silently wrong time scale or a build that never ended are
refused naming the file, the column and the row."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.support.cli_run import windquad
from windquad_cosim.errors import BuildError
from windquad_cosim.fmubuild.table import read_table


def csv(tmp_path: Path, text: str, name: str = "t.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("cell", ["", "nan", "NaN", "null"])
def test_an_empty_or_nan_cell_names_its_column_and_data_row(tmp_path, cell):
    path = csv(tmp_path, f"time,a\n0,1\n1,2\n2,{cell}\n")
    with pytest.raises(BuildError, match=r"t\.csv: column 'a', data row 3: an empty or NaN cell"):
        read_table(path)


def test_a_time_that_does_not_increase_names_the_row_and_both_times(tmp_path):
    path = csv(tmp_path, "time,a\n0,1\n1,2\n1,3\n")
    with pytest.raises(BuildError, match=r"must increase strictly; data row 3 has 1\.0 after 1\.0"):
        read_table(path)


def test_a_time_column_in_milliseconds_is_refused_not_played_a_thousand_times_slower(tmp_path):
    path = csv(tmp_path, "time [ms],a\n0,1\n1000,2\n")
    with pytest.raises(BuildError, match=r"the time column 'time' is in \[ms\]; expected seconds \[s\]"):
        read_table(path)


@pytest.mark.parametrize("header, says", [
    ("time,a,a", "column 'a' is there twice"),
    ("time,a,", "column 3 has no name"),
    ("time,linear", "column 'linear': the FMU has a variable of that name"),
    ("time,time", "column 'time': the FMU has a variable of that name"),
    ("time,column_1,b", "column 'column_1': the FMU has a variable of that name"),
])
def test_an_output_name_the_fmu_cannot_have_is_refused_naming_the_table_not_a_scratch_model(tmp_path, header, says):
    path = csv(tmp_path, f"{header}\n0,1{',2' * (header.count(',') - 1)}\n1,2{',3' * (header.count(',') - 1)}\n")
    out = windquad("table-fmu", path, "-o", tmp_path / "t.fmu")
    assert out.returncode != 0 and "Traceback" not in out.stderr and "model.toml" not in out.stderr
    assert f"{path}: " in out.stderr and says in out.stderr


@pytest.mark.slow
def test_a_column_named_like_its_own_c_field_builds(tmp_path):
    path = csv(tmp_path, "time,column_0\n0,1\n1,2\n")
    out = windquad("table-fmu", path, "-o", tmp_path / "t.fmu")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "t.fmu").stat().st_size > 0


@pytest.mark.parametrize("column, kind", [(pa.array([[1], [2]]), "list<"),
                                          (pa.array([0, 1], pa.timestamp("s")), "timestamp[")])
@pytest.mark.slow
def test_a_parquet_column_of_lists_or_timestamps_is_refused_with_its_type(tmp_path, column, kind):
    path = tmp_path / "t.parquet"
    pq.write_table(pa.table({"time": [0.0, 1.0], "x": column}), path)
    out = windquad("table-fmu", path, "-o", tmp_path / "t.fmu")
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert f"{path}: column 'x' is not numbers (its type is {kind}" in out.stderr


def test_a_table_of_more_columns_than_the_cap_is_refused_at_once_naming_the_setting(tmp_path, monkeypatch):
    path = csv(tmp_path, "time," + ",".join(f"c{i}" for i in range(30)) + "\n0" + ",1" * 30 + "\n")
    monkeypatch.setenv("WINDQUAD_TABLE_MAX_COLUMNS", "20")
    with pytest.raises(BuildError, match=r"31 columns, more than 20 .*WINDQUAD_TABLE_MAX_COLUMNS"):
        read_table(path)


@pytest.mark.slow
def test_twenty_thousand_columns_are_refused_in_seconds_by_the_default_cap(tmp_path):
    path = csv(tmp_path, "time," + ",".join(f"c{i}" for i in range(20000)) + "\n0" + ",1" * 20000 + "\n")
    out = windquad("table-fmu", path, "-o", tmp_path / "t.fmu")
    assert out.returncode != 0 and "20001 columns, more than 2000" in out.stderr


def test_a_csv_separated_by_semicolons_is_told_to_use_commas(tmp_path):
    path = csv(tmp_path, "time;wind_x\n0;1\n1;2\n")
    with pytest.raises(BuildError, match=r"one column only \('time;wind_x'\).*separated by commas \(this file is "
                                         r"separated by ';'\)"):
        read_table(path)


def test_a_column_named_as_an_array_element_keeps_its_index_and_a_bracket_after_a_space_is_a_unit(tmp_path):
    # result files name a Modelica array's scalars e[1], e[2] (and A[1,2]): that is the name, not a unit
    path = csv(tmp_path, "time,e[1],e[2],\"A[1,2]\",x [m],y[m/s],z [1]\n0,1,2,3,4,5,6\n1,2,3,4,5,6,7\n")
    names, units, _ = read_table(path)
    assert names == ["time", "e[1]", "e[2]", "A[1,2]", "x", "y", "z"]
    assert units == [None, None, None, None, "m", "m/s", "1"]


def test_a_trailing_comma_is_said_as_a_column_without_a_name(tmp_path):
    path = csv(tmp_path, "time,u,\n0,1,\n1,2,\n")
    with pytest.raises(BuildError, match=r"t\.csv: column 3 has no name \(a trailing comma\?\)"):
        read_table(path)
