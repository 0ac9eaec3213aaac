"""What a hostile review of the whole tool found, each kept fixed: results never overwritten
or deleted outside what the README says, links never followed out of a results folder,
aliased inputs refused, damaged series rerun, our own SSP annotation read whole, and
clear errors where there were tracebacks."""

from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from tests.support.cli_run import windquad
from tests.support.signals import default_sigint
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.rerun import rerun
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import CampaignError, SystemDescriptionError, WindquadError
from windquad_cosim.master.system.description import load_system
from windquad_cosim.paths import built_fmu, project_root

REPO_ROOT = project_root()
STRAIGHT = REPO_ROOT / "experiments" / "straight_line.toml"


@pytest.fixture(scope="module", autouse=True)
def project_fmus(built_fmus):
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]


def small(tmp_path: Path, name: str = "c1", values: str = "[1.0, 2.0]") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "{name}"\n[master]\nstop_time = 2.0\n'
                    f'[design]\nmethod = "grid"\n[design.values]\n"controller.K_p_x" = {values}\n')
    return path


def campaign(tmp_path: Path, out: str = "res", **kw) -> Path:
    result = run_campaign(load_experiment(small(tmp_path)), CampaignOptions(out_dir=tmp_path / out, workers=1,
                                                                            progress=False, **kw))
    return result.directory


# -- results are never overwritten or deleted beyond what is promised ---------------------

@pytest.mark.slow
def test_rerun_never_writes_into_what_the_campaign_wrote(tmp_path):
    folder = campaign(tmp_path)
    runs = pd.read_parquet(folder / "runs.parquet")
    a, b = runs.run_id
    before = {p.name: p.read_bytes() for p in (folder / "timeseries").iterdir()}
    for target in (folder / "timeseries" / f"{b}.parquet", folder / "runs.parquet", folder / "runs" / "x.parquet",
                   folder / "elsewhere.parquet"):
        with pytest.raises(CampaignError, match="a rerun never writes over what the campaign wrote"):
            rerun(folder, a, target)
    assert {p.name: p.read_bytes() for p in (folder / "timeseries").iterdir()} == before
    assert len(pd.read_parquet(folder / "runs.parquet")) == 2
    assert rerun(folder, a).out.parent == folder / "reruns"   # the default place is allowed


@pytest.mark.slow
def test_fresh_keeps_reruns_and_refuses_a_folder_that_is_no_campaigns(tmp_path):
    folder = campaign(tmp_path)
    rerun(folder, str(pd.read_parquet(folder / "runs.parquet").run_id[0]))
    campaign(tmp_path, fresh=True)
    assert list((folder / "reruns").iterdir()), "--fresh deleted reruns/"
    foreign = tmp_path / "res5" / "c1"
    (foreign / "runs").mkdir(parents=True)
    (foreign / "runs" / "thesis.tex").write_text("years of work")
    (foreign / "report.md").write_text("mine")
    with pytest.raises(CampaignError, match="no manifest.json: it is not a campaign's results folder"):
        campaign(tmp_path, out="res5", fresh=True)
    assert (foreign / "runs" / "thesis.tex").read_text() == "years of work" and (foreign / "report.md").exists()


def test_a_results_folder_that_is_a_link_is_refused(tmp_path):
    victim = tmp_path / "outside" / "victim"
    (victim / "runs").mkdir(parents=True)
    (victim / "runs" / "k.json").write_text("{}")
    (tmp_path / "res3").mkdir()
    (tmp_path / "res3" / "c1").symlink_to(victim)
    with pytest.raises(CampaignError, match="is a link"):
        campaign(tmp_path, out="res3", fresh=True)
    assert (victim / "runs" / "k.json").read_text() == "{}" and not (victim / "runs.parquet").exists()


@pytest.mark.slow
def test_no_folder_is_made_through_a_link_out_of_the_results(tmp_path):
    folder = campaign(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    (folder / "stale").symlink_to(outside)
    path = small(tmp_path, values="[3.0]")  # other runs: the old ones would be moved to stale/
    with pytest.raises(CampaignError, match="outside the results folder"):
        run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False))
    assert list(outside.iterdir()) == []
    (folder / "stale").unlink()
    (folder / "reruns").symlink_to(outside, target_is_directory=True)
    with pytest.raises(CampaignError, match="is a link"):
        rerun(folder, str(pd.read_parquet(folder / "runs.parquet").run_id[0]))
    assert list(outside.iterdir()) == []


@pytest.mark.slow
def test_a_finished_run_whose_series_is_lost_or_damaged_runs_again(tmp_path):
    folder = campaign(tmp_path)
    files = sorted((folder / "timeseries").glob("*.parquet"))
    files[0].unlink()
    files[1].write_bytes(files[1].read_bytes()[:100])
    again = run_campaign(load_experiment(small(tmp_path)), CampaignOptions(out_dir=tmp_path / "res", workers=1,
                                                                           progress=False))
    assert again.ran == 2
    series = pd.read_parquet(folder / "timeseries")
    assert series.groupby("run_id").size().tolist() == [41, 41]


@pytest.mark.slow
def test_result_files_get_the_mode_any_file_gets(tmp_path):
    folder = campaign(tmp_path)
    mask = os.umask(0)
    os.umask(mask)
    for path in (folder / "runs.parquet", folder / "manifest.json", *(folder / "timeseries").iterdir()):
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask, path


# -- silently wrong results ---------------------------------------------------------------

