"""`windquad compare` of real campaigns: A, B and B - A with units, a design point that holds
several runs on one side left unpaired and said, and every provenance difference once."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.cli.format import number
from windquad_cosim.cli.main import main
from windquad_cosim.paths import project_root

# its tests share module fixtures that run campaigns: one xdist worker runs them all, so they run once
pytestmark = pytest.mark.xdist_group(__name__)

STRAIGHT = project_root() / "experiments" / "straight_line.toml"


def invoke(*args) -> object:
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="windquad")


def campaign(folder: Path, name: str, values: str, overrides: dict | None = None) -> Path:
    """The straight line for 6 s (past the 5 s transient of the _ss metrics), swept as `values` says."""
    path = folder / f"{name}.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "{name}"\n[master]\nstop_time = 6.0\n'
                    f'[design]\nmethod = "grid"\n[design.values]\n{values}')
    result = run_campaign(load_experiment(path, overrides),
                          CampaignOptions(out_dir=folder / "results", workers=2, progress=False))
    assert result.counts == {"completed": result.total}
    return result.directory


@pytest.fixture(scope="module")
def sides(tmp_path_factory, built_fmus) -> dict[str, Path]:
    """A: sliding on and off at two winds; B: the winds alone, with K_p_x set; C: another controller
    (it has no sliding term, so no controller.sliding column)."""
    for model in ("plant", "wind", "reference", "controller", "controller_pid"):
        built_fmus[(model, "2.0")]
    tmp = tmp_path_factory.mktemp("compare")
    return {"A": campaign(tmp, "with_sliding", '"controller.sliding" = [false, true]\n"wind.w0_x" = [0.0, 2.5]\n'),
            "B": campaign(tmp, "winds", '"wind.w0_x" = [0.0, 2.5, 5.0]\n', {"controller.K_p_x": 1.5}),
            "C": campaign(tmp, "other_controller", '"wind.w0_x" = [0.0, 2.5]\n',
                          {"controller.fmu": "@fmus/controller_pid"})}


def test_two_campaigns_print_a_b_and_b_minus_a_of_each_metric_with_its_unit(sides):
    result = invoke("compare", sides["A"], sides["B"], "--metric", "rms_pos_error_ss", "--metric", "max_heading_rate")
    assert result.exit_code == 0, result.output
    out = result.output
    # B has controller.sliding as its default (on): the points with sliding on pair, two of them
    assert "joined on: controller.sliding, wind.w0_x; 2 shared points, 2 runs only in A, 1 only in B" in out
    assert "rms_pos_error_ss [m]\ncontroller.sliding  wind.w0_x [m/s]  A" in out
    assert "max_heading_rate [rad/s]\n" in out
    ra, rb = pd.read_parquet(sides["A"] / "runs.parquet"), pd.read_parquet(sides["B"] / "runs.parquet")
    a = ra[ra["controller.sliding"] & (ra["wind.w0_x"] == 2.5)].iloc[0]
    b = rb[rb["wind.w0_x"] == 2.5].iloc[0]
    metric = "rms_pos_error_ss"
    line = next(li for li in out.splitlines() if li.startswith("True") and " 2.5 " in li)  # the first table's
    assert line.split()[2:] == [number(a[metric]), number(b[metric]), number(b[metric] - a[metric])]
    assert "rms_pos_error [m]" not in out  # only the metrics asked for


def test_each_provenance_difference_is_listed_once(sides):
    out = invoke("compare", sides["A"], sides["B"]).output
    provenance = out[out.index("provenance:"):].splitlines()
    assert provenance[0] == "provenance: 1 differences"
    assert provenance[1].strip() == "controller.K_p_x: 1.0 -> 1.5 (--set on B)"
    assert "overrides." not in out


def test_a_point_with_several_runs_on_one_side_is_said_and_not_paired(sides):
    result = invoke("compare", sides["A"], sides["C"])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "joined on: wind.w0_x; 0 shared points" in out
    assert ("not paired: 2 points with several runs in A (4 runs), told apart by controller.sliding "
            "(controller.sliding: no such column in B)") in out
    assert "  at wind.w0_x = 0.0\n  at wind.w0_x = 2.5\n" in out
    assert "B - A" not in out  # no row paired by a guess
    assert "controller.fmu: " in out and out.count("controller.fmu: ") == 1


@pytest.mark.slow
def test_joining_on_the_column_that_tells_the_runs_apart_pairs_them(sides):
    out = invoke("compare", sides["A"], sides["B"], "--on", "wind.w0_x").output
    assert ("not paired: 2 points with several runs in A (4 runs), told apart by controller.sliding; "
            "--on wind.w0_x --on controller.sliding pairs them") in out
    out = invoke("compare", sides["A"], sides["B"], "--on", "wind.w0_x", "--on", "controller.sliding").output
    assert "joined on: wind.w0_x, controller.sliding; 2 shared points" in out and "not paired" not in out
    result = invoke("compare", sides["A"], sides["B"], "--on", "controller.no_such")
    assert result.exit_code == 1 and "no column controller.no_such to join on" in result.output
    result = invoke("compare", sides["A"], sides["B"], "--metric", "no_such_metric")
    assert result.exit_code == 2 and "no_such_metric: not a metric both sides have" in result.output


def test_two_runs_print_one_line_per_metric_with_its_unit(sides):
    ids = pd.read_parquet(sides["A"] / "runs.parquet").run_id.tolist()
    out = invoke("compare", f"{sides['A']}:{ids[0]}", f"{sides['A']}:{ids[1][:8]}").output
    assert out.splitlines()[2].split() == ["metric", "unit", "A", "B", "B", "-", "A"]
    assert any(li.split()[:2] == ["rms_pos_error_ss", "m"] for li in out.splitlines())
