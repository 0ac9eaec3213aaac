"""The commands around a campaign's results: simulate --out by extension, export (CSV
round trip), plot, compare, reports drawn again only when their inputs change, one
problem listed once for many runs, progress in a log, `make fmus` quiet, Ctrl-C under
Dask, the analysis notebook, and the reports as a browser shows them."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from tests.support.browser import screenshot
from tests.support.signals import default_sigint
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.formats import read_table, sidecar
from windquad_cosim.campaign.progress import Progress
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.cli.main import main
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.paths import project_root

REPO = project_root()
STRAIGHT = REPO / "experiments" / "straight_line.toml"
PNG = b"\x89PNG\r\n\x1a\n"
WINDQUAD = [sys.executable, "-m", "windquad_cosim"]


def invoke(*args) -> object:
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="windquad")


def small_comparison(folder: Path, name: str = "small_comparison", extra: str = "") -> Path:
    """Two controllers x two static winds, 8 s (past the 5 s transient of the _ss metrics): four runs."""
    path = folder / f"{name}.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "{name}"\n[master]\nstop_time = 8.0\n{extra}'
                    '[design]\nmethod = "grid"\n[design.values]\n'
                    '"controller.fmu" = ["@fmus/controller", "@fmus/controller_nominal"]\n'
                    '"wind.w0_x" = [0.0, 2.5]\n')
    return path


@pytest.fixture(scope="module")
def campaign(tmp_path_factory, built_fmus) -> Path:
    for model in ("plant", "wind", "reference", "controller", "controller_nominal"):
        built_fmus[(model, "2.0")]
    tmp = tmp_path_factory.mktemp("commands")
    result = run_campaign(load_experiment(small_comparison(tmp)),
                          CampaignOptions(out_dir=tmp / "results", workers=2, progress=False))
    assert result.counts == {"completed": 4}
    return result.directory


# ----------------------------------------------------------------------------- formats and export

def test_simulate_refuses_an_unknown_extension_before_simulating(tmp_path):
    result = invoke("simulate", STRAIGHT, "--out", tmp_path / "series.txt")
    assert result.exit_code == 2
    assert "'--out'" in result.output and ".parquet, .csv, .feather, .arrow" in result.output
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["series.csv", "series.feather", "series.arrow", "series.parquet"])
def test_simulate_writes_the_format_of_the_extension(tmp_path, name, built_fmus):
    out = tmp_path / name
    result = invoke("simulate", STRAIGHT, "--stop-time", "2", "--out", out)
    assert result.exit_code == 0, result.output
    head = out.read_bytes()[:8]
    if name.endswith(".csv"):
        assert head.startswith(b'"time"') and json.loads(sidecar(out).read_text())["columns"]
    elif name.endswith(".parquet"):
        assert head.startswith(b"PAR1")
    else:
        assert head.startswith(b"ARROW1")
        assert b"windquad.fmus" in b"".join(read_table(out).schema.metadata)  # provenance kept
    assert read_table(out).num_rows == 41  # 2 s recorded every 0.05 s


@pytest.mark.slow
def test_export_csv_reads_back_exactly(campaign, tmp_path):
    result = invoke("export", campaign, "--format", "csv", "--out", tmp_path / "csv")
    assert result.exit_code == 0, result.output
    stored = pd.read_parquet(campaign / "runs.parquet")
    again = pd.read_csv(tmp_path / "csv" / "runs.csv")
    assert list(again.run_id) == list(stored.run_id)
    for col in ("rms_pos_error", "wind.w0_x", "master.step"):
        assert (again[col].to_numpy() == stored[col].to_numpy()).all(), col
    for rid in stored.run_id:
        a = pq.read_table(campaign / "timeseries" / f"{rid}.parquet").to_pandas()
        b = pd.read_csv(tmp_path / "csv" / "timeseries" / f"{rid}.csv")
        assert list(b.columns) == list(a.columns)
        for col in a.columns:  # every value, time included, bit for bit (a controller without an estimate: NaN)
            assert np.array_equal(b[col].to_numpy(), a[col].to_numpy(), equal_nan=a[col].dtype.kind == "f"), (rid, col)
        assert (b.time == 1.5).sum() == 1
        units = {c["column"]: c["unit"] for c in json.loads(sidecar(tmp_path / "csv" / "timeseries" / f"{rid}.csv")
                                                            .read_text())["columns"]}
        assert units["plant.x"] == "m" and units["time"] == "s"


def test_export_chosen_runs_as_parquet(campaign, tmp_path):
    ids = pd.read_parquet(campaign / "runs.parquet").run_id.tolist()
    result = invoke("export", campaign, "--format", "parquet", "--runs", f"{ids[0][:6]},{ids[2]}",
                    "--out", tmp_path / "pq")
    assert result.exit_code == 0, result.output
    assert pd.read_parquet(tmp_path / "pq" / "runs.parquet").run_id.tolist() == [ids[0], ids[2]]
    assert sorted(p.stem for p in (tmp_path / "pq" / "timeseries").glob("*.parquet")) == sorted([ids[0], ids[2]])
    bad = invoke("export", campaign, "--runs", "zzzz", "--out", tmp_path / "bad")
    assert bad.exit_code == 1 and "no run with id 'zzzz'" in bad.output


# ----------------------------------------------------------------------------- plot and compare

@pytest.mark.slow
def test_plot_by_metric_and_by_variable(campaign, tmp_path):
    runs = pd.read_parquet(campaign / "runs.parquet")
    best = runs.sort_values("rms_pos_error_ss").run_id.tolist()
    result = invoke("plot", campaign, "--best", "rms_pos_error_ss", "--count", "2", "--out", tmp_path / "best.png")
    assert result.exit_code == 0, result.output
    assert f"runs: {best[0]}, {best[1]}" in result.output
    assert (tmp_path / "best.png").read_bytes().startswith(PNG) and (tmp_path / "best.png").stat().st_size > 20_000
    result = invoke("plot", campaign, best[-1][:6], "--worst", "rms_pos_error_ss", "--out", tmp_path / "one.pdf")
    assert result.exit_code == 0 and f"runs: {best[-1]}\n" in result.output  # the same run once
    assert (tmp_path / "one.pdf").read_bytes().startswith(b"%PDF")
    result = invoke("plot", campaign, "--var", "plant.x", "--var", "controller.tau_psi", "--out", tmp_path / "v.svg")
    assert result.exit_code == 0 and b"<svg" in (tmp_path / "v.svg").read_bytes()[:400]
    assert invoke("plot", campaign, "--best", "no_such_metric").exit_code == 1
    assert invoke("plot", campaign, "--out", tmp_path / "x.gif").exit_code == 2


@pytest.mark.slow
def test_compare_two_runs_and_two_campaigns(campaign, tmp_path):
    ids = pd.read_parquet(campaign / "runs.parquet").run_id.tolist()
    result = invoke("compare", f"{campaign}:{ids[0]}", f"{campaign}:{ids[2][:8]}", "--out", tmp_path / "pair.png")
    assert result.exit_code == 0, result.output
    assert "rms_pos_error_ss" in result.output and "fmus.controller:" in result.output  # another controller FMU
    assert (tmp_path / "pair.png").read_bytes().startswith(PNG)
    other = run_campaign(load_experiment(small_comparison(tmp_path), {"controller.K_p_x": 1.5}),
                         CampaignOptions(out_dir=tmp_path / "b", workers=2, progress=False)).directory
    result = invoke("compare", campaign, other)
    assert result.exit_code == 0, result.output
    assert "joined on: controller.fmu, wind.w0_x; 4 shared points, 0 runs only in A, 0 only in B" in result.output
    assert "controller.K_p_x: 1.0 -> 1.5 (--set on B)" in result.output
    assert invoke("compare", campaign, tmp_path / "nowhere").exit_code == 2


# ----------------------------------------------------------------------------- reports drawn only when needed

@pytest.mark.slow
def test_reports_are_drawn_again_only_when_their_inputs_change(campaign, tmp_path):
    from windquad_cosim.study.updates import update_report

    folder = tmp_path / "copy"
    shutil.copytree(campaign, folder)
    _, html, drawn = update_report(folder)
    assert drawn and (folder / "report.inputs.json").is_file()
    assert not update_report(folder)[2]
    manifest = json.loads((folder / "manifest.json").read_text())  # a run-campaign that ran nothing
    manifest["invocations"].append({**manifest["invocations"][-1], "ran": [], "started": "later", "finished": "x"})
    manifest.update(started="later", finished="x", command="windquad run-campaign again --workers 1")
    (folder / "manifest.json").write_text(json.dumps(manifest))
    assert not update_report(folder)[2]
    assert update_report(folder, selected=1)[2]  # another option
    assert update_report(folder, selected=1, force=True)[2]
    html.unlink()
    assert update_report(folder, selected=1)[2]  # a missing report is drawn
    runs = pd.read_parquet(folder / "runs.parquet")
    runs.loc[0, "rms_pos_error"] = 99.0
    runs.to_parquet(folder / "runs.parquet")
    assert update_report(folder, selected=1)[2]
    out = invoke("report", folder, "--selected", "1")
    assert out.exit_code == 0 and "up to date" in out.output


# ----------------------------------------------------------------------------- conventions

def test_a_problem_of_every_run_is_listed_once_with_the_runs(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'extends = "{STRAIGHT}"\n[components.controller.parameters]\nK_px = 1.0\n'
                   '[design]\nmethod = "grid"\n[design.values]\n"wind.w0_x" = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]\n')
    with pytest.raises(SystemDescriptionError) as err:
        load_experiment(bad)
    assert err.value.problems == ["in runs 0-5 (all 6): component 'controller' parameter K_px: controller.fmu "
                                  "has no variable 'K_px' (did you mean 'K_p_x'?)"]


def test_progress_in_a_log_is_a_line_every_ten_percent_at_most_one_per_interval():
    log = io.StringIO()
    bar = Progress(total=156, desc="c", unit="run", stream=log, interval=0.0)
    assert not bar.tty
    for _ in range(156):
        bar.set_postfix(failed=0)
        bar.update(1)
    bar.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 10 and "\r" not in log.getvalue()
    assert lines[-1].startswith("c: 156/156 runs (100%), 0 failed, ")
    assert lines[-1].endswith(" s so far, about 0 s left")
    quiet = io.StringIO()  # a task shorter than the interval prints nothing: its command's own line says it
    short = Progress(total=156, desc="c", unit="run", stream=quiet)
    for _ in range(156):
        short.update(1)
    assert quiet.getvalue() == ""


@pytest.mark.slow
def test_make_fmus_is_quiet_when_everything_is_up_to_date():
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    env = {k: v for k, v in os.environ.items() if not k.startswith("MAKE")}
    subprocess.run(["make", "--no-print-directory", "fmus"], cwd=REPO, capture_output=True, env=env, check=True)
    again = subprocess.run(["make", "--no-print-directory", "fmus"], cwd=REPO, capture_output=True, text=True,
                           env=env, check=True)
    assert again.stdout == "" and again.stderr == ""


@pytest.mark.slow
def test_ctrl_c_under_dask_is_one_clean_line(tmp_path, built_fmus):
    pytest.importorskip("distributed")
    experiment = tmp_path / "long.toml"  # enough runs to be interrupted in the middle
    experiment.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "long"\n[design]\nmethod = "grid"\n'
                          '[design.values]\n"wind.w0_x" = [' + ", ".join(f"{0.05 * i:.2f}" for i in range(80))
                          + "]\n")
    proc = subprocess.Popen([*WINDQUAD, "run-campaign", str(experiment), "--executor", "dask", "--workers", "2",
                             "--out-dir", str(tmp_path / "out")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,  # its own group: Ctrl-C reaches every process of it
                            preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + 90
        journal = tmp_path / "out" / "long" / "runs"
        while time.monotonic() < deadline and not (journal.is_dir() and any(journal.glob("*.json"))):
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.1)  # the cluster is up once a run has finished
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "WARNING" not in err
    said = [line for line in err.strip().splitlines() if line and not re.match(r"\S+: \d+/\d+ runs \(", line)]
    assert len(said) <= 2, err  # progress lines aside: one line, not tracebacks
    assert "interrupted: finished runs are kept" in err


# ----------------------------------------------------------------------------- the notebook

@pytest.mark.slow
def test_the_analysis_notebook_runs_on_a_small_campaign(campaign, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    path = REPO / "examples" / "analysis.ipynb"
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") and not c.get("execution_count") for c in nb.cells if c.cell_type == "code"), \
        "commit the notebook without outputs"
    os.environ["WINDQUAD_RESULTS"] = str(campaign)
    try:
        nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        del os.environ["WINDQUAD_RESULTS"]
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 2  # the paper's figures
    text = "".join(o.get("text", "") + o.get("data", {}).get("text/plain", "") for o in outputs)
    assert "controller_nominal minus controller" in text


# ----------------------------------------------------------------------------- as a browser shows them

@pytest.mark.slow
def test_the_comparison_report_in_a_browser(campaign, tmp_path):
    from windquad_cosim.study.updates import update_report

    _, html, _ = update_report(campaign)
    png = screenshot(html, tmp_path / "report.png")
    assert png.startswith(PNG) and len(png) > 100_000  # text, tables and figures, not a blank page
    page = html.read_text()
    assert "Comparison of the controllers<" in page and "`" not in page.split("<body>")[1].split("<pre>")[0]
    assert "w0_x=0" in page and "<th>controller_nominal</th>" not in page  # conditions named; FMUs as rows
    assert "windquad rerun" in page
