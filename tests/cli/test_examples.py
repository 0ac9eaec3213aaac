"""Every example runs as printed: each command and Python snippet of the README, of docs/*.md, of
experiments/controllers.md and of every `--help`, in the order a reader meets them, in a scratch
copy of the project, after the quick start's `make run-campaign`. Placeholders are written
<RUN_ID>, <RUN_A>, <RUN_B> (a run id of the campaign the command names) and <COMMAND>; $EDITOR is
the reader's editor (here: one that changes nothing). `make test` itself is the one example not run
here (it is what runs this test), and `make extra-NAME` is dry-run (it would install into the
suite's own venv)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import click
import pyarrow.parquet as pq
import pytest

from windquad_cosim.paths import project_root

ROOT = project_root()
VENV_BIN = Path(sys.executable).parent
COMMAND = re.compile(r"^(\.venv/bin/\S+|windquad|make|cp|\$EDITOR)\b")
NOT_RUN = ("make test",)  # this test runs inside it
# `make extra-NAME` installs into the venv, which the scratch copy shares with the suite: dry-run
# (make -n), so that the target and its recipe are checked and nothing is installed
INSTALLS = re.compile(r"^make (extra-\w+)")
# studies that have their own make target and take minutes each (the full controller benchmark, a
# tuning, a Saltelli campaign and its indices, a remote Dask scheduler): parsed as printed, every
# option and argument checked by the command line itself, not run here; their own tests run them small
LONG = re.compile(r"windquad (benchmark \S+(?! --short)(?! --scenario)(\s+--controller \S+)?\s*(#.*)?$|tune )"
                  r"|--scheduler tcp://host")
# docs/cli.md is the --help of every command, whose examples are run from the commands themselves
PAGES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").glob("*.md") if p.name != "cli.md"),
         ROOT / "experiments" / "controllers.md"]


def _blocks(text: str) -> list[tuple[str, str]]:
    """The code of a Markdown page in order: ("shell", lines) of indented blocks and of fenced
    blocks without a language, ("python", code) of ```python blocks."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            lang, body = line[3:].strip(), []
            i += 1
            while i < len(lines) and not lines[i].startswith("```"):
                body.append(lines[i])
                i += 1
            out.append(("python" if lang == "python" else "shell", "\n".join(body)))
        elif line.startswith("    ") and (i == 0 or not lines[i - 1].strip() or lines[i - 1].startswith("    ")):
            body = []
            while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                body.append(lines[i][4:])
                i += 1
            out.append(("shell", "\n".join(body)))
            continue
        i += 1
    return out


def _commands(shell: str) -> list[str]:
    """The command lines of a shell block (a trailing backslash joins the next line); other lines
    (printed output, TOML) are not commands."""
    joined = re.sub(r"\\\n\s*", " ", shell)
    return [line.strip() for line in joined.splitlines() if COMMAND.match(line.strip())]


def help_examples() -> list[str]:
    """Every `windquad ...` line of every command's --help."""
    from windquad_cosim.cli.main import main

    root = click.Context(main, info_name="windquad", **main.context_settings)
    texts = [main.get_help(root)]
    for name in sorted(main.commands):
        texts.append(main.commands[name].get_help(click.Context(main.commands[name], info_name=name, parent=root)))
    return [line.strip().split("  ")[0] for text in texts for line in text.splitlines()
            if re.match(r"^\s+windquad \S", line)]


def examples() -> list[tuple[str, str, str]]:
    """(where, kind, code) of every example, in reading order."""
    out = []
    for page in PAGES:
        for kind, code in _blocks(page.read_text()):
            if kind == "python":
                out.append((page.name, "python", code))
            else:
                out += [(page.name, "shell", c) for c in _commands(code) if not c.startswith(NOT_RUN)]
    return out + [("--help", "shell", c) for c in help_examples()]


def test_the_pages_examples_are_found():
    found = examples()
    shell = [c for _, kind, c in found if kind == "shell"]
    assert "make run-campaign" in " ".join(shell)
    assert any("controller_py.py my_ctrl.py" in c for c in shell)
    assert any(LONG.search(c) for c in shell) and not any(LONG.search(c) for c in shell if "--short" in c)
    assert sum(kind == "python" for _, kind, _ in found) >= 2
    assert any(where == "--help" and c.startswith("windquad rerun") for where, _, c in found)


def _scratch(tmp: Path) -> Path:
    """The project's tracked files and its builds, the venv linked: a reader's checkout after set-up."""
    copy = tmp / "project"
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    for name in listed.splitlines():
        if (ROOT / name).is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, copy / name)
    shutil.copytree(ROOT / "build" / "fmus", copy / "build" / "fmus", copy_function=shutil.copy2)
    if (ROOT / "build" / "kernel").is_dir():
        shutil.copytree(ROOT / "build" / "kernel", copy / "build" / "kernel", copy_function=shutil.copy2)
    (copy / ".venv").symlink_to(VENV_BIN.parent)
    os.utime(copy / "pyproject.toml", (0, 0))  # the venv is never older: make never reinstalls it from here
    return copy


