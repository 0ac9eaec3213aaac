"""Running the `windquad` command as a user does: a real process, from the project folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from windquad_cosim.paths import project_root


def windquad(*args, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "windquad_cosim", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or project_root())


def invoke(*args):
    """`windquad ARGS` in this process (click's runner): its exit code and output, for tests of many commands."""
    from click.testing import CliRunner

    from windquad_cosim.cli.main import main

    return CliRunner().invoke(main, [str(a) for a in args], prog_name="windquad")
