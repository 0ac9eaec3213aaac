"""Nothing destroyed, nothing unbounded: campaign names, the results folder's lock,
deletes that stay inside it, option bounds, memory limits, FMU archives checked
before extraction, workers that die with their parent, scratch folders cleaned."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from windquad_cosim.campaign import thread_supervisors
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.folder import FolderLock, check_name, remove
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import CampaignError, SystemDescriptionError
from windquad_cosim.fmubuild.build import build_fmu
from windquad_cosim.master.fmi.component import unpack
from windquad_cosim.paths import project_root
from windquad_cosim.scratch import make_scratch, remove_orphans

REPO_ROOT = project_root()


@pytest.fixture(scope="module")
def faulty_fmu() -> Path:
    return build_fmu(REPO_ROOT / "tests" / "fmus" / "faulty", "2.0", REPO_ROOT / "build" / "test-fmus").resolve()


def faulty_experiment(tmp_path: Path, fmu: Path, name: str = "faulty", design: str = "", stop: float = 0.2,
                      extra: str = "") -> Path:
    path = tmp_path / f"{name.replace('/', '_')}.toml"
    path.write_text(textwrap.dedent(f"""
        connections = []
        [campaign]
        name = "{name}"
        [components.f]
        fmu = "{fmu}"
        {extra}
        [master]
        step = 0.01
        stop_time = {stop}
        [record]
        interval = 0.01
        variables = ["f.y"]
        """) + textwrap.dedent(design))
    return path


ZIP3 = """
[design]
method = "zip"
[design.values]
"f.fault_time" = [0.05, 0.06, 0.07]
"""


# -- campaign names and deletes ------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", ["../victim", "/tmp/victim", "a/b", "..", ".", "", "x" * 200, "a b"])
def test_campaign_name_that_leaves_the_results_folder_is_refused(tmp_path, faulty_fmu, name):
    victim = tmp_path / "victim"
    (victim / ".tmp").mkdir(parents=True)
    (victim / "runs.parquet").write_text("precious")
    path = faulty_experiment(tmp_path, faulty_fmu, name=name.replace('"', ""))
    with pytest.raises(CampaignError, match="not a plain name"):
        load_experiment(path)
    assert (victim / ".tmp").is_dir() and (victim / "runs.parquet").read_text() == "precious"


def test_plain_names_pass():
    for name in ("paper_sinusoid", "run-1", "v1.2", "A_b-C.d"):
        assert check_name(name) == name


@pytest.mark.slow
def test_fresh_deletes_a_link_never_what_it_points_to(tmp_path, faulty_fmu):
    exp = load_experiment(faulty_experiment(tmp_path, faulty_fmu, design=ZIP3))
    out = tmp_path / "res"
    run_campaign(exp, CampaignOptions(out_dir=out, workers=1, progress=False))
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "keep.json").write_text("{}")
    folder = out / "faulty"
    (folder / "report_files").symlink_to(outside)   # a link planted where --fresh deletes
    result = run_campaign(exp, CampaignOptions(out_dir=out, workers=1, progress=False, fresh=True))
    assert result.ran == 3
    assert (outside / "keep.json").read_text() == "{}"


def test_remove_refuses_a_target_outside_the_folder(tmp_path):
    root = tmp_path / "res"
    root.mkdir()
    (tmp_path / "other").write_text("x")
    with pytest.raises(CampaignError, match="outside the results folder"):
        remove(root / ".." / "other", root)
    assert (tmp_path / "other").exists()


# -- the lock ------------------------------------------------------------------------------

@pytest.mark.slow
def test_second_process_on_a_folder_in_use_is_refused_and_destroys_nothing(tmp_path, faulty_fmu):
    exp = load_experiment(faulty_experiment(tmp_path, faulty_fmu, design=ZIP3))
    out = tmp_path / "res"
    run_campaign(exp, CampaignOptions(out_dir=out, workers=1, progress=False))
    folder = out / "faulty"
    finished = sorted(p.name for p in (folder / "runs").glob("*.json"))
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        from windquad_cosim.campaign.folder import FolderLock
        FolderLock({str(folder)!r}).acquire()
        print("locked", flush=True)
        time.sleep(60)
        """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(CampaignError, match=rf"in use by another windquad process \(pid {holder.pid}\)"):
            run_campaign(exp, CampaignOptions(out_dir=out, workers=1, progress=False, fresh=True))
        assert sorted(p.name for p in (folder / "runs").glob("*.json")) == finished
    finally:
        holder.kill()
        holder.wait()
    # the kernel released the lock of the killed holder
    with FolderLock(folder):
        pass


