"""The co-simulation accuracy study: every run of a campaign against the
monolithic reference (windquad_cosim.study.monolithic), and the observed order of
convergence in the communication step.

A study campaign sweeps master.step (with controller.h_c linked to it, so the
controller samples at the communication step), master.algorithm and
master.extrapolation, and records on a grid common to every step (record.interval
a multiple of each step). For each run:

    d(t)         = |zeta_cosim(t) - zeta_ref(t)|   on the recording grid
    rms_pos_diff = sqrt(mean d^2),  max_pos_diff = max d,  max_w_hat_diff likewise for W_hat

The reference is computed once per scenario (every parameter that is not the
step, the algorithm or the extrapolation) on the common grid. Per (algorithm,
extrapolation) the observed order p is the least-squares slope of log(error)
against log(step), error ~ C step^p, and the local orders between consecutive
steps are log(e_i / e_j) / log(h_i / h_j).

The theoretical order is 1 for the sample-and-hold controller
(controller.discretisation = 0: outputs held over h_c = step, W_hat by forward
Euler, psi_d held into the command filter), a first-order approximation of the
continuous law the reference integrates. The mid-step controller
(discretisation = 1, docs/model.md section 4) holds the law's value at the
middle of the hold on predicted states: the midpoint rule, second order under
Gauss-Seidel with zoh; Jacobi's one-step delay of every command and linear
extrapolation (inputs already at mid-step, plus the controller's own half-step
prediction) keep it first order. The plant's RK4 (h_int = 1 ms) is fourth order
and negligible."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import pandas as pd

from ..campaign.experiment import _apply
from ..errors import StudyError
from ..master.system import SystemSpec, parse_system
from .monolithic import IGNORED, reference_for_spec, resolve_parameters, spec_parameters
from .units import column_codes, value_name

STEP = "master.step"
ALGORITHM = "master.algorithm"
EXTRAPOLATION = "master.extrapolation"
METRICS = ("rms_pos_diff", "max_pos_diff", "max_w_hat_diff")
# the run's own estimate of its error (master/execution/richardson.py; NaN when the run had none)
ESTIMATED = ("cosim_err_pos_max", "cosim_err_pos_rms")
BAND = 2.0  # the estimate is validated when within this factor of the measured error
THEORETICAL_ORDER = 1.0  # of the sample-and-hold controller; 2 for the mid-step one under Gauss-Seidel, zoh


def _scalar(value: Any) -> Any:
    """A value read back from Parquet as the Python scalar TOML would have given."""
    if hasattr(value, "item"):
        value = value.item()
    return value


def _manifest(results_dir: Path) -> dict:
    path = Path(results_dir) / "manifest.json"
    if not path.exists():
        raise StudyError(f"{path} does not exist: is {results_dir} a campaign's results directory?")
    return json.loads(path.read_text())


def step_links(manifest: dict) -> list[str]:
    """The design keys copied from master.step (e.g. controller.h_c)."""
    links = manifest.get("experiment_data", {}).get("design", {}).get("links", {})
    return [target for target, source in links.items() if source == STEP]


def scenario_columns(manifest: dict) -> list[str]:
    """Swept keys that select a scenario: all but the step (and what links to it),
    the algorithm and the extrapolation."""
    skip = {STEP, ALGORITHM, EXTRAPOLATION, *step_links(manifest)}
    return [k for k in manifest.get("swept", []) if k not in skip]


def run_spec(manifest: dict, row: pd.Series) -> SystemSpec:
    """A run's SystemSpec rebuilt from the experiment as run (manifest.json) and
    the run's design values (runs.parquet)."""
    values = {k: _scalar(row[k]) for k in manifest.get("swept", []) if k in row.index}
    return parse_system(_apply(manifest["experiment_data"], values), f"run {row['run_id']}")


