"""Reproducible FMU archives: the same sources give the same bytes, so a
`touch` or a `git checkout` does not change an FMU's sha256 (which names the
finished runs of a campaign).

A zip entry carries a timestamp and permissions: every entry gets the same
ones (SOURCE_DATE_EPOCH when set, as reproducible-builds.org asks, else
1980-01-01, the earliest a zip can hold), in sorted order, from a fixed
"system", compressed the same way."""

from __future__ import annotations

import hashlib
import os
import re
import time
import uuid
import zipfile
from pathlib import Path

ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)
_SHARED_LIBRARIES = (".so", ".dylib", ".dll")


def zip_time() -> tuple[int, int, int, int, int, int]:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if not epoch:
        return ZIP_EPOCH
    stamp = time.gmtime(int(epoch))[:6]
    return max(ZIP_EPOCH, min(stamp, (2107, 12, 31, 23, 59, 58)))  # what a zip's DOS time can hold


def write_zip(target: Path, entries: dict[str, bytes]) -> None:
    """Write entries (archive name -> bytes) to target deterministically."""
    stamp = zip_time()
    with zipfile.ZipFile(target, "w") as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=stamp)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # unix, so the permissions below are read as such
            mode = 0o755 if name.endswith(_SHARED_LIBRARIES) else 0o644
            info.external_attr = (0o100000 | mode) << 16  # a regular file
            zf.writestr(info, entries[name], compresslevel=9)


def zip_directory(root: Path, target: Path) -> None:
    """Every file under root, by its path relative to root."""
    write_zip(target, {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()})


_GUID = re.compile(r'\sguid="[^"]*"')
_GENERATED_AT = re.compile(r'\sgenerationDateAndTime="[^"]*"')


def repack_fmu(path: Path) -> None:
    """Rewrite an FMU another tool zipped (pythonfmu) deterministically: its
    modelDescription.xml loses the build's clock time, and its random GUID
    becomes one derived from the contents (so another content, another GUID)."""
    with zipfile.ZipFile(path) as zf:
        entries = {info.filename: zf.read(info) for info in zf.infolist() if not info.is_dir()}
    md = entries["modelDescription.xml"].decode("utf-8")
    md = _GENERATED_AT.sub("", md, count=1)
    digest = hashlib.sha256(_GUID.sub(' guid=""', md, count=1).encode())
    for name in sorted(entries):
        if name != "modelDescription.xml":
            digest.update(name.encode() + b"\0" + entries[name])
    guid = str(uuid.UUID(bytes=digest.digest()[:16], version=4))
    entries["modelDescription.xml"] = _GUID.sub(f' guid="{guid}"', md, count=1).encode("utf-8")
    partial = path.with_name(f".{path.name}.repack")
    write_zip(partial, entries)
    partial.replace(path)
