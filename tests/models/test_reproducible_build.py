"""The same sources give the same FMU bytes: a `touch` or a `git checkout`
(new file times) must not change an FMU's sha256, which names finished runs."""

from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path

import pytest

from windquad_cosim.fmubuild.build import _inputs, build_fmu
from windquad_cosim.fmubuild.python_fmus import build_python_fmu, python_sources
from windquad_cosim.paths import models_dir

OTHER_TIME = 1_000_000_000  # 2001-09-09: any time the sources were not written at


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class touched:
    """Give the files another modification time, and their own back afterwards."""

    def __init__(self, paths: list[Path]):
        self.paths = [p for p in paths if p.is_file()]

    def __enter__(self):
        self.saved = {p: p.stat() for p in self.paths}
        for p in self.paths:
            os.utime(p, (OTHER_TIME, OTHER_TIME))

    def __exit__(self, *exc):
        for p, st in self.saved.items():
            os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns))


@pytest.mark.slow
@pytest.mark.parametrize("model", ["plant", "controller"])
def test_touching_the_sources_does_not_change_the_fmu_bytes(tmp_path, fmi_version, model):
    model_dir = models_dir() / model
    first = build_fmu(model_dir, fmi_version, tmp_path / "a", force=True)
    with touched(_inputs(model_dir)):
        second = build_fmu(model_dir, fmi_version, tmp_path / "b", force=True)
    assert sha256(first) == sha256(second)


@pytest.mark.slow
def test_fmu_entries_have_fixed_times_order_and_permissions(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")  # 2023-11-14 22:13:20 UTC
    path = build_fmu(models_dir() / "wind", "3.0", tmp_path, force=True)
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        md = zf.read("modelDescription.xml").decode()
    assert [i.filename for i in infos] == sorted(i.filename for i in infos)
    assert {i.date_time for i in infos} == {(2023, 11, 14, 22, 13, 20)}
    binaries = [i for i in infos if i.filename.startswith("binaries/")]
    assert binaries and {i.external_attr >> 16 for i in binaries} == {0o100755}
    assert {i.external_attr >> 16 for i in infos if i not in binaries} == {0o100644}
    assert "generationDateAndTime" not in md


@pytest.mark.slow
def test_touching_the_script_does_not_change_the_python_fmu_bytes(tmp_path, monkeypatch):
    pytest.importorskip("pythonfmu")
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    script = python_sources()[0]
    first = build_python_fmu(script, tmp_path / "a", force=True)
    with touched([script]):
        second = build_python_fmu(script, tmp_path / "b", force=True)
    assert sha256(first) == sha256(second)
    with zipfile.ZipFile(second) as zf:
        md = zf.read("modelDescription.xml").decode()
        assert {i.date_time for i in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    assert "generationDateAndTime" not in md and 'guid="' in md
