"""The document layer of the study reports: a list of blocks (Heading, Para,
Bullets, Code, Table, Image) rendered twice, as Markdown and as a self-contained
HTML page.

    write_document(directory, stem, title, blocks) -> (directory/<stem>.md, directory/<stem>.html)

The HTML embeds its figures as base64 PNG and refers to nothing outside itself;
the Markdown refers to the same PNGs written to directory/<stem>_files/.
figure_png turns a matplotlib Figure into the PNG bytes of an Image block."""

from __future__ import annotations

import base64
import html
import io
import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 90  # of every PNG: small enough to embed, sharp enough to read


@dataclass
class Heading:
    level: int
    text: str


@dataclass
class Para:
    text: str                       # `backticks` mark code; [text](href) is a link


@dataclass
class Bullets:
    items: list[str]                # `backticks` mark code


@dataclass
class Code:
    text: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    numeric: list[bool]             # per column: right-aligned
    row_class: list[str] = field(default_factory=list)


@dataclass
class Image:
    png: bytes
    name: str                       # file name under <stem>_files/
    alt: str


Block = Union[Heading, Para, Bullets, Code, Table, Image]


# ----------------------------------------------------------------------------- values and figures

def is_missing(v: Any) -> bool:
    """None, NA, NaT or a float NaN."""
    if v is None or v is pd.NA or v is pd.NaT:
        return True
    try:
        return isinstance(v, (float, np.floating)) and math.isnan(v)
    except TypeError:
        return False


def fmt(v: Any) -> str:
    """A value in a table cell, compactly: 4 significant digits, true/false, '-' for missing."""
    if is_missing(v):
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v == 0:
            return "0"
        return f"{v:.4g}"
    return str(v)


def figure_png(fig: Figure) -> bytes:
    """The figure as PNG bytes at DPI; the figure is cleared afterwards. Drawn on the
    Agg canvas, never through pyplot: the caller's backend is left alone."""
    buf = io.BytesIO()
    FigureCanvasAgg(fig)
    fig.savefig(buf, format="png", dpi=DPI)
    fig.clear()
    return buf.getvalue()


# ----------------------------------------------------------------------------- Markdown

def _md_inline(text: str) -> str:
    return text.replace("<", "&lt;")


def _md_cell(text: str) -> str:
    return " ".join(str(text).split()).replace("\\", "\\\\").replace("|", "\\|").replace("<", "&lt;") or " "


def _md_table(b: Table) -> str:
    lines = ["| " + " | ".join(_md_cell(h) for h in b.header) + " |",
             "|" + "|".join("---:" if n else "---" for n in b.numeric) + "|"]
    lines += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in b.rows]
    return "\n".join(lines)


def render_markdown(blocks: list[Block], fig_dir: str) -> str:
    """The blocks as Markdown; images refer to fig_dir/<name>."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(_md_inline(b.text))
        elif isinstance(b, Bullets):
            out.append("\n".join("- " + _md_inline(i) for i in b.items))
        elif isinstance(b, Code):
            out.append("```\n" + b.text + "\n```")
        elif isinstance(b, Table):
            out.append(_md_table(b))
        elif isinstance(b, Image):
            out.append(f"![{b.alt}]({fig_dir}/{b.name})")
    return "\n\n".join(out) + "\n"


# ----------------------------------------------------------------------------- HTML

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1150px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; border-bottom: 2px solid #ddd; padding-bottom: .2em; }
h2 { font-size: 1.3em; margin-top: 1.8em; border-bottom: 1px solid #eee; }
h3 { font-size: 1.05em; margin-top: 1.4em; font-family: ui-monospace, Menlo, Consolas, monospace; }
code, pre { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: .92em; }
pre { background: #f5f5f5; padding: .6em .8em; border-radius: 4px; overflow-x: auto; }
code { background: #f3f3f3; padding: 0 .2em; border-radius: 3px; }
.table-wrap { overflow-x: auto; }
table { border-collapse: collapse; font-size: .82em; margin: .6em 0; }
th, td { border: 1px solid #ddd; padding: .2em .45em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; position: sticky; top: 0; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.failed td { background: #fdeeee; }
img { max-width: 100%; height: auto; display: block; margin: .6em 0; }
"""


LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")  # [text](href), as Markdown writes a link


def _html_text(text: str) -> str:
    """Plain text with its [text](href) links as <a> elements."""
    out, pos = [], 0
    for m in LINK.finditer(text):
        out.append(html.escape(text[pos:m.start()]))
        out.append(f'<a href="{html.escape(m.group(2), quote=True)}">{html.escape(m.group(1))}</a>')
        pos = m.end()
    return "".join(out) + html.escape(text[pos:])


def _html_inline(text: str) -> str:
    parts = text.split("`")
    if len(parts) % 2 == 0:  # unbalanced backticks: plain text
        return _html_text(text)
    return "".join(f"<code>{html.escape(p)}</code>" if i % 2 else _html_text(p) for i, p in enumerate(parts))


def _html_table(b: Table) -> str:
    rows = []
    head = "".join(f"<th>{html.escape(h)}</th>" for h in b.header)
    for i, r in enumerate(b.rows):
        cls = b.row_class[i] if i < len(b.row_class) else ""
        cells = "".join(f'<td class="num">{html.escape(c)}</td>' if b.numeric[j] else
                        f"<td>{html.escape(c)}</td>" for j, c in enumerate(r))
        rows.append(f'<tr class="{cls}">{cells}</tr>' if cls else f"<tr>{cells}</tr>")
    return (f'<div class="table-wrap"><table><thead><tr>{head}</tr></thead><tbody>'
            + "".join(rows) + "</tbody></table></div>")


def render_html(title: str, blocks: list[Block]) -> str:
    """The blocks as one HTML page, CSS inline and figures embedded."""
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{html.escape(title)}</title>", f"<style>{CSS}</style>", "</head>", "<body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{html.escape(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{_html_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_html_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Code):
            out.append(f"<pre>{html.escape(b.text)}</pre>")
        elif isinstance(b, Table):
            out.append(_html_table(b))
        elif isinstance(b, Image):
            data = base64.b64encode(b.png).decode("ascii")
            out.append(f'<img alt="{html.escape(b.alt)}" src="data:image/png;base64,{data}">')
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------- files

def write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp makes it private
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def write_document(directory: Path, stem: str, title: str, blocks: list[Block]) -> tuple[Path, Path]:
    """Render blocks to directory/<stem>.md (figures in directory/<stem>_files/) and a
    self-contained directory/<stem>.html; return both paths."""
    fig_name = f"{stem}_files"
    fig_dir = directory / fig_name
    fig_dir.mkdir(parents=True, exist_ok=True)
    for old in fig_dir.glob("*.png"):  # figures of an earlier document
        old.unlink()
    for b in blocks:
        if isinstance(b, Image):
            write_atomic(fig_dir / b.name, b.png)
    md_path, html_path = directory / f"{stem}.md", directory / f"{stem}.html"
    write_atomic(md_path, render_markdown(blocks, fig_name).encode("utf-8"))
    write_atomic(html_path, render_html(title, blocks).encode("utf-8"))
    return md_path, html_path
