"""The campaign report and its figures on a real grid campaign: a 2-D map per metric with a
labelled colour bar, linked keys as one axis, the best, median and worst runs by the tracking
error, a long flat trajectory drawn so that its deviation shows, legends outside the data, one
legend per multi-run figure, codes by name, units from the field metadata, and the
reproduction's sentence only where it is true."""

from __future__ import annotations

import re

import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.results_folder import ResultsFolder
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.paths import project_root
from windquad_cosim.study.axes import design_axes
from windquad_cosim.study.figures import chatter_figure, overlay_figure, plane_figure, run_figure
from windquad_cosim.study.maps import map_axes, map_figure
from windquad_cosim.study.report import write_report
from windquad_cosim.study.selection import representative
from windquad_cosim.study.units import column_codes, column_units, value_name

# its tests share module fixtures that run campaigns: one xdist worker runs them all, so they run once
pytestmark = pytest.mark.xdist_group(__name__)

EXPERIMENTS = project_root() / "experiments"
# a user's grid, named like a reproduction campaign: two keys, the wind a pair, K_s_y linked to K_s_x
GRID = f'''extends = "{EXPERIMENTS / "straight_line.toml"}"
[campaign]
name = "robustness_wind"
[master]
stop_time = 6.0
[design]
method = "grid"
[design.values]
"wind.w0_x+wind.w0_y" = [[0.0, 0.0], [0.0, 3.0], [-3.0, 0.0]]
"controller.K_s_x" = [0.0, 2.0]
[design.links]
"controller.K_s_y" = "controller.K_s_x"
'''


@pytest.fixture(scope="module")
def grid(tmp_path_factory, built_fmus) -> dict:
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]
    tmp = tmp_path_factory.mktemp("grid")
    (tmp / "grid.toml").write_text(GRID)
    folder = run_campaign(load_experiment(tmp / "grid.toml"),
                          CampaignOptions(out_dir=tmp / "results", workers=2, progress=False)).directory
    return {"dir": folder, "runs": pd.read_parquet(folder / "runs.parquet")}


@pytest.fixture(scope="module")
def report(grid) -> dict:
    """The grid's report (its maps and figures take seconds to draw)."""
    md, html = write_report(grid["dir"])
    return {**grid, "md": md.read_text(), "html": html.read_text()}


def _series(folder, run_id: str) -> pd.DataFrame:
    return ResultsFolder(folder).series_frame(run_id)


def _legends_outside(fig) -> list[str]:
    """The axes whose legend overlaps their own data area."""
    FigureCanvasAgg(fig).draw()
    bad = []
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is not None and legend.get_window_extent().overlaps(ax.get_window_extent()):
            bad.append(ax.get_title())
    return bad


@pytest.mark.slow
def test_a_two_key_grid_gets_a_map_per_metric_with_a_labelled_colour_bar(report):
    md = report["md"]
    assert "## Maps over the grid" in md
    maps = re.findall(r"\(report_files/map_\d\d_(\w+)\.png\)", md)
    assert "rms_pos_error" in maps and "max_pos_error_ss" in maps and len(maps) == len(set(maps)) >= 6


def test_a_map_puts_the_design_points_in_cells_under_a_labelled_colour_bar(grid):
    runs, manifest = grid["runs"], ResultsFolder(grid["dir"]).manifest()
    axes = design_axes(manifest, runs, manifest["swept"], column_units(grid["dir"]))
    x, y, facet, rest = map_axes(axes, runs)
    assert (x.columns, y.columns, facet, rest) == (["wind.w0_x", "wind.w0_y"], ["controller.K_s_x"], None, [])
    fig = map_figure(runs, x, y, facet, "rms_pos_error", "rms_pos_error [m]")
    bar = fig.axes[-1]
    assert bar.get_ylabel() == "rms_pos_error [m]"
    panel = fig.axes[0]
    assert [t.get_text() for t in panel.get_xticklabels()] == ["(0, 0)", "(0, 3)", "(-3, 0)"]  # design order
    assert panel.get_ylabel() == "controller.K_s_x (= controller.K_s_y) [m/s]"
    cells = sorted(float(t.get_text()) for t in panel.texts)  # each cell's value written in it
    assert cells == sorted(float(f"{v:.3g}") for v in runs["rms_pos_error"])


@pytest.mark.slow
def test_linked_keys_are_one_axis_not_two_blocks(report):
    md = report["md"]
    headings = re.findall(r"^### (.+)$", md.split("## Metrics against")[1].split("## Selected")[0], re.M)
    assert sorted(headings) == ["(wind.w0_x, wind.w0_y)", "controller.K_s_x (= controller.K_s_y)"]  # not K_s_y
    assert "`(wind.w0_x, wind.w0_y)`" in md.split("swept parameters: ")[1].splitlines()[0]


def test_representative_runs_spread_over_the_ranking_however_many_there_are(grid):
    runs = grid["runs"]
    ranked = runs.sort_values("rms_pos_error_ss")["run_id"].tolist()
    assert representative(runs, "rms_pos_error_ss", 3) == [(ranked[0], "best"), (ranked[2], "median"),
                                                           (ranked[-1], "worst")]  # 6 runs: round(2.5) = 2
    assert representative(runs, "rms_pos_error_ss", 1) == [(ranked[2], "median")]
    assert representative(runs.head(1), "rms_pos_error_ss", 3) == [(runs.run_id[0], "the only one")]
    assert representative(runs, "rms_pos_error_ss", 0) == []
    assert [p for _, p in representative(runs, "rms_pos_error_ss", 5)] == [
        "best", "25th percentile", "median", "75th percentile", "worst"]


