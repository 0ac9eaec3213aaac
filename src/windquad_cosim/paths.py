"""Where the project is (its FMU sources, experiments, builds and results).

The package may be installed anywhere (editable or not), so the project folder
is located when first needed, never at import time:

1. WINDQUAD_PROJECT (set by `windquad --project DIR` or `use_project`);
2. else the current directory or the nearest parent that is a project;
3. else the checkout an editable install points at.

A project folder has fmus/framework/ and experiments/systems/windquad.toml, or a
pyproject.toml whose project is windquad-cosim. WINDQUAD_FMU_DIR overrides
where the FMUs are built."""

from __future__ import annotations

import functools
import os
import tomllib
from pathlib import Path

from .errors import ProjectNotFoundError

PROJECT_ENV = "WINDQUAD_PROJECT"
FMU_DIR_ENV = "WINDQUAD_FMU_DIR"
PACKAGE_NAME = "windquad-cosim"

# an editable install imports this file from <checkout>/src/windquad_cosim/
_CHECKOUT = Path(__file__).resolve().parents[2]


def is_project(folder: Path) -> bool:
    """Whether folder is a windquad project (see the module docstring)."""
    folder = Path(folder)
    if (folder / "fmus" / "framework").is_dir() and (folder / "experiments" / "systems" / "windquad.toml").is_file():
        return True
    pyproject = folder / "pyproject.toml"
    if not pyproject.is_file():
        return False
    try:
        meta = tomllib.loads(pyproject.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # someone else's broken pyproject is not ours to report
    name = meta.get("project", {}).get("name") if isinstance(meta.get("project"), dict) else None
    return isinstance(name, str) and name.replace("_", "-").lower() == PACKAGE_NAME


def use_project(path: Path | str) -> None:
    """Use the project at path for this process and the processes it starts."""
    folder = Path(path).expanduser().resolve()
    if not is_project(folder):
        raise ProjectNotFoundError(f"{folder} is not a windquad project: it has neither fmus/framework/ with "
                                   f"experiments/systems/windquad.toml nor a pyproject.toml naming {PACKAGE_NAME}")
    os.environ[PROJECT_ENV] = str(folder)


def project_root() -> Path:
    """The project folder; ProjectNotFoundError says what was searched when there is none."""
    env = os.environ.get(PROJECT_ENV) or None
    # the current directory matters only when the variable is unset (or relative)
    return _resolve(env, None if env and os.path.isabs(env) else os.getcwd())


def find_project() -> Path | None:
    """The project folder, or None when there is none (or WINDQUAD_PROJECT is wrong)."""
    try:
        return project_root()
    except ProjectNotFoundError:
        return None


@functools.lru_cache(maxsize=32)
def _resolve(env: str | None, cwd: str | None) -> Path:
    if env is not None:
        folder = Path(env).expanduser().resolve()
        if is_project(folder):
            return folder
        # a wrong explicit choice is an error, not a reason to guess elsewhere
        raise ProjectNotFoundError(f"{PROJECT_ENV}={env} is not a windquad project (no fmus/framework/ with "
                                   f"experiments/systems/windquad.toml, no pyproject.toml naming {PACKAGE_NAME}); "
                                   f"point it (or --project) at a checkout of {PACKAGE_NAME}")
    start = Path(cwd).resolve()
    for folder in (start, *start.parents):
        if is_project(folder):
            return folder
    if is_project(_CHECKOUT):
        return _CHECKOUT
    raise ProjectNotFoundError(
        f"no windquad project found: {PROJECT_ENV} is unset, neither {start} nor any folder above it is a project "
        f"(fmus/framework/ with experiments/systems/windquad.toml, or a pyproject.toml naming {PACKAGE_NAME}), "
        f"and the package is not an editable install of one (it is in {_CHECKOUT}). "
        f"Fix: cd into a checkout of {PACKAGE_NAME}, or pass `windquad --project DIR`, "
        f"or set {PROJECT_ENV}=DIR.")


def fmu_sources() -> Path:
    """fmus/: the FMU sources (framework, models, shared C, pythonfmu scripts)."""
    return project_root() / "fmus"


def framework_dir() -> Path:
    """fmus/framework/: the C framework every model is compiled with."""
    return fmu_sources() / "framework"


def models_dir() -> Path:
    """fmus/models/: one folder per model declaration."""
    return fmu_sources() / "models"


def fmu_build_dir() -> Path:
    """Built FMUs: <project>/build/fmus unless WINDQUAD_FMU_DIR says otherwise."""
    override = os.environ.get(FMU_DIR_ENV)
    # with the override set, no project is needed to find built FMUs
    return Path(override) if override else project_root() / "build" / "fmus"


def built_fmu(model: str, fmi_version: str = "2.0") -> Path:
    """Path of a built FMU, e.g. built_fmu("plant", "3.0")."""
    return fmu_build_dir() / f"fmi{fmi_version[0]}" / f"{model}.fmu"
