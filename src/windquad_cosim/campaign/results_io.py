"""Writing results so that a killed process never leaves a damaged file:
everything is written to a temporary file beside its target and renamed."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq


def _umask() -> int:
    mask = os.umask(0o022)  # reading it means setting it: done once, at import, before any thread
    os.umask(mask)
    return mask


_UMASK = _umask()


def _tmp_folder(path: Path) -> Path:
    """The hidden folder a write to path makes its temporary file in (a series': its campaign's)."""
    return path.parent.parent / ".tmp" if path.parent.name == "timeseries" else path.parent / ".tmp"


def _temp_beside(path: Path) -> Path:
    """A temporary name in a hidden sibling folder, so datasets never see it."""
    tmp_dir = _tmp_folder(path)
    for attempt in range(5):
        try:
            tmp_dir.mkdir(parents=True, exist_ok=True)
        except FileExistsError:  # made and removed by another command between mkdir's two looks
            if attempt < 4:
                continue
            raise
        except OSError as exc:  # named by the file asked for, not by the helper folder
            raise OSError(exc.errno, f"{exc.strerror} (its temporary folder {tmp_dir} cannot be made)",
                          str(path)) from exc
        try:
            fd, name = tempfile.mkstemp(dir=tmp_dir, prefix=path.name + ".")
            break
        except FileNotFoundError:  # removed by another command's tidy_tmp in between
            if attempt == 4:
                raise
    os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; a result file gets the mode any file would
    os.close(fd)
    return Path(name)


@contextmanager
def tidy_tmp(*outputs: Path | str) -> Iterator[None]:
    """For a command that writes files outside a campaign (simulate -o, rerun -o, export): the hidden
    .tmp folders its writes make beside them are removed at the end, when empty, so the user's folder
    holds what was asked for. Not per write: a campaign's writers share their .tmp folder, and
    removing it under one that is about to use it lost that run."""
    folders = {_tmp_folder(Path(o).absolute()) for o in outputs}
    made = [f for f in folders if not f.exists()]
    try:
        yield
    finally:
        for folder in made:
            try:
                folder.rmdir()  # only when empty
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
        tmp.unlink(missing_ok=True)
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
        tmp.unlink(missing_ok=True)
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
        tmp.unlink(missing_ok=True)
    return path
