"""The report section of `windquad tune` (campaign/tune.py): the study, the best
against the defaults (on the tuned conditions and on held-out seeds), the
optimisation history, Optuna's parameter importances and, for several objectives,
the Pareto front. study/report.py adds it when the folder holds tune.json."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

from matplotlib.figure import Figure

from ..errors import ResultsError
from .document import DPI, Block, Bullets, Heading, Image, Para, Table, figure_png, fmt

SUMMARY_FILE = "tune.json"  # campaign/tune.py SUMMARY_FILE


def _study(results_dir: Path, name: str):
    from ..campaign.tune import open_study

    return open_study(results_dir, name)


def _history(trials: list, summary: dict) -> Figure:
    objectives, directions = summary["objectives"], summary["directions"]
    fig = Figure(figsize=(6.4, 2.6 * len(objectives) + 0.4), dpi=DPI, layout="constrained")
    axes = fig.subplots(len(objectives), 1, squeeze=False)[:, 0]
    for i, (ax, metric) in enumerate(zip(axes, objectives)):
        done = [t for t in trials if t.state.name == "COMPLETE"]
        feasible = [t for t in done if all(v <= 0 for k, v in t.system_attrs.items() if k.startswith("constraints"))]
        infeasible = [t for t in done if t not in feasible]
        ax.scatter([t.number for t in feasible], [t.values[i] for t in feasible], s=14, color="tab:blue",
                   label="trial (constraints met)")
        if infeasible:
            ax.scatter([t.number for t in infeasible], [t.values[i] for t in infeasible], s=14, marker="x",
                       color="tab:red", label="trial (a constraint not met)")
        if len(objectives) == 1 and feasible:
            better = min if directions[i] == "minimize" else max
            xs, ys, cur = [], [], None
            for t in sorted(feasible, key=lambda t: t.number):
                cur = t.values[i] if cur is None else better(cur, t.values[i])
                xs.append(t.number)
                ys.append(cur)
            ax.step(xs, ys, where="post", color="black", lw=1.2, label="best so far")
        start = next((t for t in done if t.user_attrs.get("defaults")), None)
        if start is not None:
            ax.axhline(start.values[i], color="tab:green", ls="--", lw=1, label="defaults (trial 0)")
        ax.set_xlabel("trial")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    handles, labels = max((a.get_legend_handles_labels() for a in axes), key=lambda hl: len(hl[1]))
    fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=8, frameon=False)  # one, below
    return fig


def importances(study, objectives: list[str]) -> tuple[dict[str, dict[str, float]], list[str]]:
    """Optuna's PED-ANOVA importances of the parameters, per objective, and notes on the objectives
    they could not be computed for. Named, not Optuna's default: that was fANOVA before Optuna 5,
    which needs scikit-learn (not installed) and fits an unseeded random forest; PED-ANOVA needs
    nothing more and gives the same numbers for the same study."""
    import optuna

    found: dict[str, dict[str, float]] = {}
    notes = []
    for i, metric in enumerate(objectives):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                imp = optuna.importance.get_param_importances(
                    study, evaluator=optuna.importance.PedAnovaImportanceEvaluator(),
                    target=(lambda t, i=i: t.values[i]) if len(objectives) > 1 else None)
        except (RuntimeError, ValueError, ImportError) as exc:
            notes.append(f"importances of {metric}: not computed ({exc})")
            continue
        if imp:
            found[metric] = imp
        else:  # no completed trial, or no parameter varied: an empty panel would say nothing
            notes.append(f"importances of {metric}: not computed (no completed trial varies a parameter)")
    return found, notes


def _importances(study, summary: dict) -> tuple[Figure | None, list[str]]:
    """The importances as bars, one panel per objective."""
    found, notes = importances(study, summary["objectives"])
    if not found:
        return None, notes
    fig = Figure(figsize=(6.4, 1.0 + 0.45 * len(summary["parameters"]) * len(found)), dpi=DPI, layout="constrained")
    axes = fig.subplots(len(found), 1, squeeze=False)[:, 0]
    for ax, (metric, imp) in zip(axes, found.items()):
        names = list(imp)[::-1]
        ax.barh(names, [imp[n] for n in names], color="tab:purple")
        ax.set_xlabel(f"importance for {metric} (Optuna, PED-ANOVA; sums to 1)")
        ax.grid(axis="x", alpha=0.3)
    return fig, notes


def _pareto(trials: list, best: list[dict], summary: dict) -> Figure:
    a, b = summary["objectives"][:2]
    fig = Figure(figsize=(5.2, 4.2), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    done = [t for t in trials if t.state.name == "COMPLETE"]
    ax.scatter([t.values[0] for t in done], [t.values[1] for t in done], s=14, color="0.6", label="trial")
    front = sorted(best, key=lambda t: t["values"][0])
    ax.plot([t["values"][0] for t in front], [t["values"][1] for t in front], "o-", color="tab:red",
            label="Pareto front (feasible)")
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.grid(alpha=0.3)
    fig.legend(loc="outside lower center", ncols=2, fontsize=8, frameon=False)  # below, outside the points
    return fig


def _value(v) -> str:
    return fmt(v) if isinstance(v, float) and math.isfinite(v) else ("-" if v is None else str(v))


_SUMMARY_KEYS = ("campaign", "objectives", "directions", "sampler", "finished", "completed", "failed",
                 "conditions", "aggregate", "constraints", "parameters")


def _summary(path: Path) -> dict:
    """tune.json, refused naming it when damaged or not `windquad tune`'s (the same tune command writes it anew)."""
    again = "run the same `windquad tune` command again to write it anew"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ResultsError(f"{path}: not readable JSON ({exc}); {again}") from None
    missing = [k for k in _SUMMARY_KEYS if k not in summary] if isinstance(summary, dict) else list(_SUMMARY_KEYS)
    if missing:
        raise ResultsError(f"{path}: not a summary of `windquad tune` (no {', '.join(missing[:4])}); {again}")
    return summary


