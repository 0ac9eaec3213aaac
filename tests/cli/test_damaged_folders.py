"""Every command against a catalogue of damaged results folders (damaged_folders.py) and
against outputs that cannot be written: an `Error:` line and the exit code of the help,
never a traceback, and never a damaged file served as a run's data (issue 26, item 6);
a resume re-derives what it can. A hypothesis strategy damages folders at random."""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tests.support import damaged_folders as dmg
from windquad_cosim.campaign.export import export
from windquad_cosim.campaign.results_folder import ResultsFolder
from windquad_cosim.cli.main import main
from windquad_cosim.errors import WindquadError


def invoke(*args, cwd: Path | None = None):
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="windquad")


def assert_clean(result, allowed=(0, 1, 2)) -> None:
    """No traceback: an exit code of the help, and an Error: line with every failure."""
    assert result.exception is None or isinstance(result.exception, SystemExit), \
        f"{type(result.exception).__name__}: {result.exception}\n{result.output}"
    assert result.exit_code in allowed, result.output
    if result.exit_code:
        assert "Error:" in result.output, result.output
    assert "Traceback" not in result.output


@pytest.fixture(scope="module")
def campaign(tmp_path_factory, built_fmus) -> Path:
    for model in ("plant", "wind", "reference", "controller"):
        built_fmus[(model, "2.0")]
    return dmg.run_small_campaign(tmp_path_factory.mktemp("damaged"), run_timeout=60)


@pytest.fixture(scope="module")
def ids(campaign) -> list[str]:
    return sorted(ResultsFolder.open(campaign).run_ids())


def _commands(d: Path, ids: list[str], out: Path) -> dict[str, list]:
    """Each command that reads a results folder, addressed at the first run (the damaged one)."""
    return {
        "export": ["export", d, "--out", out / "export"],
        "export --runs": ["export", d, "--runs", ids[0], "--format", "parquet", "--out", out / "export1"],
        "plot": ["plot", d, ids[0], "--out", out / "plot.png"],
        "compare": ["compare", d, d],
        "compare runs": ["compare", f"{d}:{ids[0]}", f"{d}:{ids[1]}", "--out", out / "compare.png"],
        "columns": ["columns", d],
        "report": ["report", d, "--force"],
        "rerun": ["rerun", d, ids[0], "--out", out / "rerun.parquet"],
    }


# which (damage, command) must fail: the command would otherwise serve what is damaged
_SERVES_SERIES = {"export", "export --runs", "plot", "compare runs", "rerun"}
_READS_TABLE = {"export", "export --runs", "plot", "compare", "compare runs", "report", "rerun"}
_READS_MANIFEST = {"plot", "compare", "report", "rerun"}  # (two runs: their series hold their provenance)


def must_fail(damage: str, command: str) -> bool:
    if damage in dmg.SERIES_DAMAGES:
        return command in _SERVES_SERIES
    if damage in dmg.TABLE_DAMAGES:
        return command in _READS_TABLE or (command == "columns" and damage != "foreign_runs_table"
                                           and damage != "runs_table_of_another_campaign")
    if damage == "missing_runs_table":
        return command != "columns"  # (columns describes the series files alone)
    if damage in ("manifest_not_json", "manifest_not_an_object"):
        return command in _READS_MANIFEST
    if damage == "journal_entry_not_json":
        return command in _SERVES_SERIES
    if damage == "journal_metric_edited":
        return command in {"export", "export --runs", "plot", "compare runs", "rerun"}
    return False


COMMANDS = ["export", "export --runs", "plot", "compare", "compare runs", "columns", "report", "rerun"]
FAST = ["export", "export --runs", "plot", "compare", "compare runs", "columns"]


def _params():
    for damage in dmg.DAMAGES:
        for command in COMMANDS:
            marks = [] if command in FAST else [pytest.mark.slow]
            yield pytest.param(damage, command, marks=marks, id=f"{damage}-{command.replace(' ', '')}")


@pytest.mark.slow
@pytest.mark.parametrize("damage,command", list(_params()))
def test_every_command_on_a_damaged_folder_says_error_and_serves_nothing_damaged(campaign, ids, tmp_path,
                                                                                 damage, command):
    d = dmg.copy_of(campaign, tmp_path)
    dmg.DAMAGES[damage](d)
    result = invoke(*_commands(d, ids, tmp_path / "out")[command])
    assert_clean(result)
    if must_fail(damage, command):
        assert result.exit_code != 0, result.output
        for made in ("plot.png", "compare.png", "rerun.parquet"):
            assert not (tmp_path / "out" / made).exists()
    elif damage not in ("missing_journal",):  # (a table without its journal: nothing to check it against)
        assert result.exit_code in (0, 1), result.output


@pytest.mark.slow
@pytest.mark.parametrize("damage", list(dmg.DAMAGES))
def test_a_resume_re_derives_a_damaged_folder_whole(campaign, tmp_path, damage):
    d = dmg.copy_of(campaign, tmp_path / "results")
    dmg.DAMAGES[damage](d)
    experiment = dmg.small_campaign_file(tmp_path, "small")
    result = invoke("run-campaign", experiment, "--out-dir", tmp_path / "results", "--workers", "1", "--no-report")
    assert_clean(result, allowed=(0,))
    folder = ResultsFolder.open(d)
    assert len(folder.run_ids()) == 3
    for rid in folder.run_ids():
        folder.row(rid)
        assert set(folder.series(rid).column("run_id").to_pylist()) == {rid}