def _scenario_key(spec: SystemSpec) -> str:
    """What determines the reference: the resolved parameters (without those
    of the discrete implementation), the time span and the recording interval."""
    params = {k: v for k, v in resolve_parameters(spec_parameters(spec)).items() if k not in IGNORED}
    m = spec.master
    return json.dumps({"p": params, "t": [m.start_time, m.stop_time], "dt": spec.output_interval},
                      sort_keys=True, default=str)


def differences(run: pd.DataFrame, ref: pd.DataFrame, where: str = "the run") -> dict[str, float]:
    """RMS and max position difference (and max W_hat difference) of one run to the reference;
    `where` names the run's series in the error when the grids differ."""
    if len(run) != len(ref) or not np.allclose(run["time"].to_numpy(), ref["time"].to_numpy(), rtol=0,
                                               atol=1e-9):
        raise StudyError(f"{where}: the recording grid ({len(run)} rows, t = {run['time'].iloc[0]:g} .. "
                         f"{run['time'].iloc[-1]:g} s) is not the reference's ({len(ref)} rows)")
    d = np.hypot(run["plant.x"].to_numpy() - ref["plant.x"].to_numpy(),
                 run["plant.y"].to_numpy() - ref["plant.y"].to_numpy())
    out = {"rms_pos_diff": float(np.sqrt(np.mean(d ** 2))), "max_pos_diff": float(d.max()),
           "t_max_pos_diff": float(run["time"].iloc[int(np.argmax(d))]), "max_w_hat_diff": math.nan}
    if "controller.w_hat_x" in run.columns and "controller.w_hat_y" in run.columns:
        dw = np.hypot(run["controller.w_hat_x"].to_numpy() - ref["controller.w_hat_x"].to_numpy(),
                      run["controller.w_hat_y"].to_numpy() - ref["controller.w_hat_y"].to_numpy())
        out["max_w_hat_diff"] = float(dw.max())
    return out


def step_errors(results_dir: Path | str) -> pd.DataFrame:
    """One row per run: the design values, the status and the differences to the
    monolithic reference (NaN for runs that did not complete)."""
    results_dir = Path(results_dir)
    manifest = _manifest(results_dir)
    runs_path = results_dir / "runs.parquet"
    if not runs_path.is_file():
        raise StudyError(f"{runs_path} does not exist: is {results_dir} a campaign's results directory?")
    runs = pd.read_parquet(runs_path)
    if STEP not in runs.columns:
        raise StudyError(f"{runs_path}: no column {STEP}: the campaign does not sweep it "
                         f"(swept: {manifest.get('swept')})")
    references: dict[str, pd.DataFrame] = {}
    rows = []
    for _, row in runs.sort_values("index").iterrows():
        spec = run_spec(manifest, row)
        out = {"run_id": row["run_id"], "status": row["status"]}
        for key in scenario_columns(manifest):
            out[key] = _scalar(row[key])
        out.update({ALGORITHM: spec.master.algorithm, EXTRAPOLATION: spec.master.extrapolation,
                    STEP: float(spec.master.step)})
        for key in step_links(manifest):
            out[key] = _scalar(row[key])
        out.update({m: math.nan for m in METRICS}, t_max_pos_diff=math.nan)
        for name in ESTIMATED:
            out[name] = float(row[name]) if name in row.index and row[name] is not None else math.nan
        if row["status"] == "completed":
            key = _scenario_key(spec)
            if key not in references:
                references[key] = reference_for_spec(spec)
            path = results_dir / "timeseries" / f"{row['run_id']}.parquet"
            out.update(differences(pd.read_parquet(path), references[key], str(path)))
        rows.append(out)
    table = pd.DataFrame(rows)
    table["max_pos_diff_per_step"] = table["max_pos_diff"] / table[STEP]
    table["ratio_max"] = table["cosim_err_pos_max"] / table["max_pos_diff"]
    table["ratio_rms"] = table["cosim_err_pos_rms"] / table["rms_pos_diff"]
    group = scenario_columns(manifest) + [ALGORITHM, EXTRAPOLATION]
    table = table.sort_values(group + [STEP], ascending=[True] * len(group) + [False]).reset_index(drop=True)
    table.attrs["group"] = group
    table.attrs["links"] = step_links(manifest)
    return table


