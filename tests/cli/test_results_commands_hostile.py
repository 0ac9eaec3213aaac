"""A hostile review of the commands a user runs on results: a metric no run has a value of,
a campaign compared with one of its own runs, an id prefix several runs share, a folder
that is no campaign's, a campaign where every run failed. Each is an answer the user can
act on (the right exit code, the runs named, no warning on the console), never a silent
guess."""

from __future__ import annotations

import warnings
from pathlib import Path

import pandas as pd
import pytest

from tests.support import damaged_folders as dmg
from tests.support.cli_run import invoke
from tests.support.damaged_folders import small_campaign_of
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign


@pytest.fixture(scope="module")
def campaign(tmp_path_factory, built_fmus) -> Path:
    """Three runs of 2 s: shorter than the 5 s transient, so rms_pos_error_ss is NaN in each."""
    return small_campaign_of(tmp_path_factory, built_fmus, "hostile")


@pytest.fixture(scope="module")
def ids(campaign) -> list[str]:
    return pd.read_parquet(campaign / "runs.parquet").run_id.tolist()


@pytest.mark.parametrize("choice", ["--best", "--worst"])
def test_plot_by_a_metric_no_completed_run_has_a_value_of_is_refused_not_the_first_run_drawn(campaign, tmp_path,
                                                                                              choice):
    assert pd.read_parquet(campaign / "runs.parquet").rms_pos_error_ss.isna().all()
    result = invoke("plot", campaign, choice, "rms_pos_error_ss", "--out", tmp_path / "best.png")
    assert result.exit_code == 1, result.output
    assert "rms_pos_error_ss has no value in any of the 3 completed runs" in result.output
    assert not (tmp_path / "best.png").exists()


def test_plot_by_a_column_that_is_no_metric_is_refused(campaign, tmp_path):
    result = invoke("plot", campaign, "--best", "status", "--out", tmp_path / "best.png")
    assert result.exit_code == 1 and "has no metric 'status'" in result.output, result.output


def test_a_campaign_compared_with_one_of_its_own_runs_has_no_provenance_difference(campaign, ids):
    result = invoke("compare", campaign, f"{campaign}:{ids[0]}")
    assert result.exit_code == 0, result.output
    assert "1 shared points, 2 runs only in A, 0 only in B" in result.output
    assert "provenance: the same FMUs, master settings, versions and overrides" in result.output, result.output


def test_compare_with_a_folder_that_is_no_campaigns_results_is_a_usage_error(campaign, tmp_path):
    (tmp_path / "empty").mkdir()
    for a, b in ((tmp_path / "empty", campaign), (campaign, tmp_path / "empty")):
        result = invoke("compare", a, b)
        assert result.exit_code == 2, result.output
        assert "empty has no runs.parquet: is it a campaign's results folder?" in result.output


@pytest.fixture(scope="module")
def seventeen(tmp_path_factory, campaign) -> Path:
    """Seventeen runs of 0.2 s: two of them share at least their first hex digit."""
    folder = tmp_path_factory.mktemp("seventeen")
    path = folder / "seventeen.toml"
    path.write_text(f'extends = "{dmg.STRAIGHT}"\n[campaign]\nname = "seventeen"\n[master]\nstop_time = 0.2\n'
                    f'[design]\nmethod = "grid"\n[design.values]\n"wind.w0_x" = {[float(i) for i in range(17)]}\n')
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=folder / "results", workers=1,
                                                                 progress=False))
    assert result.counts == {"completed": 17}
    return result.directory


def test_an_id_prefix_several_runs_share_names_the_runs_it_matches(seventeen, tmp_path):
    ids = pd.read_parquet(seventeen / "runs.parquet").run_id.tolist()
    prefix = max((a[:n] for a in ids for b in ids if a != b
                  for n in [next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)]), key=len)
    assert prefix  # 17 ids, 16 first digits
    matching = [i for i in ids if i.startswith(prefix)]
    assert len(matching) >= 2
    for args in (["plot", seventeen, prefix, "--out", tmp_path / "p.png"],
                 ["export", seventeen, "--runs", prefix, "--out", tmp_path / "e"],
                 ["rerun", seventeen, prefix],
                 ["compare", f"{seventeen}:{prefix}", f"{seventeen}:{ids[0]}"]):
        result = invoke(*args)
        assert result.exit_code == 1, result.output
        assert f"{len(matching)} runs start with {prefix!r} ({', '.join(sorted(matching))})" in result.output, \
            (args, result.output)
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "e").exists()


def test_an_empty_run_id_to_plot_is_refused_as_matching_every_run(campaign, tmp_path):
    result = invoke("plot", campaign, "", "--out", tmp_path / "p.png")
    assert result.exit_code == 1 and "an empty run id (it would match every run)" in result.output, result.output


