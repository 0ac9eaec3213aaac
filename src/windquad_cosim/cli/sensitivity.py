"""`windquad sensitivity RESULTS_DIR`: Sobol' indices or Morris effects of a saltelli or morris campaign."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .format import number, table
from .options import ResultsDir
from .verbosity import NORMAL, QUIET, VERBOSE, level, say

TOP = 3  # parameters per metric in the summary: a screening reads the few that matter


def _ranked(rows: list[dict], key: str) -> dict[str, list[dict]]:
    """Each metric's single-parameter rows, the largest `key` first (NaN last)."""
    out: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("parameter_2") is None:
            out.setdefault(r["metric"], []).append(r)
    for group in out.values():
        group.sort(key=lambda r: (math.isnan(r[key]), -r[key] if not math.isnan(r[key]) else 0.0))
    return out


def _with_conf(row: dict, name: str) -> str:
    conf = row.get(f"{name}_conf")
    text = number(row[name])
    return text if conf is None or math.isnan(conf) else f"{text} +- {number(conf)}"


def summary(rows: list[dict]) -> str:
    """Per metric the TOP parameters by total index ST (saltelli) or mu* (morris), with their
    95 % half-widths: what the console shows; sensitivity.parquet and -v have every index."""
    saltelli = any("ST" in r for r in rows)
    key = "ST" if saltelli else "mu_star"
    ranked = _ranked(rows, key)
    shown = [{"metric": metric if i == 0 else "", "parameter": r["parameter"],
              **({"S1": _with_conf(r, "S1"), "ST": _with_conf(r, "ST")} if saltelli else
                 {"mu_star": _with_conf(r, "mu_star"), "sigma": number(r["sigma"])})}
             for metric, group in ranked.items() for i, r in enumerate(group[:TOP])]
    out = table(shown, ["metric", "parameter", *(("S1", "ST") if saltelli else ("mu_star", "sigma"))])
    hidden = sum(max(0, len(g) - TOP) for g in ranked.values())
    pairs = sum(r.get("parameter_2") is not None for r in rows)
    rest = [f"{hidden} less influential parameter rows"] if hidden else []
    rest += [f"{pairs} pair (S2) rows"] if pairs else []
    if rest:
        out += f"\n({' and '.join(rest)} not shown: -v prints every index)"
    return out


@click.command()
@click.argument("results_dir", type=ResultsDir("manifest.json", "runs.parquet"))
@click.option("--metric", "metrics", multiple=True, metavar="M",
              help="A metric column of runs.parquet (repeatable; default: every metric finite in every run).")
@click.option("--seed", type=click.IntRange(min=0), default=0,
              help="Seed of SALib's bootstrap of the confidence intervals.")
@click.option("--no-report", is_flag=True, help="Do not write the report again with the sensitivity section.")
def sensitivity(results_dir: Path, metrics: tuple[str, ...], seed: int, no_report: bool) -> None:
    """Sensitivity indices of every metric of a finished saltelli or morris campaign.

    RESULTS_DIR is the results folder of a campaign whose [design] method is
    "saltelli" (first-order S1 and total ST Sobol' indices, and S2 with
    second_order) or "morris" (mu, mu_star, sigma), estimated by SALib with 95 %
    confidence intervals. Writes RESULTS_DIR/sensitivity.parquet and the report's
    Sensitivity section (docs/sensitivity.md). Prints, per metric, the three
    most influential parameters (by ST, or mu_star); -v prints every index.

    \b
    Example:
      windquad run-campaign experiments/sensitivity_robustness.toml
      windquad sensitivity results/sensitivity_robustness --metric rms_pos_error_ss"""
    from ..campaign.sensitivity import SENSITIVITY_FILE, analyse

    result, notes = analyse(results_dir, list(metrics) or None, seed)
    rows = [{k: v for k, v in r.items() if v is not None} for r in result.to_pylist()]
    if level() >= VERBOSE:
        say(table(rows, [c for c in result.column_names if c not in ("method",)]))
    elif rows:
        say(summary(rows))
    for note in notes:
        say(f"note: {note}", at=NORMAL)
    say(f"wrote {results_dir / SENSITIVITY_FILE}", at=QUIET)
    if not no_report:
        from ..study.updates import update_report

        md, html, _ = update_report(results_dir, force=True)
        say(f"report: {md} and {html}", at=QUIET)
