"""`windquad compare`: two campaigns, or two runs, side by side.

    compare(a, b, on=None) -> Comparison   A, B and B - A of every metric on the shared design
                                           points; the points a side cannot pair; provenance
    compare_figure(c, out) -> out          the shared point where the two differ most, overlaid

Two campaigns are joined on the design columns both have. A point that holds several runs
on one side (a column of that side tells them apart, e.g. controller.sliding that the other
side does not sweep or has not at all) is not paired: which run would be B's partner is a
guess, so the comparison names those columns and leaves the point out."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..campaign.results_folder import ResultsFolder
from ..errors import StudyError
from ..master.execution import read_provenance
from .figures import fmu_name, overlay_figure
from .plots import campaign_manifest, read_runs, read_series, resolve_id, save_figure, swept_columns
from .units import column_units

COMPARE_METRICS = ("rms_pos_error", "rms_pos_error_ss", "max_pos_error_ss", "rms_wind_estimate_error",
                   "rms_heading_error", "max_heading_rate", "tau_total_variation_rate")
# columns that tell two runs of one design point apart besides the parameters
DISTINGUISHING = ("replicate",)


@dataclass
class Side:
    """One side of a comparison: a campaign folder, or one run of it."""
    results_dir: Path
    run_id: str | None = None

    @property
    def name(self) -> str:
        return f"{self.results_dir}:{self.run_id}" if self.run_id else str(self.results_dir)


@dataclass
class Unpaired:
    """Design points of the join that hold several runs on one side: left out of the pairing."""
    side: str                     # "A" or "B"
    points: list[dict[str, str]]  # the key values of each such point
    runs: int                     # the runs at those points on that side
    differ: list[str]             # the columns that tell those runs apart
    absent: list[str]             # of them, the ones the other side has no column for


@dataclass
class Comparison:
    a: Side
    b: Side
    keys: list[str]                              # the columns joined on
    table: pd.DataFrame                          # the shared points: keys, then metric_a, metric_b, metric_diff
    metrics: list[str] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)   # from runs.parquet's field metadata
    only_a: int = 0
    only_b: int = 0
    unpaired: list[Unpaired] = field(default_factory=list)
    provenance: list[str] = field(default_factory=list)  # what differs, one line per key
    pairs: list[tuple[str, str]] = field(default_factory=list)  # run ids (a, b) of the shared points


def parse_side(text: str) -> Side:
    """DIR or DIR:RUN_ID."""
    path = Path(text)
    folder, sep, rid = text.rpartition(":")
    side = Side(path) if path.is_dir() else Side(Path(folder), rid) if sep and Path(folder).is_dir() and rid else None
    if side is None:
        raise StudyError(f"{text}: neither a campaign's results folder nor FOLDER:RUN_ID")
    if not (side.results_dir / "runs.parquet").is_file():  # as every other command's RESULTS_DIR (cli/options.py)
        raise StudyError(f"{side.results_dir} has no runs.parquet: is it a campaign's results folder?")
    return side


def _parameter_columns(runs: pd.DataFrame) -> list[str]:
    return [c for c in runs.columns if "." in c and not c.endswith(".fmu_sha256")]


# ----------------------------------------------------------------------------- provenance

def _leaves(label: str, value: Any, out: dict[str, Any]) -> dict[str, Any]:
    if isinstance(value, dict):
        for k, v in value.items():
            _leaves(f"{label}.{k}" if label else str(k), v, out)
    else:
        out[label] = value
    return out


def _run_provenance(results_dir: Path, rid: str) -> dict:
    folder = ResultsFolder(results_dir)
    if not folder.has_series(rid):
        return {}
    prov = read_provenance(folder.series_schema(rid))
    return {"fmus": {c: f.get("sha256") for c, f in (prov.get("fmus") or {}).items()},
            "master": prov.get("master"), "versions": prov.get("versions"), "overrides": prov.get("overrides"),
            "values": prov.get("values")}


def _campaign_provenance(results_dir: Path) -> dict:
    m = campaign_manifest(results_dir)
    data = m.get("experiment_data") or {}
    return {"fmus": {c: (f or {}).get("sha256") for c, f in (m.get("fmus") or {}).items()},
            "master": data.get("master"), "versions": m.get("versions"), "overrides": m.get("overrides"),
            "git_revision": m.get("git_revision")}


def _name(label: str) -> str:
    """One name per quantity: a run's values.K and a column K are the same parameter."""
    return label[len("values."):] if label.startswith("values.") else label


