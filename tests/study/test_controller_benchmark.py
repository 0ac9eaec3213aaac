"""The controller benchmark (campaign/benchmark.py, study/benchmark.py, `windquad
benchmark`): every controller over the scenarios, one campaign per plant and scenario,
ranked tables with 95 % intervals over the seeds, a figure per scenario, and
--controller adding the user's own."""

from __future__ import annotations

import math
import re

import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.benchmark import benchmark_entries, read_benchmark
from windquad_cosim.campaign.controllers import controller_setting
from windquad_cosim.paths import project_root
from windquad_cosim.study.benchmark import Campaign, interval, scenario_table

EXPERIMENTS = project_root() / "experiments"
SHIPPED = EXPERIMENTS / "controller_benchmark.toml"


@pytest.mark.slow
def test_the_95_percent_interval_is_students_t_over_the_seeds():
    mean, half, n = interval([1.0, 2.0, 3.0, math.nan])
    assert (mean, n) == (2.0, 3)
    assert half == pytest.approx(4.302652729911275 / math.sqrt(3))  # t(0.975, 2) s / sqrt(n), s = 1
    assert math.isnan(interval([5.0])[1]) and interval([])[2] == 0


@pytest.mark.slow
def test_the_shipped_benchmark_covers_the_papers_scenarios_on_both_plants_with_ten_seeds():
    bench = read_benchmark(SHIPPED)
    assert set(bench.plants) == {"kinematic", "vehicle"} and bench.seeds >= 10
    assert [s.name for s in bench.scenarios] == ["line_static", "line_varying", "sinusoid_static",
                                                 "sinusoid_varying", "gust", "dryden"]
    entries = benchmark_entries(bench)
    assert len(entries) == 12
    dryden = next(e for e in entries if e.plant == "vehicle" and e.scenario.name == "dryden")
    assert len(dryden.experiment.runs) == 5 * bench.seeds
    assert {r.values["wind.seed"] for r in dryden.experiment.runs} == set(range(1, bench.seeds + 1))
    spec = dryden.experiment.runs[0].spec  # the twin flies the same controller
    assert spec.components["kinematic_controller"].fmu == spec.components["controller"].fmu
    assert spec.components["wind"].parameters["sigma_u"] == 1.0


def test_a_controller_with_values_of_its_own_gets_a_campaign_of_its_own_per_scenario(tmp_path):
    settings = tmp_path / "tuned.toml"
    settings.write_text('name = "tuned_pid"\nfmu = "@fmus/controller_pid"\n[parameters]\nK_p_x = 2.0\n')
    entries = benchmark_entries(read_benchmark(SHIPPED), [controller_setting(settings)], short=True)
    own = [e for e in entries if e.controllers == ["tuned_pid"]]
    assert len(own) == 6 and all(e.experiment.name.endswith("--tuned_pid") for e in own)
    dryden = next(e for e in own if e.scenario.name == "dryden")
    assert len(dryden.experiment.runs) == 3
    assert dryden.experiment.runs[0].spec.components["controller"].parameters["K_p_x"] == 2.0


def test_a_controller_that_fails_a_seed_ranks_after_every_controller_that_completed_all_its_runs(tmp_path):
    """Its mean is over the seeds it survived: failing the hard seeds must not rank it first."""
    import pandas as pd

    rows = [("steady", s, "completed", 0.30 + 0.01 * s) for s in range(4)]
    rows += [("lucky", s, "completed" if s < 2 else "diverged", 0.10 if s < 2 else math.nan) for s in range(4)]
    rows += [("good", s, "completed", 0.20) for s in range(4)]
    pd.DataFrame(rows, columns=["controller.fmu", "wind.seed", "status", "rms_pos_error_ss"]).assign(
        max_pos_error_ss=1.0).to_parquet(tmp_path / "runs.parquet")
    (tmp_path / "manifest.json").write_text("{}")
    table = scenario_table([Campaign("kinematic", "dryden", "turbulence", tmp_path)])
    assert table["controller"].tolist() == ["good", "steady", "lucky"]
    assert table["rank"].tolist() == [1, 2, 3] and table["failed"].tolist() == [0, 0, 2]
    assert table.loc[2, "rms_pos_error_ss"] == pytest.approx(0.10)  # the mean it has, shown, not ranked on


@pytest.mark.slow
def test_the_benchmark_ranks_every_controller_and_the_users_own_per_scenario(tmp_path):
    small = tmp_path / "bench.toml"
    small.write_text(f"""
[benchmark]
name = "small"
controllers = ["@fmus/controller", "@fmus/controller_nominal"]
seeds = 3
plants = {{ kinematic = "{EXPERIMENTS / 'benchmark' / 'kinematic.toml'}" }}
[[scenario]]
name = "line_static"
title = "line"
[scenario.set]
"master.stop_time" = 8.0
"wind.t_change" = 6.0
[[scenario]]
name = "dryden"
title = "turbulence"
seeds = true
[scenario.set]
"master.stop_time" = 8.0
"wind.sigma_u" = 1.0
"wind.sigma_v" = 1.0
""")
    mine = tmp_path / "ctrl" / "my_ctrl.py"
    mine.parent.mkdir()
    mine.write_text((project_root() / "fmus" / "python" / "controller_py.py").read_text())
    out = windquad("benchmark", small, "--controller", mine, "--out-dir", tmp_path / "res")
    assert out.returncode == 0, out.stderr
    assert "small: 2 campaigns, 12 runs" in out.stdout  # 3 controllers x (1 + 3 seeds): the .py in the sweep
    md = (tmp_path / "res" / "small" / "benchmark.md").read_text()
    line = md[md.index("### line"):md.index("### turbulence")]
    rows = [r for r in line.splitlines() if re.match(r"\| \d \|", r)]
    assert [r.split("|")[2].strip() for r in rows] == sorted(
        ["controller", "controller_nominal", "my_ctrl"], key=lambda n: float(
            next(r for r in rows if r.split("|")[2].strip() == n).split("|")[4]))
    turbulence = md[md.index("### turbulence"):]
    assert turbulence.count(" ± ") >= 6  # RMS and max, three controllers, three seeds each
    figures = sorted(p.name for p in (tmp_path / "res" / "small" / "benchmark_files").glob("*.png"))
    assert figures == ["kinematic_dryden.png", "kinematic_line_static.png"]