@pytest.fixture(scope="module")
def diverged(tmp_path_factory, campaign) -> Path:
    """Three runs that diverge at t = 0 (a divergence limit of 1 mm)."""
    folder = tmp_path_factory.mktemp("diverged")
    path = dmg.small_campaign_file(folder, "diverged", extra="divergence_limit = 0.001\n")
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=folder / "results", workers=1,
                                                                 progress=False))
    assert result.counts == {"diverged": 3}
    return result.directory


def test_accuracy_of_a_campaign_where_every_run_failed_warns_nothing(diverged):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning would reach the console
        out = invoke("accuracy", diverged, "--force")
    assert out.exit_code == 0, out.output
    assert "Warning" not in out.output
    assert (diverged / "accuracy.png").stat().st_size > 0


def test_the_report_of_a_campaign_where_every_run_failed_warns_nothing(diverged):
    """Its notes column holds no text at all (a float column of nulls): filling it with text is
    a pandas deprecation today and an error in pandas 4."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = invoke("report", diverged, "--force")
    assert out.exit_code == 0, out.output
    assert "diverged" in (diverged / "report.md").read_text()


def test_an_accuracy_drawing_interrupted_is_drawn_again_next_time_not_said_up_to_date(diverged, monkeypatch):
    """Ctrl-C while `accuracy --force` writes its figure: the stamp of the earlier drawing must
    not vouch for the half-written files."""
    from windquad_cosim.study import accuracy as drawing

    assert invoke("accuracy", diverged).exit_code == 0  # drawn and stamped

    def interrupted(errors, orders, path, codes=None):
        Path(path).write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(drawing, "plot_errors", interrupted)
        assert invoke("accuracy", diverged, "--force").exit_code == 130
    again = invoke("accuracy", diverged)
    assert again.exit_code == 0 and "accuracy: wrote" in again.output, again.output
    assert (diverged / "accuracy.png").read_bytes() != b"\x89PNG half"


def test_an_output_outside_a_campaign_leaves_nothing_beside_it_but_what_was_asked(campaign, ids, tmp_path,
                                                                                  monkeypatch):
    """The atomic writes' hidden .tmp folder belongs to a results folder, not to the user's own."""
    monkeypatch.chdir(tmp_path)  # a name relative to the working folder, as a user types it
    result = invoke("simulate", dmg.STRAIGHT, "--stop-time", "0.2", "-q", "--out", "s.parquet")
    assert result.exit_code == 0, result.output
    assert invoke("rerun", campaign, ids[0], "-q", "--out", tmp_path / "r.parquet").exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.parquet", "s.parquet"]
    assert invoke("export", campaign, "--format", "csv", "--out", tmp_path / "e").exit_code == 0
    assert sorted(p.name for p in (tmp_path / "e").iterdir()) == ["runs.csv", "runs.csv.json", "timeseries"]


def test_columns_of_a_folder_that_is_no_campaigns_results_is_a_usage_error(tmp_path):
    (tmp_path / "empty").mkdir()
    result = invoke("columns", tmp_path / "empty")
    assert result.exit_code == 2 and "'PATH'" in result.output, result.output
    assert "has neither runs.parquet nor timeseries/*.parquet" in result.output


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_an_export_of_some_runs_over_an_export_of_more_is_refused_not_mixed(campaign, ids, tmp_path, fmt):
    """Its runs table would list one run while timeseries/ still held three: a dataset read of
    the folder would serve runs the table does not have."""
    out = tmp_path / "e"
    assert invoke("export", campaign, "--format", fmt, "--out", out).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    result = invoke("export", campaign, "--format", fmt, "--runs", ids[0], "--out", out)
    assert result.exit_code == 1, result.output
    assert f"{out / 'timeseries'} holds the series of 2 runs this export does not write" in result.output
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before  # nothing written
    assert invoke("export", campaign, "--format", fmt, "--out", out).exit_code == 0  # the same runs again: fine
    assert invoke("export", campaign, "--format", fmt, "--runs", ids[0], "--out", tmp_path / "one").exit_code == 0
    assert invoke("export", campaign, "--format", fmt, "--runs", ids[0], "--out", tmp_path / "one").exit_code == 0


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_an_export_of_some_runs_into_the_default_folder_replaces_an_earlier_export_of_more(campaign, ids, tmp_path,
                                                                                          fmt):
    """RESULTS_DIR/export/<fmt> is windquad's own: the guide exports two runs there, then one (the
    --help's example); the second leaves the one run's series and table, and says what it removed."""
    import shutil

    folder = Path(shutil.copytree(campaign, tmp_path / "c"))
    ext = {"parquet": ".parquet", "csv": ".csv"}[fmt]
    assert invoke("export", folder, "--format", fmt).exit_code == 0
    result = invoke("export", folder, "--format", fmt, "--runs", ids[0])
    assert result.exit_code == 0, result.output
    assert f"removed the series of {len(ids) - 1} run(s) of an earlier export" in result.output
    series = sorted(p.name for p in (folder / "export" / fmt / "timeseries").iterdir())
    assert series == [f"{ids[0]}{ext}"] + ([f"{ids[0]}{ext}.json"] if fmt == "csv" else [])
    runs = pd.read_parquet(folder / "export" / fmt / "runs.parquet") if fmt == "parquet" else \
        pd.read_csv(folder / "export" / fmt / "runs.csv")
    assert runs["run_id"].tolist() == [ids[0]]


def test_a_plot_interrupted_while_it_is_saved_leaves_the_earlier_file_whole(campaign, ids, tmp_path, monkeypatch):
    """Ctrl-C in the middle of matplotlib's savefig: the figure file is the earlier one, not half of the new."""
    from matplotlib.figure import Figure

    out = tmp_path / "fig.png"
    assert invoke("plot", campaign, ids[0], "--out", out).exit_code == 0
    earlier = out.read_bytes()

    def interrupted(self, fname, *args, **kwargs):
        if hasattr(fname, "write"):
            fname.write(earlier[:100])
        else:
            Path(fname).write_bytes(earlier[:100])
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", interrupted)
    for args in (["plot", campaign, ids[1], "--out", out], ["compare", campaign, campaign, "--out", out]):
        assert invoke(*args).exit_code == 130
        assert out.read_bytes() == earlier
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]


