"""Locating the project (paths.py): WINDQUAD_PROJECT or use_project, the current
directory and its parents, the editable checkout; WINDQUAD_FMU_DIR; and a
non-editable install that finds the project only through the first two."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from windquad_cosim import paths
from windquad_cosim.errors import ProjectNotFoundError, WindquadError
from windquad_cosim.paths import (
    built_fmu,
    find_project,
    fmu_build_dir,
    framework_dir,
    models_dir,
    project_root,
    use_project,
)

REPO_ROOT = project_root()


def make_project(folder: Path) -> Path:
    """The two marker files of a project, nothing else."""
    (folder / "fmus" / "framework").mkdir(parents=True)
    (folder / "experiments" / "systems").mkdir(parents=True)
    (folder / "experiments" / "systems" / "windquad.toml").write_text("")
    return folder.resolve()


@pytest.fixture
def clean(monkeypatch, tmp_path):
    """No project variables, cwd in an empty folder, and no editable checkout to fall back on."""
    for name in (paths.PROJECT_ENV, paths.FMU_DIR_ENV):
        # setenv first so that monkeypatch restores the variable even when use_project() sets it directly
        monkeypatch.setenv(name, "")
        monkeypatch.delenv(name)
    monkeypatch.setattr(paths, "_CHECKOUT", tmp_path / "not-a-checkout")
    nowhere = tmp_path / "nowhere"
    nowhere.mkdir()
    monkeypatch.chdir(nowhere)
    paths._resolve.cache_clear()  # results cached by earlier tests must not leak in (nor out)
    yield tmp_path
    paths._resolve.cache_clear()


def test_the_checkout_is_a_project():
    assert paths.is_project(REPO_ROOT)
    assert (REPO_ROOT / "pyproject.toml").is_file()
    assert framework_dir() == REPO_ROOT / "fmus" / "framework"
    assert models_dir() == REPO_ROOT / "fmus" / "models"


def test_environment_variable_wins_over_the_current_directory(clean, monkeypatch):
    chosen = make_project(clean / "chosen")
    here = make_project(clean / "here")
    monkeypatch.chdir(here)
    assert project_root() == here
    monkeypatch.setenv(paths.PROJECT_ENV, str(chosen))
    assert project_root() == chosen
    assert models_dir() == chosen / "fmus" / "models"


def test_use_project_sets_the_variable_for_children(clean):
    chosen = make_project(clean / "chosen")
    use_project(chosen)  # the fixture restores the environment afterwards
    assert os.environ[paths.PROJECT_ENV] == str(chosen)
    assert project_root() == chosen
    child = subprocess.run([sys.executable, "-c", "from windquad_cosim.paths import project_root; "
                            "print(project_root())"], capture_output=True, text=True, check=True)
    assert child.stdout.strip() == str(chosen)


def test_use_project_refuses_a_folder_that_is_not_a_project(clean):
    with pytest.raises(ProjectNotFoundError, match="not a windquad project"):
        use_project(clean)
    assert paths.PROJECT_ENV not in os.environ


def test_a_wrong_environment_variable_is_an_error_not_a_fallback(clean, monkeypatch):
    monkeypatch.chdir(make_project(clean / "here"))
    monkeypatch.setenv(paths.PROJECT_ENV, str(clean / "missing"))
    with pytest.raises(ProjectNotFoundError, match=f"{paths.PROJECT_ENV}=.*missing is not a windquad project"):
        project_root()
    assert find_project() is None


def test_the_current_directory_and_its_parents_are_searched(clean, monkeypatch):
    root = make_project(clean / "proj")
    deep = root / "results" / "some_campaign"
    deep.mkdir(parents=True)
    monkeypatch.chdir(deep)
    assert project_root() == root
    assert fmu_build_dir() == root / "build" / "fmus"


def test_the_nearest_project_upward_is_taken(clean, monkeypatch):
    outer = make_project(clean / "outer")
    inner = make_project(outer / "vendor" / "inner")
    monkeypatch.chdir(inner / "fmus")
    assert project_root() == inner


def test_a_pyproject_naming_the_package_marks_a_project(clean, monkeypatch):
    mine, other = clean / "mine", clean / "other"
    for folder, name in ((mine, "windquad_cosim"), (other, "something-else")):
        (folder / "sub").mkdir(parents=True)
        (folder / "pyproject.toml").write_text(f'[project]\nname = "{name}"\n')
    monkeypatch.chdir(mine / "sub")
    assert project_root() == mine.resolve()
    monkeypatch.chdir(other / "sub")
    with pytest.raises(ProjectNotFoundError):
        project_root()
    (other / "pyproject.toml").write_text("not [ toml")
    assert not paths.is_project(other)


def test_a_folder_with_only_one_marker_is_not_a_project(clean):
    (clean / "half" / "fmus" / "framework").mkdir(parents=True)
    assert not paths.is_project(clean / "half")


def test_the_editable_checkout_is_the_last_resort(clean, monkeypatch):
    checkout = make_project(clean / "checkout")
    monkeypatch.setattr(paths, "_CHECKOUT", checkout)
    assert project_root() == checkout
    here = make_project(clean / "here")
    monkeypatch.chdir(here)
    assert project_root() == here  # the current directory comes first


def test_not_found_says_what_was_searched_and_how_to_fix_it(clean):
    with pytest.raises(ProjectNotFoundError) as info:
        project_root()
    assert isinstance(info.value, WindquadError)
    text = str(info.value)
    assert str(Path.cwd()) in text  # where the search started
    assert "not-a-checkout" in text  # where the package is
    for fix in ("cd into a checkout", "--project DIR", f"{paths.PROJECT_ENV}=DIR"):
        assert fix in text
    assert find_project() is None
    with pytest.raises(ProjectNotFoundError):
        framework_dir()


def test_the_answer_follows_the_variable_and_the_current_directory(clean, monkeypatch):
    a, b = make_project(clean / "a"), make_project(clean / "b")
    monkeypatch.chdir(a)
    assert project_root() == a
    monkeypatch.chdir(b)
    assert project_root() == b
    monkeypatch.setenv(paths.PROJECT_ENV, str(a))
    assert project_root() == a
    monkeypatch.setenv(paths.PROJECT_ENV, str(b))
    assert project_root() == b


def test_fmu_dir_variable_overrides_the_build_dir_and_needs_no_project(clean, monkeypatch):
    out = clean / "elsewhere"
    monkeypatch.setenv(paths.FMU_DIR_ENV, str(out))
    assert fmu_build_dir() == out
    assert built_fmu("plant", "3.0") == out / "fmi3" / "plant.fmu"
    assert built_fmu("wind") == out / "fmi2" / "wind.fmu"
    monkeypatch.chdir(make_project(clean / "proj"))
    assert fmu_build_dir() == out  # wins over the project's build/fmus too
    monkeypatch.delenv(paths.FMU_DIR_ENV)
    assert fmu_build_dir() == clean.resolve() / "proj" / "build" / "fmus"


@pytest.mark.slow
def test_importing_every_module_needs_no_project(tmp_path):
    """Resolution is lazy: with a wrong WINDQUAD_PROJECT every module still imports."""
    code = ("import importlib, pkgutil, windquad_cosim\n"
            "for m in pkgutil.walk_packages(windquad_cosim.__path__, 'windquad_cosim.'):\n"
            "    if not m.name.endswith('__main__'):\n"
            "        importlib.import_module(m.name)\n"
            "from windquad_cosim.paths import project_root\n"
            "project_root()\n")
    env = {**os.environ, paths.PROJECT_ENV: str(tmp_path / "missing")}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines()[-1].startswith("windquad_cosim.errors.ProjectNotFoundError"), proc.stderr


@pytest.mark.slow
def test_a_non_editable_install_finds_the_project(tmp_path):
    """pip install (not -e) into a folder: the package no longer sits in the checkout,
    so only WINDQUAD_PROJECT and the current directory can find it. Offline."""
    source = tmp_path / "source"  # a copy, so the build leaves nothing in the checkout
    shutil.copytree(REPO_ROOT / "src", source / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO_ROOT / name, source / name)
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--no-index", "--target", str(site), str(source)], check=True, capture_output=True, text=True)
    shutil.rmtree(source)  # the installed copy must not lean on its source either

    env = {k: v for k, v in os.environ.items() if k not in (paths.PROJECT_ENV, paths.FMU_DIR_ENV)}
    env["PYTHONPATH"] = str(site)
    code = ("import windquad_cosim, windquad_cosim.paths as p; "
            "print(windquad_cosim.__file__); print(p.project_root())")

    def run(cwd: Path, **extra: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", code], cwd=cwd, env={**env, **extra},
                              capture_output=True, text=True)

    inside = run(REPO_ROOT / "experiments")
    assert inside.returncode == 0, inside.stderr
    where, root = inside.stdout.split()
    assert Path(where).is_relative_to(site), "the test must import the installed copy, not the checkout"
    assert Path(root) == REPO_ROOT

    outside = run(tmp_path)
    assert outside.returncode != 0
    assert "ProjectNotFoundError" in outside.stderr
    assert "--project DIR" in outside.stderr and paths.PROJECT_ENV in outside.stderr

    named = run(tmp_path, **{paths.PROJECT_ENV: str(REPO_ROOT)})
    assert named.returncode == 0, named.stderr
    assert Path(named.stdout.split()[1]) == REPO_ROOT

    cli = subprocess.run([sys.executable, "-c", "import sys; from windquad_cosim.cli.main import run; "
                          "sys.argv = ['windquad', '--help']; run()"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr  # the CLI starts without a project; only commands need one
    assert "run-campaign" in cli.stdout
