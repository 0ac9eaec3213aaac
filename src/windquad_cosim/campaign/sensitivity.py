"""Sensitivity indices of a finished saltelli or morris campaign, by SALib's estimators:

    analyse(results_dir, metrics) -> results_dir/sensitivity.parquet

Sobol' (saltelli): one row per metric and parameter with S1, S1_conf, ST, ST_conf (the
confidence half-widths at 95 %, SALib's bootstrap), and with second order one row per
metric and pair of parameters (parameter, parameter_2) with S2, S2_conf. Morris: mu,
mu_star, mu_star_conf, sigma per metric and parameter. The design's matrix is drawn
again from the manifest (salib_design.sample_matrix) and each row's run found by its
values, so runs the campaign ran once for two equal rows serve both."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import CampaignError
from .results_folder import ResultsFolder
from .results_io import write_parquet_atomic
from .salib_design import SALIB_METHODS, design_options, problem, sample_matrix

SENSITIVITY_FILE = "sensitivity.parquet"
FIELDS = {
    "metric": ("-", "the runs.parquet metric the indices are of"),
    "parameter": ("-", "the design key (design.ranges) the index is of"),
    "parameter_2": ("-", "the second design key of a second-order index S2 (null for the other rows)"),
    "method": ("-", "the design: saltelli (Sobol' indices) or morris (elementary effects)"),
    "S1": ("1", "first-order Sobol' index: the share of the metric's variance the parameter causes alone"),
    "S1_conf": ("1", "half-width of the 95 % confidence interval of S1 (SALib's bootstrap)"),
    "ST": ("1", "total Sobol' index: the share of variance the parameter takes part in, interactions included"),
    "ST_conf": ("1", "half-width of the 95 % confidence interval of ST"),
    "S2": ("1", "second-order Sobol' index: the share of variance of the pair's interaction alone"),
    "S2_conf": ("1", "half-width of the 95 % confidence interval of S2"),
    "mu": ("metric", "Morris: the mean elementary effect (in the metric's unit per unit of the scaled range)"),
    "mu_star": ("metric", "Morris: the mean absolute elementary effect, the importance measure"),
    "mu_star_conf": ("metric", "Morris: half-width of the 95 % confidence interval of mu_star"),
    "sigma": ("metric", "Morris: the standard deviation of the elementary effects (non-linearity, interaction)"),
}


def _manifest_design(results_dir: Path) -> dict:
    manifest = ResultsFolder(results_dir).manifest()  # refuses a manifest that is no JSON object
    data = manifest.get("experiment_data")
    design = (data if isinstance(data, dict) else {}).get("design")
    design = dict(design) if isinstance(design, dict) else {}
    if not isinstance(design.get("ranges", {}), dict):
        raise CampaignError(f"{results_dir / 'manifest.json'}: experiment_data.design.ranges is no table")
    if design.get("method") not in SALIB_METHODS:
        raise CampaignError(f"{results_dir}: the campaign's design.method is {design.get('method', 'grid')!r}; "
                            f"`windquad sensitivity` needs one of {', '.join(SALIB_METHODS)} (docs/sensitivity.md)")
    # the manifest's tables are written with sorted keys; the matrix's columns are in the
    # experiment's order of design.ranges, which `swept` keeps
    order = {k: i for i, k in enumerate(manifest.get("swept") or [])}
    ranges = design.get("ranges") or {}
    design["ranges"] = {k: ranges[k] for k in sorted(ranges, key=lambda k: order.get(k, len(order)))}
    return design


def metric_columns(schema: pa.Schema) -> list[str]:
    """The metric columns of runs.parquet (field metadata kind = metric)."""
    return [f.name for f in schema if (f.metadata or {}).get(b"kind") == b"metric"]


def outputs(results_dir: Path, metrics: list[str] | None = None) -> tuple[dict, np.ndarray, dict[str, np.ndarray],
                                                                           list[str]]:
    """(design, X, {metric: Y in X's row order}, notes): every asked metric (default: every metric
    column finite in every run) of the runs of the design's rows."""
    design = _manifest_design(results_dir)
    X = sample_matrix(design)
    keys = list(design["ranges"])
    path = results_dir / "runs.parquet"
    schema = pq.read_schema(path)
    known = metric_columns(schema)
    asked = list(dict.fromkeys(metrics)) if metrics else known
    unknown = [m for m in asked if m not in known]  # a design key, run_id or status is a column but no metric
    if unknown:
        raise CampaignError(f"{path}: no metric column {', '.join(unknown)} (metrics: {', '.join(known)})")
    absent = [k for k in keys if k not in schema.names]
    if absent:
        raise CampaignError(f"{path}: no column of the design key {', '.join(absent)} that manifest.json's "
                            "design.ranges names: runs.parquet and manifest.json are not of the same campaign")
    table = pq.read_table(path, columns=[*keys, "status", *asked])
    by_values = {tuple(row): i for i, row in enumerate(zip(*(table.column(k).to_pylist() for k in keys)))}
    missing = [i for i, row in enumerate(X.tolist()) if tuple(row) not in by_values]
    if missing:
        raise CampaignError(f"{path}: {len(missing)} of the design's {len(X)} runs have no row (first: design row "
                            f"{missing[0]}); finish the campaign first (the same run-campaign command again)")
    rows = np.array([by_values[tuple(r)] for r in X.tolist()])
    notes, out = [], {}
    for metric in asked:
        y = np.asarray(table.column(metric).to_numpy(zero_copy_only=False), dtype=float)[rows]
        bad = int(np.count_nonzero(~np.isfinite(y)))
        if bad == len(y) and not metrics:
            continue  # a metric of columns this system does not record (the quadrotor's, on another system)
        if bad:
            if metrics:
                raise CampaignError(f"{path}: metric {metric} is NaN or infinite in {bad} of the design's {len(y)} "
                                    "runs (failed runs, or not recorded): its indices cannot be estimated")
            notes.append(f"{metric}: left out, NaN in {bad} of {len(y)} runs")
            continue
        out[metric] = y
    return design, X, out, notes


def analyse(results_dir: Path | str, metrics: list[str] | None = None, seed: int = 0) -> tuple[pa.Table, list[str]]:
    """Write results_dir/sensitivity.parquet (module docstring); returns the table and notes."""
    from SALib.analyze import morris, sobol

    from ..master.execution import with_field_metadata

    results_dir = Path(results_dir)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:  # numpy's generators take 0 and up
        raise CampaignError(f"sensitivity seed {seed!r}: expected a whole number, 0 or more")
    design, X, ys, notes = outputs(results_dir, metrics)
    prob = problem(design["ranges"])
    second, levels = design_options(design, [])
    names = prob["names"]
    rows: list[dict] = []
    for metric, y in ys.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a constant metric: 0/0 gives NaN indices, said below
            if design["method"] == "saltelli":
                # a Generator, not the int: SALib's sobol seeds only when `if seed:` holds, so 0 (our
                # default) would draw its bootstrap from numpy's global state, a new interval each call
                res = sobol.analyze(prob, y, calc_second_order=second, seed=np.random.default_rng(seed))
            else:
                res = morris.analyze(prob, X, y, num_levels=levels, seed=seed)
        if float(np.var(y)) == 0.0:
            notes.append(f"{metric}: the same value in every run; its indices are undefined (NaN)")
        for i, name in enumerate(names):
            row = {"metric": metric, "parameter": name, "parameter_2": None, "method": design["method"]}
            if design["method"] == "saltelli":
                row.update({k: float(res[k][i]) for k in ("S1", "S1_conf", "ST", "ST_conf")})
            else:
                row.update({k: float(res[k][i]) for k in ("mu", "mu_star", "mu_star_conf", "sigma")})
            rows.append(row)
        if design["method"] == "saltelli" and second:
            for i in range(len(names)):
                for j in range(i + 1, len(names)):
                    rows.append({"metric": metric, "parameter": names[i], "parameter_2": names[j],
                                 "method": "saltelli", "S2": float(res["S2"][i, j]),
                                 "S2_conf": float(res["S2_conf"][i, j])})
    columns = ["metric", "parameter", "parameter_2", "method",
               *(("S1", "S1_conf", "ST", "ST_conf", *(("S2", "S2_conf") if second else ()))
                 if design["method"] == "saltelli" else ("mu", "mu_star", "mu_star_conf", "sigma"))]
    data = {c: [r.get(c, math.nan if c not in ("parameter_2",) else None) for r in rows] for c in columns}
    table = pa.table({c: pa.array(v, pa.string() if c in ("metric", "parameter", "parameter_2", "method")
                                  else pa.float64()) for c, v in data.items()})
    table = with_field_metadata(table, {c: {"unit": FIELDS[c][0], "description": FIELDS[c][1]} for c in columns})
    write_parquet_atomic(table, results_dir / SENSITIVITY_FILE)
    return table, notes
