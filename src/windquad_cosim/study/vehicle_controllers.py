"""The controller comparison on the full vehicle (docs/vehicle.md section 6,
experiments/vehicle_controller_comparison.toml): every controller FMU flying the rigid-body
quadrotor through the autopilot and, in the same co-simulation, its kinematic twin, under the
same wind; each run gives both plants' tracking error. When the kinematic comparison
(experiments/controller_comparison.toml, V = 12 m/s with the kinematic heading settings) has
results too, its error is a column of its own.

comparison_table(results_dir) reads the runs (one row per run); comparison_blocks(results_dir)
gives the report's section, or [] when the campaign has not been run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from matplotlib.figure import Figure

from ..campaign.metrics import compute_metrics
from ..master.execution import read_provenance
from .document import Block, Heading, Image, Para, Table, figure_png
from .figures import fmu_name, position_error
from .selection import journal_settings
from .vehicle import HOLDS, SPEED, TAU_MAX, TILT_MAX, as_kinematic, limits_cause

CAMPAIGN = "vehicle_controller_comparison"
KINEMATIC = "controller_comparison"   # the kinematic comparison at the paper's V = 12 m/s
CONTROLLERS = {"controller": "robust-adaptive (paper)", "controller_nominal": "nominal", "controller_pid": "PID",
               "controller_dob": "disturbance observer", "controller_py": "Python template"}
CONDITIONS = ("line, wind change", "sinusoid, wind change", "sinusoid + varying wind")


def condition_of(runs: pd.DataFrame) -> pd.Series:
    """The flight condition of each run, from its path and its time-varying wind."""
    line = runs["reference.shape"].astype(int) == 0
    varying = runs["wind.a_x"].astype(float) > 0
    return pd.Series(np.where(line, CONDITIONS[0], np.where(varying, CONDITIONS[2], CONDITIONS[1])),
                     index=runs.index)


def _series_path(results_dir: Path, campaign: str, run_id: str) -> Path:
    return Path(results_dir) / campaign / "timeseries" / f"{run_id}.parquet"


def _twin(results_dir: Path, run: pd.Series) -> tuple[dict[str, float], list[str]]:
    """The kinematic twin's metrics (as TwinResults computes them) and what the run dropped."""
    path = _series_path(results_dir, CAMPAIGN, run.run_id)
    if not path.is_file():  # a run that never wrote its series (crashed, timed out)
        return {}, []
    dropped = read_provenance(pq.read_schema(path)).get("dropped", [])
    if run.status != "completed":
        return {}, dropped
    settings = journal_settings(Path(results_dir) / CAMPAIGN, run.run_id)
    settings.t_change = 20.0 if settings.t_change is None else settings.t_change
    settings.tau_max = TAU_MAX if settings.tau_max is None else settings.tau_max
    return compute_metrics(as_kinematic(pd.read_parquet(path)), settings), dropped


def _kinematic_comparison(results_dir: Path) -> dict[tuple[str, str], float]:
    """(condition, controller) -> RMS error after the transient of controller_comparison, if run."""
    path = Path(results_dir) / KINEMATIC / "runs.parquet"
    if not path.is_file():
        return {}
    runs = pd.read_parquet(path)
    runs = runs[runs.status == "completed"]
    return {(c, fmu_name(f)): e for c, f, e in zip(condition_of(runs), runs["controller.fmu"],
                                                   runs["rms_pos_error_ss"])}


def comparison_table(results_dir: Path) -> pd.DataFrame:
    """One row per run: condition, controller, status and both plants' metrics, the limits
    active on the vehicle (`cause`), and whether the saturation input was connected."""
    runs = pd.read_parquet(Path(results_dir) / CAMPAIGN / "runs.parquet").copy()
    runs["condition"] = condition_of(runs)
    runs["name"] = runs["controller.fmu"].map(fmu_name)
    twin, dropped = zip(*(_twin(results_dir, r) for _, r in runs.iterrows())) if len(runs) else ((), ())
    for key in ("rms_pos_error_ss", "max_pos_error_ss"):
        runs[f"twin_{key}"] = [t.get(key, math.nan) for t in twin]
    runs["freeze_input"] = ["dropped" if any("controller.saturated" in d for d in ds) else "connected"
                            for ds in dropped]
    done = runs.status == "completed"
    runs["holds"] = done & (runs.rms_pos_error_ss < HOLDS)
    runs["twin_holds"] = done & (runs.twin_rms_pos_error_ss < HOLDS)
    runs["cause"] = [limits_cause(r) for _, r in runs.iterrows()]
    known = {name: i for i, name in enumerate(CONTROLLERS)}
    runs["order"] = [known.get(n, len(known)) for n in runs.name]
    kinematic = _kinematic_comparison(results_dir)
    runs["kinematic_12"] = [kinematic.get((c, n), math.nan) for c, n in zip(runs.condition, runs.name)]
    return runs.sort_values(["condition", "order", "name"], key=lambda s: s.map(
        {c: i for i, c in enumerate(CONDITIONS)}) if s.name == "condition" else s)