def estimate_check(results_dir: Path | str) -> pd.DataFrame:
    """Every run of a campaign with an error estimate (master.error_estimate): its
    estimated position error (cosim_err_pos_max, _rms) against the difference to the
    monolithic reference, and their ratios; `note` says why a run has no reference
    (sign(), turbulence, a swapped FMU: what the reference does not model)."""
    from ..errors import MonolithicError

    results_dir = Path(results_dir)
    manifest = _manifest(results_dir)
    runs = pd.read_parquet(results_dir / "runs.parquet")
    references: dict[str, pd.DataFrame] = {}
    rows = []
    for _, row in runs.sort_values("index").iterrows():
        out = {"run_id": row["run_id"], "status": row["status"]}
        for key in manifest.get("swept", []):
            out[key] = _scalar(row[key]) if key in row.index else None
        out.update({name: float(row[name]) if name in row.index else math.nan for name in ESTIMATED})
        out.update(rms_pos_diff=math.nan, max_pos_diff=math.nan, note="")
        if row["status"] != "completed":
            out["note"] = f"run {row['status']}"
        elif math.isnan(out["cosim_err_pos_max"]):
            out["note"] = "no error estimate (master.error_estimate = \"none\")"
        else:
            spec = run_spec(manifest, row)
            try:
                key = _scenario_key(spec)
                if key not in references:
                    references[key] = reference_for_spec(spec)
            except MonolithicError as exc:
                out["note"] = f"no reference: {str(exc).split(':')[0]}"
            else:
                path = results_dir / "timeseries" / f"{row['run_id']}.parquet"
                d = differences(pd.read_parquet(path), references[key], str(path))
                out.update(rms_pos_diff=d["rms_pos_diff"], max_pos_diff=d["max_pos_diff"])
        rows.append(out)
    table = pd.DataFrame(rows)
    table["ratio_max"] = table["cosim_err_pos_max"] / table["max_pos_diff"]
    table["ratio_rms"] = table["cosim_err_pos_rms"] / table["rms_pos_diff"]
    return table


def in_band(table: pd.DataFrame, band: float = BAND) -> pd.Series:
    """Whether each run's estimate is within a factor `band` of its measured error (max and RMS);
    NaN where there is no estimate or no measurement."""
    ok = table[["ratio_max", "ratio_rms"]].apply(lambda r: (r >= 1 / band) & (r <= band))
    measured = table[["ratio_max", "ratio_rms"]].notna().all(axis=1)
    return ok.all(axis=1).where(measured)