def test_a_percentile_place_reads_as_english(grid):
    """Eight runs spread over eighteen: 14th, 29th, 43rd, 57th, 71st, 86th (not 43th, 71th)."""
    runs = pd.concat([grid["runs"]] * 3, ignore_index=True).assign(
        run_id=lambda r: [f"{i:016x}" for i in range(len(r))], rms_pos_error_ss=lambda r: range(len(r)))
    assert [p for _, p in representative(runs, "rms_pos_error_ss", 8)] == [
        "best", "14th percentile", "29th percentile", "43rd percentile", "57th percentile", "71st percentile",
        "86th percentile", "worst"]


@pytest.mark.slow
def test_the_runs_shown_are_the_best_the_median_and_the_worst_by_the_tracking_error(report):
    ranked = report["runs"].sort_values("rms_pos_error_ss")["run_id"].tolist()  # six runs
    md = report["md"]
    shown = re.findall(r"^- run id: (\w+)$", md.split("## Selected runs")[1], re.M)
    assert shown == [ranked[0], ranked[round(0.5 * 5)], ranked[-1]]
    places = re.findall(r"^### (best|median|worst): ", md.split("## Selected runs")[1], re.M)
    assert places == ["best", "median", "worst"]
    assert "chosen by it: best, median, worst (lowest is best)" in md


@pytest.mark.slow
def test_a_long_flat_trajectory_is_drawn_not_to_scale_and_says_so_beside_the_plane_error(grid):
    df = _series(grid["dir"], grid["runs"]["run_id"].iloc[0])
    assert df["plant.x"].max() - df["plant.x"].min() > 20 * (df["plant.y"].max() - df["plant.y"].min())
    fig = run_figure(df, "a run", 50.0, "")
    trajectory, plane = fig.axes[0], fig.axes[1]
    assert trajectory.get_title() == "trajectory in the plane (axes not to scale)"
    assert trajectory.get_ylabel() == "y (north) [m], not to scale with x"
    assert trajectory.get_aspect() == "auto" and plane.get_aspect() == 1.0  # the error at its own, equal scale
    assert plane.get_title().startswith("position error in the plane")
    assert _legends_outside(fig) == []


def test_several_runs_share_one_legend_outside_the_data(grid):
    series = {rid[:8]: _series(grid["dir"], rid) for rid in grid["runs"]["run_id"][:3]}
    fig = overlay_figure(series, "three runs")
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["reference", *series]
    fig = plane_figure(series, "fig. 12 style")
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    assert fig.axes[0].get_title() == "trajectory (axes not to scale)"


def test_the_sign_and_tanh_panels_share_one_y_scale_and_say_so(grid):
    ids = grid["runs"]["run_id"]
    a, b = _series(grid["dir"], ids.iloc[0]), _series(grid["dir"], ids.iloc[-1])
    a, b = (df.assign(time=df["time"] + 30.0) for df in (a, b))  # the figure's window is 30-35 s
    fig = chatter_figure(a, b)
    FigureCanvasAgg(fig).draw()
    assert fig.axes[0].get_ylim() == fig.axes[1].get_ylim()
    assert "the same y scale" in fig.get_suptitle()


def test_integer_codes_are_named_from_the_field_metadata(grid):
    codes = column_codes(grid["dir"])
    assert codes["reference.shape"] == {0: "line", 1: "sinusoid", 2: "circle", 3: "figure-eight"}
    assert codes["controller.discretisation"] == {0: "sample and hold", 1: "mid-step"}
    assert value_name("controller.discretisation", 1, codes) == "discretisation = mid-step"
    assert value_name("master.algorithm", "jacobi", codes) == "jacobi"
    runs = grid["runs"]  # a design axis of a code shows its names, in code order (maps, metric figures)
    manifest = {"experiment_data": {"design": {"values": {"reference.shape": [0]}}}}
    (axis,) = design_axes(manifest, runs, ["reference.shape"], column_units(grid["dir"]), codes)
    assert set(axis.labels(runs)) == {"line"} and axis.order == ["line", "sinusoid", "circle", "figure-eight"]


@pytest.mark.slow
def test_the_run_table_scrolls_sideways(report):
    html = report["html"]
    assert ".table-wrap { overflow-x: auto; }" in html
    assert html.count('<div class="table-wrap"><table>') == html.count("<table>")


@pytest.mark.slow
def test_a_users_campaign_named_like_the_reproductions_does_not_claim_to_be_part_of_it(report):
    assert "paper reproduction" not in report["md"]


@pytest.mark.slow
def test_the_reproductions_experiment_changed_by_set_says_it_is_not_the_reproductions_run(tmp_path, built_fmus):
    folder = run_campaign(load_experiment(EXPERIMENTS / "paper_straight_line.toml", {"master.stop_time": 6.0}),
                          CampaignOptions(out_dir=tmp_path, workers=2, progress=False)).directory
    md = write_report(folder, selected=0)[0].read_text()
    assert ("This campaign runs the paper reproduction's experiment `experiments/paper_straight_line.toml`, "
            "changed here (`master.stop_time = 6.0`)") in md
    assert "This campaign is part of the paper reproduction" not in md


def test_a_metrics_only_campaign_says_once_that_it_keeps_no_series(tmp_path, ishigami_fmu):
    from tests.campaign.test_metrics_only import experiment as metrics_only_experiment

    path = metrics_only_experiment(tmp_path, ishigami_fmu, 3)  # three runs, series = false
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "res", workers=1,
                                                                 progress=False))
    md = write_report(result.directory)[0].read_text()
    selected = md[md.index("## Selected runs"):]
    assert selected.count("keeps no time series") == 1
    assert "No figure: no time series recorded" not in md
    assert selected.count("run id: ") == 3  # each run still named with its values
