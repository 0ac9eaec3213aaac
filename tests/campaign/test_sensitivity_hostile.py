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
