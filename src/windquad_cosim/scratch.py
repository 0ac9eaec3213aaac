"""Temporary folders that name their owner, so that what a killed process left
behind is found and removed by the next one.

Every scratch folder of the package is `windquad-<pid>-<what>-XXXX` in the
system's temporary directory, where <pid> is the process responsible for
removing it. `remove_orphans()` deletes those whose owner is no longer alive."""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

PREFIX = "windquad-"
_OWNED = re.compile(r"^windquad-(\d+)-")


def make_scratch(what: str, owner: int | None = None) -> str:
    """A new scratch folder owned by `owner` (default: this process)."""
    pid = os.getpid() if owner is None else owner
    return tempfile.mkdtemp(prefix=f"{PREFIX}{pid}-{what}-")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process: alive, and not ours to clean
    return True


def remove_orphans(directory: str | None = None) -> list[Path]:
    """Delete the scratch folders whose owner process has died; returns them."""
    root = Path(directory or tempfile.gettempdir())
    removed = []
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = _OWNED.match(entry.name)
        if m is None or not entry.is_dir() or entry.is_symlink():
            continue
        if int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed
