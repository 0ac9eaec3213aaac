"""A hostile review of `windquad sensitivity` on a small saltelli campaign of the Ishigami test
FMU: a --metric that is a column but no metric, a foreign manifest, a manifest whose design
keys runs.parquet lacks are refused naming the file (they were tracebacks)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.campaign.test_sensitivity import experiment as ishigami_experiment
from tests.support.builds import TEST_FMU_DIR, TEST_MODELS_DIR
from tests.support.cli_run import windquad
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.campaign.sensitivity import analyse
from windquad_cosim.errors import CampaignError, ResultsError
from windquad_cosim.fmubuild.build import build_fmu


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    fmu = build_fmu(TEST_MODELS_DIR / "ishigami", "2.0", TEST_FMU_DIR).resolve()
    tmp = tmp_path_factory.mktemp("sens")
    path = ishigami_experiment(tmp, fmu, 'method = "saltelli"\nsamples = 8\nsecond_order = false', order=(1, 2))
    return run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp / "res", workers=1,
                                                               progress=False)).directory


def copy(campaign: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(campaign, tmp_path / "ish"))


@pytest.mark.slow
@pytest.mark.parametrize("column", ["status", "run_id", "f.x1"])
def test_a_metric_option_naming_a_column_that_is_no_metric_is_refused_listing_the_metrics(campaign, column):
    out = windquad("sensitivity", campaign, "--metric", column, "--metric", column, "--no-report")
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert f"runs.parquet: no metric column {column} (metrics: " in out.stderr and "final(f.y)" in out.stderr


def test_the_same_metric_twice_gives_its_indices_once(campaign, tmp_path):
    folder = copy(campaign, tmp_path)
    table, _ = analyse(folder, ["final(f.y)", "final(f.y)"])
    assert table.column("parameter").to_pylist() == ["f.x1", "f.x2"]


def test_a_manifest_that_is_no_json_object_is_refused_naming_it(campaign, tmp_path):
    folder = copy(campaign, tmp_path)
    (folder / "manifest.json").write_text("[1, 2]")
    with pytest.raises(ResultsError, match=r"manifest\.json: expected a JSON object"):
        analyse(folder)


def test_a_manifest_whose_design_keys_runs_parquet_lacks_is_refused_as_of_another_campaign(campaign, tmp_path):
    folder = copy(campaign, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    ranges = manifest["experiment_data"]["design"]["ranges"]
    ranges["f.x9"] = ranges.pop("f.x2")
    manifest["swept"] = ["f.x1", "f.x9"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(CampaignError, match=r"no column of the design key f\.x9 .* not of the same campaign"):
        analyse(folder)


def test_a_negative_seed_is_a_usage_error_not_numpys_traceback(campaign):
    out = windquad("sensitivity", campaign, "--metric", "final(f.y)", "--seed", "-1", "--no-report")
    assert out.returncode == 2 and "Traceback" not in out.stderr and "--seed" in out.stderr
    with pytest.raises(CampaignError, match=r"sensitivity seed -1: expected a whole number, 0 or more"):
        analyse(campaign, ["final(f.y)"], seed=-1)


def test_the_confidence_intervals_are_the_same_on_every_call_with_the_default_seed_and_move_with_another(
        campaign, tmp_path):
    """SALib's sobol seeds its bootstrap only for a truthy seed: our default 0 drew from numpy's global
    state, so each call gave other intervals (the indices themselves were the same)."""
    import numpy as np

    folder = copy(campaign, tmp_path)
    first, _ = analyse(folder, ["final(f.y)"])
    np.random.seed(12345)  # the global state a caller left behind must not matter
    again, _ = analyse(folder, ["final(f.y)"])
    other, _ = analyse(folder, ["final(f.y)"], seed=7)
    assert first.column("S1_conf").to_pylist() == again.column("S1_conf").to_pylist()
    assert first.column("ST_conf").to_pylist() == again.column("ST_conf").to_pylist()
    assert first.column("S1").to_pylist() == other.column("S1").to_pylist()
    assert first.column("S1_conf").to_pylist() != other.column("S1_conf").to_pylist()


@pytest.mark.slow
def test_the_console_shows_each_metrics_parameters_by_total_index_and_every_index_only_with_v(campaign, tmp_path):
    folder = copy(campaign, tmp_path)
    table, _ = analyse(folder, ["final(f.y)"])
    by_st = [r["parameter"] for r in sorted(table.to_pylist(), key=lambda r: -r["ST"])]
    out = windquad("sensitivity", folder, "--metric", "final(f.y)", "--no-report")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].split() == ["metric", "parameter", "S1", "ST"]
    assert [line.split()[1 if i == 0 else 0] for i, line in enumerate(lines[1:3])] == by_st  # ST order
    assert " +- " in lines[1] and "S1_conf" not in out.stdout
    verbose = windquad("sensitivity", folder, "--metric", "final(f.y)", "--no-report", "-v")
    assert "S1_conf" in verbose.stdout.splitlines()[0] and "ST_conf" in verbose.stdout.splitlines()[0]
    quiet = windquad("sensitivity", folder, "--metric", "final(f.y)", "--no-report", "-q")
    assert quiet.stdout.splitlines() == [f"wrote {folder / 'sensitivity.parquet'}"]


def test_the_summary_keeps_the_three_largest_total_indices_and_says_what_it_leaves_out():
    from windquad_cosim.cli.sensitivity import summary

    nan = float("nan")
    rows = [{"metric": "m", "parameter": p, "S1": s, "S1_conf": 0.01, "ST": st, "ST_conf": 0.02}
            for p, s, st in [("a", 0.1, 0.2), ("b", 0.3, 0.9), ("c", 0.0, nan), ("d", 0.2, 0.5), ("e", 0.1, 0.4)]]
    rows.append({"metric": "m", "parameter": "a", "parameter_2": "b", "S1": nan, "ST": nan, "S2": 0.1})
    text = summary(rows).splitlines()
    assert [line.split()[1 if i == 0 else 0] for i, line in enumerate(text[1:4])] == ["b", "d", "e"]
    assert text[-1] == "(2 less influential parameter rows and 1 pair (S2) rows not shown: -v prints every index)"
    morris = summary([{"metric": "m", "parameter": p, "mu": 0.0, "mu_star": v, "mu_star_conf": 0.1, "sigma": 1.0}
                      for p, v in [("a", 1.0), ("b", 3.0)]]).splitlines()
    assert morris[0].split() == ["metric", "parameter", "mu_star", "sigma"] and morris[1].split()[1] == "b"
