"""The controller benchmark's report (campaign/benchmark.py runs it): per plant and
scenario, one table ranking the controllers by the RMS position error after the
transient, with the largest error after it, each as the mean and a 95 % interval
over the seeds (Student's t), beside control effort and saturation; a figure per
scenario, one colour per controller throughout."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from . import student_t
from .document import Block, Bullets, Heading, Image, Para, Table, figure_png, fmt, write_document
from .figures import fmu_name

RANKED = ("rms_pos_error_ss", "max_pos_error_ss")
BESIDE = ("rms_tau_psi", "saturation_fraction", "rms_v_q")
TITLES = {"rms_pos_error_ss": "RMS error after the transient [m]",
          "max_pos_error_ss": "largest error after the transient [m]",
          "rms_tau_psi": "control effort: RMS tau_psi [N.m]", "saturation_fraction": "saturated fraction",
          "rms_v_q": "RMS v_q [m/s]"}


@dataclass
class Campaign:
    """One plant x scenario campaign's results folder, as the report reads it."""
    plant: str
    scenario: str
    title: str
    directory: Path


def interval(values: np.ndarray) -> tuple[float, float, int]:
    """(mean, half-width of the 95 % interval of the mean, n) of the finite values; the
    half-width is NaN for one value. Student's t quantile: the seeds are few."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = len(v)
    if n == 0:
        return math.nan, math.nan, 0
    if n == 1:
        return float(v[0]), math.nan, 1
    return float(v.mean()), float(student_t.quantile(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n)), n


def controller_names(runs: pd.DataFrame, manifest: dict) -> pd.Series:
    """Each run's controller by name: the FMU's stem, or the name a settings file gave it."""
    record = manifest.get("controller") if isinstance(manifest.get("controller"), dict) else None
    names = runs["controller.fmu"].map(fmu_name) if "controller.fmu" in runs.columns else \
        pd.Series("controller", index=runs.index)
    if record:
        names = names.where(names != Path(str(record.get("fmu", ""))).stem, str(record.get("name")))
    return names


def scenario_table(campaigns: list[Campaign]) -> pd.DataFrame:
    """One row per controller: mean, interval and n of each ranked metric, the means of
    the others, completed and failed counts; sorted by the mean RMS error (rank 1 first), a
    controller with a failed run after every controller without one."""
    rows = []
    for c in campaigns:
        runs = pd.read_parquet(c.directory / "runs.parquet")
        manifest = json.loads((c.directory / "manifest.json").read_text())
        runs = runs.assign(_controller=controller_names(runs, manifest))
        for name, part in runs.groupby("_controller", sort=False):
            done = part[part["status"] == "completed"]
            row = {"controller": name, "runs": len(part), "failed": int((part["status"] != "completed").sum())}
            for m in RANKED:
                row[m], row[m + "_ci"], row[m + "_n"] = interval(done[m].to_numpy() if m in done else [])
                row[m + "_runs"] = done[m].to_numpy(dtype=float) if m in done else np.array([])
            worst = done["rms_pos_error_ss"].max() if "rms_pos_error_ss" in done and len(done) else math.nan
            row["worst"] = float(worst)  # a mean over seeds hides the one seed that loses the path
            for m in BESIDE:
                row[m] = float(done[m].mean()) if m in done and len(done) else math.nan
            rows.append(row)
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    # a controller that lost runs ranks after every one that completed all of its own: its mean is over
    # the runs it survived, which are the easy seeds when it fails the hard ones
    table = table.assign(_lost=table["failed"] > 0).sort_values(
        ["_lost", "rms_pos_error_ss"], na_position="last", kind="stable").drop(columns="_lost").reset_index(drop=True)
    table.insert(0, "rank", range(1, len(table) + 1))
    return table


def _cell(row: pd.Series, m: str) -> str:
    ci = row[m + "_ci"]
    return fmt(row[m]) + ("" if math.isnan(ci) else f" ± {fmt(ci)}")


def scenario_figure(table: pd.DataFrame, title: str, colours: dict[str, str]) -> Figure:
    """The ranked metrics as horizontal bars with their 95 % intervals and each seed as a dot,
    a colour per controller."""
    fig = Figure(figsize=(10, 0.45 * len(table) + 1.6))
    axes = fig.subplots(1, len(RANKED), sharey=True)
    y = np.arange(len(table))[::-1]
    for ax, m in zip(axes, RANKED):
        ci = table[m + "_ci"].to_numpy()
        has_ci = bool(np.isfinite(ci).any())  # one run per controller: no interval, no whiskers
        ax.barh(y, table[m].to_numpy(), xerr=np.nan_to_num(ci) if has_ci else None,
                color=[colours[n] for n in table["controller"]], capsize=3 if has_ci else 0, edgecolor="none")
        if has_ci:  # every seed as a dot: an outlier the mean and its interval only hint at
            for yi, runs in zip(y, table[m + "_runs"]):
                ax.plot(runs, np.full(len(runs), yi) + np.linspace(-0.25, 0.25, len(runs)), "o", ms=3,
                        color="black", alpha=0.6)
        ax.set_title(TITLES[m], fontsize=10)
        ax.grid(axis="x", alpha=0.3)
        ax.set_xlim(left=0)
    axes[0].set_yticks(y, [f"{r}. {n}" for r, n in zip(table["rank"], table["controller"])])
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def write_benchmark_report(directory: Path, name: str, campaigns: list[Campaign], seeds: int,
                           notes: list[str] = (), order: list[str] = ()) -> tuple[Path, Path]:
    """directory/benchmark.md and .html: per plant and scenario the ranked table and its figure
    (`order`: the controllers in the benchmark's order, which fixes their colours)."""
    groups: dict[tuple[str, str], list[Campaign]] = {}
    for c in campaigns:
        groups.setdefault((c.plant, c.scenario), []).append(c)
    tables = {key: scenario_table(cs) for key, cs in groups.items()}
    every = list(dict.fromkeys([*order, *(n for t in tables.values() if not t.empty for n in t["controller"])]))
    colours = {n: f"C{i % 10}" for i, n in enumerate(every)}
    blocks: list[Block] = [
        Heading(1, f"Controller benchmark: {name}"),
        Para("Every controller over the paper's scenarios. Per plant and scenario, the controllers are ranked by "
             "the mean RMS position error after the transient (`rms_pos_error_ss`), a controller with a failed run "
             "(diverged, timed out, ...) after every controller that completed all of its runs, since its means "
             "are over the runs it completed; beside it the largest error "
             "after the transient (`max_pos_error_ss`), each as the mean ± the half-width of its 95 % interval "
             f"over the seeds (Student's t; the turbulence scenario has {seeds} seeds, the others one run, so "
             "no interval) and, where there are seeds, the worst seed's RMS error, then the control effort (RMS "
             "of `tau_psi`), the fraction of samples with `tau_psi` saturated and the RMS airspeed command. The "
             "figures draw every seed as a dot. Metrics: docs/metrics.md; the scenarios and plants: "
             "docs/controllers.md."),
        Bullets([f"controllers: {', '.join(f'`{n}`' for n in every)}", *notes]),
    ]
    for plant in dict.fromkeys(p for p, _ in groups):
        blocks.append(Heading(2, f"{plant} plant"))
        for (p, scenario), cs in groups.items():
            if p != plant:
                continue
            table = tables[(p, scenario)]
            blocks.append(Heading(3, f"{cs[0].title}"))
            if table.empty:
                blocks.append(Para("No runs."))
                continue
            seeded = bool((table["rms_pos_error_ss_n"] > 1).any())
            header = ["rank", "controller", "runs", *(TITLES[m] for m in RANKED),
                      *(["worst seed: RMS error [m]"] if seeded else []), *(TITLES[m] for m in BESIDE)]
            rows = [[str(r["rank"]), str(r["controller"]),
                     f"{r['runs']}" + (f" ({r['failed']} failed)" if r["failed"] else ""),
                     *(_cell(r, m) for m in RANKED), *([fmt(r["worst"])] if seeded else []),
                     *(fmt(r[m]) for m in BESIDE)]
                    for _, r in table.iterrows()]
            blocks.append(Table(header, rows, [True, False, True] + [True] * (len(header) - 3),
                                ["failed" if r["failed"] else "" for _, r in table.iterrows()]))
            png = figure_png(scenario_figure(table, f"{scenario} ({plant} plant)", colours))
            blocks.append(Image(png, f"{plant}_{scenario}.png", f"{scenario} on the {plant} plant"))
            blocks.append(Para("Campaigns: " + ", ".join(
                f"[{c.directory.name}]({c.directory.name}/report.html)" if (c.directory / "report.html").is_file()
                else f"`{c.directory.name}/runs.parquet`" for c in cs) + "."))
    return write_document(Path(directory), "benchmark", f"Controller benchmark: {name}", blocks)