def provenance_lines(pa_: dict, pb_: dict, constant: dict[str, tuple[str, str]]) -> list[str]:
    """'key: a -> b' once per key that differs: the provenance's leaves, then the parameters
    constant on each side (`constant`: key -> (A's values, B's)); an --set override of a key
    already listed is said on that key's line instead of a line of its own."""
    la, lb = _leaves("", pa_, {}), _leaves("", pb_, {})
    differ: dict[str, tuple[Any, Any]] = {}
    for label in list(dict.fromkeys([*la, *lb])):
        va, vb = la.get(label, "<absent>"), lb.get(label, "<absent>")
        if va != vb:
            differ.setdefault(_name(label), (va, vb))
    for key, (va, vb) in constant.items():
        differ.setdefault(key, (va, vb))
    lines, said = [], set()
    prefix = "overrides."
    for key, (va, vb) in differ.items():
        if key.startswith(prefix) and key[len(prefix):] in differ:
            continue  # said on the key's own line
        line = f"{key}: {va} -> {vb}"
        set_on = (differ.get(prefix + key) if not key.startswith(prefix) else None)
        if set_on is not None:
            sides = [s for s, v in zip("AB", set_on) if v != "<absent>"]
            line += f" (--set on {' and '.join(sides)})"
        if line not in said:
            said.add(line)
            lines.append(line)
    return lines


# ----------------------------------------------------------------------------- the join