def test_report_selected_beyond_the_eight_it_draws_is_a_usage_error_not_cut_silently(campaign):
    result = invoke("report", campaign, "--selected", "9")
    assert result.exit_code == 2 and "'--selected'" in result.output and "0<=x<=8" in result.output, result.output


@pytest.mark.parametrize("name", ["again.csv", "again.feather", "again.txt"])
def test_rerun_to_a_file_that_is_not_parquet_is_refused_before_running(campaign, ids, tmp_path, name):
    """It wrote Parquet bytes under the name again.csv."""
    result = invoke("rerun", campaign, ids[0], "--out", tmp_path / name)
    assert result.exit_code == 2 and "'-o' / '--out'" in result.output, result.output
    assert "a rerun's series is a Parquet file (.parquet)" in result.output
    assert not (tmp_path / name).exists()


def test_a_results_folder_that_cannot_be_written_is_said_naming_the_file_not_an_errno(tmp_path, built_fmus):
    path = dmg.small_campaign_file(tmp_path)
    (tmp_path / "results" / "small").mkdir(parents=True)
    (tmp_path / "results" / "small" / "timeseries").write_text("a file where the series folder goes")
    result = invoke("run-campaign", path, "-o", tmp_path / "results", "-j", "1")
    assert result.exit_code == 1, result.output
    assert "[Errno" not in result.output, result.output
    assert f"Error: {tmp_path / 'results' / 'small' / 'timeseries'}: File exists; finished runs are kept" \
        in result.output


def test_an_output_whose_folder_takes_no_new_folder_is_said_naming_the_output():
    """/proc takes no .tmp folder for the atomic write: the error named /proc/.tmp, not the file asked for."""
    result = invoke("simulate", dmg.STRAIGHT, "--stop-time", "0.1", "--out", "/proc/windquad-x.parquet")
    assert result.exit_code == 1 and "Traceback" not in result.output, result.output
    assert "Error: /proc/windquad-x.parquet: " in result.output, result.output


@pytest.mark.parametrize("dry", [[], ["--dry-run"]])
def test_two_experiments_of_one_campaign_name_in_one_command_are_refused_before_any_run(tmp_path, built_fmus, dry):
    """The second moved the first's runs, just run, to stale/: the command asked for both."""
    a = dmg.small_campaign_file(tmp_path)
    (tmp_path / "b").mkdir()
    b = dmg.small_campaign_file(tmp_path / "b", extra="step = 0.025\n")  # the same name, other runs
    result = invoke("run-campaign", a, b, "-o", tmp_path / "results", "-j", "1", *dry)
    assert result.exit_code == 2, result.output
    assert f"{a} and {b} are both campaign 'small'" in result.output, result.output
    assert not (tmp_path / "results").exists()
    assert invoke("run-campaign", a, a, "-o", tmp_path / "results", "--dry-run").exit_code == 0  # one, twice


def test_a_run_that_did_not_complete_asked_for_its_series_says_how_it_ended(diverged):
    rid = pd.read_parquet(diverged / "runs.parquet").run_id[0]
    for args in (["plot", diverged, rid, "--out", diverged / "plots" / "x.png"], ["compare", f"{diverged}:{rid}",
                 f"{diverged}:{rid}", "--out", diverged / "plots" / "x.png"]):
        result = invoke(*args)
        assert result.exit_code == 1, result.output
        assert f"no series stored for run {rid}: it ended diverged (|controller.v_q| = " in result.output, \
            result.output