def _placeholders(command: str, project: Path) -> str:
    """<RUN_ID>, <RUN_A>, <RUN_B>: runs of the campaign whose results folder the command names."""
    if "<RUN" not in command:
        return command.replace("<COMMAND>", "simulate")
    folder = re.search(r"(results/[\w./-]+?)(?::<|\s|$)", command).group(1)
    ids = sorted(pq.read_table(project / folder / "runs.parquet", columns=["run_id"])["run_id"].to_pylist())
    return command.replace("<RUN_ID>", ids[0]).replace("<RUN_A>", ids[0]).replace("<RUN_B>", ids[1])


def _run(where: str, kind: str, code: str, project: Path, env: dict) -> subprocess.CompletedProcess:
    if kind == "python":
        return subprocess.run([sys.executable, "-c", code], cwd=project, env=env, capture_output=True, text=True)
    if LONG.search(code):
        return _parsed(code, project)
    if INSTALLS.match(code):
        return subprocess.run(["make", "-n", INSTALLS.match(code).group(1)], cwd=project, env=env,
                              capture_output=True, text=True)
    return subprocess.run(["bash", "-c", code], cwd=project, env=env, capture_output=True, text=True)


# what Python prints for a warning (`file.py:12: UserWarning: ...`) or an exception
NOISE = re.compile(r"\b[A-Z]\w*Warning: |^Traceback \(most recent call last\)")


# The reader's checkout after the quick start and every example, shared by the tests below: one
# xdist worker runs them all (make's --dist loadgroup), so the examples run once per suite.
QUICK_START = pytest.mark.xdist_group("quick_start")


@pytest.fixture(scope="module")
def quick_start(tmp_path_factory, built_fmus) -> tuple[Path, list[str]]:
    """(the scratch project, the examples that failed or printed a warning or a traceback), every
    example run in reading order. A command printed twice (a --help repeating a page) runs once:
    the same text in the same checkout, the second time only slower. Copying and editing the template run each time."""
    project = _scratch(tmp_path_factory.mktemp("examples"))
    env = {**os.environ, "WINDQUAD_PROJECT": str(project), "PATH": f"{project / '.venv' / 'bin'}:{os.environ['PATH']}",
           "EDITOR": "true", "MAKEFLAGS": ""}
    env.pop("VENV", None)
    failed, seen = [], set()
    for where, kind, code in examples():
        code = _placeholders(code, project) if kind == "shell" else code
        key = (kind, re.sub(r"^(\.venv/bin/)", "", code.split("  #")[0].split(" #")[0]).strip())
        if key in seen and not code.startswith(("cp ", "$EDITOR")):
            continue
        seen.add(key)
        proc = _run(where, kind, code, project, env)
        noise = [line for line in (proc.stderr or "").splitlines() if NOISE.search(line)]
        if proc.returncode != 0:
            failed.append(f"{where}: {code}\n  exit {proc.returncode}: {(proc.stderr or proc.stdout)[-600:]}")
        elif noise:  # a quiet console: a library's warning or a traceback is not for the reader
            failed.append(f"{where}: {code}\n  printed: {noise[0][:300]}")
    return project, failed


@pytest.mark.slow
@QUICK_START
def test_every_example_runs_as_printed(quick_start):
    project, failed = quick_start
    assert not failed, "examples that do not run as printed:\n" + "\n".join(failed)
    assert (project / "results" / "reproduction.html").is_file()
    assert (project / "results" / "paper_sinusoid--my_ctrl" / "runs.parquet").is_file()


@pytest.mark.slow
@QUICK_START
def test_the_quick_starts_reproduction_links_every_campaign_report_and_shows_in_a_browser(quick_start, tmp_path):
    """What `make run-campaign` leaves: results/reproduction.html links each paper campaign's
    report, which links back, and a browser draws the claims table and the figures."""
    from tests.support.browser import screenshot
    from windquad_cosim.study.reproduction import CAMPAIGNS

    results = quick_start[0] / "results"
    page = (results / "reproduction.html").read_text()
    for name in CAMPAIGNS:
        assert f'<a href="{name}/report.html">' in page, name
        assert '<a href="../reproduction.html">' in (results / name / "report.html").read_text(), name
    png = screenshot(results / "reproduction.html", tmp_path / "reproduction.png")
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 100_000  # the claims table and figures


def _parsed(code: str, cwd: Path) -> subprocess.CompletedProcess:
    """A long study's command line parsed by `windquad` as it would be run (its options, choices and
    paths checked), without running it: (returncode, stdout, stderr) as a process's."""
    import shlex

    from windquad_cosim.cli.main import main

    args = shlex.split(code.split("#")[0])
    args = args[args.index(next(a for a in args if a.endswith("windquad"))) + 1:]
    here = os.getcwd()
    os.chdir(cwd)  # relative paths as the reader's shell resolves them
    try:
        with main.make_context("windquad", list(args), resilient_parsing=False) as ctx:
            sub = main.get_command(ctx, args[0])
            sub.make_context(args[0], list(args[1:]), parent=ctx)
    except click.ClickException as exc:
        return subprocess.CompletedProcess(args, 2, "", exc.format_message())
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(args, 0, "", "")
