"""Generic metrics ([metrics] extra = ["final(comp.var)", ...]) on a non-quadrotor FMU:
the integrator test FMU (x = x0 + u t), a real campaign, runs.parquet read back."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.support.builds import TEST_FMU_DIR, TEST_MODELS_DIR
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.extra_metrics import parse_extra
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.fmubuild.build import build_fmu


@pytest.fixture(scope="module")
def integrator() -> Path:
    return build_fmu(TEST_MODELS_DIR / "integrator", "2.0", TEST_FMU_DIR).resolve()


def experiment(tmp_path: Path, fmu: Path, extra: list[str], record: str = '"i.x"') -> Path:
    path = tmp_path / "integ.toml"
    path.write_text(f"""connections = []
[campaign]
name = "integ"
[master]
step = 0.25
stop_time = 2.0
[record]
variables = [{record}]
interval = 0.25
[components.i]
fmu = "{fmu}"
[components.i.parameters]
u = 2.0
[design]
method = "grid"
[design.values]
"i.x0" = [0.0, 1.0]
[metrics]
extra = [{", ".join(f'"{e}"' for e in extra)}]
""")
    return path


@pytest.mark.slow
def test_final_mean_min_max_rms_of_an_integrator_are_its_exact_values_with_unit_and_description(tmp_path, integrator):
    extra = ["final(i.x)", "mean(i.x)", "min(i.x, 1)", "max(i.x,0.5,1.0)", "rms(i.x)"]
    result = run_campaign(load_experiment(experiment(tmp_path, integrator, extra)),
                          CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    table = pq.read_table(result.directory / "runs.parquet")
    rows = sorted(table.to_pylist(), key=lambda r: r["i.x0"])
    t = np.arange(0.0, 2.0 + 1e-9, 0.25)
    for row in rows:
        x = row["i.x0"] + 2.0 * t  # the integrator is exact for a held input
        assert row["final(i.x)"] == pytest.approx(x[-1], abs=1e-12)
        assert row["mean(i.x)"] == pytest.approx(x.mean(), abs=1e-12)
        assert row["min(i.x, 1)"] == pytest.approx(x[t >= 1].min(), abs=1e-12)
        assert row["max(i.x, 0.5, 1)"] == pytest.approx(x[(t >= 0.5) & (t <= 1)].max(), abs=1e-12)
        assert row["rms(i.x)"] == pytest.approx(math.sqrt(np.mean(x ** 2)), abs=1e-12)
    meta = table.schema.field("final(i.x)").metadata
    assert meta[b"unit"] == b"m.s" and b"Integral of u" in meta[b"description"] and meta[b"kind"] == b"metric"
    assert b"0.5 <= t <= 1" in table.schema.field("max(i.x, 0.5, 1)").metadata[b"description"]


@pytest.mark.slow
def test_a_changed_extra_list_is_measured_again_from_the_stored_series_without_running(tmp_path, integrator):
    out = CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False)
    run_campaign(load_experiment(experiment(tmp_path, integrator, ["final(i.x)"])), out)
    again = run_campaign(load_experiment(experiment(tmp_path, integrator, ["final(i.x)", "max(i.x, 0, 1)"])), out)
    assert again.ran == 0
    rows = pq.read_table(again.directory / "runs.parquet").to_pylist()
    assert sorted(r["max(i.x, 0, 1)"] for r in rows) == pytest.approx([2.0, 3.0])


@pytest.mark.parametrize("extra, expected", [
    (["median(i.x)"], "no function 'median'"),
    (["final(i.x"], "is not of the form f(comp.var)"),
    (["rms(i.x, 2, 1)"], "starts at 2 s, after its end 1 s"),
    (["rms(i.x, soon)"], "'soon' is not a number of seconds"),
    (["final(i.x)", "final( i.x )"], "'final(i.x)' is listed twice"),
    (["final(j.x)"], "no component 'j'"),
])
def test_bad_extra_metrics_are_refused_naming_the_text(tmp_path, integrator, extra, expected):
    with pytest.raises(SystemDescriptionError, match="integ.toml") as err:
        load_experiment(experiment(tmp_path, integrator, extra))
    assert expected in str(err.value)


def test_an_extra_metric_of_a_variable_not_recorded_says_to_record_it(tmp_path, integrator):
    with pytest.raises(SystemDescriptionError, match=r'i.u is not recorded; add "i.u" to \[record\] variables'):
        load_experiment(experiment(tmp_path, integrator, ["final(i.u)"]))


def test_the_column_name_is_the_expression_normalised():
    assert parse_extra("rms( plant.x ,5 )").name == "rms(plant.x, 5)"
    assert parse_extra("max(a.b, 0.5, 10.0)").window == "0.5 <= t <= 10"