def plot_estimates(tables: dict[str, pd.DataFrame], path: Path | str, band: float = BAND) -> Path:
    """Estimated against measured position error (max and RMS), one marker per run,
    a series per label of `tables`, with the line of equality and the factor-`band` band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    markers = "osD^vP*X"
    for ax, what in zip(axes, ("max", "rms")):
        lo, hi = math.inf, 0.0
        for i, (label, t) in enumerate(tables.items()):
            ok = t[f"ratio_{what}"].notna()
            x, y = t.loc[ok, f"{what}_pos_diff"], t.loc[ok, f"cosim_err_pos_{what}"]
            if len(x):
                ax.loglog(x, y, markers[i % len(markers)], label=label, alpha=0.8, linestyle="none")
                lo, hi = min(lo, x.min(), y.min()), max(hi, x.max(), y.max())
        if hi > 0:
            line = np.array([lo / 2, hi * 2])
            ax.loglog(line, line, color="k", linewidth=1, label="estimate = measured")
            ax.fill_between(line, line / band, line * band, color="grey", alpha=0.2, label=f"factor {band:g}")
        ax.set_xlabel(f"{'max' if what == 'max' else 'RMS'} position difference to the monolithic reference [m]")
        ax.set_ylabel("estimated (Richardson, h and h/2) [m]")
        ax.set_title(f"{'max' if what == 'max' else 'RMS'} position error: estimate against truth")
        ax.grid(True, which="both", alpha=0.3)
    # one legend for both panels (the same series), below them, outside the data
    handles, labels = max((a.get_legend_handles_labels() for a in axes), key=lambda hl: len(hl[1]))
    fig.tight_layout(rect=(0, 0.04 + 0.035 * math.ceil(len(labels) / 2), 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def _group_of(errors: pd.DataFrame) -> list[str]:
    """The columns that tell one convergence curve from another."""
    if "group" in errors.attrs:
        return list(errors.attrs["group"])
    fixed = {"run_id", "status", STEP, "max_pos_diff_per_step", "t_max_pos_diff", *METRICS, *ESTIMATED,
             "ratio_max", "ratio_rms", *errors.attrs.get("links", [])}
    return [c for c in errors.columns if c not in fixed]


def fit_order(steps: Iterable[float], errors: Iterable[float]) -> tuple[float, float, list[float]]:
    """(p, C, local orders) of error ~ C step^p: the least-squares slope of
    log(error) on log(step) and the slopes between consecutive steps."""
    h = np.asarray(list(steps), dtype=float)
    e = np.asarray(list(errors), dtype=float)
    ok = np.isfinite(h) & np.isfinite(e) & (h > 0) & (e > 0)
    h, e = h[ok], e[ok]
    order = np.argsort(h)[::-1]
    h, e = h[order], e[order]
    if h.size < 2:
        return math.nan, math.nan, []
    p, logc = np.polyfit(np.log(h), np.log(e), 1)
    local = [float(np.log(e[i] / e[i + 1]) / np.log(h[i] / h[i + 1])) for i in range(h.size - 1)]
    return float(p), float(np.exp(logc)), local


def observed_orders(errors: pd.DataFrame, group: list[str] | None = None) -> pd.DataFrame:
    """Per group (default: scenario columns, algorithm, extrapolation): the
    observed orders of the RMS and max position differences and of the max W_hat
    difference, the constants C and the local orders (of the max difference)."""
    if group is None:
        group = _group_of(errors)
    rows = []
    for keys, part in errors.groupby(group, sort=True, dropna=False):
        keys = keys if isinstance(keys, tuple) else (keys,)
        row = dict(zip(group, keys))
        done = part[part["status"] == "completed"]
        row["steps"] = int(done[STEP].nunique())
        for metric in METRICS:
            p, c, local = fit_order(done[STEP], done[metric])
            name = metric.removesuffix("_diff")
            row[f"order_{name}"] = p
            row[f"C_{name}"] = c
            if metric == "max_pos_diff":
                row["local_orders_max_pos"] = local
        rows.append(row)
    return pd.DataFrame(rows)


def plot_errors(errors: pd.DataFrame, orders: pd.DataFrame, path: Path | str,
                codes: dict[str, dict[int, str]] | None = None) -> Path:
    """Log-log figure of the RMS and max position differences against the step
    (one line per group of `orders`), with a slope-1 guide; saved as PNG. `codes`: the
    names of integer-coded columns (study/units.py column_codes), shown instead of the codes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    group = _group_of(errors)
    fig, axes = plt.subplots(1, 2, figsize=(11, 7), sharex=True, layout="constrained")
    markers = "osD^vP*X"
    done = errors[errors["status"] == "completed"]
    for ax, metric, title in zip(axes, ("rms_pos_diff", "max_pos_diff"),
                                 ("RMS position difference", "max position difference")):
        for i, (keys, part) in enumerate(done.groupby(group, sort=True, dropna=False)):
            keys = keys if isinstance(keys, tuple) else (keys,)
            part = part.sort_values(STEP)
            match = orders
            for k, v in zip(group, keys):
                match = match[match[k] == v]
            p = match[f"order_{metric.removesuffix('_diff')}"].iloc[0] if len(match) else math.nan
            label = ", ".join(value_name(c, k, codes or {}) for c, k in zip(group, keys)) + f"  (p = {p:.3f})"
            ax.loglog(part[STEP], part[metric], marker=markers[i % len(markers)], label=label,
                      linestyle="-" if "zoh" in keys else "--", alpha=0.85)
        if len(done):
            h = np.array(sorted(done[STEP].unique()))
            anchor = done[metric].median() / np.median(h)
            ax.loglog(h, 0.5 * anchor * h, color="grey", linestyle=":", label="slope 1")
        ax.set_xlabel("communication step = controller step h [s]")
        ax.set_ylabel("difference to the monolithic reference [m]")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        # below the panel, outside the curves: its own, as each curve's fitted order p is the panel's;
        # none without a completed run (matplotlib would warn on the console that it has no entry)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1, frameon=False)
    fig.suptitle("Co-simulation against the monolithic reference: convergence in the step")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    if isinstance(value, list):
        return ", ".join(f"{v:.3f}" for v in value)
    return str(value)


