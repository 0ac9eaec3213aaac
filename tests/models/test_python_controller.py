"""The Python controller template (fmus/python/controller_py.py, built with
pythonfmu): it meets the controller contract, validates, tracks, swaps in for
the C controller from the command line and in a campaign (local and Dask),
and an FMU that breaks the contract is refused before anything runs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.campaign.metrics import compute_metrics
from windquad_cosim.campaign.roles import check_interface, contract
from windquad_cosim.campaign.run_task import RunTask, execute_run
from windquad_cosim.campaign.runner import CampaignOptions, run_campaign
from windquad_cosim.errors import BuildError, SystemDescriptionError
from windquad_cosim.fmubuild.build import build_all, build_fmu
from windquad_cosim.fmubuild.build import main as build_main
from windquad_cosim.fmubuild.python_fmus import build_python_fmu, python_fmus_dir
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.master.fmi.component import InstancePool
from windquad_cosim.master.system.description import load_system
from windquad_cosim.paths import built_fmu, fmu_build_dir, models_dir, project_root

# its tests share module fixtures that run campaigns: one xdist worker runs them all, so they run once
pytestmark = pytest.mark.xdist_group(__name__)

REPO_ROOT = project_root()
TEMPLATE = python_fmus_dir() / "controller_py.py"
STRAIGHT_LINE = REPO_ROOT / "experiments" / "straight_line.toml"
COMPARISON = REPO_ROOT / "experiments" / "controller_comparison.toml"


@pytest.fixture(scope="module")
def comparison_system(tmp_path_factory) -> Path:
    """The comparison's system without its design (a design is not inherited through extends)."""
    path = tmp_path_factory.mktemp("comparison") / "comparison_system.toml"
    path.write_text(f'extends = "{COMPARISON}"\n')
    return path

CONTROLLERS = ("controller", "controller_nominal", "controller_pid", "controller_dob", "controller_py")
TIMING = ["wall_time_s", "setup_s", "init_s", "step_s", "write_s", "reused"]  # differ between executors


@pytest.fixture(scope="module")
def controllers() -> list[str]:
    """Build the standard FMUs and controller_py; the other controllers only
    if their sources are there and compile. Returns the controllers available."""
    build_all([models_dir() / m for m in ("plant", "wind", "reference", "controller")], fmu_build_dir())
    build_python_fmu(TEMPLATE, fmu_build_dir())
    available = []
    for name in CONTROLLERS:
        if name not in ("controller", "controller_py") and (models_dir() / name / "model.toml").exists():
            try:
                build_fmu(models_dir() / name, "2.0", fmu_build_dir())
            except BuildError:
                continue
        if built_fmu(name, "2.0").exists():
            available.append(name)
    return available


@pytest.fixture(scope="module")
def py_fmu(controllers) -> Path:
    return built_fmu("controller_py", "2.0")


def run(path: Path, overrides: dict) -> pd.DataFrame:
    spec = load_system(path, overrides)
    with Simulation(spec) as sim:
        table = sim.run()
        assert sim.exit_reason.value == "completed", sim.exit_message
    return table.to_pandas()


# -- the FMU itself --------------------------------------------------------------

def test_template_meets_the_contract_and_validates(py_fmu):
    assert check_interface(py_fmu) == []
    assert validate_fmu(str(py_fmu)) == []
    md = read_model_description(str(py_fmu))
    assert (md.fmiVersion, md.modelName, md.coSimulation.modelIdentifier) == ("2.0", "controller_py", "controller_py")
    # the units are written (pythonfmu 0.7 cannot: the template adds them) and are the C controller's
    c = {v.name: v for v in read_model_description(str(built_fmu("controller", "2.0"))).modelVariables}
    py = {v.name: v for v in md.modelVariables}
    for req in contract("controller"):
        if req.required or req.name in py:
            assert py[req.name].unit == c[req.name].unit == req.unit, req.name
            assert py[req.name].causality == req.causality, req.name
    assert {u.name for u in md.unitDefinitions} >= {v.unit for v in md.modelVariables if v.unit}
    # sampled: discrete outputs without feedthrough (the master then steps it first)
    assert all(py[n].variability == "discrete" for n in ("v_q", "tau_psi", "psi_d"))
    assert all(u.dependencies == [] for u in md.outputs)
    params = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    assert set(params) == {"K_p", "Lambda", "eps", "tau_max", "I_z", "h_c"}


