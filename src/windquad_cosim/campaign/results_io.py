"""Writing results so that a killed process never leaves a damaged file:
everything is written to a temporary file beside its target and renamed."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq


def _umask() -> int:
    mask = os.umask(0o022)  # reading it means setting it: done once, at import, before any thread
    os.umask(mask)
    return mask


_UMASK = _umask()


def _temp_beside(path: Path) -> Path:
    """A temporary name in a hidden sibling folder, so datasets never see it."""
    tmp_dir = path.parent.parent / ".tmp" if path.parent.name == "timeseries" else path.parent / ".tmp"
    for attempt in range(5):
        created = not tmp_dir.is_dir()
        try:
            tmp_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:  # named by the file asked for, not by the helper folder
            raise OSError(exc.errno, f"{exc.strerror} (its temporary folder {tmp_dir} cannot be made)",
                          str(path)) from exc
        try:
            fd, name = tempfile.mkstemp(dir=tmp_dir, prefix=path.name + ".")
            break
        except FileNotFoundError:  # another writer's _done_with removed the folder in between
            if attempt == 4:
                raise
    os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; a result file gets the mode any file would
    os.close(fd)
    if created:
        _CREATED.add(Path(name).parent)  # as _done_with sees it: mkstemp's name is absolute
    return Path(name)


_CREATED: set[Path] = set()  # .tmp folders a write made: removed again once empty


def _done_with(tmp: Path) -> None:
    """The temporary file gone, and its folder too when a write made it and nothing else is in it:
    `simulate -o FILE` leaves FILE, not a hidden .tmp beside it."""
    tmp.unlink(missing_ok=True)
    if tmp.parent in _CREATED:
        try:
            tmp.parent.rmdir()  # only when empty: another writer's file keeps it
            _CREATED.discard(tmp.parent)
        except OSError:
            pass


# A run's series: dictionary encoding only for run_id (the float columns have no
# repeats worth it: it cost 60 % of the write and made the file larger), statistics
# only for the columns a reader filters on (BENCHMARKS.md, "Writing a run's series").
SERIES_OPTIONS = {"use_dictionary": ["run_id"], "write_statistics": ["run_id", "time", "step"]}


def write_parquet_atomic(table: pa.Table, path: Path | str, **options: Any) -> Path:
    """table to path through a temporary file (pyarrow.parquet.write_table's options)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    try:
        pq.write_table(table, tmp, **options)
        os.replace(tmp, path)
    finally:
        _done_with(tmp)
    return path


def write_json_atomic(data: Any, path: Path | str, indent: int | None = 2) -> Path:
    """data as JSON to path through a temporary file; indent None: one line (a journal
    entry: indenting took 0.6 of its 1.1 ms)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    try:
        tmp.write_text(json.dumps(data, indent=indent, sort_keys=True, default=str))
        os.replace(tmp, path)
    finally:
        _done_with(tmp)
    return path


PARQUET_MAGIC = b"PAR1"


def _footer_of(f, size: int) -> bytes | None:
    """The footer (thrift metadata, its length and the closing magic) of an open Parquet file."""
    if size < 12:
        return None
    f.seek(size - 8)
    tail = f.read(8)
    length = int.from_bytes(tail[:4], "little")
    if tail[4:] != PARQUET_MAGIC or not 0 < length <= size - 12:
        return None
    f.seek(size - 8 - length)
    return f.read(length) + tail


def series_footer(path: Path | str) -> str | None:
    """The sha256 of a Parquet file's footer, which holds every column chunk's offsets and
    statistics and the schema metadata (a campaign series: its run id): what the journal keeps of
    the file it wrote, so that a resume tells that file from a damaged one or another run's."""
    try:
        with open(path, "rb") as f:
            footer = _footer_of(f, f.seek(0, os.SEEK_END))
    except OSError:
        return None
    return None if footer is None else hashlib.sha256(footer).hexdigest()


def parquet_intact(path: Path | str, footer: str | None = None) -> bool:
    """Whether path holds a whole Parquet file: the magic at both ends and a footer that fits
    (what a truncated, emptied or overwritten file lacks) and, given `footer` (series_footer of the
    file as written), that very footer (a byte changed in it, or another file in its place, fails).
    Reads the footer only, parses nothing: a resume checks every finished run's series, 10,000 of
    them in a fraction of a second."""
    try:
        with open(path, "rb") as f:
            head = f.read(4)
            found = _footer_of(f, f.seek(0, os.SEEK_END))
    except OSError:
        return False
    if head != PARQUET_MAGIC or found is None:
        return False
    return footer is None or hashlib.sha256(found).hexdigest() == footer


def file_sha256(path: Path | str) -> str:
    """The sha256 of a file's bytes (a run's series, as written: the journal keeps it)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def write_text_atomic(text: str, path: Path | str) -> Path:
    """text to path through a temporary file (a settings file windquad tune writes)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        _done_with(tmp)
    return path