# -- options ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    ({"workers": 0}, "--workers 0"), ({"workers": -3}, "--workers -3"),
    ({"run_timeout": 0.0}, "--run-timeout 0.0"), ({"run_timeout": -5.0}, "--run-timeout -5.0"),
    ({"run_timeout": math.nan}, "--run-timeout nan"), ({"run_timeout": math.inf}, "--run-timeout inf"),
    ({"run_memory": 0}, "--run-memory 0"),
    ({"scheduler": "tcp://127.0.0.1:8786"}, "only used with --executor dask"),
    ({"executor": "dask", "scheduler": "not a url"}, "expected an address"),
    ({"executor": "threads"}, "--executor 'threads'"),
])
def test_bad_campaign_options_are_refused_before_anything_is_touched(tmp_path, faulty_fmu, kwargs, match):
    exp = load_experiment(faulty_experiment(tmp_path, faulty_fmu, design=ZIP3))
    with pytest.raises(CampaignError, match=match):
        run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", progress=False, **kwargs))
    assert not (tmp_path / "res").exists()


@pytest.mark.slow
def test_a_scheduler_that_does_not_answer_fails_within_seconds(tmp_path, faulty_fmu):
    pytest.importorskip("distributed")
    exp = load_experiment(faulty_experiment(tmp_path, faulty_fmu, design=ZIP3))
    t0 = time.monotonic()
    with pytest.raises(CampaignError, match="no Dask scheduler answered"):
        run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", executor="dask",
                                          scheduler="tcp://127.0.0.1:9", progress=False))
    assert time.monotonic() - t0 < 20


@pytest.mark.slow
def test_workers_are_capped_at_the_number_of_runs(tmp_path, faulty_fmu):
    exp = load_experiment(faulty_experiment(tmp_path, faulty_fmu, design=ZIP3))
    seen = []
    run_campaign(exp, CampaignOptions(out_dir=tmp_path / "res", workers=1000, progress=False),
                 on_result=lambda r: seen.append(len(thread_supervisors._all)))
    assert seen and max(seen) <= 3


@pytest.mark.slow
def test_a_leaking_fmu_is_stopped_at_the_memory_limit(tmp_path, faulty_fmu):
    path = faulty_experiment(tmp_path, faulty_fmu, stop=1.0, design="""
        [design]
        method = "zip"
        [design.values]
        "f.mode" = [4, 0]
        "f.leak_mb" = [64, 64]
        """)
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "res", workers=1,
                                                                 run_memory=1 << 30, progress=False))
    runs = pd.read_parquet(result.directory / "runs.parquet").sort_values("index")
    assert list(runs.status) == ["out_of_memory", "completed"]
    assert "memory limit of 1024 MiB" in runs.message.iloc[0]


# -- FMU archives ------------------------------------------------------------------------------

MD = '<?xml version="1.0"?><fmiModelDescription fmiVersion="{v}" modelName="m" guid="x"></fmiModelDescription>'


