"""The 2-D maps of a grid campaign: one figure per metric, the metric's colour over two
design axes, and for a third axis with few values one panel per value (one colour scale,
so the panels compare). Cells are design points; a cell holds the median of its completed
runs (replicates, or axes beyond the third) and its value is written in it.

    map_axes(axes) -> (x, y, facet or None, rest): which axis goes where
    map_figure(done, x, y, facet, metric, label, rest) -> Figure"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .axes import Axis
from .document import DPI, fmt

MAX_FACETS = 4       # a third axis with more values than this is folded into the median
MAX_ANNOTATED = 160  # cells with their value written in them, at most
MAX_WIDTH = 11.0     # inches: wider panels side by side are stacked instead


def map_axes(axes: list[Axis], runs: pd.DataFrame) -> tuple[Axis, Axis, Axis | None, list[Axis]]:
    """x: the axis with the most values, y: the next; a third with at most MAX_FACETS values
    as panels; the rest folded into each cell's median."""
    sizes = {id(a): a.labels(runs).astype(str).nunique() for a in axes}
    ranked = sorted(axes, key=lambda a: -sizes[id(a)])
    x, y, rest = ranked[0], ranked[1], ranked[2:]
    small = [a for a in rest if sizes[id(a)] <= MAX_FACETS]
    facet = small[-1] if small else None
    return x, y, facet, [a for a in rest if a is not facet]


def _ordered(axis: Axis, values: pd.Series) -> list:
    """The axis' values in order: design order for several columns, else sorted."""
    present = list(dict.fromkeys(values.tolist()))
    if axis.order:
        return [v for v in axis.order if v in present] + [v for v in present if v not in axis.order]
    try:
        return sorted(present)
    except TypeError:
        return sorted(present, key=str)


def map_figure(done: pd.DataFrame, x: Axis, y: Axis, facet: Axis | None, metric: str, label: str,
               rest: list[Axis] = ()) -> Figure:
    """The metric over x and y (one panel per value of facet), median per cell; label: the
    metric with its unit, for the colour bar."""
    frame = pd.DataFrame({"x": x.labels(done).to_numpy(), "y": y.labels(done).to_numpy(),
                          "f": facet.labels(done).to_numpy() if facet else "",
                          "v": pd.to_numeric(done[metric], errors="coerce").to_numpy()})
    xs, ys = _ordered(x, frame["x"]), _ordered(y, frame["y"])
    panels = _ordered(facet, frame["f"]) if facet else [""]
    per_cell = int(frame.groupby(["x", "y", "f"]).size().max()) if len(frame) else 0
    values = frame["v"].to_numpy(dtype=float)
    finite = values[np.isfinite(values)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    width, height = min(7.5, 1.6 + 0.5 * len(xs)), 1.0 + 0.42 * len(ys)
    stacked = width * len(panels) > MAX_WIDTH  # panels one under the other: the page shows them full size
    rows, cols = (len(panels), 1) if stacked else (1, len(panels))
    # margins in inches, set by hand: a layout engine would double the time to draw a report's maps
    tick_room = 0.75 if not x.single and len(xs) > 6 else 0.25
    left, right, top, bottom, gap = 1.7, 1.3, 0.75, 0.45 + tick_room, 0.45 + tick_room
    fig_w = width * cols + left + right + (cols - 1) * 0.3
    fig_h = height * rows + top + bottom + (rows - 1) * gap
    fig = Figure(figsize=(fig_w, fig_h), dpi=DPI)
    fig.subplots_adjust(left=left / fig_w, right=1 - right / fig_w, top=1 - top / fig_h, bottom=bottom / fig_h,
                        hspace=gap / height, wspace=0.3 / width)
    axs = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False).ravel()
    image = None
    for ax, panel in zip(axs, panels):
        part = frame[frame["f"] == panel]
        grid = part.pivot_table(index="y", columns="x", values="v", aggfunc="median", dropna=False)
        grid = grid.reindex(index=ys, columns=xs)
        data = grid.to_numpy(dtype=float)
        image = ax.imshow(np.ma.masked_invalid(data), origin="lower", aspect="auto", cmap="viridis",
                          vmin=vmin, vmax=vmax if vmax > vmin else vmin + 1e-12)
        ax.set_facecolor("0.85")  # a cell without a value: grey, said in the title
        ax.set_xticks(range(len(xs)), [fmt(v) if not isinstance(v, str) else v for v in xs],
                      rotation=90 if not x.single and len(xs) > 6 else 0, fontsize=7)
        ax.set_yticks(range(len(ys)), [fmt(v) if not isinstance(v, str) else v for v in ys], fontsize=7)
        ax.tick_params(labelbottom=True)
        if ax is axs[-1] or not stacked:
            ax.set_xlabel(x.axis_label, fontsize=8)
        if ax is axs[0] or stacked:
            ax.set_ylabel(y.axis_label, fontsize=8)
        if panel != "":
            ax.set_title(f"{facet.axis_label} = {fmt(panel) if not isinstance(panel, str) else panel}", fontsize=9)
        if data.size <= MAX_ANNOTATED:
            middle = (vmin + vmax) / 2
            for (i, j), v in np.ndenumerate(data):
                if math.isfinite(v):
                    ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                            color="k" if v > middle else "w")
    bar = fig.add_axes((1 - (right - 0.25) / fig_w, bottom / fig_h, 0.18 / fig_w, 1 - (top + bottom) / fig_h))
    fig.colorbar(image, cax=bar, label=label)
    notes = []
    if per_cell > 1:
        notes.append(f"median of up to {per_cell} runs per cell"
                     + (f" (over {', '.join(a.name for a in rest)})" if rest else ""))
    if not np.isfinite(values).all() or len(frame) < len(xs) * len(ys) * len(panels):
        notes.append("grey: no value")
    title = f"{label} over {x.name} and {y.name}" + (f"; {'; '.join(notes)}" if notes else "")
    fig.suptitle(textwrap.fill(title, int(fig.get_figwidth() * 11)), fontsize=10)  # ~11 characters an inch
    return fig
