"""The documents: the generated ones are current, the README stays a front door, and every link
between them lands on a file."""

from __future__ import annotations

import re

import pytest

from windquad_cosim.cli.docgen import documents
from windquad_cosim.paths import project_root

ROOT = project_root()
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(documents(ROOT)), ids=lambda p: p.name)
def test_a_generated_document_is_what_the_code_gives_today(path):
    text = documents(ROOT)[path]
    assert path.is_file(), f"{path} is missing: make docs writes it"
    assert path.read_text() == text, f"{path} is out of date: make docs writes it again"


def test_the_cli_reference_holds_every_command_and_every_option():
    from windquad_cosim.cli.main import main

    text = (ROOT / "docs" / "cli.md").read_text()
    for name, command in main.commands.items():
        assert f"## windquad {name}\n" in text
        for param in command.params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("-"):
                    assert opt in text, f"{name} {opt} missing from docs/cli.md"


def test_the_readme_is_at_most_200_lines_and_starts_with_the_quick_start_in_its_first_screen():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines; the reference belongs in docs/"
    first_screen = "\n".join(lines[:40])
    assert "make run-campaign" in first_screen and "make test" in first_screen
    assert "results/reproduction.html" in first_screen


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_relative_link_of_a_page_lands_on_a_file(page):
    text = page.read_text()
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    broken = [t for t in targets if "://" not in t and not (page.parent / t).exists()]
    assert not broken, f"{page.name} links to files that do not exist: {broken}"


def test_the_readme_figure_is_a_small_committed_image():
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", (ROOT / "README.md").read_text())
    assert images, "the README shows one figure"
    for image in images:
        path = ROOT / image
        assert path.suffix == ".png" and path.is_file()
        assert path.stat().st_size < 300_000, f"{image}: {path.stat().st_size} bytes; keep it small"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
