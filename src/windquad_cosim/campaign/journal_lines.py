"""The journal of a metrics-only campaign ([campaign] series = false): finished runs as
lines of a few append-only JSON Lines files, not one file per run, so that a campaign
of 100,000 runs makes about a hundred files in runs/ instead of 100,000.

    runs/journal-<started>-<pid>-<k>.jsonl   at most LINES_PER_FILE entries each

A line is written whole and flushed the moment its run finishes (one write of one
line, fsync left to the system as for the per-run files); a killed campaign can leave
at most a torn last line, which read_lines skips, so that run runs again. Files sort
in the order they were written; a later entry of a run (--retry-failed) wins.
A line holds the run's row but not its system description: the experiment and the
run's values (in runs.parquet and the manifest) give it again (campaign/rerun.py).

Each line carries a checksum, as a per-run journal file's metrics carry their seal
(results_folder.metric_seal): its last key `line_sha256` is the sha256 of the line's
JSON without that key, so a line changed on disk (a flipped byte, an edit) is found
on resume and its run runs again, said. Lines of journals written before the checksum
(a file none of whose lines has one) are read as they are."""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Iterator

LINES_PER_FILE = 1000
PATTERN = "journal-*.jsonl"
CHECKSUM = "line_sha256"
_CHECKSUM_KEY = f',"{CHECKSUM}":"'.encode()
_CHECKSUM_TAIL = len(_CHECKSUM_KEY) + 64 + len(b'"}')  # ,"line_sha256":"<64 hex digits>"}


def line_of(entry: dict) -> str:
    """An entry as its journal line: canonical JSON, its checksum the last key (no newline)."""
    if not entry or CHECKSUM in entry:
        raise ValueError(f"a journal line needs a non-empty entry without a '{CHECKSUM}' key")
    body = json.dumps(entry, sort_keys=True, default=str, separators=(",", ":"))  # ASCII: \u escapes
    return f'{body[:-1]},"{CHECKSUM}":"{hashlib.sha256(body.encode()).hexdigest()}"}}'


def _checked(text: bytes) -> bool | None:
    """Whether a line (without its newline) matches its checksum; None when it carries none."""
    tail = text[-_CHECKSUM_TAIL:]
    if len(text) <= _CHECKSUM_TAIL or not tail.startswith(_CHECKSUM_KEY) or not tail.endswith(b'"}'):
        return None
    digest = tail[len(_CHECKSUM_KEY):-2].decode("ascii", "replace")
    return hashlib.sha256(text[:-_CHECKSUM_TAIL] + b"}").hexdigest() == digest


class Damaged:
    """Where read_lines found a line that is no whole entry or fails its checksum: "file:line", and
    the run it names when that much of it can be read (None otherwise)."""

    def __init__(self, where: str, run_id: str | None) -> None:
        self.where, self.run_id = where, run_id

    def __repr__(self) -> str:
        return f"Damaged({self.where!r}, {self.run_id!r})"


class LineJournal:
    """Appends journal entries to runs/journal-*.jsonl, a new file every LINES_PER_FILE."""

    def __init__(self, runs_dir: Path) -> None:
        self.runs_dir = Path(runs_dir)
        self._stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S%f")
        self._file = None
        self._count = 0
        self._part = 0

    def append(self, entry: dict) -> None:
        if self._file is None or self._count >= LINES_PER_FILE:
            self.close()
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            path = self.runs_dir / f"journal-{self._stamp}-{os.getpid()}-{self._part:05d}.jsonl"
            self._file = open(path, "a", encoding="utf-8")
            self._part += 1
            self._count = 0
        self._file.write(line_of(entry) + "\n")
        self._file.flush()  # the line is in the file once the run is reported finished
        self._count += 1

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read_lines(runs_dir: Path, damaged: list[Damaged] | None = None) -> Iterator[dict]:
    """Every whole entry of runs/journal-*.jsonl, oldest first. A torn last line (a kill) is
    skipped; so is a line that is no JSON object with a run id and a status, or that fails its
    checksum, or has none in a file whose other lines have one: each is added to `damaged`."""
    for path in sorted(Path(runs_dir).glob(PATTERN)):
        try:
            with open(path, "rb") as f:
                lines = f.read().split(b"\n")
        except OSError:
            continue
        lines.pop()  # after the last newline: empty, or a line torn by a kill (that run is not done)
        checks = [_checked(line) for line in lines]
        sealed = any(c is not None for c in checks)  # written with checksums: every line has one
        for number, (line, check) in enumerate(zip(lines, checks), 1):
            entry = _entry(line)
            if entry is not None and (check is True or (check is None and not sealed)):
                entry.pop(CHECKSUM, None)
                yield entry
            elif damaged is not None:
                run_id = entry.get("run_id") if entry is not None else None
                damaged.append(Damaged(f"{path.name}:{number}", run_id))


def _entry(line: bytes) -> dict | None:
    """A line's entry: a JSON object with a text run_id and status; None otherwise (bytes that are
    no UTF-8, no JSON)."""
    try:
        entry = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    if isinstance(entry, dict) and isinstance(entry.get("run_id"), str) and isinstance(entry.get("status"), str):
        return entry
    return None


def find_line(runs_dir: Path, run_id: str) -> dict | None:
    """The latest entry of run_id in the line journal, or None."""
    found = None
    for entry in read_lines(runs_dir):
        if entry["run_id"] == run_id:
            found = entry
    return found


def said_damaged(directory: Path, damaged: list[Damaged], entries: dict[str, dict]) -> None:
    """Say the damaged lines whose run has no other entry: those runs run again (a line whose run
    ran again since stays in its file, append-only, and is no longer said)."""
    left = [d for d in damaged if d.run_id is None or d.run_id not in entries]
    if left:
        print(f"{Path(directory).name}: {len(left)} journal lines are damaged (no whole entry, or not matching "
              f"their {CHECKSUM} checksum) and their runs run again: "
              f"{', '.join(f'runs/{d.where}' for d in left[:5])}{' ...' if len(left) > 5 else ''}", file=sys.stderr)