@pytest.mark.slow
def test_builder_skips_up_to_date_and_takes_scripts_on_the_command_line(tmp_path):
    script = tmp_path / "my_ctrl.py"
    script.write_text(TEMPLATE.read_text())
    out = tmp_path / "out"
    assert build_main([str(script), "--out", str(out)]) == 0
    target = out / "fmi2" / "my_ctrl.fmu"
    assert read_model_description(str(target)).modelName == "my_ctrl"  # the model is named after its file
    assert not (out / "fmi3").exists()                                 # pythonfmu: FMI 2.0 only
    built = target.stat().st_mtime_ns
    assert build_python_fmu(script, out) == target and target.stat().st_mtime_ns == built
    os.utime(script, ns=(built + 10**9, built + 10**9))
    build_python_fmu(script, out)
    assert target.stat().st_mtime_ns > built
    assert [p.name for p in (out / "fmi2").iterdir()] == ["my_ctrl.fmu"]  # no partial file left


def test_a_broken_script_fails_the_build_with_its_error(tmp_path):
    script = tmp_path / "broken.py"
    script.write_text(TEMPLATE.read_text().replace("import math\n", "import math_that_does_not_exist\n"))
    with pytest.raises(BuildError, match="math_that_does_not_exist"):
        build_python_fmu(script, tmp_path / "out")
    assert not (tmp_path / "out" / "fmi2" / "broken.fmu").exists()


# -- in the loop -----------------------------------------------------------------

def test_tracks_the_straight_line_and_estimates_the_static_wind(py_fmu):
    df = run(STRAIGHT_LINE, {"controller.fmu": str(py_fmu)})   # paper figs. 5-8: wind change at 20 s, 40 s
    m = compute_metrics(df)
    assert m["final_pos_error"] < 1e-3 and m["rms_pos_error"] < 1.5 and m["max_pos_error_ss"] < 6.0
    last = df.iloc[-1]
    # adaptation without the sliding term estimates a static wind exactly (docs/model.md section 7)
    assert last["controller.w_hat_x"] == pytest.approx(-3.0, abs=1e-3)
    assert last["controller.w_hat_y"] == pytest.approx(2.0, abs=1e-3)
    assert abs(last["plant.psi"] - last["controller.psi_d"]) < 1e-3
    assert np.abs(df["controller.tau_psi"]).max() <= 50.0


@pytest.fixture(scope="module")
def continuous_py_fmu(tmp_path_factory, controllers) -> Path:
    """The template with its outputs declared continuous (pythonfmu's default)."""
    old = "variability=Fmi2Variability.discrete"
    text = TEMPLATE.read_text()
    assert old in text
    tmp = tmp_path_factory.mktemp("continuous")
    script = tmp / "controller_continuous.py"
    script.write_text(text.replace(old, "variability=Fmi2Variability.continuous"))
    return build_python_fmu(script, tmp / "out")


def test_gauss_seidel_order_does_not_depend_on_a_swapped_controllers_declarations(py_fmu, continuous_py_fmu):
    """The standard wiring says its controller is sampled: a controller that declares its outputs
    continuous is stepped in the same place, and flies the same flight as the C law."""
    from windquad_cosim.master.system.ordering import gauss_seidel_order

    flights = {}
    for fmu in (py_fmu, continuous_py_fmu):
        spec = load_system(STRAIGHT_LINE, {"controller.fmu": str(fmu), "master.stop_time": 25.0})
        with Simulation(spec) as sim:
            flights[fmu] = sim.run().to_pandas()
            assert sim.exit_reason.value == "completed", sim.exit_message
        assert gauss_seidel_order(spec, {(c.source.component, c.source.variable): "continuous"
                                         for c in spec.connections})[0] == "controller"
    c = run(STRAIGHT_LINE, {"controller.sliding": False, "controller.heading_ff": False,
                            "controller.discretisation": 0, "master.stop_time": 25.0})
    for col in ("plant.x", "plant.y", "plant.psi", "controller.v_q", "controller.tau_psi"):
        np.testing.assert_array_equal(flights[continuous_py_fmu][col], flights[py_fmu][col], err_msg=col)
        np.testing.assert_allclose(flights[continuous_py_fmu][col], c[col], rtol=0, atol=1e-9, err_msg=col)


@pytest.mark.slow
def test_check_interface_warns_of_continuous_controller_outputs(py_fmu, continuous_py_fmu):
    from windquad_cosim.campaign.roles import interface_findings

    problems, warnings = interface_findings(continuous_py_fmu, "controller")
    assert problems == []
    assert any("outputs v_q, tau_psi, psi_d" in w and "declared continuous" in w for w in warnings), warnings
    assert not any("declared continuous" in w for w in interface_findings(py_fmu, "controller")[1])
    out = subprocess.run([sys.executable, "-m", "windquad_cosim", "check-interface", str(continuous_py_fmu)],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "warning: outputs v_q" in out.stdout


@pytest.mark.slow
def test_is_the_c_law_without_sliding_term_and_heading_feedforward(py_fmu, comparison_system):
    """The template is docs/model.md section 4 with sliding = false, heading_ff = false, sampled
    and held: the C controller with those switches (and discretisation = 0) flies the same flight,
    to rounding."""
    for scenario in ({}, {"master.stop_time": 60.0, "reference.shape": 1, "wind.a_x": 1.0, "wind.a_y": 1.0}):
        py = run(comparison_system, {"controller.fmu": str(py_fmu), **scenario})
        c = run(comparison_system, {"controller.sliding": False, "controller.heading_ff": False,
                                    "controller.discretisation": 0, **scenario})
        for col in ("plant.x", "plant.y", "plant.psi", "controller.v_q", "controller.tau_psi",
                    "controller.w_hat_x", "controller.w_hat_y"):
            np.testing.assert_allclose(py[col], c[col], rtol=0, atol=1e-9, err_msg=col)


@pytest.mark.slow
@pytest.mark.parametrize("fmu", ["controller_py", "controller", "@fmus/controller_py"])
def test_swap_from_the_command_line(py_fmu, fmu, comparison_system):
    if not fmu.startswith("@"):  # a path relative to the working directory
        fmu = os.path.relpath(built_fmu(fmu, "2.0"), REPO_ROOT)
    for experiment in (STRAIGHT_LINE, comparison_system):  # the comparison without its design: the same flight
        out = subprocess.run([sys.executable, "-m", "windquad_cosim", "simulate", str(experiment),
                              "--set", f"controller.fmu={fmu}", "--stop-time", "30"],
                             capture_output=True, text=True, cwd=REPO_ROOT)
        assert out.returncode == 0, out.stderr
        assert ": completed" in out.stdout and "tracking error" in out.stdout


@pytest.mark.slow
def test_reused_instances_give_the_same_run_as_fresh_ones(py_fmu, tmp_path):
    """fmi2Reset of a pythonfmu FMU makes a new Python object: a pooled
    instance starts from the parameters' start values, not from the last run."""
    exp = load_experiment(COMPARISON)
    py = [r for r in exp.runs if r.values["controller.fmu"] == "@fmus/controller_py"]
    line = next(r for r in py if r.values["reference.shape"] == 0)
    other = next(r for r in py if r.values["wind.a_x"] == 1.0)

    def task(r, tag, **params):
        data = r.data
        if params:
            data = {**data, "components": {**data["components"], "controller": {
                **data["components"]["controller"], "parameters": params}}}
        return RunTask(run_id=r.run_id, index=r.index, data=data, source="test",
                       timeseries=str(tmp_path / tag / f"{r.run_id}.parquet"))

    pool = InstancePool()
    first = execute_run(task(line, "1"), pool)
    execute_run(task(other, "2", K_p=2.0, Lambda=1.0), pool)  # other values, then reset
    third = execute_run(task(line, "3"), pool)
    pool.close()
    fresh = execute_run(task(line, "4"), None)
    assert first["status"] == third["status"] == fresh["status"] == "completed"
    for key in ("rms_pos_error", "max_heading_rate", "final_wind_estimate_error"):
        assert first[key] == third[key] == fresh[key]
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "1" / f"{line.run_id}.parquet"),
                                  pd.read_parquet(tmp_path / "3" / f"{line.run_id}.parquet"))


# -- in campaigns ----------------------------------------------------------------

