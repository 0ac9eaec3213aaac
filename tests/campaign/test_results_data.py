"""Results that stand on their own: every effective value in runs.parquet, a rerun
from a run's row and journal alone, provenance and units in every Parquet file, an
exact time column, and a manifest that keeps every invocation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from windquad_cosim.campaign.columns import column_docs, undocumented
from windquad_cosim.campaign.experiment import load_experiment, run_id_of
from windquad_cosim.campaign.metrics import ESTIMATE_NAMES, METRIC_BY_NAME, METRIC_NAMES
from windquad_cosim.campaign.rerun import rerun, series_differences
from windquad_cosim.campaign.runner import BOOKKEEPING, CampaignOptions, run_campaign
from windquad_cosim.cli.main import main
from windquad_cosim.errors import CampaignError, SystemDescriptionError
from windquad_cosim.master.execution.observers import grid_decimals, grid_times
from windquad_cosim.master.execution.provenance import read_provenance
from windquad_cosim.master.system.description import parse_system
from windquad_cosim.paths import project_root

# its tests share module fixtures that run campaigns: one xdist worker runs them all, so they run once
pytestmark = pytest.mark.xdist_group(__name__)

EXPERIMENTS = project_root() / "experiments"

SMALL = f"""extends = "{EXPERIMENTS / 'straight_line.toml'}"
[campaign]
name = "data"
[master]
stop_time = 1.0
[design]
method = "grid"
[design.values]
"controller.K_s_x" = [0.0, 2.0]
"""


@pytest.fixture(scope="module", autouse=True)
def project_fmus():
    from windquad_cosim.fmubuild.build import build_all
    from windquad_cosim.paths import fmu_build_dir, models_dir

    build_all(sorted(p for p in models_dir().iterdir() if (p / "model.toml").exists()), fmu_build_dir())


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory) -> dict[float, Path]:
    """The same experiment run with --set controller.K_p_x=1.5 and =2.0, into two folders;
    the first one run twice (the second time with nothing to do)."""
    root = tmp_path_factory.mktemp("data")
    path = root / "exp.toml"
    path.write_text(SMALL)
    out = {}
    for k_p in (1.5, 2.0):
        exp = load_experiment(path, {"controller.K_p_x": k_p})
        result = run_campaign(exp, CampaignOptions(out_dir=root / f"res_{k_p}", workers=2, progress=False))
        out[k_p] = result.directory
    again = run_campaign(load_experiment(path, {"controller.K_p_x": 1.5}),
                         CampaignOptions(out_dir=root / "res_1.5", workers=1, progress=False))
    assert again.ran == 0
    return out


def _parameter_columns(runs: pd.DataFrame) -> list[str]:
    return [c for c in runs.columns
            if c not in BOOKKEEPING and c not in METRIC_NAMES + ESTIMATE_NAMES and c != "overrides"]


@pytest.mark.slow
def test_two_campaigns_with_different_sets_join_on_their_parameter_columns_without_nan(campaigns):
    a, b = (pd.read_parquet(campaigns[k] / "runs.parquet") for k in (1.5, 2.0))
    params = _parameter_columns(a)
    assert params == _parameter_columns(b)
    # the --set value, the fixed values and the start values the FMUs got, the master settings
    assert {"controller.K_p_x", "controller.sliding", "controller.K_p_y", "plant.tau_max", "wind.seed",
            "master.step", "master.algorithm", "record.interval", "controller.step_multiple"} <= set(params)
    assert list(a["controller.K_p_x"]) == [1.5, 1.5] and list(b["controller.K_p_x"]) == [2.0, 2.0]
    assert a["controller.sliding"].dtype == bool and a["wind.seed"].dtype == "int64"
    assert (a["controller.K_p_y"] == 1.0).all() and (a["master.step"] == 0.01).all()
    assert [json.loads(o) for o in a.overrides] == [{"controller.K_p_x": 1.5}] * 2
    both = pd.concat([a, b], ignore_index=True)
    assert not both[params].isna().any().any()
    assert {c: str(t) for c, t in a.dtypes.items()} == {c: str(t) for c, t in b.dtypes.items()}
    on = [c for c in params if c != "controller.K_p_x" and not c.endswith(".fmu_sha256")]
    joined = a.merge(b, on=on, suffixes=("_a", "_b"))
    assert len(joined) == 2 and set(joined["controller.K_s_x"]) == {0.0, 2.0}


@pytest.mark.slow
def test_rerun_reproduces_a_stored_run_bit_for_bit(campaigns, tmp_path):
    directory = campaigns[1.5]
    run_id = pd.read_parquet(directory / "runs.parquet").sort_values("index").run_id.iloc[1]
    stored = directory / "timeseries" / f"{run_id}.parquet"
    before = stored.read_bytes()
    result = rerun(directory, run_id)
    assert result.identical and result.differences == [] and result.status == "completed"
    assert result.out == directory / "reruns" / f"{run_id}.parquet"
    assert series_differences(pq.read_table(result.out), pq.read_table(stored)) == []
    assert rerun(directory, run_id[:8]).out.name == f"{run_id}.2.parquet"  # never over an earlier file
    assert stored.read_bytes() == before
    with pytest.raises(CampaignError, match="never writes over"):
        rerun(directory, run_id, stored)
    out = CliRunner().invoke(main, ["rerun", str(directory), run_id, "--out", str(tmp_path / "mine.parquet")])
    assert out.exit_code == 0, out.output
    assert "identical to the stored series" in out.output and (tmp_path / "mine.parquet").is_file()
    # the row and the journal must describe the same run: a changed value is refused before running
    journal = directory / "runs" / f"{run_id}.json"
    entry = json.loads(journal.read_text())
    entry["system"]["components"]["controller"]["parameters"]["K_p_x"] = 3.0
    journal.write_text(json.dumps(entry))
    try:
        with pytest.raises(SystemDescriptionError, match="controller.K_p_x"):
            rerun(directory, run_id, tmp_path / "other.parquet")
    finally:
        entry["system"]["components"]["controller"]["parameters"]["K_p_x"] = 1.5
        journal.write_text(json.dumps(entry))


def test_series_differences_are_exact():
    import pyarrow as pa

    a = pa.table({"time": [0.0, 0.35], "x": [1.0, math.nan]})
    assert series_differences(a, a) == []
    b = pa.table({"time": [0.0, 0.35000000000000003], "x": [1.0, math.nan]})
    assert series_differences(a, b)[0].startswith("time: 1 values differ")


def _simulated(tmp_path: Path) -> Path:
    out = tmp_path / "sim.parquet"
    result = CliRunner().invoke(main, ["simulate", str(EXPERIMENTS / "straight_line.toml"), "--stop-time", "0.5",
                                       "--set", "controller.K_p_x=1.5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_every_parquet_column_has_a_unit_or_a_documented_reason(campaigns, tmp_path):
    files = [*column_docs(campaigns[1.5]), *column_docs(_simulated(tmp_path))]
    assert [label for label, _ in files] == ["runs.parquet", "timeseries/*.parquet", "sim.parquet"]
    for label, cols in files:
        assert undocumented(cols) == [], label
        assert all(c["unit"] and c["description"] for c in cols), label
        assert all(c["note"] for c in cols if c["unit"] == "-"), label
    runs = {c["column"]: c for c in files[0][1]}
    for name, metric in METRIC_BY_NAME.items():
        assert runs[name]["unit"] == metric.unit and runs[name]["kind"] == "metric"
    assert runs["controller.K_p_x"]["unit"] == "1/s" and runs["master.step"]["unit"] == "s"
    series = {c["column"]: c for c in files[1][1]}
    assert series["plant.x"]["unit"] == "m" and series["plant.x"]["causality"] == "output"
    assert series["time"]["unit"] == "s" and series["step"]["type"] == "int64"
    out = CliRunner().invoke(main, ["columns", str(campaigns[1.5])])
    assert out.exit_code == 0 and "controller.K_p_x" in out.output and "plant.x" in out.output


def test_simulate_out_and_campaign_series_carry_their_provenance(campaigns, tmp_path):
    meta = read_provenance(pq.read_schema(_simulated(tmp_path)))
    assert meta["values"]["controller.K_p_x"] == 1.5 and meta["values"]["controller.sliding"] is True
    assert meta["overrides"] == {"controller.K_p_x": 1.5, "master.stop_time": 0.5}  # --stop-time too
    assert set(meta["fmus"]) == {"plant", "wind", "reference", "controller"}
    assert all(len(f["sha256"]) == 64 for f in meta["fmus"].values())
    assert meta["master"]["stop_time"] == 0.5 and meta["settings"]["master.step"] == 0.01
    assert {"windquad-cosim", "python", "fmpy", "numpy", "pyarrow"} <= set(meta["versions"])
    assert meta["system"]["components"]["controller"]["parameters"]["K_p_x"] == 1.5
    runs = pd.read_parquet(campaigns[2.0] / "runs.parquet")
    for run_id, sha in zip(runs.run_id, runs["controller.fmu_sha256"]):
        meta = read_provenance(pq.read_schema(campaigns[2.0] / "timeseries" / f"{run_id}.parquet"))
        assert meta["run_id"] == run_id and meta["fmus"]["controller"]["sha256"] == sha
        assert meta["overrides"] == {"controller.K_p_x": 2.0} and meta["values"]["controller.K_p_x"] == 2.0


def test_time_is_exact_on_the_decimal_grid(campaigns):
    ts = pd.read_parquet(campaigns[1.5] / "timeseries")
    assert ts["step"].dtype == "int64"
    hits = ts[ts.time == 0.35].groupby("run_id").size()
    assert len(hits) == 2 and (hits == 1).all()
    assert (ts.time == [round(k * 0.01, 2) for k in ts.step]).all()


def test_grid_times_rule():
    assert grid_decimals(0.01, 0.0) == 2 and grid_decimals(2.5e-4, 1.0) == 5 and grid_decimals(1 / 3) is None
    assert grid_times(0.0, 0.01, [35]).tolist() == [0.35]
    assert grid_times(0.1, 0.2, [0, 1, 2]).tolist() == [0.1, 0.3, 0.5]
    assert grid_times(0.0, 1e-3, [123456789]).tolist() == [123456.789]
    assert grid_times(0.0, 1 / 3, [3]).tolist() == [1.0]  # no short decimal form: start + k h
    big = 10 ** 12
    assert grid_times(0.0, 0.001, [big]).tolist() == [1e9]  # beyond 2**53 in integers: exact still


def test_manifest_keeps_every_invocation(campaigns):
    manifest = json.loads((campaigns[1.5] / "manifest.json").read_text())
    first, second = manifest["invocations"]
    assert len(first["ran"]) == 2 and first["counts"] == {"completed": 2} and first["workers"] == 2
    assert second["ran"] == [] and second["counts"] == {} and second["workers"] == 1
    assert all(i["command"] and i["started"] and i["finished"] and i["executor"] == "local"
               for i in (first, second))
    assert first["overrides"] == {"controller.K_p_x": 1.5}
    assert manifest["counts"] == {"completed": 2}  # the folder's runs, not the last invocation's


def test_run_ids_are_what_they_were():
    """The content hash of a run is unchanged by the provenance work (a pinned value)."""
    spec = parse_system({"components": {"a": {"fmu": "/x/a.fmu", "parameters": {"k": 2, "on": True}},
                                        "b": {"fmu": "/x/b.fmu", "step_multiple": 2}},
                         "connections": ["a.y -> b.u"], "master": {"step": 0.01, "stop_time": 1.0},
                         "record": {"variables": ["a.y", "b.y"], "interval": 0.02}})
    assert run_id_of(spec, {"a": "0" * 64, "b": "1" * 64}) == "641ffc84eb3cbae9"


def test_runs_table_columns_follow_one_typing_rule_on_any_values():
    """column_array's Arrow-inferred fast path gives what its rule says, for any mix of values:
    bool, int64 (text past its range), float64 (numbers, booleans among numbers), else text (lists
    and tables as JSON); an unsigned 64-bit value never stops runs.parquet from being written."""
    import json
    import random

    import pyarrow as pa

    from windquad_cosim.campaign.runner import column_array

    def rule(values):
        present = [v for v in values if v is not None]
        if present and all(isinstance(v, bool) for v in present):
            return pa.array(values, pa.bool_())
        if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            if all(-2 ** 63 <= v <= 2 ** 63 - 1 for v in present):
                return pa.array(values, pa.int64())
            return pa.array([None if v is None else str(v) for v in values])  # exact, never rounded
        if all(isinstance(v, (int, float)) for v in present):
            return pa.array([None if v is None else float(v) for v in values], pa.float64())
        return pa.array([v if v is None or isinstance(v, str) else json.dumps(v, sort_keys=True) for v in values])

    pool = [None, True, False, 0, 1, -5, 2 ** 40, 2 ** 63, 2 ** 64 - 1, -2 ** 63, 1.5, float("nan"), float("inf"),
            "a", "", [1, 2], {"k": 1}, 2.0]
    rng = random.Random(1)
    for _ in range(5000):
        kinds = rng.sample(pool, k=rng.randint(1, 4))
        values = [rng.choice(kinds) for _ in range(rng.randint(0, 6))]
        got, want = column_array(values), rule(values)
        assert got.type == want.type and got.to_pylist().__repr__() == want.to_pylist().__repr__(), values
