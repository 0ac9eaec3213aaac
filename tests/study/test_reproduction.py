"""The reproduction end to end: the paper campaigns run as `make run-campaign`
runs them, and the claims table is built from their Parquet results."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import StudyError
from windquad_cosim.paths import project_root
from windquad_cosim.study.reproduction import CAMPAIGNS, Results, write_reproduction
from windquad_cosim.study.verdicts import NOT, PARTLY, REPRODUCED

# its tests share module fixtures that run campaigns: one xdist worker runs them all, so they run once
pytestmark = pytest.mark.xdist_group(__name__)

REPO_ROOT = project_root()


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    for name in CAMPAIGNS:
        exp = load_experiment(REPO_ROOT / "experiments" / f"{name}.toml")
        result = run_campaign(exp, CampaignOptions(out_dir=out, workers=2, progress=False))
        assert result.counts == {"completed": len(exp.runs)}, name
    return out


@pytest.mark.slow
def test_the_step_size_study_joins_the_reproduction(results, tmp_path):
    """A small step-size study (the design of experiments/step_size_study.toml,
    cut short) gives the report its accuracy section, measured against the reference."""
    small = tmp_path / "step_size_study.toml"
    small.write_text(f'extends = "{REPO_ROOT / "experiments" / "step_size_study.toml"}"\n'
                     '[campaign]\nname = "step_size_study"\n[master]\nstop_time = 10.0\n'
                     '[design]\nmethod = "grid"\n[design.values]\n"master.step" = [0.02, 0.01]\n'
                     '"controller.discretisation" = [0, 1]\n'
                     '[design.links]\n"controller.h_c" = "master.step"\n')
    run_campaign(load_experiment(small), CampaignOptions(out_dir=results, workers=2, progress=False))
    md, _, _ = write_reproduction(results)
    headings = [li for li in md.read_text().splitlines() if li.startswith("## ")]
    # the paper's figures right after the claims table, the accuracy material after them
    assert headings[:3] == ["## Claims", "## The paper's figures, drawn again",
                            "## How much of it is the co-simulation?"]
    section = md.read_text().split("## How much of it is the co-simulation?")[1].split("## ")[0]
    rows = {line.split("|")[1].strip(): line for line in section.splitlines()
            if line.startswith("| ") and "| gauss-seidel | zoh |" in line}
    order, constant = (float(c) for c in rows["sample and hold"].strip("|").split("|")[3:5])
    assert 0.8 < order < 1.3 and 5.0 < constant < 20.0  # first order, about 11 m/s x step
    # the mid-step controller, the default since issue #15: second order (the midpoint rule)
    order = float(rows["mid-step"].strip("|").split("|")[3])
    assert 1.6 < order < 2.8


@pytest.mark.slow
def test_claims_table_from_the_campaigns_and_an_up_to_date_reproduction_says_the_same_claims(results):
    from windquad_cosim.study.updates import update_reproduction

    md, html, items, drawn = update_reproduction(results, force=True)  # write_reproduction, and its stamp
    assert drawn
    _, _, again, drawn_again = update_reproduction(results)
    assert not drawn_again  # nothing changed: the claims it drew, not drawn again
    assert [(c.number, c.verdict, c.measured) for c in again] == [(c.number, c.verdict, c.measured) for c in items]
    assert [c.number for c in items] == [*range(1, 10), 11]  # no full-vehicle results here: no claim 10
    assert all(c.verdict in (REPRODUCED, PARTLY, NOT) and c.measured and c.reason and c.window for c in items)
    text = md.read_text()
    for c in items:
        assert c.claim.replace("|", "\\|") in text  # Markdown table cells escape |
    accuracy_figure = (results / "step_size_study" / "accuracy.png").exists()
    # the paper's ten, the step-size study's, the runs' error estimates against the reference
    assert html.read_text().count("data:image/png;base64,") == 10 + accuracy_figure + 1
    assert "within a factor of 2 in both RMS and max" in text
    # claim 1's numbers are the series' own: recompute them from the Parquet
    runs = pd.read_parquet(results / "paper_straight_line" / "runs.parquet")
    nominal = runs[runs["controller.adaptive"] == False].run_id.iloc[0]  # noqa: E712
    s = pd.read_parquet(results / "paper_straight_line" / "timeseries", filters=[("run_id", "==", nominal)])
    w = s[(s.time >= 15) & (s.time < 20)]
    mean_err = np.hypot(w["plant.x"] - w["reference.x_d"], w["plant.y"] - w["reference.y_d"]).mean()
    assert f"[15, 20) s: no compensation: mean error {mean_err:.3f} m" in items[0].measured
    # what docs/model.md section 7 states must come out: the uncompensated offset is |W_o|/K_p
    # and the static wind is estimated exactly by the adaptive law
    assert abs(mean_err - np.hypot(2.5, 2.0)) < 0.05
    assert items[1].verdict == REPRODUCED
    # the steady claims are measured outside the wind change at 20 s, and say so in the table
    assert all(c.window == "[10, 20) s; [30, 60] s" for c in items if c.number in (4, 5, 6, 11))
    assert "| [10, 20) s; [30, 60] s |" in text
    # claim 4 outside the change: adaptive alone is many times worse under the varying wind
    assert items[3].verdict == REPRODUCED and all(t.value > 10 for t in items[3].tests)
    # claim 5 shows its gain-matched baseline beside the paper's equal-K_p comparison
    assert "gain-matched baseline, adaptive only at K_p = K_p + K_s/phi = 11 1/s" in items[4].notes
    # the headline says which settings it counts and how many verdicts are fragile
    assert "(the paper's own settings, its heading law" in text and "of the verdicts fragile" in text
    # chattering of both commands from every controller sample
    assert "every controller sample" in items[8].reason and "v_q" in items[8].measured


def test_missing_campaigns_are_named(tmp_path):
    (tmp_path / "paper_sinusoid").mkdir()
    pd.DataFrame({"run_id": ["a"], "status": ["completed"]}).to_parquet(tmp_path / "paper_sinusoid" / "runs.parquet")
    missing = "no results of paper_straight_line, paper_baselines, paper_sign_vs_tanh"
    with pytest.raises(StudyError, match=missing) as raised:
        write_reproduction(tmp_path)
    assert "paper_sinusoid" not in str(raised.value)


def test_a_run_not_found_names_the_runs_table(tmp_path):
    for name in CAMPAIGNS:
        (tmp_path / name).mkdir()
        pd.DataFrame({"run_id": ["a", "b"], "status": ["completed"] * 2, "controller.phi": [0.0, 0.0]}) \
            .to_parquet(tmp_path / name / "runs.parquet")
    r = Results(tmp_path)
    with pytest.raises(StudyError, match=r"paper_sign_vs_tanh/runs\.parquet: 2 completed runs match"):
        r.run("paper_sign_vs_tanh", controller__phi=0.0)
    with pytest.raises(StudyError, match=r"paper_sinusoid/runs\.parquet: no column wind\.a_x"):
        r.run("paper_sinusoid", wind__a_x=1.0)