def test_connections_of_an_extending_file_add_to_the_base_wiring(tmp_path):
    path = tmp_path / "dc.toml"
    path.write_text(f'extends = "{STRAIGHT}"\nconnections = ["wind.wind_x -> plant.wind_x"]\n')
    base, extended = load_system(STRAIGHT), load_system(path)
    assert [str(c) for c in extended.connections] == [str(c) for c in base.connections]
    path.write_text(f'extends = "{STRAIGHT}"\nconnections = ["reference.vx_d -> plant.wind_x"]\n')
    with pytest.raises(SystemDescriptionError, match="input plant.wind_x is driven twice"):
        load_experiment(path)


def _alias_fmu(tmp_path: Path) -> Path:
    """The controller with input y given x's value reference (a faulty modelDescription)."""
    dst = tmp_path / "dupvr.fmu"
    with zipfile.ZipFile(built_fmu("controller", "2.0")) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                vr_x = re.search(r'name="x" valueReference="(\d+)"', text).group(1)
                text = re.sub(r'(name="y" valueReference=")\d+', lambda m, v=vr_x: m.group(1) + v, text)
                data = text.encode()
            zout.writestr(info, data)
    return dst


def test_inputs_sharing_a_value_reference_are_refused(tmp_path):
    fmu = _alias_fmu(tmp_path)
    with pytest.raises(SystemDescriptionError, match=r"inputs x, y share value reference \d+"):
        load_experiment(STRAIGHT, {"controller.fmu": str(fmu)})
    check = windquad("check-interface", fmu)
    assert check.returncode == 1 and "share value reference" in check.stdout


# -- clear errors, not tracebacks -----------------------------------------------------------

@pytest.mark.parametrize("ranges, samples, expected", [
    ('"controller.K_p_x" = [1.0, nan]', 4, "low and high must be finite numbers"),
    ('"controller.K_p_x" = [1.0, 2.0]', 100_000_000_000, "at most 10,000,000 runs"),
])
def test_designs_that_cannot_be_sampled_are_refused(tmp_path, ranges, samples, expected):
    path = tmp_path / "d.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[design]\nmethod = "lhs"\nsamples = {samples}\n'
                    f'[design.ranges]\n{ranges}\n')
    with pytest.raises(SystemDescriptionError, match=expected):
        load_experiment(path)


def test_a_grid_too_large_to_run_is_refused_before_it_is_built(tmp_path):
    path = tmp_path / "g.toml"
    keys = "\n".join(f'"controller.{k}" = [{", ".join(str(1.0 + i) for i in range(40))}]'
                     for k in ("K_p_x", "K_p_y", "K_s_x", "K_s_y", "Lambda_x"))
    path.write_text(f'extends = "{STRAIGHT}"\n[design]\nmethod = "grid"\n[design.values]\n{keys}\n')
    with pytest.raises(SystemDescriptionError, match="more than 10,000,000 runs"):
        load_experiment(path)


def test_a_string_order_is_refused_not_split_into_letters():
    run = windquad("simulate", STRAIGHT, "--set", "master.order=plant")
    assert run.returncode == 1 and "master.order must be a list of component names" in run.stderr


@pytest.mark.slow
def test_a_memory_limit_too_small_to_start_says_so(tmp_path):
    folder = campaign(tmp_path, run_memory=100 << 20)
    runs = pd.read_parquet(folder / "runs.parquet")
    assert set(runs.status) == {"out_of_memory"}
    assert "below what a worker needs" in runs.message[0] and "not a readable FMU" not in runs.message[0]


@pytest.mark.slow
def test_ctrl_c_on_simulate_exits_130_and_writes_nothing(tmp_path):
    out = tmp_path / "x.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "windquad_cosim", "simulate", str(STRAIGHT), "--step", "0.0001",
                             "--stop-time", "4000", "--set", "controller.h_c=0.0001", "--set",
                             'master.kernel="python"', "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT,
                            preexec_fn=default_sigint)
    time.sleep(4)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
def test_our_own_ssp_annotation_is_read_whole(tmp_path):
    ssp = tmp_path / "line.ssp"
    assert windquad("export-ssp", STRAIGHT, "-o", ssp).returncode == 0
    with zipfile.ZipFile(ssp) as z:
        entries = {i.filename: z.read(i) for i in z.infolist()}
    ssd = entries["SystemStructure.ssd"].decode()
    cases = {
        "attr": (ssd.replace("recordInterval=", "recordIntervall=", 1), "unknown attributes recordIntervall"),
        "element": (ssd.replace("</wq:Master>", "<wq:Orders/></wq:Master>", 1), "unknown element wq:Orders"),
        "step": (re.sub(r'baseStepSize="[^"]*"', 'baseStepSize="0.02"', ssd, count=1), "contradicts the OSP"),
        "number": (re.sub(r'baseStepSize="[^"]*"', 'baseStepSize="abc"', ssd, count=1), "'abc' is not a number"),
    }
    for name, (text, expected) in cases.items():
        bad = tmp_path / f"{name}.ssp"
        with zipfile.ZipFile(bad, "w") as z:
            for entry, data in entries.items():
                z.writestr(entry, text.encode() if entry == "SystemStructure.ssd" else data)
        run = windquad("simulate", bad, "--stop-time", 1)
        assert run.returncode != 0 and expected in run.stderr and "Traceback" not in run.stderr, (name, run.stderr)


def test_messages_use_the_right_article():
    from windquad_cosim.master.words import with_article

    assert with_article("input") == "an input" and with_article("local") == "a local"
    assert with_article("parameter") == "a parameter" and with_article("output") == "an output"
    with pytest.raises(WindquadError):
        load_experiment(STRAIGHT, {"controller.fmu": str(built_fmu("plant", "2.0"))})