def markdown_table(frame: pd.DataFrame, columns: list[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "| " + " | ".join("---" for _ in columns) + " |"]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(_fmt(row[c]) for c in columns) + " |")
    return "\n".join(lines)


def error_columns(errors: pd.DataFrame) -> list[str]:
    est = [c for c in (*ESTIMATED, "ratio_max", "ratio_rms") if errors[c].notna().any()]
    return [*_group_of(errors), STEP, "rms_pos_diff", "max_pos_diff", "t_max_pos_diff", "max_pos_diff_per_step",
            "max_w_hat_diff", *est, "status"]


def order_columns(orders: pd.DataFrame) -> list[str]:
    return [c for c in orders.columns if not c.startswith("C_")] + ["C_max_pos"]


# The paper's two scenarios at the default 10 ms step and master (Gauss-Seidel, zoh), each with
# both discretisations of the controller and both Gauss-Seidel orders: the standard wiring's
# (the plant before the wind) and the topological one (the wind first; what the standard wiring
# had before), so that the "before" is reproduced exactly and each change is seen alone.
SCENARIOS = (("straight line (adaptive + sliding, 40 s)", "straight_line.toml", None),
             ("sinusoid (adaptive + sliding, varying wind, 60 s)", "paper_sinusoid.toml", 2))
VARIANTS = (("sample and hold, wind before plant (before)", 0, []),
            ("sample and hold, plant before wind", 0, None),
            ("mid-step, wind before plant", 1, []),
            ("mid-step, plant before wind (the default)", 1, None))


def scenario_comparison(experiments_dir: Path | str | None = None) -> pd.DataFrame:
    """The rows of SCENARIOS x VARIANTS at 10 ms: RMS and max position difference to the
    monolithic reference, when the max occurs, and each run's own error estimate."""
    from ..campaign.experiment import load_experiment
    from ..campaign.metrics import estimate_metrics
    from ..master import RunSettings, run
    from ..paths import project_root

    folder = Path(experiments_dir) if experiments_dir else project_root() / "experiments"
    rows = []
    for label, file, point in SCENARIOS:
        ref = None
        for variant, disc, order in VARIANTS:
            sets = {"controller.discretisation": disc, "master.error_estimate": "richardson", "master.step": 0.01,
                    "controller.h_c": 0.01}
            if order is not None:
                sets["master.order"] = order
            exp = load_experiment(folder / file, sets)
            spec = exp.runs[point or 0].spec
            outcome = run(spec, RunSettings(error_estimate="richardson"))
            if outcome.status.value != "completed" or outcome.estimate is None:
                raise StudyError(f"{file} ({variant}): the run ended {outcome.status.value}: {outcome.message}"
                                 + (f" ({outcome.estimate_note})" if outcome.estimate_note else ""))
            table, est = outcome.table, outcome.estimate
            if ref is None:
                ref = reference_for_spec(spec)
            d = differences(table.to_pandas(), ref, f"{file} ({variant})")
            m = estimate_metrics(est.errors)
            rows.append({"scenario": label, "controller and order": variant, "rms_pos_diff": d["rms_pos_diff"],
                         "max_pos_diff": d["max_pos_diff"], "t_max_pos_diff": d["t_max_pos_diff"],
                         "cosim_err_pos_rms": m["cosim_err_pos_rms"], "cosim_err_pos_max": m["cosim_err_pos_max"]})
    return pd.DataFrame(rows)