def test_the_comparison_campaign_crosses_every_controller_with_every_condition(controllers):
    missing = [c for c in CONTROLLERS if c not in controllers]
    if missing:
        pytest.skip(f"not built yet: {', '.join(missing)}")
    exp = load_experiment(COMPARISON)
    assert len(exp.runs) == 15
    assert [r.values["controller.fmu"] for r in exp.runs[:5]] == [f"@fmus/{c}" for c in CONTROLLERS]
    assert {(r.values["master.stop_time"], r.values["reference.shape"], r.values["wind.a_x"]) for r in exp.runs} \
        == {(40.0, 0, 0.0), (60.0, 1, 0.0), (60.0, 1, 1.0)}
    assert not any(r.spec.components["controller"].parameters for r in exp.runs)  # each at its defaults
    assert {r.spec.components["controller"].fmu for r in exp.runs} == {built_fmu(c, "2.0") for c in CONTROLLERS}
    assert all("fmi2" in str(c.fmu) for r in exp.runs for c in r.spec.components.values())


def comparison_experiment(tmp_path: Path, controllers: list[str]) -> Path:
    """controller_comparison.toml's design with the controllers built so far,
    two conditions, 10 s flights ([design] is not inherited: it is restated)."""
    path = tmp_path / "comparison.toml"
    fmus = ", ".join(f'"@fmus/{c}"' for c in controllers)
    path.write_text(f'extends = "{COMPARISON}"\n[campaign]\nname = "cmp"\n[design]\nmethod = "grid"\n'
                    '[design.values]\n"master.stop_time+reference.shape+wind.a_x+wind.a_y" = '
                    '[[10.0, 0, 0.0, 0.0], [10.0, 1, 1.0, 1.0]]\n'
                    f'"controller.fmu" = [{fmus}]\n')
    return path


def read_runs(directory: Path) -> pd.DataFrame:
    return pd.read_parquet(directory / "runs.parquet").sort_values("index").reset_index(drop=True)


def read_series(directory: Path) -> pd.DataFrame:
    s = pd.read_parquet(directory / "timeseries")
    s["run_id"] = s.run_id.astype(str)
    return s.sort_values(["run_id", "time"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def local_campaign(tmp_path_factory, controllers) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("campaign")
    path = comparison_experiment(tmp, controllers)
    result = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp / "local", workers=2, progress=False))
    return path, result.directory


@pytest.mark.slow
def test_runs_in_a_local_campaign(local_campaign, controllers):
    _, directory = local_campaign
    runs = read_runs(directory)
    assert len(runs) == 2 * len(controllers) and (runs.status == "completed").all()
    assert set(runs["controller.fmu"]) == {f"build/fmus/fmi2/{c}.fmu" for c in controllers}  # path and sha256
    py = runs[runs["controller.fmu"] == "build/fmus/fmi2/controller_py.fmu"]
    assert len(py) == 2 and (py.rms_pos_error < 3.0).all() and py.rms_wind_estimate_error.notna().all()
    assert py["controller.fmu_sha256"].nunique() == 1


@pytest.mark.slow
def test_the_comparison_report_tables_every_controller(local_campaign, controllers):
    from windquad_cosim.study.report import write_report

    _, directory = local_campaign
    md, _ = write_report(directory)
    text = md.read_text()
    section = text[text.index("## Comparison of the controllers"):text.index("## Metrics against")]
    table = section[section.index("### rms_pos_error_ss"):].split("###")[1]
    for c in controllers:  # by the FMU's stem, one row each
        assert f"| {c} |" in table


@pytest.mark.slow
def test_dask_gives_the_same_runs_as_the_local_executor(local_campaign, tmp_path):
    path, local = local_campaign
    dask = run_campaign(load_experiment(path), CampaignOptions(out_dir=tmp_path / "dask", executor="dask", workers=2,
                                                               progress=False)).directory
    a, b = read_runs(local), read_runs(dask)
    assert (b.status == "completed").all()
    pd.testing.assert_frame_equal(a.drop(columns=TIMING), b.drop(columns=TIMING))
    pd.testing.assert_frame_equal(read_series(local), read_series(dask))


# -- incompatible FMUs are refused before any run ------------------------------------

BROKEN = {
    # output v_q renamed v_cmd
    "controller_renamed": (('("v_q", "m/s"', 'self.v_q,'), ('("v_cmd", "m/s"', 'self.v_cmd,'),
                           "missing required output 'v_q' [m/s]", "has no variable 'v_q'"),
    # heading input declared in degrees
    "controller_deg": (('("psi", "rad",',), ('("psi", "deg",',),
                       "'psi' has unit 'deg'; the controller contract needs 'rad'",
                       "unit 'rad' of plant.psi does not match 'deg' of controller.psi"),
}


