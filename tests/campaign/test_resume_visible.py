"""Resume is visible: a dry run says each run's state and the stale runs, --fresh moves finished
runs to stale/ and says how many, and the manifest marks an interrupted invocation. Real worker
processes, real Parquet and journals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.plan import DONE, FAILED, TO_RUN, plan_of
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.paths import project_root

LINE = project_root() / "experiments" / "straight_line.toml"


@pytest.fixture(scope="module", autouse=True)
def project_fmus():
    from windquad_cosim.fmubuild.build import build_all
    from windquad_cosim.paths import fmu_build_dir, models_dir

    build_all(sorted(p for p in models_dir().iterdir() if (p / "model.toml").exists()), fmu_build_dir())


def experiment(tmp_path: Path, gains: list[float]) -> Path:
    path = tmp_path / "exp.toml"
    path.write_text(f'extends = "{LINE}"\n[campaign]\nname = "visible"\n[master]\nstop_time = 1.0\n'
                    f'[design]\nmethod = "grid"\n[design.values]\n"controller.K_s_x" = {gains}\n')
    return path


def options(tmp_path: Path, **kw) -> CampaignOptions:
    return CampaignOptions(out_dir=tmp_path / "res", workers=1, progress=False, **kw)


@pytest.mark.slow
def test_a_plan_marks_each_run_done_or_to_run_and_finds_the_stale_ones(tmp_path):
    first = load_experiment(experiment(tmp_path, [0.0, 1.0]))
    assert set(plan_of(first, tmp_path / "res").states.values()) == {TO_RUN}
    run_campaign(first, options(tmp_path))
    changed = load_experiment(experiment(tmp_path, [1.0, 2.0]))
    plan = plan_of(changed, tmp_path / "res")
    by_gain = {r.values["controller.K_s_x"]: plan.states[r.run_id] for r in changed.runs}
    assert by_gain == {1.0: DONE, 2.0: TO_RUN}
    assert plan.stale == [first.runs[0].run_id]
    assert "1 done, 1 to run, 1 stale" in plan.summary()
    assert plan.work_left > 0 and plan_of(first, tmp_path / "res").work_left == 0
    fresh = plan_of(changed, tmp_path / "res", fresh=True)
    assert set(fresh.states.values()) == {TO_RUN} and len(fresh.stale) == 2


@pytest.mark.slow
def test_a_run_that_did_not_complete_is_failed_in_the_plan_and_to_run_with_retry_failed(tmp_path):
    exp = load_experiment(experiment(tmp_path, [0.0, 1.0]))
    result = run_campaign(exp, options(tmp_path))
    journal = result.directory / "runs" / f"{exp.runs[1].run_id}.json"
    entry = json.loads(journal.read_text())
    journal.write_text(json.dumps({**entry, "status": "diverged"}))
    assert plan_of(exp, tmp_path / "res").states[exp.runs[1].run_id] == FAILED
    assert plan_of(exp, tmp_path / "res", retry_failed=True).states[exp.runs[1].run_id] == TO_RUN


@pytest.mark.slow
def test_fresh_moves_every_finished_run_to_stale_says_how_many_and_deletes_none(tmp_path, capsys):
    exp = load_experiment(experiment(tmp_path, [0.0, 1.0, 2.0]))
    folder = run_campaign(exp, options(tmp_path)).directory
    series = {p.name: p.read_bytes() for p in (folder / "timeseries").glob("*.parquet")}
    capsys.readouterr()
    again = run_campaign(exp, options(tmp_path, fresh=True))
    assert again.ran == 3
    assert "--fresh: 3 earlier runs moved to" in capsys.readouterr().err
    [aside] = (folder / "stale").iterdir()
    assert {p.name: p.read_bytes() for p in (aside / "timeseries").glob("*.parquet")} == series
    assert len(list((aside / "runs").glob("*.json"))) == 3
    manifest = json.loads((folder / "manifest.json").read_text())
    assert len(manifest["invocations"]) == 2  # the history is kept across --fresh


@pytest.mark.slow
def test_an_interrupted_invocation_is_marked_in_the_manifest_and_a_finished_one_too(tmp_path):
    exp = load_experiment(experiment(tmp_path, [0.0, 1.0, 2.0]))

    def interrupt(result: dict) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(exp, options(tmp_path), on_result=interrupt)
    folder = tmp_path / "res" / "visible"
    [stopped] = json.loads((folder / "manifest.json").read_text())["invocations"]
    assert stopped["outcome"] == "interrupted" and len(stopped["ran"]) == 1
    run_campaign(exp, options(tmp_path))
    history = json.loads((folder / "manifest.json").read_text())["invocations"]
    assert [i["outcome"] for i in history] == ["interrupted", "finished"]
    assert len(history[1]["ran"]) == 2
