"""A small campaign's results folder, and the ways a results folder is found damaged
(test_damaged_folders.py, test_results_folder.py): each damage is a function that
changes a copy of the folder, as a disk, a user or another program would."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from contextlib import contextmanager
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.paths import project_root

STRAIGHT = project_root() / "experiments" / "straight_line.toml"


def small_campaign_file(folder: Path, name: str = "small", extra: str = "") -> Path:
    """Three runs of the straight line, 2 s each (winds 0, 1 and 2 m/s)."""
    path = folder / f"{name}.toml"
    path.write_text(f'extends = "{STRAIGHT}"\n[campaign]\nname = "{name}"\n[master]\nstop_time = 2.0\n{extra}'
                    '[design]\nmethod = "grid"\n[design.values]\n"wind.w0_x" = [0.0, 1.0, 2.0]\n')
    return path


def small_campaign_of(tmp_path_factory, built_fmus, name: str) -> Path:
    """A module fixture's campaign: the standard wiring's FMI 2.0 FMUs built, three short runs."""
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]
    return run_small_campaign(tmp_path_factory.mktemp(name))


def run_small_campaign(folder: Path, name: str = "small", **options) -> Path:
    exp = load_experiment(small_campaign_file(folder, name))
    result = run_campaign(exp, CampaignOptions(out_dir=folder / "results", workers=1, progress=False, **options))
    assert result.counts == {"completed": 3}
    return result.directory


def copy_of(folder: Path, where: Path) -> Path:
    target = where / folder.name
    shutil.copytree(folder, target, symlinks=True, ignore=shutil.ignore_patterns(".lock"))
    return target


def series_files(folder: Path) -> list[Path]:
    return sorted((folder / "timeseries").glob("*.parquet"))


def truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


# ----------------------------------------------------------------------------- the catalogue

def truncated_runs_table(d: Path) -> None:
    truncate(d / "runs.parquet")


def foreign_runs_table(d: Path) -> None:
    pq.write_table(pa.table({"a": [1, 2], "b": ["x", "y"]}), d / "runs.parquet")


def runs_table_of_another_campaign(d: Path) -> None:
    table = pq.read_table(d / "runs.parquet")
    ids = pa.array([f"{'f' * 16}{i}" for i in range(table.num_rows)])
    pq.write_table(table.set_column(table.column_names.index("run_id"), "run_id", ids), d / "runs.parquet")


def missing_runs_table(d: Path) -> None:
    (d / "runs.parquet").unlink()


def truncated_series(d: Path) -> None:
    truncate(series_files(d)[0])


def swapped_series(d: Path) -> None:
    a, b = series_files(d)[:2]
    tmp = a.with_suffix(".swap")
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)


def foreign_series(d: Path) -> None:
    pq.write_table(pa.table({"time": [0.0, 1.0], "plant.x": [5.0, 6.0]}), series_files(d)[0])


def missing_series(d: Path) -> None:
    series_files(d)[0].unlink()


def manifest_not_json(d: Path) -> None:
    (d / "manifest.json").write_text("{this is not JSON")


def manifest_not_an_object(d: Path) -> None:
    (d / "manifest.json").write_text("[1, 2, 3]")


def journal_entry_not_json(d: Path) -> None:
    sorted((d / "runs").glob("*.json"))[0].write_text("not JSON at all")


def journal_metric_edited(d: Path) -> None:
    path = sorted((d / "runs").glob("*.json"))[0]
    entry = json.loads(path.read_text())
    entry["rms_pos_error"] = 0.0
    path.write_text(json.dumps(entry))


def missing_journal(d: Path) -> None:
    shutil.rmtree(d / "runs")


def binary_garbage_runs_table(d: Path) -> None:
    (d / "runs.parquet").write_bytes(os.urandom(3000))


DAMAGES = {f.__name__: f for f in (
    truncated_runs_table, foreign_runs_table, runs_table_of_another_campaign, missing_runs_table,
    binary_garbage_runs_table, truncated_series, swapped_series, foreign_series, missing_series,
    manifest_not_json, manifest_not_an_object, journal_entry_not_json, journal_metric_edited, missing_journal)}

# the damages after which a run's data must not be served: a command that reads it fails
SERIES_DAMAGES = ("truncated_series", "swapped_series", "foreign_series", "missing_series")
TABLE_DAMAGES = ("truncated_runs_table", "foreign_runs_table", "runs_table_of_another_campaign",
                 "binary_garbage_runs_table")


@contextmanager
def read_only(folder: Path):
    """folder read-only for this process: a read-only bind mount as root (who ignores modes), else modes."""
    if os.geteuid() == 0:
        done = subprocess.run(["mount", "--bind", "-o", "ro", str(folder), str(folder)], capture_output=True)
        if done.returncode != 0:
            import pytest
            pytest.skip(f"a read-only folder needs a bind mount as root: {done.stderr.decode().strip()}")
        try:
            yield folder
        finally:
            subprocess.run(["umount", str(folder)], check=True)
        return
    modes = {}
    for p in [folder, *folder.rglob("*")]:
        modes[p] = p.stat().st_mode
        p.chmod(modes[p] & ~0o222)
    try:
        yield folder
    finally:
        for p, mode in modes.items():
            p.chmod(mode)
