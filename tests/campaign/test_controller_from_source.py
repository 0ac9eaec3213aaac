"""A Python controller run from its source file (fmubuild/python_fmus.py
fmu_from_source): built with pythonfmu into a cache keyed by the file's content and
pythonfmu's version; an edit takes effect on the next run, an unchanged file is not
rebuilt, two files of one name in different folders do not collide, and the run's
provenance holds the source's sha256."""

from __future__ import annotations

import hashlib
import json
import re
import zipfile
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.support.cli_run import windquad
from windquad_cosim.campaign.experiment import load_experiment
from windquad_cosim.fmubuild.python_fmus import fmu_from_source, python_fmus_dir
from windquad_cosim.master.execution.simulation import Simulation
from windquad_cosim.paths import project_root

TEMPLATE = python_fmus_dir() / "controller_py.py"
STRAIGHT_LINE = project_root() / "experiments" / "straight_line.toml"


def _copy(path: Path, k_p: float = 1.0, extra: str = "") -> Path:
    """The template with another K_p (and a comment that makes the content, and so the cache key, new)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = TEMPLATE.read_text().replace('("K_p", 1.0,', f'("K_p", {k_p!r},')
    path.write_text(text + f"\n# {extra or path}\n")
    return path


def _rms(out: str) -> float:
    return float(re.search(r"RMS ([0-9.e+-]+) m", out).group(1))


def test_an_unchanged_source_is_not_rebuilt_and_an_edited_one_is(tmp_path):
    source = _copy(tmp_path / "my_ctrl.py")
    first = fmu_from_source(source, tmp_path / "cache")
    again = fmu_from_source(source, tmp_path / "cache")
    assert first.built and not again.built
    assert again.fmu == first.fmu and again.fmu.stat().st_mtime_ns == first.fmu.stat().st_mtime_ns
    _copy(source, k_p=2.0, extra="edited")
    edited = fmu_from_source(source, tmp_path / "cache")
    assert edited.built and edited.fmu != first.fmu
    assert edited.source_sha256 == hashlib.sha256(source.read_bytes()).hexdigest()


def test_the_fmus_sha256_covers_the_source_it_holds(tmp_path):
    source = _copy(tmp_path / "my_ctrl.py")
    built = fmu_from_source(source, tmp_path / "cache")
    with zipfile.ZipFile(built.fmu) as z:
        assert z.read(f"resources/{built.module}.py") == source.read_bytes()


def test_two_sources_of_one_name_in_different_folders_do_not_collide_in_one_process(tmp_path):
    a = fmu_from_source(_copy(tmp_path / "a" / "my_ctrl.py", k_p=0.5), tmp_path / "cache")
    b = fmu_from_source(_copy(tmp_path / "b" / "my_ctrl.py", k_p=3.0), tmp_path / "cache")
    assert a.fmu != b.fmu and a.module != b.module

    def final_error(fmu: Path) -> float:
        exp = load_experiment(STRAIGHT_LINE, {"master.stop_time": 4.0, "controller.fmu": str(fmu)})
        with Simulation(exp.runs[0].spec) as sim:
            table = sim.run().to_pandas()
        return float(((table["plant.y"] - table["reference.y_d"]) ** 2).mean())

    first_a, first_b, again_a = final_error(a.fmu), final_error(b.fmu), final_error(a.fmu)
    assert first_a != first_b           # b ran its own law, not a's module imported earlier
    assert again_a == first_a           # and a its own after b


@pytest.mark.slow
def test_simulate_runs_a_copy_of_the_template_and_an_edit_changes_the_next_result(tmp_path):
    source = _copy(tmp_path / "some" / "dir" / "my_ctrl.py")
    out = tmp_path / "run.parquet"
    first = windquad("simulate", STRAIGHT_LINE, "--controller", source, "--stop-time", 8, "--out", out)
    assert first.returncode == 0, first.stderr
    assert f"controller: my_ctrl (built from {source}" in first.stderr
    meta = pq.read_schema(out).metadata
    record = json.loads(meta[b"windquad.controller"])
    assert record["source"]["source_sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()
    fmus = json.loads(meta[b"windquad.fmus"])
    assert fmus["controller"]["sha256"] == record["fmu_sha256"]
    _copy(source, k_p=2.5, extra="a gain changed")
    second = windquad("simulate", STRAIGHT_LINE, "--controller", source, "--stop-time", 8)
    assert second.returncode == 0, second.stderr
    assert _rms(second.stdout) != _rms(first.stdout)


def test_a_system_may_name_a_python_source_as_a_components_fmu(tmp_path):
    source = _copy(tmp_path / "ctrl" / "my_law.py")
    experiment = tmp_path / "exp.toml"
    experiment.write_text(f'extends = "{STRAIGHT_LINE}"\n[master]\nstop_time = 1.0\n'
                          '[components.controller]\nfmu = "ctrl/my_law.py"\n')
    exp = load_experiment(experiment)
    fmu = exp.runs[0].spec.components["controller"].fmu
    assert fmu.suffix == ".fmu" and fmu.stem == "my_law"
    assert exp.sources["controller"]["source_sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()


def test_a_source_that_does_not_build_is_a_usage_error_with_pythonfmus_reason(tmp_path):
    broken = tmp_path / "broken.py"
    broken.write_text("this is not python(\n")
    out = windquad("simulate", STRAIGHT_LINE, "--controller", broken)
    assert out.returncode == 2 and "build failed" in out.stderr and "SyntaxError" in out.stderr


def test_a_design_may_sweep_python_sources_beside_fmus(tmp_path):
    _copy(tmp_path / "ctrl" / "mine.py")
    experiment = tmp_path / "exp.toml"
    experiment.write_text(f'extends = "{STRAIGHT_LINE}"\n[master]\nstop_time = 1.0\n[design]\n[design.values]\n'
                          '"controller.fmu" = ["ctrl/mine.py", "@fmus/controller_pid"]\n')
    exp = load_experiment(experiment)
    assert [r.spec.components["controller"].fmu.stem for r in exp.runs] == ["mine", "controller_pid"]
    assert [r["source"] for r in exp.sources.values()] == [str((tmp_path / "ctrl" / "mine.py").resolve())]
