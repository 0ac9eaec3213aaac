"""Bring your own controller (campaign/controllers.py): an experiment's scenario
flown by another controller with `--controller X`; the replaced controller's
sweeps kept only where X has the parameter with the same name and unit; equal
runs merged; an X that does not fit the controller role refused before any run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.controllers import controller_setting
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.fmubuild.python_fmus import python_fmus_dir
from windquad_cosim.paths import project_root

EXPERIMENTS = project_root() / "experiments"
SINUSOID = EXPERIMENTS / "paper_sinusoid.toml"
SHORT = {"master.stop_time": 1.0, "master.error_estimate": "none"}
SHIPPED_CONTROLLERS = ("controller", "controller_nominal", "controller_pid", "controller_dob", "controller_py")
PAPER_EXPERIMENTS = ("paper_straight_line", "paper_sinusoid", "paper_sign_vs_tanh", "robustness_wind",
                     "robustness_gust")


def _options(tmp_path: Path, workers: int = 2) -> CampaignOptions:
    return CampaignOptions(out_dir=tmp_path / "results", workers=workers, progress=False)


@pytest.mark.slow
def test_the_pid_on_the_paper_sinusoid_drops_the_sliding_sweep_and_flies_each_wind_once(tmp_path):
    exp = load_experiment(SINUSOID, SHORT, controller_setting("@fmus/controller_pid"))
    rep = exp.controller
    assert rep.dropped == ["controller.sliding"] and rep.kept == []
    assert any("controller.sliding" in line and "dropped" in line for line in rep.lines())
    # (0, 0, off), (1, 1, off), (1, 1, on): the last two are one run once sliding is gone
    assert exp.design_runs == 3 and len(exp.runs) == 2
    assert [(r.values["wind.a_x"], r.values["wind.a_y"]) for r in exp.runs] == [(0.0, 0.0), (1.0, 1.0)]
    assert all(r.spec.components["controller"].fmu.name == "controller_pid.fmu" for r in exp.runs)
    assert exp.name == "paper_sinusoid--controller_pid"
    result = run_campaign(exp, _options(tmp_path))
    assert result.counts == {"completed": 2}
    manifest = json.loads((result.directory / "manifest.json").read_text())
    assert manifest["controller"]["sweeps_dropped"] == ["controller.sliding"]
    assert manifest["controller"]["name"] == "controller_pid" and manifest["design_runs"] == 3
    series = next((result.directory / "timeseries").glob("*.parquet"))
    meta = pq.read_schema(series).metadata
    assert json.loads(meta[b"windquad.controller"])["sweeps_dropped"] == ["controller.sliding"]


def test_the_command_says_what_happened_to_the_sliding_sweep_and_counts_the_merged_run(tmp_path):
    out = windquad("run-campaign", SINUSOID, "--controller", "@fmus/controller_pid", "--dry-run")
    assert out.returncode == 0, out.stderr
    assert "sweeps dropped (not parameters of controller_pid with that unit): controller.sliding" in out.stdout
    assert "2 runs (3 in the design, 1 identical to another and run once)" in out.stdout


def test_the_experiments_own_controller_as_x_keeps_every_run_and_run_id():
    plain = load_experiment(EXPERIMENTS / "paper_sign_vs_tanh.toml")
    same = load_experiment(EXPERIMENTS / "paper_sign_vs_tanh.toml", controller=controller_setting("@fmus/controller"))
    assert [r.run_id for r in same.runs] == [r.run_id for r in plain.runs]
    assert same.controller.kept == ["controller.phi"] and same.controller.dropped == []


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _sweep_experiment(tmp_path: Path) -> Path:
    return _write(tmp_path / "sweep.toml", f"""
extends = "{EXPERIMENTS / 'straight_line.toml'}"
[campaign]
name = "sweep"
[master]
stop_time = 1.0
[components.controller.parameters]
phi = 0.1
[design]
method = "grid"
[design.values]
"controller.K_p_x" = [0.5, 1.0]
"controller.K_s_x" = [0.0, 2.0]
"wind.w0_x" = [1.0, 2.0]
[design.links]
"controller.K_s_y" = "controller.K_s_x"
""")


def test_a_sweep_carries_over_only_to_a_parameter_with_the_same_name_and_unit(tmp_path):
    path = _sweep_experiment(tmp_path)
    pid = load_experiment(path, controller=controller_setting("@fmus/controller_pid"))
    assert pid.controller.kept == ["controller.K_p_x"]
    assert pid.controller.dropped == ["controller.K_s_x", "controller.K_s_y"]
    assert pid.controller.values_dropped == ["controller.phi"]
    assert len(pid.runs) == 4 and pid.design_runs == 8
    assert {(r.values["controller.K_p_x"], r.values["wind.w0_x"]) for r in pid.runs} == \
        {(0.5, 1.0), (0.5, 2.0), (1.0, 1.0), (1.0, 2.0)}
    # a Python controller with its own phi in another unit: the value is not carried over
    source = (python_fmus_dir() / "controller_py.py").read_text().replace(
        '("h_c", 0.01, "s",', '("phi", 0.3, "rad", "Unrelated angle"),\n    ("h_c", 0.01, "s",')
    own = load_experiment(path, controller=controller_setting(_write(tmp_path / "ctrl" / "phi_rad.py", source)))
    assert "controller.phi" in own.controller.values_dropped
    assert own.controller.kept == [] and len(own.runs) == 2
    assert own.runs[0].spec.components["controller"].parameters == {}


def test_a_controller_settings_file_sets_values_and_crosses_its_own_sweep_with_the_scenario(tmp_path):
    settings = _write(tmp_path / "best.toml", """
