"""The campaign report on a synthetic results directory laid out as the campaign
runner writes it (runs.parquet, manifest.json, timeseries/<run_id>.parquet)."""

from __future__ import annotations

import base64
import json
import re
import sys

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from windquad_cosim.campaign.metrics import METRIC_NAMES, compute_metrics
from windquad_cosim.cli.main import run
from windquad_cosim.cli.report import report
from windquad_cosim.errors import StudyError
from windquad_cosim.study.report import MAIN_METRICS, write_report

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SWEPT = ["controller.sliding", "controller.K_s_x"]
FAILED_MESSAGE = "|x| > 1e6 m at t=3.21 s"
MAPS = len(MAIN_METRICS)  # a grid of two keys: a 2-D map per main metric


def series(run_id: str, k_s: float, sliding: bool, stop: float = 10.0, partial: bool = False) -> pd.DataFrame:
    t = np.arange(0.0, stop + 1e-9, 0.05)
    xd, yd = 12.0 * t, np.zeros_like(t)
    decay = np.exp(-t / (1.0 + k_s))
    x, y = xd + 0.3 * decay * np.sin(t), yd + decay + (0.0 if sliding else 0.05 * np.sin(3 * t))
    wx = np.where(t < 5.0, 2.5, -3.0)
    psi = 0.2 * decay * np.cos(2 * t) + (2 * np.pi if sliding else 0.0)  # continuous, not wrapped
    df = pd.DataFrame({
        "run_id": run_id, "time": t, "plant.x": x, "plant.y": y, "plant.psi": psi,
        "plant.r": np.gradient(psi, t), "plant.vx": np.gradient(x, t), "plant.vy": np.gradient(y, t),
        "reference.x_d": xd, "reference.y_d": yd, "wind.wind_x": wx, "wind.wind_y": -2.0 + 0 * t,
        "controller.w_hat_x": wx * (1 - decay), "controller.w_hat_y": -2.0 * (1 - decay),
        "controller.v_q": 12.0 + decay, "controller.tau_psi": np.clip(-40 * decay * np.sin(5 * t), -50, 50),
        "controller.psi_d": psi + 0.05 * decay, "controller.e_r": 0.5 * np.gradient(psi, t),
    })
    if partial:  # a failed run's partial file: fewer rows, some series missing
        df = df.iloc[: len(df) // 3].drop(columns=["controller.w_hat_x", "controller.w_hat_y"])
    return df


def make_results(root, selected_runs=None, with_manifest=True):
    """Four runs: three completed with series, one diverged with none."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "timeseries").mkdir()
    design = [(False, 0.5), (False, 2.0), (True, 2.0), (True, 0.5)]
    rows = []
    for i, (sliding, k_s) in enumerate(design):
        run_id = f"{i:x}" * 2 + "0123456789abcd"[: 14]
        failed = i == 3
        row = {"run_id": run_id, "index": i, "status": "diverged" if failed else "completed",
               "message": FAILED_MESSAGE if failed else "", "replicate": 0,
               "wall_time_s": 0.5, "setup_s": 0.1, "init_s": 0.05, "step_s": 0.3, "write_s": 0.05,
               "controller.sliding": sliding, "controller.K_s_x": k_s, "controller.K_p": 1.0,
               "wind.a_x": 1.0, "master.step": 0.01,
               "controller.fmu": "controller.fmu", "controller.fmu_sha256": "ab" * 32}
        if failed:
            row.update({m: np.nan for m in METRIC_NAMES})
        else:
            df = series(run_id, k_s, sliding)
            df.to_parquet(root / "timeseries" / f"{run_id}.parquet", index=False)
            row.update(compute_metrics(df))
        rows.append(row)
    runs = pd.DataFrame(rows)
    runs.to_parquet(root / "runs.parquet", index=False)
    if with_manifest:
        manifest = {"campaign": "synthetic", "description": "A synthetic campaign for the report test.",
                    "experiment": "experiments/synthetic.toml", "swept": SWEPT,
                    "started": "2024-01-01T00:00:00", "finished": "2024-01-01T00:01:00", "host": "testhost",
                    "git_revision": "deadbeef", "versions": {"windquad-cosim": "0.1.0"},
                    "fmus": {"controller": {"path": "controller.fmu", "sha256": "ab" * 32}},
                    "counts": {"completed": 3, "diverged": 1}}
        if selected_runs is not None:
            manifest["selected_runs"] = selected_runs
        (root / "manifest.json").write_text(json.dumps(manifest))
    return runs


def images(page: str) -> list[str]:
    return re.findall(r'<img [^>]*src="([^"]*)"', page)


@pytest.mark.slow
def test_report_files_self_contained_and_complete(tmp_path):
    runs = make_results(tmp_path / "res")
    md_path, html_path = write_report(tmp_path / "res")
    assert md_path == tmp_path / "res" / "report.md" and md_path.is_file()
    assert html_path == tmp_path / "res" / "report.html" and html_path.is_file()
    page, md = html_path.read_text(), md_path.read_text()

    # nothing outside the page
    assert 'src="http' not in page and "<script" not in page and "<link" not in page
    srcs = images(page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    # a 2 x 2 grid -> a map per main metric; 2 swept parameters -> 2 metric figures; the best, the median
    # and the worst of the 3 completed runs -> 3 run figures
    assert len(srcs) == MAPS + 2 + 3
    png = base64.b64decode(srcs[0].split(",", 1)[1])
    assert png.startswith(PNG_SIGNATURE)
    assert len(re.findall(r"!\[[^\]]*\]\(report_files/[^)]+\.png\)", md)) == MAPS + 2 + 3

    for text in (page, md):
        for rid in runs["run_id"]:
            assert rid in text
        for metric in MAIN_METRICS:
            assert metric in text
        assert "windquad run-campaign experiments/synthetic.toml" in text
        assert "3 completed" in text and "1 diverged" in text
    assert FAILED_MESSAGE in page.replace("&gt;", ">")
    assert FAILED_MESSAGE.replace("|", "\\|") in md
    assert "`controller.sliding`" in md and "`controller.K_s_x`" in md
    # the run table: bools and floats formatted compactly
    failed_id = runs["run_id"].iloc[3]
    line = next(li for li in md.splitlines() if li.startswith(f"| {failed_id} | diverged"))
    assert "| true | 0.5 |" in line


@pytest.mark.slow
def test_manifest_selected_runs_honoured(tmp_path):
    res = tmp_path / "res"
    runs = make_results(res, selected_runs=None)
    ids = list(runs["run_id"])
    manifest = json.loads((res / "manifest.json").read_text())
    manifest["selected_runs"] = [ids[2], ids[3]]  # one completed, the failed one without series
    (res / "manifest.json").write_text(json.dumps(manifest))
    md_path, html_path = write_report(res, selected=4)  # the manifest's list wins
    md = md_path.read_text()
    assert f"- run id: {ids[2]}" in md and f"- run id: {ids[3]}" in md  # headed by controller + condition
    assert f"run id: {ids[0]}" not in md and f"run id: {ids[1]}" not in md
    assert "No figure: no time series recorded" in md
    assert sorted(p.name for p in (res / "report_files").glob("run_*.png")) == [f"run_{ids[2]}.png"]
    assert len(images(html_path.read_text())) == MAPS + 2 + 1


@pytest.mark.slow
def test_selected_count_and_partial_series(tmp_path):
    res = tmp_path / "res"
    runs = make_results(res)
    failed_id = runs["run_id"].iloc[3]
    series(failed_id, 0.5, True, partial=True).to_parquet(res / "timeseries" / f"{failed_id}.parquet")
    _, html_path = write_report(res, selected=1)
    assert len(images(html_path.read_text())) == MAPS + 2 + 1
    median = runs[runs.status == "completed"].sort_values("rms_pos_error_ss").run_id.iloc[1]  # of three
    assert sorted(p.name for p in (res / "report_files").glob("run_*.png")) == [f"run_{median}.png"]

    manifest = json.loads((res / "manifest.json").read_text())
    manifest["selected_runs"] = [failed_id]
    (res / "manifest.json").write_text(json.dumps(manifest))
    md_path, _ = write_report(res)  # a partial file is drawn as far as it goes; stale figures removed
    assert sorted(p.name for p in (res / "report_files").glob("run_*.png")) == [f"run_{failed_id}.png"]
    assert "No figure" not in md_path.read_text()


@pytest.mark.slow
def test_without_manifest_swept_from_varying_columns(tmp_path):
    make_results(tmp_path / "res", with_manifest=False)
    md_path, html_path = write_report(tmp_path / "res", selected=0)
    md = md_path.read_text()
    assert "`controller.sliding`" in md and "`controller.K_s_x`" in md and "`wind.a_x`" not in md
    assert len(images(html_path.read_text())) == MAPS + 2


def test_main_metrics_are_metrics():
    assert set(MAIN_METRICS) <= set(METRIC_NAMES)


def test_missing_runs_parquet_is_a_clear_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(StudyError, match="runs.parquet"):
        write_report(tmp_path / "empty")
    with pytest.raises(StudyError, match="nowhere: no such results directory"):
        write_report(tmp_path / "nowhere")


def test_malformed_input_names_the_file_and_column(tmp_path):
    res = tmp_path / "res"
    runs = make_results(res)
    (res / "manifest.json").write_text("{not json")
    with pytest.raises(StudyError, match=r"manifest\.json: not valid JSON"):
        write_report(res)
    (res / "manifest.json").write_text("[]")
    with pytest.raises(StudyError, match=r"manifest\.json: expected a JSON object"):
        write_report(res)
    runs.drop(columns=["status"]).to_parquet(res / "runs.parquet", index=False)
    with pytest.raises(StudyError, match=r"runs\.parquet: missing column\(s\) status"):
        write_report(res)


@pytest.mark.slow
def test_cli_report(tmp_path, monkeypatch, capsys):
    make_results(tmp_path / "res")
    result = CliRunner().invoke(report, [str(tmp_path / "res"), "--selected", "2"])
    assert result.exit_code == 0, result.output
    assert "report.html" in result.output
    assert len(images((tmp_path / "res" / "report.html").read_text())) == MAPS + 2 + 2
    (tmp_path / "empty").mkdir()  # through the installed entry point, which reports a StudyError
    monkeypatch.setattr(sys, "argv", ["windquad", "report", str(tmp_path / "empty")])
    with pytest.raises(SystemExit) as stopped:
        run()
    assert stopped.value.code != 0 and "runs.parquet" in capsys.readouterr().err


def test_a_comparison_cell_says_how_many_of_its_runs_failed_and_takes_the_median_of_the_others():
    """A controller that diverges in a condition shows the median of the runs it completed, and says
    how many it lost, rather than looking as good as one that completed them all."""
    from windquad_cosim.study.report import comparison_table

    runs = pd.DataFrame({"controller.fmu": ["build/a.fmu"] * 4 + ["build/b.fmu"] * 4,
                         "wind.w0_x": [0.0, 0.0, 3.0, 3.0] * 2,
                         "status": ["completed"] * 3 + ["diverged"] + ["completed"] * 2 + ["diverged"] * 2,
                         "rms_pos_error": [0.1, 0.3, 0.5, np.nan, 0.2, 0.4, np.nan, np.nan]})
    columns, rows = comparison_table(runs, "controller.fmu", ["wind.w0_x"], "rms_pos_error")
    assert columns == ["w0_x=0", "w0_x=3"]
    assert rows == [["a", "0.2", "0.5 (1 of 2 failed)"], ["b", "0.3", "- (2 of 2 failed)"]]
