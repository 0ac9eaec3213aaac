"""Pages as a browser shows them: a headless Chromium screenshot."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(page: Path, out: Path, height: int = 3000) -> bytes:
    """A headless Chromium screenshot of a page; skips when Chromium is not installed."""
    browser = chromium()
    if browser is None:
        pytest.skip("chromium is not installed (apt-get install chromium): no screenshot")
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                        "--disable-background-networking", "--disable-component-update", "--disable-sync",
                        f"--user-data-dir={profile}", f"--screenshot={out}", f"--window-size=1400,{height}",
                        page.resolve().as_uri()], capture_output=True, timeout=120, check=False)
    assert out.is_file(), f"chromium wrote no screenshot of {page}"
    return out.read_bytes()