name = "tuned_pid"
fmu = "@fmus/controller_pid"
[parameters]
K_i_x = 0.5
[design.values]
K_d_x = [0.1, 0.2]
""")
    exp = load_experiment(SINUSOID, SHORT, controller_setting(settings))
    assert exp.name == "paper_sinusoid--tuned_pid"
    assert len(exp.runs) == 4 and exp.swept == ["wind.a_x", "wind.a_y", "controller.K_d_x"]
    assert {r.values["controller.K_d_x"] for r in exp.runs} == {0.1, 0.2}
    assert all(r.spec.components["controller"].parameters["K_i_x"] == 0.5 for r in exp.runs)
    assert exp.controller.own == ["controller.K_d_x"]


def test_a_controller_settings_file_with_a_parameter_the_fmu_lacks_is_refused_naming_it(tmp_path):
    settings = _write(tmp_path / "bad.toml", 'fmu = "@fmus/controller_pid"\n[parameters]\nK_s_x = 1.0\n')
    with pytest.raises(SystemDescriptionError, match="controller_pid.fmu has no parameter 'K_s_x'"):
        load_experiment(SINUSOID, SHORT, controller_setting(settings))
    with pytest.raises(SystemDescriptionError, match="unknown key 'gains'"):
        controller_setting(_write(tmp_path / "typo.toml", 'fmu = "@fmus/controller_pid"\ngains = 1\n'))


def test_an_fmu_that_does_not_fit_the_controller_role_is_refused_before_any_run_naming_what_it_misses(tmp_path):
    with pytest.raises(SystemDescriptionError) as info:
        load_experiment(SINUSOID, SHORT, controller_setting("@fmus/wind"))
    text = str(info.value)
    assert "does not fit the controller role" in text
    assert "missing required input 'x_d'" in text and "missing required output 'tau_psi'" in text
    out = windquad("run-campaign", SINUSOID, "--controller", "@fmus/wind", "--out-dir", tmp_path)
    assert out.returncode != 0 and "missing required output 'v_q'" in out.stderr
    assert not (tmp_path / "paper_sinusoid--wind").exists()


def test_controller_and_a_set_of_controller_fmu_together_are_refused():
    out = windquad("simulate", EXPERIMENTS / "straight_line.toml", "--controller", "@fmus/controller_pid",
                   "--set", "controller.fmu=@fmus/controller_dob")
    assert out.returncode == 2 and "both choose the controller" in out.stderr


def test_the_vehicle_twin_flies_x_in_both_controller_components():
    exp = load_experiment(EXPERIMENTS / "vehicle_sinusoid.toml", controller=controller_setting("@fmus/controller_dob"))
    assert exp.controller.components == ["controller", "kinematic_controller"]
    spec = exp.runs[0].spec
    assert spec.components["kinematic_controller"].fmu.name == "controller_dob.fmu"
    # the vehicle's heading-loop settings are the DOB's too (same name and unit): kept
    assert spec.components["controller"].parameters["tau_max"] == pytest.approx(0.12)


@pytest.mark.slow
@pytest.mark.parametrize("experiment", PAPER_EXPERIMENTS)
def test_every_shipped_paper_and_robustness_experiment_flies_every_shipped_controller(experiment, tmp_path):
    for name in SHIPPED_CONTROLLERS:
        exp = load_experiment(EXPERIMENTS / f"{experiment}.toml", {"master.stop_time": 0.2,
                                                                  "master.error_estimate": "none"},
                              controller_setting(f"@fmus/{name}"))
        result = run_campaign(exp, _options(tmp_path / name))
        assert result.counts == {"completed": len(exp.runs)}, (experiment, name, result.counts)
        runs = pq.read_table(result.directory / "runs.parquet").to_pylist()
        assert all(r["controller.fmu"].endswith(f"{name}.fmu") for r in runs)
        assert all(not math.isnan(r["rms_pos_error"]) for r in runs)


@pytest.mark.slow
def test_a_point_past_the_merged_design_says_why_the_design_is_shorter():
    out = windquad("simulate", SINUSOID, "--point", 2, "--controller", "@fmus/controller_pid")
    assert out.returncode == 2
    assert "has 2 design points (0 to 1; 3 in the design, 1 identical to another once controller.sliding was " \
           "dropped for --controller)" in " ".join(out.stderr.split())


def test_an_fmus_name_that_is_not_built_is_refused_listing_the_built_ones():
    with pytest.raises(SystemDescriptionError, match=r"there is no FMU .*nope\.fmu \(built: .*controller_pid"):
        load_experiment(SINUSOID, SHORT, controller_setting("@fmus/nope"))