@pytest.fixture(scope="module", params=sorted(BROKEN))
def broken(request, tmp_path_factory, controllers) -> tuple[Path, str, str]:
    olds, news, interface_msg, system_msg = BROKEN[request.param]
    tmp = tmp_path_factory.mktemp(request.param)
    text = TEMPLATE.read_text()
    for old, new in zip(olds, news):
        assert old in text, old
        text = text.replace(old, new)
    script = tmp / f"{request.param}.py"
    script.write_text(text)
    return build_python_fmu(script, tmp / "out"), interface_msg, system_msg


@pytest.mark.slow
def test_check_interface_names_the_variable(broken):
    fmu, interface_msg, _ = broken
    assert validate_fmu(str(fmu)) == []          # a valid FMU, just not a controller
    problems = check_interface(fmu)
    assert len(problems) == 1 and interface_msg in problems[0]
    out = subprocess.run([sys.executable, "-m", "windquad_cosim", "check-interface", str(fmu)],
                         capture_output=True, text=True)
    assert out.returncode == 1 and interface_msg in out.stdout


@pytest.mark.slow
def test_simulation_refuses_it_before_instantiating(broken):
    fmu, _, system_msg = broken
    spec = load_system(STRAIGHT_LINE, {"controller.fmu": str(fmu)})
    with pytest.raises(SystemDescriptionError) as info:
        Simulation(spec)
    assert system_msg in str(info.value)
    out = subprocess.run([sys.executable, "-m", "windquad_cosim", "simulate", str(STRAIGHT_LINE),
                          "--set", f"controller.fmu={fmu}"], capture_output=True, text=True)
    assert out.returncode != 0 and system_msg in out.stderr


@pytest.mark.slow
def test_campaign_refuses_it_before_any_run(broken, tmp_path):
    fmu, _, system_msg = broken
    path = tmp_path / "exp.toml"
    path.write_text(f'extends = "{COMPARISON}"\n[campaign]\nname = "bad"\n[design.values]\n'
                    f'"controller.fmu" = ["@fmus/controller", "{fmu}"]\n')
    with pytest.raises(SystemDescriptionError) as info:
        load_experiment(path)
    assert system_msg in str(info.value) and str(path) in str(info.value)
    out = subprocess.run([sys.executable, "-m", "windquad_cosim", "run-campaign", str(path),
                          "--out-dir", str(tmp_path / "res")], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode != 0 and system_msg in out.stderr
    assert not (tmp_path / "res").exists()


@pytest.mark.slow
def test_two_python_fmus_from_scripts_of_one_name_each_run_their_own(tmp_path, controllers):
    """pythonfmu imports a script by module name once per process; the component
    layer makes each FMU load its own script even when the names collide."""
    finals = []
    for k_p in (1.0, 3.0):
        folder = tmp_path / f"kp{k_p:g}"
        folder.mkdir()
        text = TEMPLATE.read_text()
        assert '("K_p", 1.0, "1/s"' in text
        script = folder / "same_name.py"
        script.write_text(text.replace('("K_p", 1.0, "1/s"', f'("K_p", {k_p!r}, "1/s"'))
        fmu = build_python_fmu(script, folder / "out")
        df = run(STRAIGHT_LINE, {"controller.fmu": str(fmu), "master.stop_time": 3.0})
        finals.append(float((df["plant.y"] - df["reference.y_d"]).iloc[20]))  # at t = 1 s
    # from y0 = 1 m a stiffer gain is closer at 1 s (were the first script run twice, equal)
    assert abs(finals[1]) < abs(finals[0]) - 0.05


def test_the_native_kernel_steps_a_python_controller_bit_for_bit(py_fmu):
    """ctypes releases the GIL for every FMU call, from Python as from the
    kernel, and pythonfmu takes it in each call: the kernel runs it, exactly."""
    tables = {}
    for kernel in ("python", "native"):
        spec = load_system(STRAIGHT_LINE, {"controller.fmu": str(py_fmu), "master.stop_time": 4.0,
                                           "master.kernel": kernel})
        with Simulation(spec) as sim:
            tables[kernel] = sim.run()
            assert sim.loop == kernel and sim.exit_reason.value == "completed"
    pd.testing.assert_frame_equal(tables["python"].to_pandas(), tables["native"].to_pandas(), check_exact=True)
