"""The axes of a campaign's design, as the report draws them: one per design key.

A design key is one column, or several swept together ("wind.w0_x+wind.w0_y", a list of
pairs); a linked column (design.links: "controller.K_s_y" = "controller.K_s_x") follows its
leader and is the same axis, not another one.

    design_axes(manifest, runs, swept) -> [Axis, ...]
    is_grid(done, axes) -> every combination of the axes' values has a run"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from .document import fmt
from .figures import fmu_name


@dataclass
class Axis:
    columns: list[str]                                 # the design key's own columns
    linked: list[str] = field(default_factory=list)    # the columns that follow them (design.links)
    order: list[str] = field(default_factory=list)     # the values' labels in design order (several columns)
    unit: str = ""                                     # from runs.parquet's field metadata; "" for none
    codes: dict[int, str] = field(default_factory=dict)  # an integer code's names (study/units.py)

    @property
    def name(self) -> str:
        """'controller.K_s_x (= controller.K_s_y)', '(wind.w0_x, wind.w0_y)'."""
        own = self.columns[0] if len(self.columns) == 1 else f"({', '.join(self.columns)})"
        return own + (f" (= {', '.join(self.linked)})" if self.linked else "")

    @property
    def axis_label(self) -> str:
        """The name with the unit, for an axis of a figure."""
        return self.name + (f" [{self.unit}]" if self.unit else "")

    @property
    def single(self) -> bool:
        return len(self.columns) == 1

    def labels(self, runs: pd.DataFrame) -> pd.Series:
        """The value of each run on this axis: the column's own for one column, else '(a, b)'."""
        if self.single:
            column = self.columns[0]
            if self.codes:  # by name, never a bare 0/1
                return runs[column].map(lambda v: self.codes.get(int(v), fmt(v)) if not pd.isna(v) else fmt(v))
            return runs[column].map(fmu_name) if column.endswith(".fmu") else runs[column]
        return runs[self.columns].apply(lambda r: "(" + ", ".join(_text(r[c], c) for c in self.columns) + ")",
                                        axis=1)


def _text(value, column: str) -> str:
    return fmu_name(value) if column.endswith(".fmu") else fmt(value)


def design_axes(manifest: dict, runs: pd.DataFrame, swept: list[str], units: dict[str, str] | None = None,
                codes: dict[str, dict[int, str]] | None = None) -> list[Axis]:
    """The axes of the design the manifest records (experiment_data.design: values, links);
    without it, the swept columns, those equal in every run taken as one axis. `units`: of
    the columns (study/units.py), an axis' unit when its columns share one; `codes`: the names
    of integer codes (study/units.py column_codes), an axis' values by name."""
    design = (manifest.get("experiment_data") or {}).get("design") or {}
    values = design.get("values") if isinstance(design.get("values"), dict) else {}
    links = design.get("links") if isinstance(design.get("links"), dict) else {}
    axes: list[Axis] = []
    for key, listed in values.items():
        columns = [c for c in str(key).split("+") if c in runs.columns]
        if not columns:
            continue
        linked = [f for f, leader in links.items() if leader in columns and f in runs.columns]
        axis = Axis(columns, linked)
        if not axis.single and isinstance(listed, list):
            axis.order = [("(" + ", ".join(_text(v, c) for v, c in zip(item, columns)) + ")")
                          for item in listed if isinstance(item, list) and len(item) == len(columns)]
        axes.append(axis)
    covered = {c for a in axes for c in (*a.columns, *a.linked)}
    for column in [c for c in swept if c not in covered]:  # no design recorded: link by equal values
        same = next((a for a in axes if a.single and not a.columns[0].endswith(".fmu")
                     and runs[a.columns[0]].astype(str).equals(runs[column].astype(str))), None)
        if same is not None:
            same.linked.append(column)
        else:
            axes.append(Axis([column]))
    for axis in axes:
        if axis.single and (codes or {}).get(axis.columns[0]):
            axis.codes = dict(codes[axis.columns[0]])
            axis.order = [axis.codes[k] for k in sorted(axis.codes)]
        own = {(units or {}).get(c, "-") for c in axis.columns}
        axis.unit = own.pop() if len(own) == 1 and own != {"-"} and own != {""} else ""
    return axes


def is_grid(done: pd.DataFrame, axes: list[Axis]) -> bool:
    """Whether the completed runs cover every combination of the axes' values (a grid)."""
    if len(axes) < 2 or done.empty:
        return False
    labels = pd.DataFrame({i: a.labels(done).astype(str).to_numpy() for i, a in enumerate(axes)})
    combinations = 1
    for i in labels.columns:
        combinations *= labels[i].nunique()
    return len(labels.drop_duplicates()) == combinations