def _as_keys(runs: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    return runs.assign(**{k: runs[k].astype(str) for k in keys})


def _crowded(runs: pd.DataFrame, keys: list[str], other: pd.DataFrame, side: str) -> tuple[set, Unpaired | None]:
    """The key tuples with several runs on this side that the other side also has."""
    if not keys:
        return set(), None
    sizes = runs.groupby(keys, sort=False).size()
    present = set(map(tuple, other[keys].to_numpy().tolist()))
    crowded = [k if isinstance(k, tuple) else (k,) for k in sizes[sizes > 1].index]
    crowded = [k for k in crowded if k in present]
    if not crowded:
        return set(), None
    at = runs[[tuple(r) in set(crowded) for r in runs[keys].to_numpy().tolist()]]
    candidates = [c for c in [*_parameter_columns(runs), *DISTINGUISHING] if c in runs.columns and c not in keys]
    differ = [c for c in candidates if (at.groupby(keys)[c].nunique(dropna=False) > 1).any()]
    absent = [c for c in differ if c not in other.columns]
    points = [dict(zip(keys, k)) for k in crowded]
    return set(crowded), Unpaired(side, points, len(at), differ, absent)


def _join_keys(a: Side, b: Side, ra: pd.DataFrame, rb: pd.DataFrame, on: list[str] | None) -> list[str]:
    if on:
        for side, runs in ((a, ra), (b, rb)):
            missing = [k for k in on if k not in runs.columns]
            if missing:
                raise StudyError(f"{side.results_dir}/runs.parquet has no column {', '.join(missing)} to join on "
                                 f"(parameters: {', '.join(_parameter_columns(runs)[:12])}, ...)")
        return list(dict.fromkeys(on))
    swept = set(swept_columns(a.results_dir, ra)) | set(swept_columns(b.results_dir, rb))
    shared = [c for c in _parameter_columns(ra) if c in rb.columns]
    return [c for c in shared if c in swept] or shared


def compare(a: Side, b: Side, on: list[str] | None = None) -> Comparison:
    """A against B: on the design points both have (`on`: the columns to join on, else the swept
    parameter columns both have), or two runs."""
    ra, rb = read_runs(a.results_dir), read_runs(b.results_dir)
    for side, runs in ((a, ra), (b, rb)):
        if side.run_id:  # the row checked against its journal (ResultsFolder.row)
            side.run_id = str(ResultsFolder(side.results_dir).row(resolve_id(runs, side.run_id, side.results_dir))
                              ["run_id"])
    if a.run_id:
        ra = ra[ra.run_id == a.run_id]
    if b.run_id:
        rb = rb[rb.run_id == b.run_id]
    metrics = [m for m in COMPARE_METRICS if m in ra.columns and m in rb.columns]
    unpaired: list[Unpaired] = []
    if a.run_id and b.run_id:  # two runs: one row, no join
        keys: list[str] = []
        joined = pd.concat([ra.reset_index(drop=True).add_suffix("_a"), rb.reset_index(drop=True).add_suffix("_b")],
                           axis=1)
    else:
        keys = _join_keys(a, b, ra, rb, on)
        la, lb = _as_keys(ra, keys), _as_keys(rb, keys)
        crowded = set()
        for side, this, other in (("A", la, lb), ("B", lb, la)):
            points, note = _crowded(this, keys, other, side)
            crowded |= points
            if note:
                unpaired.append(note)
        if crowded:
            def keep(df: pd.DataFrame) -> pd.DataFrame:
                return df[[tuple(r) not in crowded for r in df[keys].to_numpy().tolist()]]
            la, lb = keep(la), keep(lb)
        joined = la.merge(lb, on=keys, suffixes=("_a", "_b")) if keys else la.merge(lb, how="cross",
                                                                                    suffixes=("_a", "_b"))
    # the keys as A holds them (joined on their text, so that 1 and 1.0 or True and "True" meet)
    table = (ra.set_index("run_id").loc[joined["run_id_a"].tolist(), keys].reset_index(drop=True) if keys
             else pd.DataFrame(index=joined.index))
    for m in metrics:
        va = pd.to_numeric(joined[f"{m}_a"], errors="coerce")
        vb = pd.to_numeric(joined[f"{m}_b"], errors="coerce")
        table[f"{m}_a"], table[f"{m}_b"], table[f"{m}_diff"] = va.to_numpy(), vb.to_numpy(), (vb - va).to_numpy()
    pairs = list(zip(joined["run_id_a"], joined["run_id_b"]))
    # one kind on both sides: a run's provenance holds every effective value and master setting, a
    # campaign's only what its experiment set, so a campaign against a run would differ in every key
    both_runs = bool(a.run_id and b.run_id)
    pa_ = _run_provenance(a.results_dir, a.run_id) if both_runs else _campaign_provenance(a.results_dir)
    pb_ = _run_provenance(b.results_dir, b.run_id) if both_runs else _campaign_provenance(b.results_dir)
    constant: dict[str, tuple[str, str]] = {}
    if not (a.run_id and b.run_id):  # parameters constant on each side that differ
        for c in [c for c in _parameter_columns(ra) if c in rb.columns and c not in keys]:
            va, vb = set(ra[c].astype(str)), set(rb[c].astype(str))
            if va != vb:
                constant[c] = (", ".join(sorted(va)), ", ".join(sorted(vb)))
    units = {**column_units(b.results_dir), **column_units(a.results_dir)}
    only_a, only_b = (_only(ra, keys, rb), _only(rb, keys, ra)) if keys else (0, 0)
    return Comparison(a, b, keys, table, metrics, units, only_a=only_a, only_b=only_b, unpaired=unpaired,
                      provenance=provenance_lines(pa_, pb_, constant), pairs=pairs)


def _only(runs: pd.DataFrame, keys: list[str], other: pd.DataFrame) -> int:
    """The runs of a side whose design point the other side has not at all."""
    present = set(map(tuple, _as_keys(other, keys)[keys].to_numpy().tolist()))
    mine = _as_keys(runs, keys)
    return int(sum(tuple(r) not in present for r in mine[keys].to_numpy().tolist()))


def compare_figure(c: Comparison, out: Path, variables: list[str] | None = None) -> Path:
    """The series of the shared point where the two differ most (rms_pos_error_ss), overlaid."""
    if not c.pairs:
        raise StudyError("no shared design point: nothing to overlay")
    index = 0
    if "rms_pos_error_ss_diff" in c.table.columns and c.table["rms_pos_error_ss_diff"].notna().any():
        index = int(np.nanargmax(np.abs(c.table["rms_pos_error_ss_diff"].to_numpy(dtype=float))))
    ra, rb = c.pairs[index]
    series = {f"A {c.a.results_dir.name}:{ra[:8]}": read_series(c.a.results_dir, ra),
              f"B {c.b.results_dir.name}:{rb[:8]}": read_series(c.b.results_dir, rb)}
    point = ", ".join(f"{k.split('.', 1)[-1]}={fmu_name(c.table.iloc[index][k])}" for k in c.keys)
    return save_figure(overlay_figure(series, f"A against B{f' at {point}' if point else ''}", variables), out)