def _scenario_section(results_dir: Path) -> list[str]:
    table = scenario_comparison()
    table.to_json(results_dir / "scenarios.json", orient="records", indent=1)
    shown = table.copy()
    for c in ("rms_pos_diff", "max_pos_diff", "cosim_err_pos_rms", "cosim_err_pos_max"):
        shown[c] = 100 * shown[c]
    shown.columns = ["scenario", "controller and order", "RMS [cm]", "max [cm]", "t of max [s]",
                     "estimated RMS [cm]", "estimated max [cm]"]
    return [
        "## The paper's two scenarios at 10 ms: before and after",
        "",
        "Default master (Gauss-Seidel, zoh, 10 ms, h_c = 10 ms), against the monolithic reference. "
        "`controller.discretisation` 0 is the sample-and-hold law (kept as an option), 1 the mid-step law "
        "(docs/model.md section 4). With the wind stepped before the plant, Gauss-Seidel hands the plant the "
        "wind of t + h for the step [t, t + h): the static wind's change at 20 s arrives one step early, "
        "|dW| h = 6.8 cm at t = 20.0 s, whatever the controller; the standard wiring therefore steps the "
        "plant before the wind (`master.order`).",
        "",
        markdown_table(shown, list(shown.columns)),
        "",
    ]


TOLERANCES = (1e-2, 1e-3, 1e-4)  # m: the adaptive step's tolerances the accuracy report measures


def mid_step(spec: SystemSpec) -> bool:
    """Whether the study flies the mid-step controller (controller.discretisation = 1, set or by
    default): the adaptive comparison's premise. A sample-and-hold controller's error is first order
    in the step, so tolerances of 1e-4 m would take the adaptive step down to microseconds (a million
    steps for a 12 s run)."""
    return int(resolve_parameters(spec_parameters(spec)).get("controller.discretisation", 1)) == 1


