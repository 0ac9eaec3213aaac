"""The controller comparison on the full vehicle (experiments/vehicle_controller_comparison.toml,
study/vehicle_controllers.py): the experiment's runs, every controller flying the vehicle and its
twin for a short time through the real CLI, and the report section made from that campaign."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.paths import project_root
from windquad_cosim.study.document import Heading, Image, Table
from windquad_cosim.study.vehicle_controllers import CAMPAIGN, CONDITIONS, comparison_blocks, comparison_table

# its tests share module fixtures that run campaigns: one xdist worker runs them all, so they run once
pytestmark = pytest.mark.xdist_group(__name__)

COMPARISON = project_root() / "experiments" / f"{CAMPAIGN}.toml"
STEMS = ["controller", "controller_nominal", "controller_pid", "controller_dob", "controller_py"]
VEHICLE = {"I_z": 7.03e-3, "tau_max": 0.12, "eps": 0.35}   # systems/windquad_6dof.toml
TRANSIENT = 1.0


def test_the_experiment_flies_every_controller_on_both_plants_with_the_vehicle_settings():
    runs = load_experiment(COMPARISON).runs
    assert len(runs) == 15
    seen = set()
    for run in runs:
        c = run.spec.components
        assert c["controller"].fmu == c["kinematic_controller"].fmu  # the twin flies the same FMU
        for name in ("controller", "kinematic_controller"):
            assert {k: c[name].parameters[k] for k in VEHICLE} == VEHICLE
        assert c["reference"].parameters["V"] == 6.0 and c["plant"].parameters["v_a0"] == 6.0
        assert {n: s.fmi_version for n, s in c.items()} == dict.fromkeys(c, "2.0")
        seen.add((c["controller"].fmu.stem, c["reference"].parameters["shape"], run.values["wind.a_x"]))
    assert seen == {(s, shape, a) for s in STEMS for shape, a in ((0, 0.0), (1, 0.0), (1, 1.0))}


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """The comparison's experiment, 2 of its conditions for 3 s, run by `windquad run-campaign`."""
    folder = tmp_path_factory.mktemp("vcomp")
    toml = folder / "small.toml"
    toml.write_text(f'extends = "{COMPARISON}"\n[campaign]\nname = "{CAMPAIGN}"\n'
                    f'[metrics]\ntransient = {TRANSIENT}\n[design]\nmethod = "grid"\n'
                    '[design.values]\n"master.stop_time+reference.shape+wind.a_x+wind.a_y" = '
                    '[[3.0, 0, 0.0, 0.0], [3.0, 1, 1.0, 1.0]]\n'
                    f'"controller.fmu" = {[f"@fmus/{s}" for s in STEMS]}\n'.replace("'", '"')
                    + '[design.links]\n"kinematic_controller.fmu" = "controller.fmu"\n')
    result = windquad("run-campaign", toml, "--out-dir", folder / "results", "--no-report")
    assert result.returncode == 0, result.stdout + result.stderr
    return folder / "results"


@pytest.mark.slow
def test_every_controller_flies_the_full_vehicle(small):
    runs = pd.read_parquet(small / CAMPAIGN / "runs.parquet")
    assert len(runs) == 10 and (runs.status == "completed").all(), runs[["status", "message"]]
    assert np.isfinite(runs.rms_pos_error_ss).all() and np.isfinite(runs.rms_rplane_diff).all()
    table = comparison_table(small)
    inputs = dict(zip(table.name, table.freeze_input))
    assert inputs == {"controller": "connected", **dict.fromkeys(STEMS[1:], "dropped")}


def _twin_rms(results: Path, run_id: str) -> float:
    """The twin's RMS position error after the transient, from its recorded columns."""
    df = pd.read_parquet(results / CAMPAIGN / "timeseries" / f"{run_id}.parquet")
    ss = df.time >= TRANSIENT
    e = np.hypot(df["kinematic.x"] - df["reference.x_d"], df["kinematic.y"] - df["reference.y_d"])[ss]
    return float(np.sqrt(np.mean(e ** 2)))


@pytest.mark.slow
def test_the_report_section_puts_both_plants_side_by_side(small):
    blocks = comparison_blocks(small)
    assert isinstance(blocks[0], Heading) and sum(isinstance(b, Image) for b in blocks) == 2
    tables = [b for b in blocks if isinstance(b, Table)]
    headings = [b.text for b in blocks if isinstance(b, Heading) and b.level == 4]
    assert headings == [CONDITIONS[0], CONDITIONS[2]]  # the conditions run, in the comparison's order
    table = comparison_table(small)
    for heading, t in zip(headings, tables):
        assert len(t.rows) == 5 and t.rows[0][0] == "robust-adaptive (paper)"
        col = {h: i for i, h in enumerate(t.header)}
        for row, (_, run) in zip(t.rows, table[table.condition == heading].iterrows()):
            assert row[col["vehicle RMS [m]"]] == f"{run.rms_pos_error_ss:.3f}"
            assert math.isclose(float(row[col["twin RMS [m]"]]), _twin_rms(small, run.run_id), abs_tol=6e-4)
            assert float(row[col["twin RMS [m]"]]) != float(row[col["vehicle RMS [m]"]])
        assert "kinematic, V = 12 m/s, RMS [m]" not in t.header  # controller_comparison was not run here


@pytest.mark.slow
def test_a_run_that_did_not_complete_is_shown(small, tmp_path):
    results = tmp_path / "results"
    shutil.copytree(small, results)
    path = results / CAMPAIGN / "runs.parquet"
    runs = pd.read_parquet(path)
    pid = runs.index[runs["controller.fmu"].str.contains("controller_pid")][0]
    runs.loc[pid, ["status", "message"]] = ["diverged", "plant.x beyond the divergence limit"]
    runs.to_parquet(path)
    blocks = comparison_blocks(results)
    line = next(b for b in blocks if isinstance(b, Table))
    row = next(i for i, r in enumerate(line.rows) if r[0] == "PID")
    assert line.row_class[row] == "failed" and line.rows[row][1] == "diverged"
    assert "diverged: plant.x beyond the divergence limit" in line.rows[row][-1]
    assert "did not complete: PID on line, wind change (diverged)" in blocks[1].text