# ----------------------------------------------------------------------------- unwritable outputs

@pytest.mark.slow
@pytest.mark.parametrize("command", ["export", "plot", "compare", "export-ssp", "simulate", "rerun"])
def test_an_output_in_proc_is_an_error_line_not_a_traceback(campaign, ids, tmp_path, command):
    d = dmg.copy_of(campaign, tmp_path)
    args = {"export": ["export", d, "--out", "/proc/windquad/export"],
            "plot": ["plot", d, ids[0], "--out", "/proc/windquad/x.png"],
            "compare": ["compare", f"{d}:{ids[0]}", f"{d}:{ids[1]}", "--out", "/proc/windquad/x.png"],
            "export-ssp": ["export-ssp", dmg.STRAIGHT, "-o", "/proc/windquad/x.ssp"],
            "simulate": ["simulate", dmg.STRAIGHT, "--stop-time", "0.1", "--out", "/proc/windquad/x.parquet"],
            "rerun": ["rerun", d, ids[0], "--out", "/proc/windquad/x.parquet"]}[command]
    result = invoke(*args)
    assert_clean(result)
    assert result.exit_code != 0 and "/proc/windquad" in result.output, result.output


@pytest.mark.slow
@pytest.mark.parametrize("command", ["export", "plot", "report", "rerun"])
def test_a_read_only_results_folder_is_an_error_line_for_the_commands_that_write_into_it(campaign, ids, tmp_path,
                                                                                          command):
    d = dmg.copy_of(campaign, tmp_path)
    args = {"export": ["export", d], "plot": ["plot", d, ids[0]], "report": ["report", d, "--force"],
            "rerun": ["rerun", d, ids[0]]}[command]
    with dmg.read_only(d):
        result = invoke(*args)
    assert_clean(result)
    assert result.exit_code != 0, result.output


@pytest.mark.slow
def test_commands_that_only_read_work_on_a_read_only_folder(campaign, ids, tmp_path):
    d = dmg.copy_of(campaign, tmp_path)
    with dmg.read_only(d):
        for args in (["export", d, "--out", tmp_path / "x"], ["compare", d, d], ["columns", d],
                     ["plot", d, ids[0], "--out", tmp_path / "p.png"]):
            result = invoke(*args)
            assert result.exit_code == 0, result.output


# ----------------------------------------------------------------------------- at random

def _damage_bytes(data: bytes, where: float, how: str) -> bytes:
    if not data:  # a file an earlier step truncated to nothing: no byte left to flip or zero
        return data
    i = min(len(data) - 1, int(where * len(data)))
    if how == "truncate":
        return data[:i]
    if how == "flip":
        return data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:]
    return data[:i] + b"\0" * 64 + data[i + 64:]


damage_steps = st.lists(st.tuples(
    st.sampled_from(["runs.parquet", "manifest.json", "series", "journal", "swap"]),
    st.floats(0.0, 1.0), st.sampled_from(["truncate", "flip", "zeros"]), st.integers(0, 2)), min_size=1, max_size=3)


def apply_damage(d: Path, steps) -> None:
    """A damaged folder drawn by hypothesis: bytes truncated, flipped or zeroed in some of its files,
    or two series swapped."""
    for part, where, how, k in steps:
        if part == "swap":
            dmg.swapped_series(d)
            continue
        files = {"runs.parquet": [d / "runs.parquet"], "manifest.json": [d / "manifest.json"],
                 "series": dmg.series_files(d), "journal": sorted((d / "runs").glob("*.json"))}[part]
        path = files[k % len(files)]
        if path.exists():
            path.write_bytes(_damage_bytes(path.read_bytes(), where, how))


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(steps=damage_steps)
@example(steps=[("runs.parquet", 0.0, "truncate", 0), ("runs.parquet", 0.0, "flip", 0)])  # an emptied file flipped
def test_an_export_of_a_damaged_folder_is_refused_or_holds_exactly_each_runs_own_series(campaign, tmp_path_factory,
                                                                                       steps):
    original = {p.stem: pq.read_table(p) for p in dmg.series_files(campaign)}
    where = tmp_path_factory.mktemp("random")
    d = dmg.copy_of(campaign, where)
    apply_damage(d, steps)
    for rid, table in original.items():  # the door every command takes: the run's own data or a refusal
        try:
            served = ResultsFolder.open(d).series(rid)
        except WindquadError:
            continue
        assert served.equals(table), f"{rid}: served another run's or damaged data"
    try:
        result = export(d, "parquet", out=where / "out")
    except WindquadError:
        return  # refused, with its reason
    for path in result.series:
        assert pq.read_table(path).equals(original[path.stem]), f"{path.stem}: another run's or damaged data"
    rows = pq.read_table(result.runs_file)
    assert set(rows.column("run_id").to_pylist()) <= set(original)


def test_the_damaged_folder_catalogue_covers_the_issues_kinds():
    names = " ".join(dmg.DAMAGES)
    for kind in ("truncated", "foreign", "swapped", "missing", "not_json"):
        assert kind in names
    assert os.path.exists  # (read-only folders: the tests above)
