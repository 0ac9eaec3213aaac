"""Time-series inputs: a CSV or Parquet table built into a source FMU of the
project's framework (fmubuild/table.py, `windquad table-fmu`), its columns
outputs held or interpolated, units from the header or the field metadata, a
time outside the table refused or held; a measured wind replayed into the
standard wiring; and the FMI Cross-Check's `_in.csv` driving an FMU as fmpy's
simulate_fmu drives it."""

from __future__ import annotations

import csv
import subprocess
import sys

import fmpy
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from windquad_cosim.errors import BuildError, ExitReason
from windquad_cosim.fmubuild.table import build_table_fmu
from windquad_cosim.master import run
from windquad_cosim.master.execution.provenance import read_provenance
from windquad_cosim.master.system import merge, parse_system, read_toml
from windquad_cosim.paths import project_root

STRAIGHT = project_root() / "experiments" / "straight_line.toml"


def _csv(path, rows, header=("time", "wind_x [m/s]", "wind_y [m/s]")):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path


def _play(fmu, stop=2.0, step=0.25, **parameters):
    spec = parse_system({"components": {"src": {"fmu": str(fmu), "parameters": parameters}},
                         "master": {"step": step, "stop_time": stop},
                         "record": {"variables": ["src.wind_x", "src.wind_y"]}}, "table")
    return run(spec)


ROWS = [(0.0, 1.0, 0.0), (1.0, 2.0, -1.0), (2.0, 2.0, 0.5)]


@pytest.mark.slow
def test_a_csv_table_is_held_or_interpolated_with_the_units_of_its_header(tmp_path):
    fmu = build_table_fmu(_csv(tmp_path / "w.csv", ROWS), tmp_path / "w.fmu")
    md = fmpy.read_model_description(str(fmu), validate=True)
    assert {v.name: v.unit for v in md.modelVariables if v.causality == "output"} == \
        {"wind_x": "m/s", "wind_y": "m/s"}
    held = _play(fmu).table
    assert held.column("src.wind_x").to_pylist() == [1.0] * 4 + [2.0] * 5
    linear = _play(fmu, linear=True).table
    assert linear.column("src.wind_y").to_pylist() == [0.0, -0.25, -0.5, -0.75, -1.0, -0.625, -0.25, 0.125, 0.5]
    assert held.schema.field("src.wind_x").metadata[b"unit"] == b"m/s"
    assert read_provenance(held.schema)["fmus"]["src"]["sha256"]  # in provenance like any FMU


@pytest.mark.slow
def test_a_parquet_table_takes_its_units_from_field_metadata(tmp_path):
    table = pa.table({"t": [0.0, 1.0], "gust": pa.array([0.5, 1.5])})
    schema = pa.schema([pa.field("t", pa.float64()), pa.field("gust", pa.float64(), metadata={"unit": "m/s"})])
    pq.write_table(table.cast(schema), tmp_path / "g.parquet")
    fmu = build_table_fmu(tmp_path / "g.parquet", tmp_path / "g.fmu", linear=True)
    md = fmpy.read_model_description(str(fmu))
    assert [(v.name, v.unit) for v in md.modelVariables if v.causality == "output"] == [("gust", "m/s")]
    theirs = fmpy.simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.25, output=["gust"])
    assert list(theirs["gust"]) == [0.5, 0.75, 1.0, 1.25, 1.5]


def test_a_time_outside_the_table_is_refused_or_held(tmp_path):
    fmu = build_table_fmu(_csv(tmp_path / "w.csv", ROWS), tmp_path / "w.fmu")
    refused = _play(fmu, stop=3.0)
    assert refused.status is ExitReason.ERROR
    assert "t = 2.25 is outside the table [0, 2] (hold_outside = false)" in refused.message
    held = _play(fmu, stop=3.0, hold_outside=True)
    assert held.status is ExitReason.COMPLETED and held.table.column("src.wind_y").to_pylist()[-1] == 0.5


def test_a_table_that_is_not_one_is_refused_naming_the_column(tmp_path):
    bad = _csv(tmp_path / "bad.csv", [(0.0, 1.0, 0.0), (0.0, 2.0, 1.0)])
    with pytest.raises(BuildError, match="the time column 'time' must increase strictly"):
        build_table_fmu(bad, tmp_path / "bad.fmu")


@pytest.mark.slow
def test_a_recorded_wind_replayed_into_the_standard_wiring_flies_the_same_trajectory(tmp_path, built_fmus):
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]
    short = {"master": {"stop_time": 4.0}, "record": {"interval": 0.01}}
    original = run(parse_system(merge(read_toml(STRAIGHT), short), str(STRAIGHT))).table.to_pandas()
    rows = zip(original["time"], original["wind.wind_x"], original["wind.wind_y"])
    fmu = build_table_fmu(_csv(tmp_path / "measured_wind.csv", rows), tmp_path / "measured_wind.fmu")
    replay = run(parse_system(merge(read_toml(STRAIGHT), {**short, "components": {"wind": {"fmu": str(fmu)}}}),
                              str(STRAIGHT)))
    assert replay.status is ExitReason.COMPLETED, replay.message
    again = replay.table.to_pandas()
    for col in ("plant.x", "plant.y", "plant.psi", "wind.wind_x"):
        np.testing.assert_array_equal(again[col].to_numpy(), original[col].to_numpy(), err_msg=col)
    assert replay.loop == "native"  # a source FMU of the framework: the kernel steps it


@pytest.mark.slow
def test_a_cross_check_in_csv_drives_an_fmu_as_fmpy_does(tmp_path, tiny_fmus):
    # the FMI Cross-Check's input file: "time" and one column per input, the FMU's inputs interpolated
    t = np.linspace(0.0, 1.0, 11)
    path = tmp_path / "integrator_in.csv"
    _csv(path, zip(t, np.sin(3 * t)), header=("time", "u"))
    source = build_table_fmu(path, tmp_path / "integrator_in.fmu", linear=True)
    integrator = tiny_fmus[("integrator", "2.0")]
    spec = parse_system({"components": {"in": {"fmu": str(source)}, "fmu": {"fmu": str(integrator)}},
                         # Jacobi: the FMU gets u(t) over [t, t + h), as fmpy applies an input file
                         "connections": ["in.u -> fmu.u"],
                         "master": {"step": 0.05, "stop_time": 1.0, "algorithm": "jacobi"},
                         "record": {"variables": ["fmu.x"]}}, "cross-check")
    ours = run(spec).table.column("fmu.x").to_numpy()
    signals = np.array(list(zip(t, np.sin(3 * t))), dtype=[("time", np.float64), ("u", np.float64)])
    theirs = fmpy.simulate_fmu(str(integrator), stop_time=1.0, step_size=0.05, output_interval=0.05,
                               input=signals, output=["x"])["x"]
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-15)


@pytest.mark.slow
def test_the_cli_builds_a_table_fmu(tmp_path):
    path = _csv(tmp_path / "w.csv", ROWS)
    done = subprocess.run([sys.executable, "-m", "windquad_cosim", "table-fmu", str(path), "-o",
                           str(tmp_path / "w.fmu"), "--linear"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "outputs wind_x, wind_y (linear, refused outside the table)" in done.stdout
    assert _play(tmp_path / "w.fmu").table.column("src.wind_x").to_pylist()[1] == 1.25


def test_the_measured_wind_example_flies_the_standard_wiring(tmp_path, built_fmus):
    # docs/fmi-ssp.md's example: examples/measured_wind.csv as the wind of experiments/straight_line.toml
    for model in ("plant", "reference", "controller"):
        built_fmus[(model, "2.0")]
    csv_path = project_root() / "examples" / "measured_wind.csv"
    fmu = build_table_fmu(csv_path, tmp_path / "measured_wind.fmu", linear=True)
    over = {"master": {"stop_time": 10.0}, "components": {"wind": {"fmu": str(fmu)}}}
    outcome = run(parse_system(merge(read_toml(STRAIGHT), over), str(STRAIGHT)))
    assert outcome.status is ExitReason.COMPLETED, outcome.message
    df = outcome.table.to_pandas().set_index("time")
    with open(csv_path) as f:
        rows = {float(r[0]): float(r[1]) for r in list(csv.reader(f))[1:]}
    assert df.loc[5.0, "wind.wind_x"] == rows[5.0]  # on a row: the row's value
    assert abs(df["plant.y"].iloc[-1] - df["reference.y_d"].iloc[-1]) < 0.5  # it tracks in the measured wind
