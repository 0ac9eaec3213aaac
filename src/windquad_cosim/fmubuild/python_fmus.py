"""Build the FMUs written in Python (fmus/python/*.py, pythonfmu Fmi2Slave
subclasses) into <out>/fmi2/<file stem>.fmu with pythonfmu's own command,
`python -m pythonfmu build -f FILE --dest DEST`, then re-packed
reproducibly (reproducible.py). FMI 2.0 only: pythonfmu makes no FMI 3.0 FMUs.

fmu_from_source builds a source file from anywhere (`--controller my_ctrl.py`,
`fmu = "my_ctrl.py"`) into a cache keyed by its content and pythonfmu's version.

Each build runs in a fresh interpreter, so builds of different scripts (or of
one script changed in between) never see each other's imported modules."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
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
        raise BuildError(f"{script.name}: pythonfmu is not installed "
                         "(`make venv` in the repository, or pip install 'windquad-cosim[python]')")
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


# -- a controller (or any FMU) from a Python source file anywhere: built on demand into a cache ------------------

CACHE_FORMAT = "1"  # bump when the way a cached FMU is made changes: every cached FMU is then rebuilt


def pythonfmu_version() -> str:
    """The installed pythonfmu's version (part of the cache key: the FMU embeds pythonfmu's files)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pythonfmu")
    except PackageNotFoundError:
        raise BuildError("pythonfmu is not installed (`make venv` in the repository, or pip install "
                         "'windquad-cosim[python]'): a Python source cannot be built into an FMU") from None


def source_key(source: bytes) -> str:
    """The cache key of a source: its content, pythonfmu's version and the cache format."""
    head = f"windquad python fmu {CACHE_FORMAT}\0pythonfmu {pythonfmu_version()}\0".encode()
    return hashlib.sha256(head + source).hexdigest()


@dataclass(frozen=True)
class SourceFmu:
    """An FMU built from a Python source file: where it is, what it was built from."""

    fmu: Path             # <cache>/<stem>-<key16>/<stem>.fmu
    source: Path          # the source file, resolved
    source_sha256: str    # sha256 of the source's bytes (the FMU's own sha256 covers them: it holds the source)
    module: str           # the module name inside the FMU: <stem>_<key10>, unique per content
    pythonfmu: str
    built: bool           # False: taken from the cache

    def record(self) -> dict[str, str]:
        """What a run's provenance says of it."""
        return {"source": str(self.source), "source_sha256": self.source_sha256, "pythonfmu": self.pythonfmu,
                "module": self.module, "fmu": str(self.fmu)}


def _module_name(stem: str, key: str) -> str:
    """A module name for the source inside the FMU, unique per content: two files named
    my_ctrl.py (in different folders, or one edited) never meet in sys.modules, where
    pythonfmu's runtime imports the module by name once per process."""
    base = re.sub(r"\W", "_", stem)
    return f"{base if base[:1].isalpha() else 'm_' + base}_{key[:10]}"


def fmu_from_source(source: Path | str, cache_dir: Path) -> SourceFmu:
    """The FMU of a Python source file (a pythonfmu Fmi2Slave subclass), built into
    cache_dir the first time its content is seen (with this pythonfmu) and taken
    from there afterwards: an edit takes effect on the next run, an unchanged file
    is not rebuilt."""
    source = Path(source).expanduser().resolve()
    try:
        text = source.read_bytes()
    except OSError as exc:
        raise BuildError(f"{source}: cannot read the Python source ({exc.strerror})") from None
    key = source_key(text)
    folder = Path(cache_dir) / f"{source.stem}-{key[:16]}"
    target = folder / f"{source.stem}.fmu"
    found = SourceFmu(target, source, hashlib.sha256(text).hexdigest(), _module_name(source.stem, key),
                      pythonfmu_version(), built=False)
    if target.is_file() and _intact(target):
        return found
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".build-", dir=folder) as tmp:
        script = Path(tmp) / f"{found.module}.py"
        script.write_bytes(text)
        partial = Path(tmp) / "out.fmu"
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "--dest", str(partial)]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0 or not partial.is_file():
            raise BuildError(f"{source} (pythonfmu {found.pythonfmu}, FMI 2.0): build failed: "
                             f"{_build_failure(proc.stdout + proc.stderr, script, source)}")
        reproducible.repack_fmu(partial)
        (folder / "source.json").write_text(json.dumps(found.record(), indent=2) + "\n")
        partial.replace(target)  # atomic: a concurrent build of the same content writes the same bytes
    return SourceFmu(target, source, found.source_sha256, found.module, found.pythonfmu, built=True)


def _intact(fmu: Path) -> bool:
    """Whether a cached FMU is a whole zip with its modelDescription.xml: a damaged one (a disk that filled,
    a hand edit) is built again rather than served."""
    import zipfile

    try:
        with zipfile.ZipFile(fmu) as archive:
            return "modelDescription.xml" in archive.namelist() and archive.testzip() is None
    except (OSError, zipfile.BadZipFile):
        return False


def _build_failure(output: str, script: Path, source: Path) -> str:
    """What pythonfmu's failed build says, about the user's file: its traceback cut to the frame of the
    source (a syntax error's line) or to the error line, the cache's copy named as the source."""
    lines = output.replace(str(script), str(source)).strip().splitlines()
    if not lines:
        return "pythonfmu said nothing"
    at = [i for i, line in enumerate(lines) if line.lstrip().startswith(f'File "{source}"')]
    shown = lines[at[-1]:] if at else lines[-1:]
    hint = " (expected a class deriving from pythonfmu's Fmi2Slave)" if "No child class of Fmi2Slave" in lines[-1] \
        else ""
    return "\n".join(line.strip() if len(shown) == 1 else line for line in shown) + hint