def _number(value: float, digits: int = 3) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _rows(part: pd.DataFrame, with_12: bool) -> list[list[str]]:
    rows = []
    for _, r in part.iterrows():
        ok = r.status == "completed"
        cells = [CONTROLLERS.get(r["name"], r["name"]), str(r.status),
                 _number(r.rms_pos_error_ss) if ok else "-", _number(r.twin_rms_pos_error_ss),
                 _number(r.max_pos_error_ss, 2) if ok else "-", _number(r.twin_max_pos_error_ss, 2),
                 _number(r.rms_rplane_diff) if ok else "-",
                 f"{math.degrees(r.max_tilt):.0f}" if ok else "-",
                 f"{r.tilt_limited_fraction:.1%}" if ok else "-", f"{r.rotor_limited_fraction:.1%}" if ok else "-",
                 f"{max(r.yaw_cut_fraction, r.saturation_fraction):.1%}" if ok else "-"]
        cells += [_number(r.kinematic_12)] if with_12 else []
        cause = r.cause.replace("none active; the kinematic twin fails too", f"none; the twin is above {HOLDS} m "
                                "too (the law's own error)") if r.cause else "none"
        rows.append(cells + [r.freeze_input, cause])
    return rows


def error_figure(table: pd.DataFrame) -> Figure:
    """Per condition, each controller's RMS error after the transient on the full vehicle and on
    its twin (log scale); a run that did not complete is a red cross at the top, named."""
    fig = Figure(figsize=(13, 4.4), layout="constrained")
    axes = fig.subplots(1, len(CONDITIONS), squeeze=False, sharey=True)[0]
    for a, condition in zip(axes, CONDITIONS):
        part = table[table.condition == condition]
        x = np.arange(len(part))
        done = (part.status == "completed").to_numpy()
        a.bar(x - 0.2, np.where(done, part.rms_pos_error_ss, np.nan), 0.4, label="full vehicle")
        a.bar(x + 0.2, part.twin_rms_pos_error_ss, 0.4, label="kinematic twin")
        if part.kinematic_12.notna().any():
            a.plot(x + 0.2, part.kinematic_12, "kD", ms=4, label="kinematic comparison, V = 12 m/s")
        for xi, r in zip(x[~done], part[~done].itertuples()):
            a.plot(xi - 0.2, 12, "rx", ms=10)
            a.text(xi - 0.2, 6, r.status, color="tab:red", ha="center", va="top", fontsize=7, rotation=90)
        for xi, v in zip(x, np.where(done, part.rms_pos_error_ss, np.nan)):
            if math.isfinite(v):
                a.text(xi - 0.2, v * 1.08, f"{v:.2f}", ha="center", fontsize=7)
        a.axhline(HOLDS, color="0.4", ls=":", lw=1, label=f"{HOLDS} m")
        a.set_yscale("log")
        a.set_ylim(0.1, 20)
        a.set_xticks(x, [CONTROLLERS.get(n, n).replace(" (paper)", "\n(paper)").replace(" ", "\n", 1)
                         if n != "controller" else "robust-\nadaptive" for n in part.name], fontsize=8)
        a.set_title(condition, fontsize=10)
        a.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("RMS position error after 5 s [m]")
    handles, labels = axes[0].get_legend_handles_labels()  # the same bars in every panel: one legend, below
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=8, frameon=False)
    fig.suptitle(f"Every controller on the full vehicle and on its kinematic twin, V = {SPEED:g} m/s, same wind")
    return fig