def adaptive_comparison(results_dir: Path | str, errors: pd.DataFrame) -> pd.DataFrame:
    """The adaptive step (master/execution/adaptive.py) on the study's scenario with the default master and
    controller, at each of TOLERANCES, next to the study's fixed steps: the error reached (against the
    monolithic reference) and its cost (doStep calls per component, wall seconds)."""
    import copy

    from ..master import run

    results_dir = Path(results_dir)
    manifest = _manifest(results_dir)
    runs = pd.read_parquet(results_dir / "runs.parquet")
    disc = "controller.discretisation"
    fixed = errors[(errors[ALGORITHM] == "gauss-seidel") & (errors[EXTRAPOLATION] == "zoh")
                   & (errors["status"] == "completed")]
    if disc in fixed.columns:
        fixed = fixed[fixed[disc] == 1]
    if fixed.empty:
        return pd.DataFrame()
    by_id = runs.set_index("run_id")
    rows = []
    for _, r in fixed.sort_values(STEP, ascending=False).iterrows():
        span = by_id.loc[r["run_id"], "master.stop_time"] - by_id.loc[r["run_id"], "master.start_time"]
        rows.append({"step control": "fixed", "step or tolerance": f"{r[STEP]:g} s",
                     "steps per component": int(round(span / r[STEP])), "rejected": 0,
                     "wall_s": float(by_id.loc[r["run_id"], "step_s"]), "max_pos_diff": r["max_pos_diff"],
                     "rms_pos_diff": r["rms_pos_diff"]})
    spec = run_spec(manifest, runs[runs["run_id"] == fixed["run_id"].iloc[0]].iloc[0])
    if not mid_step(spec):
        return pd.DataFrame()
    ref = reference_for_spec(spec)
    for tol in TOLERANCES:
        s = copy.deepcopy(spec)
        s.master.step_control, s.master.tolerance = "adaptive", tol
        s.master.error_variables = s.master.error_variables or ["plant.x", "plant.y"]  # what the study measures
        outcome = run(s)
        if outcome.status.value != "completed":
            raise StudyError(f"adaptive step, tolerance {tol:g}: the run ended {outcome.status.value}: "
                             f"{outcome.message}")
        steps = outcome.adaptive
        d = differences(steps.table.to_pandas(), ref, f"adaptive step, tolerance {tol:g}")
        hs = [h for _, h in steps.steps]
        rows.append({"step control": "adaptive",
                     "step or tolerance": f"{tol:g} m ({min(hs):.2g} to {max(hs):.2g} s)",
                     "steps per component": steps.calls, "rejected": steps.rejected, "wall_s": steps.seconds,
                     "max_pos_diff": d["max_pos_diff"], "rms_pos_diff": d["rms_pos_diff"]})
    return pd.DataFrame(rows)


def plot_adaptive(table: pd.DataFrame, path: Path | str) -> Path:
    """Error reached against cost, fixed and adaptive step, log-log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for kind, marker in (("fixed", "o-"), ("adaptive", "s--")):
        part = table[table["step control"] == kind]
        ax.loglog(part["steps per component"], part["max_pos_diff"], marker, label=f"{kind} step: max")
        ax.loglog(part["steps per component"], part["rms_pos_diff"], marker, alpha=0.5, label=f"{kind} step: RMS")
    ax.set_xlabel("doStep calls per component")
    ax.set_ylabel("position difference to the monolithic reference [m]")
    ax.set_title("Error reached against cost (Gauss-Seidel, zoh, mid-step controller)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _adaptive_section(results_dir: Path, errors: pd.DataFrame) -> list[str]:
    table = adaptive_comparison(results_dir, errors)
    if table.empty:
        return ["## Adaptive step against fixed step", "",
                "Not measured: the comparison is made against the study's Gauss-Seidel, zoh runs of the "
                "mid-step controller (`controller.discretisation = 1`), and this study has none.", ""]
    png = plot_adaptive(table, results_dir / "accuracy_adaptive.png")
    table.to_json(results_dir / "adaptive.json", orient="records", indent=1)
    return [
        "## Adaptive step against fixed step",
        "",
        "`master.step_control = \"adaptive\"` (master/execution/adaptive.py): from each communication point "
        "one step of H "
        "and, from the saved FMU state, two of H/2; their difference on plant.x, plant.y is the local error, "
        "kept within tolerance x H / (run time), else the step is rolled back and halved; the controller's h_c "
        "follows the step (a tunable parameter). Each accepted step costs three component steps. Against the "
        "study's fixed steps (Gauss-Seidel, zoh, mid-step controller), same scenario and reference:",
        "",
        markdown_table(table, list(table.columns)),
        "",
        f"![error against cost]({png.name})",
        "",
    ]


def _estimate_section(errors: pd.DataFrame, results_dir: Path) -> list[str]:
    """The runs' own error estimates against the measured error, when the study has them."""
    done = errors[errors["ratio_max"].notna()]
    if done.empty:
        return ["The study's runs have no error estimate (`master.error_estimate = \"richardson\"` gives one)."]
    ok = in_band(done)
    worst = max(float(np.max(np.abs(np.log(done[c])))) for c in ("ratio_max", "ratio_rms"))
    group, codes = _group_of(errors), column_codes(results_dir)
    png = plot_estimates({", ".join(value_name(c, k, codes) for c, k in
                                    zip(group, keys if isinstance(keys, tuple) else (keys,))): part
                          for keys, part in done.groupby(group, sort=True, dropna=False)},
                         results_dir / "accuracy_estimate.png")
    return [
        "## The error estimate against the measured error",
        "",
        "Each run's own estimate (`cosim_err_pos_max`, `cosim_err_pos_rms` in runs.parquet: Richardson "
        "extrapolation from a second pass at half the step, master/execution/richardson.py) divided by the difference "
        f"to the monolithic reference (ratio_max, ratio_rms above). {int(ok.sum())} of {len(done)} runs are "
        f"within a factor of {BAND:g} in both; the worst ratio is a factor {math.exp(worst):.3g} from 1.",
        "",
        f"![estimate against truth]({png.name})",
        "",
    ]