def tune_section(results_dir: Path) -> list[Block]:
    path = Path(results_dir) / SUMMARY_FILE
    if not path.is_file():
        return []
    summary = _summary(path)
    study = _study(Path(results_dir), summary["campaign"])
    trials = study.trials
    objectives = summary["objectives"]
    blocks: list[Block] = [Heading(2, "Tuning"), Para(
        f"`windquad tune` (docs/tune.md): Optuna's {summary['sampler']} sampler, "
        f"{summary['finished']} trials ({summary['completed']} complete, {summary['failed']} failed), each over the "
        f"{summary['conditions']} conditions of the design; objective {', '.join(f'`{m}`' for m in objectives)} "
        f"({', '.join(summary['directions'])}), the {summary['aggregate']} over the conditions"
        + (f"; constraints {', '.join(f'`{c}`' for c in summary['constraints'])} (worst run)"
           if summary["constraints"] else "") + ". The study is in `tune.db`, the best values in `best.toml`.")]
    params = list(summary["parameters"])
    start, best = summary.get("defaults"), summary.get("best") or []
    if best:
        rows = []
        for label, t in ((f"best (trial {best[0]['number']})", best[0]), ("defaults (trial 0)", start)):
            if t is not None:
                rows.append([label, *(_value(t["params"].get(p)) for p in params),
                             *(_value(v) for v in t["values"])])
        blocks.append(Table(["", *params, *objectives], rows,
                            [False, *[True] * (len(params) + len(objectives))]))
    else:
        blocks.append(Para("No trial completed with every constraint met: there is no best yet."))
    held = summary.get("heldout")
    if held:
        blocks.append(Heading(3, "Held-out conditions"))
        blocks.append(Para(f"The best and the defaults over the design again on `{held['seed_parameter']}` = "
                           f"{', '.join(str(s) for s in held['seeds'])}, seeds not tuned on (campaign `heldout/`); "
                           f"each value the {summary['aggregate']} over those runs."))
        metrics = [m for m in next(iter(held["settings"].values())) if m not in ("runs", "completed")]
        rows = [[label, f"{e['completed']} of {e['runs']}", *(_value(e.get(m)) for m in metrics)]
                for label, e in held["settings"].items()]
        blocks.append(Table(["setting", "runs completed", *metrics], rows, [False, True, *[True] * len(metrics)]))
    blocks.append(Heading(3, "Optimisation history"))
    blocks.append(Image(figure_png(_history(trials, summary)), "tune_history.png", "objective against trial"))
    fig, notes = _importances(study, summary)
    if fig is not None:
        blocks.append(Heading(3, "Parameter importances"))
        blocks.append(Image(figure_png(fig), "tune_importances.png", "parameter importances"))
    if len(objectives) > 1 and best:
        blocks.append(Heading(3, "Pareto front"))
        blocks.append(Para(f"{len(best)} trials on the feasible Pareto front (Optuna's best_trials); each is a "
                           "settings file in `pareto/`."))
        blocks.append(Image(figure_png(_pareto(trials, best, summary)), "tune_pareto.png", "Pareto front"))
    if notes:
        blocks.append(Bullets(notes))
    return blocks
