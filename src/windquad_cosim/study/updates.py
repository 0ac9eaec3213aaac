"""The documents `make run-campaign` writes, redrawn only when their inputs changed
(stamps.py): a campaign's report, the step-size study's accuracy.md and the
reproduction. Each returns what it wrote and whether it drew anything now."""

from __future__ import annotations

import json
from pathlib import Path

from ..campaign.results_folder import ResultsFolder
from ..errors import ResultsError
from .stamps import digest, is_fresh, manifest_view, record


def _manifest(results_dir: Path) -> dict:
    """The manifest as the stamp sees it; one that cannot be read counts as such (the document's
    own reading then says why, through ResultsFolder)."""
    try:
        return manifest_view(ResultsFolder(results_dir).manifest())
    except ResultsError:
        return {"unreadable": True}


def update_report(results_dir: Path | str, selected: int | None = None,
                  force: bool = False) -> tuple[Path, Path, bool]:
    """results_dir/report.md and .html, drawn again when runs.parquet, the manifest, `selected`
    or the code changed (or force); returns (md, html, drawn)."""
    results_dir = Path(results_dir)
    md, html, stamp = results_dir / "report.md", results_dir / "report.html", results_dir / "report.inputs.json"
    runs = results_dir / "runs.parquet"
    value = digest([runs], {"manifest": _manifest(results_dir), "selected": selected})
    if not force and is_fresh(stamp, value, [md, html]):
        return md, html, False
    from .report import write_report  # (matplotlib and pandas: imported only to draw)

    stamp.unlink(missing_ok=True)  # as update_accuracy
    md, html = write_report(results_dir, selected)
    record(stamp, value, [runs, results_dir / "manifest.json"])
    return md, html, True


def update_accuracy(results_dir: Path | str, force: bool = False):
    """accuracy.md and accuracy.png of a step-size study; (md, png, errors, orders, drawn), with
    errors and orders None when nothing was drawn."""
    results_dir = Path(results_dir)
    md, png, stamp = results_dir / "accuracy.md", results_dir / "accuracy.png", results_dir / "accuracy.inputs.json"
    runs = results_dir / "runs.parquet"
    value = digest([runs], {"manifest": _manifest(results_dir)})
    if not force and is_fresh(stamp, value, [md, png]):
        return md, png, None, None, False
    from .accuracy import write_accuracy

    stamp.unlink(missing_ok=True)  # an interrupted drawing must not be vouched for by the last one's stamp
    md, png, errors, orders = write_accuracy(results_dir)
    record(stamp, value, [runs, results_dir / "manifest.json"])
    return md, png, errors, orders, True


def update_reproduction(results_dir: Path | str, force: bool = False):
    """reproduction.md and .html; (md, html, claims, drawn). The claims are measured every time
    (cheap); the figures and the document only when an input changed."""
    from dataclasses import asdict

    from .reproduction import CAMPAIGNS, Claim, write_reproduction

    results_dir = Path(results_dir)
    md, html = results_dir / "reproduction.md", results_dir / "reproduction.html"
    stamp = results_dir / "reproduction.inputs.json"
    said = results_dir / "reproduction.claims.json"  # the claims as drawn, the full vehicle's included
    names = [*CAMPAIGNS, "step_size_study"]
    files = [results_dir / c / "runs.parquet" for c in names] + [results_dir / "step_size_study" / "accuracy.png"]
    value = digest(files, {c: _manifest(results_dir / c) for c in names})
    if not force and is_fresh(stamp, value, [md, html, said]):
        return md, html, [Claim.from_dict(c) for c in json.loads(said.read_text())], False
    stamp.unlink(missing_ok=True)  # as update_accuracy: claims.json is read back only under a stamp
    md, html, items = write_reproduction(results_dir)
    said.write_text(json.dumps([asdict(c) for c in items], indent=1))
    record(stamp, value, files)
    return md, html, items, True