def write_accuracy(results_dir: Path | str, scenarios: bool = True) -> tuple[Path, Path, pd.DataFrame, pd.DataFrame]:
    """accuracy.md and accuracy.png in results_dir (and with `scenarios` the paper's two scenarios
    at 10 ms, scenarios.json); returns their paths, the per-run errors and the orders."""
    results_dir = Path(results_dir)
    manifest = _manifest(results_dir)
    errors = step_errors(results_dir)
    orders = observed_orders(errors)
    png = plot_errors(errors, orders, results_dir / "accuracy.png", column_codes(results_dir))
    data = manifest.get("experiment_data", {})
    master, record = data.get("master", {}), data.get("record", {})
    failed = errors[errors["status"] != "completed"]
    text = [
        f"# Accuracy: {manifest.get('campaign', results_dir.name)}",
        "",
        f"Experiment `{manifest.get('experiment')}`; stop time {master.get('stop_time')} s, "
        f"recording interval {record.get('interval')} s (common to every step); "
        f"{len(errors)} runs, {len(failed)} not completed. Design links to the step: "
        f"{', '.join(step_links(manifest)) or 'none'}.",
        "",
        "Reference: `windquad_cosim.study.monolithic` (the continuous closed loop, Dormand-Prince 5(4), "
        "rtol = atol = 1e-10, restarted at the wind's discontinuities; no FMU). "
        "d(t) = |zeta_cosim - zeta_ref| on the recording grid.",
        "",
        "## Differences to the reference",
        "",
        markdown_table(errors, error_columns(errors)),
        "",
        "## Observed order of convergence",
        "",
        "Least-squares slope of log(error) against log(step), error ~ C step^p; local orders of the "
        "max position difference between consecutive steps (largest step first). "
        "Theoretical orders: 1 for the sample-and-hold controller (discretisation 0: its held outputs are "
        "the law at the start of each hold, a first-order approximation of the continuous law); 2 for the "
        "mid-step controller (discretisation 1: the law at the middle of the hold, the midpoint rule) "
        "under Gauss-Seidel with zoh, where it reads its inputs at the sample instant and the plant gets its "
        "commands in the same step; 1 for it under Jacobi (every command reaches the plant one step late) and "
        "under linear extrapolation (its inputs are already extrapolated to mid-step, and its own "
        "prediction adds another half step; the held wind is extrapolated across the change at 20 s).",
        "",
        markdown_table(orders, order_columns(orders)),
        "",
        f"![convergence]({png.name})",
        "",
        *_estimate_section(errors, results_dir),
        *(_scenario_section(results_dir) if scenarios else []),
        *(_adaptive_section(results_dir, errors) if scenarios else []),
    ]
    md = results_dir / "accuracy.md"
    md.write_text("\n".join(text))
    return md, png, errors, orders
