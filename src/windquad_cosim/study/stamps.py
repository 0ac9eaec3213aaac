"""Redraw a document only when its inputs changed.

Beside each document (report.html, reproduction.html, accuracy.md) a stamp file
<stem>.inputs.json holds the sha256 of what the document is made of: the bytes
of the runs.parquet files it reads, the manifest as the document uses it
(`manifest_view`: without what every invocation rewrites, its times and the
command line of a run-campaign that ran nothing), the options, and the code
version (the package version and the source of the study layer and of the
metrics). The series a document draws belong to run ids that runs.parquet
holds, and a run's series is never written over, so they are covered too.

    if is_fresh(stamp, digest, outputs): skip; else draw, then record(stamp, digest, facts)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from ..campaign.results_io import write_json_atomic

# what every invocation rewrites in manifest.json; the document uses the invocation that last ran runs
VOLATILE = ("invocations", "started", "finished", "command", "executor", "workers", "run_timeout_s",
            "git_revision")


def manifest_view(manifest: dict) -> dict:
    """The manifest as a document shows it: started, finished, command and git revision of the
    last invocation that ran something (the first when none did), without the invocation list."""
    out = {k: v for k, v in manifest.items() if k not in VOLATILE}
    invocations = [i for i in manifest.get("invocations") or [] if isinstance(i, dict)]
    ran = [i for i in invocations if i.get("ran")]
    source = ran[-1] if ran else (invocations[0] if invocations else manifest)
    for key in VOLATILE[1:]:
        if key in source:
            out[key] = source[key]
        elif key in manifest:
            out[key] = manifest[key]
    return out


def code_version() -> str:
    """sha256 of the package version and the source files documents are drawn by."""
    from importlib.metadata import PackageNotFoundError, version

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    try:
        h.update(version("windquad-cosim").encode())
    except PackageNotFoundError:
        pass
    for path in sorted([*root.joinpath("study").glob("*.py"), root / "campaign" / "metrics.py"]):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def digest(files: list[Path], facts: dict[str, Any]) -> str:
    """sha256 of the files' bytes (a missing file counts as missing), the facts as JSON and the code version."""
    h = hashlib.sha256()
    for path in files:
        h.update(str(Path(path).name).encode() + b"\0")
        h.update(Path(path).read_bytes() if Path(path).is_file() else b"<missing>")
    h.update(json.dumps(facts, sort_keys=True, default=str).encode())
    h.update(code_version().encode())
    return h.hexdigest()


def is_fresh(stamp: Path, value: str, outputs: list[Path]) -> bool:
    """Whether the outputs exist and were drawn from inputs of this digest."""
    if not all(Path(p).is_file() for p in outputs):
        return False
    try:
        return json.loads(Path(stamp).read_text()).get("sha256") == value
    except (OSError, ValueError, AttributeError):
        return False


def record(stamp: Path, value: str, inputs: list[Path]) -> None:
    write_json_atomic({"sha256": value, "inputs": [str(p) for p in inputs],
                       "note": "the sha256 of the inputs this document was drawn from (study/stamps.py); "
                               "delete this file to redraw it"}, stamp)
