"""Sensitivity designs (SALib's saltelli and morris samplers) and `windquad sensitivity`
(SALib's estimators) on the Ishigami test FMU (tests/fmus/ishigami), against the
analytic Sobol' indices of Ishigami & Homma (1990)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.campaign.salib_design import sample_matrix
from windquad_cosim.campaign.sensitivity import analyse
from windquad_cosim.errors import CampaignError, SystemDescriptionError

A, B = 7.0, 0.1
PI = math.pi


def analytic() -> dict[str, dict[str, float]]:
    """The Ishigami function's Sobol' indices for x uniform on [-pi, pi]^3."""
    v1 = 0.5 * (1 + B * PI ** 4 / 5) ** 2
    v2 = A ** 2 / 8
    v13 = B ** 2 * PI ** 8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return {"S1": {"f.x1": v1 / v, "f.x2": v2 / v, "f.x3": 0.0},
            "ST": {"f.x1": (v1 + v13) / v, "f.x2": v2 / v, "f.x3": v13 / v},
            "S2": {("f.x1", "f.x3"): v13 / v, ("f.x1", "f.x2"): 0.0, ("f.x2", "f.x3"): 0.0}}


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def experiment(tmp_path: Path, fmu: Path, design: str, order=(1, 2, 3)) -> Path:
    path = tmp_path / "ishigami.toml"
    ranges = "\n".join(f'"f.x{i}" = [{-PI!r}, {PI!r}]' for i in order)
    path.write_text(f"""connections = []
[campaign]
name = "ishigami"
[master]
step = 1.0
stop_time = 1.0
[record]
variables = ["f.y"]
[components.f]
fmu = "{fmu}"
[design]
{design}
[design.ranges]
{ranges}
[metrics]
extra = ["final(f.y)"]
""")
    return path


def run(tmp_path: Path, fmu: Path, design: str, order=(1, 2, 3)) -> Path:
    exp = load_experiment(experiment(tmp_path, fmu, design, order))
    return run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", workers=2, progress=False)).directory


@pytest.mark.slow
def test_saltelli_indices_of_the_ishigami_fmu_are_within_five_hundredths_of_the_analytic_at_n_1024(
        tmp_path, ishigami_fmu):
    directory = run(tmp_path, ishigami_fmu, 'method = "saltelli"\nsamples = 1024\nsecond_order = true')
    assert pq.read_metadata(directory / "runs.parquet").num_rows == 1024 * 8
    out = subprocess.run([sys.executable, "-m", "windquad_cosim", "sensitivity", str(directory), "--metric",
                          "final(f.y)"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    table = pq.read_table(directory / "sensitivity.parquet")
    assert {"metric", "parameter", "S1", "S1_conf", "ST", "ST_conf", "S2", "S2_conf"} <= set(table.column_names)
    exact = analytic()
    rows = table.to_pylist()
    for row in rows:
        if row["parameter_2"] is None:
            assert abs(row["S1"] - exact["S1"][row["parameter"]]) < 0.05, row
            assert abs(row["ST"] - exact["ST"][row["parameter"]]) < 0.05, row
            assert 0 < row["S1_conf"] < 0.2 and 0 < row["ST_conf"] < 0.2
        else:
            assert abs(row["S2"] - exact["S2"][(row["parameter"], row["parameter_2"])]) < 0.1, row
    assert len(rows) == 3 + 3
    assert table.schema.field("ST").metadata[b"unit"] == b"1"
    assert "Sensitivity" in (directory / "report.md").read_text()
    assert (directory / "report_files" / "sensitivity.png").stat().st_size > 1000


@pytest.mark.slow
def test_a_small_saltelli_campaign_gives_salibs_indices_of_the_function_itself(tmp_path, ishigami_fmu):
    from SALib.analyze import sobol

    design = 'method = "saltelli"\nsamples = 64\nsecond_order = false\nseed = 3'
    # the ranges out of alphabetical order: the manifest sorts its keys, the matrix must not
    directory = run(tmp_path, ishigami_fmu, design, order=(3, 1, 2))
    assert pq.read_metadata(directory / "runs.parquet").num_rows == 64 * 5
    table, _ = analyse(directory, ["final(f.y)"])
    assert table.column("parameter").to_pylist() == ["f.x3", "f.x1", "f.x2"]
    x = sample_matrix({"method": "saltelli", "samples": 64, "second_order": False, "seed": 3,
                       "ranges": {f"f.x{i}": [-PI, PI] for i in (3, 1, 2)}})
    direct = sobol.analyze({"num_vars": 3, "names": ["f.x3", "f.x1", "f.x2"], "bounds": [[-PI, PI]] * 3},
                           ishigami(x[:, [1, 2, 0]]), calc_second_order=False, seed=0)
    assert table.column("S1").to_pylist() == pytest.approx(list(direct["S1"]), abs=1e-9)
    assert table.column("ST").to_pylist() == pytest.approx(list(direct["ST"]), abs=1e-9)
    assert "S2" not in table.column_names


@pytest.mark.slow
def test_a_morris_campaign_gives_salibs_elementary_effects_of_the_function_itself(tmp_path, ishigami_fmu):
    from SALib.analyze import morris

    directory = run(tmp_path, ishigami_fmu, 'method = "morris"\nsamples = 20\nlevels = 4\nseed = 1')
    x = sample_matrix({"method": "morris", "samples": 20, "levels": 4, "seed": 1,
                       "ranges": {f"f.x{i}": [-PI, PI] for i in (1, 2, 3)}})
    assert len(x) == 20 * 4
    # equal rows of the trajectories are one run; every row still finds its value
    assert pq.read_metadata(directory / "runs.parquet").num_rows == len({tuple(r) for r in x.tolist()})
    table, _ = analyse(directory)
    direct = morris.analyze({"num_vars": 3, "names": ["f.x1", "f.x2", "f.x3"], "bounds": [[-PI, PI]] * 3},
                            x, ishigami(x), num_levels=4, seed=0)
    assert table.column("metric").to_pylist() == ["final(f.y)"] * 3  # the quadrotor's all-NaN metrics left out
    assert table.column("mu_star").to_pylist() == pytest.approx(list(direct["mu_star"]), abs=1e-9)
    assert table.column("sigma").to_pylist() == pytest.approx(list(direct["sigma"]), abs=1e-9)


@pytest.mark.parametrize("design, expected", [
    ('method = "saltelli"\nsamples = 8\nlevels = 4', "design.levels is for method 'morris'"),
    ('method = "morris"\nsamples = 8\nsecond_order = true', "design.second_order is for method 'saltelli'"),
    ('method = "morris"\nsamples = 8\nlevels = 3', "design.levels must be an even integer"),
    ('method = "saltelli"\nsamples = 8\nreplicates = 2\nseed_parameter = "f.a"', "draws each run once"),
])
def test_bad_sensitivity_designs_are_refused_naming_the_key(tmp_path, ishigami_fmu, design, expected):
    with pytest.raises(SystemDescriptionError, match="ishigami.toml") as err:
        load_experiment(experiment(tmp_path, ishigami_fmu, design))
    assert expected in str(err.value)


def test_sensitivity_of_a_grid_campaign_says_which_methods_it_needs(tmp_path, ishigami_fmu):
    path = tmp_path / "grid.toml"
    text = experiment(tmp_path, ishigami_fmu, 'method = "lhs"\nsamples = 4').read_text()
    path.write_text(text)
    directory = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "res", workers=1,
                                                                    progress=False)).directory
    with pytest.raises(CampaignError, match="needs one of saltelli, morris"):
        analyse(directory)
