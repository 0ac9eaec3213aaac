"""A hostile review of `--controller X`: a folder, an empty Python source, a source with a
syntax error or one that raises on import are usage errors that name the user's file (and
its line), not pythonfmu's traceback through a cache copy; a path with spaces and non-ASCII
letters flies."""

from __future__ import annotations

import shutil

import pytest

from tests.support.cli_run import windquad
from windquad_cosim.paths import built_fmu, project_root

STRAIGHT_LINE = project_root() / "experiments" / "straight_line.toml"


def fly(tmp_path, controller) -> object:
    return windquad("simulate", STRAIGHT_LINE, "--stop-time", "0.5", "--out", tmp_path / "out.parquet",
                    "--controller", controller)


def test_a_controller_that_is_a_folder_is_refused_as_a_folder_not_as_missing(tmp_path):
    out = fly(tmp_path, tmp_path)
    assert out.returncode == 2 and f"--controller {tmp_path}: a folder; expected @fmus/NAME" in out.stderr


@pytest.mark.slow
def test_an_empty_python_source_says_it_has_no_fmi2slave_class_naming_the_file_in_one_line(tmp_path):
    empty = tmp_path / "empty.py"
    empty.write_text("")
    out = fly(tmp_path, empty)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"No child class of Fmi2Slave found in module {empty} (expected a class deriving from" in out.stderr
    assert ".build-" not in out.stderr  # the cache's temporary copy is not what the user wrote


@pytest.mark.slow
def test_a_syntax_error_in_a_python_source_names_the_users_file_and_line(tmp_path):
    broken = tmp_path / "broken.py"
    broken.write_text("x = 1\ndef f(:\n")
    out = fly(tmp_path, broken)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f'File "{broken}", line 2' in out.stderr and "SyntaxError" in out.stderr and ".build-" not in out.stderr


@pytest.mark.slow
def test_a_source_that_raises_on_import_shows_its_own_frame_and_error_only(tmp_path):
    boom = tmp_path / "boom.py"
    boom.write_text('raise RuntimeError("no gains")\n')
    out = fly(tmp_path, boom)
    assert out.returncode == 2 and "Traceback" not in out.stderr and "pythonfmu/builder.py" not in out.stderr
    assert f'File "{boom}", line 1' in out.stderr and "RuntimeError: no gains" in out.stderr


@pytest.mark.slow
def test_a_controller_fmu_on_a_path_with_spaces_and_non_ascii_letters_flies(tmp_path):
    folder = tmp_path / "mes contrôleurs ü"
    folder.mkdir()
    fmu = shutil.copy(built_fmu("controller"), folder / "régulateur.fmu")
    out = fly(tmp_path, fmu)
    assert out.returncode == 0, out.stderr
    assert "régulateur" in out.stdout + out.stderr and (tmp_path / "out.parquet").stat().st_size > 0


def test_a_damaged_fmu_in_the_source_cache_is_built_again_not_served(tmp_path):
    from windquad_cosim.fmubuild.python_fmus import fmu_from_source, python_fmus_dir

    source = tmp_path / "mine.py"
    source.write_text((python_fmus_dir() / "controller_py.py").read_text() + f"\n# {tmp_path}\n")
    first = fmu_from_source(source, tmp_path / "cache")
    whole = first.fmu.read_bytes()
    first.fmu.write_bytes(whole[: len(whole) // 2])  # a disk that filled, a copy cut short
    again = fmu_from_source(source, tmp_path / "cache")
    assert again.built and again.fmu == first.fmu and again.fmu.read_bytes() == whole
    assert not fmu_from_source(source, tmp_path / "cache").built  # whole again: served from the cache


def test_a_list_in_a_controller_settings_parameters_is_refused_naming_the_settings_file(tmp_path):
    settings = tmp_path / "mine.toml"
    settings.write_text('fmu = "@fmus/controller"\n[parameters]\nK_p_x = [1.0, 2.0]\n')
    out = fly(tmp_path, settings)
    assert out.returncode == 2 and f"{settings}: parameters.K_p_x = [1.0, 2.0]: one value per parameter" in out.stderr