def _zip(path: Path, entries: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return path


def test_zip_bomb_is_refused_from_the_zip_directory(tmp_path):
    bomb = _zip(tmp_path / "bomb.fmu", {"modelDescription.xml": MD.format(v="2.0").encode(),
                                         "resources/zeros.bin": bytes(64 << 20)})
    assert bomb.stat().st_size < 1 << 20
    with pytest.raises(SystemDescriptionError, match="WINDQUAD_FMU_MAX_RATIO=200"):
        unpack(bomb)
    assert not list(Path(os.environ.get("TMPDIR", "/tmp")).glob(f"windquad-{os.getpid()}-fmu-bomb-*"))


def test_archive_limits_can_be_configured(tmp_path, monkeypatch):
    fmu = _zip(tmp_path / "big.fmu", {"modelDescription.xml": MD.format(v="2.0").encode(),
                                       "resources/a.bin": bytes(1000), "resources/b.bin": bytes(1000)})
    monkeypatch.setenv("WINDQUAD_FMU_MAX_FILES", "2")
    with pytest.raises(SystemDescriptionError, match="3 files in the archive, more than WINDQUAD_FMU_MAX_FILES=2"):
        unpack(fmu)
    monkeypatch.setenv("WINDQUAD_FMU_MAX_FILES", "lots")
    with pytest.raises(SystemDescriptionError, match="WINDQUAD_FMU_MAX_FILES='lots': expected a positive number"):
        unpack(fmu)


def test_an_entry_that_escapes_the_extraction_folder_is_refused(tmp_path):
    fmu = _zip(tmp_path / "slip.fmu", {"modelDescription.xml": MD.format(v="2.0").encode(),
                                        "../../evil.so": b"x"})
    with pytest.raises(SystemDescriptionError, match="outside the extraction folder"):
        unpack(fmu)


def test_an_fmi_version_the_master_does_not_run_is_refused_by_name(tmp_path):
    fmu = _zip(tmp_path / "new.fmu", {"modelDescription.xml": MD.format(v="4.0").encode()})
    with pytest.raises(SystemDescriptionError, match="fmiVersion '4.0' is not supported"):
        unpack(fmu)


# -- processes and scratch folders ---------------------------------------------------------------

def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text()
    except OSError:  # ended between the listing and the read
        return ""


@pytest.mark.slow
def test_workers_die_with_their_killed_parent(tmp_path, faulty_fmu):
    path = faulty_experiment(tmp_path, faulty_fmu, design="""
        [design]
        method = "zip"
        [design.values]
        "f.mode" = [2, 2]
        "f.fault_time" = [0.0, 0.0]
        """)
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "windquad_cosim", "run-campaign", str(path), "--workers", "2",
                             "--out-dir", str(tmp_path / "res"), "--no-report"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    kids: list[int] = []
    while time.monotonic() < deadline and len(kids) < 2:  # two workers spinning in their FMU
        kids = [k for k in _children(proc.pid) if "multiprocessing" in _cmdline(k)]
        time.sleep(0.1)
    assert len(kids) >= 2
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{k}").exists() for k in kids):
        time.sleep(0.05)
    assert not any(Path(f"/proc/{k}").exists() for k in kids), "workers outlived their parent"
    assert list(tmp_path.glob(f"windquad-{proc.pid}-*")), "the killed process's scratch folders were left..."
    remove_orphans(str(tmp_path))
    assert not list(tmp_path.glob(f"windquad-{proc.pid}-*")), "... and the next start removes them"


def test_orphan_scratch_folders_of_live_processes_are_kept(tmp_path):
    mine = Path(make_scratch("x"))
    try:
        dead = tmp_path / "windquad-999999999-worker-abc"
        dead.mkdir()
        live = tmp_path / f"windquad-{os.getppid()}-worker-abc"
        live.mkdir()
        unrelated = tmp_path / "windquad-notapid"
        unrelated.mkdir()
        removed = remove_orphans(str(tmp_path))
        assert removed == [dead] and live.exists() and unrelated.exists() and mine.exists()
    finally:
        mine.rmdir()


@pytest.mark.slow
def test_main_process_killed_ten_times_loses_and_duplicates_nothing(tmp_path, faulty_fmu):
    """SIGKILL the main process alone at random moments, rerun after each: at the end every run is
    present exactly once, no process is left running and no scratch folder is left."""
    import random

    path = faulty_experiment(tmp_path, faulty_fmu, name="killed", stop=0.5, design="""
        [design]
        method = "grid"
        [design.values]
        "f.fault_time" = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
        "f.leak_mb" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
        """)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    cmd = [sys.executable, "-m", "windquad_cosim", "run-campaign", str(path), "--workers", "2",
           "--out-dir", str(tmp_path / "res"), "--no-report"]
    journal = tmp_path / "res" / "killed" / "runs"
    rng = random.Random(7)
    pids = []
    for _ in range(10):
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        pids.append(proc.pid)
        time.sleep(rng.uniform(0.3, 2.5))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    runs = pd.read_parquet(tmp_path / "res" / "killed" / "runs.parquet")
    assert len(runs) == 60 and runs.run_id.is_unique and set(runs.status) == {"completed"}
    assert len(list(journal.glob("*.json"))) == 60
    series = pd.read_parquet(tmp_path / "res" / "killed" / "timeseries")
    assert series.groupby("run_id").size().size == 60
    assert not (series.groupby(["run_id", "time"]).size() > 1).any(), "a run's rows appear twice"
    for pid in pids:
        assert not _children(pid), f"processes of the killed campaign {pid} are still running"
    assert [p for p in scratch.iterdir() if not _pythons_probe(p)] == [], "scratch folders were left behind"


def _pythons_probe(path: Path) -> bool:
    """The file Python's tempfile writes and removes at once to find a usable temporary folder (8
    random characters, b'blat'): a SIGKILL between the two leaves it; it is no scratch of ours."""
    import re

    return (path.is_file() and re.fullmatch(r"[a-z0-9_]{8}", path.name) is not None
            and path.read_bytes() in (b"", b"blat"))


@pytest.mark.slow
def test_a_diverged_run_has_no_plausible_metrics(tmp_path):
    path = tmp_path / "diverge.toml"
    path.write_text(f'extends = "{REPO_ROOT / "experiments" / "straight_line.toml"}"\n'
                    '[campaign]\nname = "diverge"\n[master]\nstop_time = 12.0\n'
                    '[design]\nmethod = "grid"\n[design.values]\n"master.divergence_limit" = [100.0, 1e6]\n')
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "res", workers=1,
                                                                 progress=False))
    runs = pd.read_parquet(result.directory / "runs.parquet").sort_values("index")
    diverged, completed = runs.iloc[0], runs.iloc[1]
    assert diverged.status == "diverged" and completed.status == "completed"
    assert not diverged.message.startswith("diverged"), "the status is said once, not again in the message"
    assert diverged.message.startswith("|plant.x| = ")
    from windquad_cosim.campaign.metrics import METRICS
    for m in METRICS:
        assert math.isnan(diverged[m.name]), f"{m.name} of a diverged run must be NaN"
    assert math.isfinite(completed["rms_pos_error"])