def time_figure(results_dir: Path, table: pd.DataFrame) -> Figure:
    """The tracking error over time per condition: full vehicle solid, twin dotted, one colour per controller."""
    fig = Figure(figsize=(13, 4.2), layout="constrained")
    axes = fig.subplots(1, len(CONDITIONS), squeeze=False, sharey=True)[0]
    for a, condition in zip(axes, CONDITIONS):
        for i, r in enumerate(table[table.condition == condition].itertuples()):
            path = _series_path(results_dir, CAMPAIGN, r.run_id)
            if not path.is_file():
                continue
            df = pd.read_parquet(path)
            label = CONTROLLERS.get(r.name, r.name)
            a.plot(df.time, position_error(df), color=f"C{i}", lw=1, label=label)
            a.plot(df.time, position_error(as_kinematic(df)), color=f"C{i}", lw=1, ls=":")
        a.set(xlabel="time [s]", title=condition, yscale="log", ylim=(1e-3, 20))
        a.grid(alpha=0.3)
    axes[0].set_ylabel("|position error| [m]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=8)
    fig.suptitle("Tracking error over time: full vehicle solid, kinematic twin dotted (same colour: same controller)")
    return fig


def comparison_blocks(results_dir: Path) -> list[Block]:
    """The report's section; [] when the campaign has no results."""
    if not (Path(results_dir) / CAMPAIGN / "runs.parquet").is_file():
        return []
    table = comparison_table(results_dir)
    with_12 = table.kinematic_12.notna().any()
    header = ["controller", "status", "vehicle RMS [m]", "twin RMS [m]", "vehicle max [m]", "twin max [m]",
              "RMS diff to twin [m]", "max tilt [deg]", "tilt-limited", "rotors limited", "yaw torque at limit"]
    header += ["kinematic, V = 12 m/s, RMS [m]"] if with_12 else []
    header += ["freeze input", "limits active (> 5 %) / failure"]
    numeric = [False, False] + [True] * (len(header) - 4) + [False, False]
    blocks: list[Block] = [
        Heading(3, "Every controller on the full vehicle, next to the kinematic results"),
        Para(_summary(table)),
        Image(figure_png(error_figure(table)), "vehicle_controllers.png", "controller comparison, RMS errors"),
        Image(figure_png(time_figure(results_dir, table)), "vehicle_controllers_time.png",
              "controller comparison, errors over time"),
    ]
    for condition in CONDITIONS:
        part = table[table.condition == condition]
        if len(part):
            blocks += [Heading(4, condition),
                       Table(header, _rows(part, with_12), numeric,
                             ["" if s == "completed" else "failed" for s in part.status])]
    return blocks


def _summary(table: pd.DataFrame) -> str:
    done = table[table.status == "completed"]
    best = [f"{c}: {CONTROLLERS.get(p.name, p.name)} ({p.rms_pos_error_ss:.2f} m, twin {p.twin_rms_pos_error_ss:.2f} m)"
            for c in CONDITIONS for p in [done[done.condition == c].sort_values("rms_pos_error_ss").head(1)]
            for p in p.itertuples()]
    failed = table[table.status != "completed"]
    failures = ("; did not complete: " + ", ".join(f"{CONTROLLERS.get(r.name, r.name)} on {r.condition} "
                                                   f"({r.status})" for r in failed.itertuples())) if len(failed) else \
        "; every run completed"
    return ("`experiments/vehicle_controller_comparison.toml`: the five controller FMUs of "
            "`experiments/controllers.md`, each at its own defaults with the vehicle's heading settings (I_z = "
            f"7.03e-3 kg m^2, tau_max = {TAU_MAX} N m, eps = 0.35 s), on the conditions of "
            f"`experiments/controller_comparison.toml` at V = {SPEED:g} m/s (12 m/s is beyond the {TILT_MAX:g} deg "
            "tilt limit after the wind change); the kinematic twin in the same co-simulation flies the same "
            "controller FMU in the same wind. Errors are RMS and max after 5 s. Only the paper's controller has the "
            "`saturated` input: for the others the optional connection `autopilot.saturated -> "
            "controller.saturated?` is dropped (column freeze input; each run's provenance says so). "
            f"Lowest RMS error on the vehicle per condition: {'; '.join(best)}{failures}.")
