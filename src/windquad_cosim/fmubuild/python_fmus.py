"""Build the FMUs written in Python (fmus/python/*.py, pythonfmu Fmi2Slave
subclasses) into <out>/fmi2/<file stem>.fmu with pythonfmu's own command,
`python -m pythonfmu build -f FILE --dest DEST`, then re-packed
reproducibly (reproducible.py). FMI 2.0 only: pythonfmu makes no FMI 3.0 FMUs.

Each build runs in a fresh interpreter, so builds of different scripts (or of
one script changed in between) never see each other's imported modules."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

from ..errors import BuildError
from ..paths import fmu_sources
from . import reproducible


def python_fmus_dir() -> Path:
    """fmus/python/: the pythonfmu scripts."""
    return fmu_sources() / "python"


def python_sources(directory: Path | None = None) -> list[Path]:
    """The Python FMU scripts of a directory (files starting with "_" are helpers, not FMUs)."""
    directory = python_fmus_dir() if directory is None else directory
    return sorted(p for p in Path(directory).glob("*.py") if not p.name.startswith("_"))


def _up_to_date(target: Path, script: Path) -> bool:
    if not target.exists():
        return False
    built = target.stat().st_mtime
    return all(p.stat().st_mtime <= built for p in (script, Path(__file__), Path(reproducible.__file__)))


def build_python_fmu(script: Path, out_dir: Path, force: bool = False) -> Path:
    """Build one pythonfmu script into out_dir/fmi2/<stem>.fmu and return its path."""
    script = Path(script).resolve()
    target = Path(out_dir) / "fmi2" / f"{script.stem}.fmu"
    if not force and _up_to_date(target, script):
        return target
    if importlib.util.find_spec("pythonfmu") is None:
        raise BuildError(f"{script.name}: pythonfmu is not installed (pip install -e '.[dev]')")
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{script.stem}.{os.getpid()}.partial.fmu")  # pythonfmu wants ".fmu"
    cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "--dest", str(partial.resolve())]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=script.parent)
    if proc.returncode != 0 or not partial.is_file():
        partial.unlink(missing_ok=True)
        raise BuildError(f"{script.name} (pythonfmu, FMI 2.0): build failed\n{proc.stdout}{proc.stderr}")
    reproducible.repack_fmu(partial)  # pythonfmu's zip has file times, the clock time and a random GUID
    partial.replace(target)  # never leave a half-written FMU behind
    return target


def build_python_fmus(out_dir: Path, scripts: list[Path] | None = None, force: bool = False) -> list[Path]:
    """Build every script (default: every fmus/python/*.py)."""
    return [build_python_fmu(s, out_dir, force) for s in (python_sources() if scripts is None else scripts)]
