"""`windquad compare A B`: two campaigns, or two runs, side by side."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .format import cell, table
from .plot import figure_output

MAX_POINTS_LISTED = 5  # of the design points left unpaired, the ones printed


@click.command()
@click.argument("a", metavar="A")
@click.argument("b", metavar="B")
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path), callback=figure_output,
              help="Also draw the series of A and B overlaid to this .png, .pdf or .svg: the shared design "
                   "point where rms_pos_error_ss differs most (default: no figure).")
@click.option("--on", "on", multiple=True, metavar="COLUMN",
              help="Join two campaigns on this column of runs.parquet; repeatable (default: the swept "
                   "parameter columns both have).")
@click.option("--metric", "metrics", multiple=True, metavar="NAME",
              help="Print only this metric; repeatable (default: the main metrics both have).")
@click.option("--limit", type=click.IntRange(min=1), default=25, help="Print at most this many shared points.")
def compare(a: str, b: str, out: Path | None, on: tuple[str, ...], metrics: tuple[str, ...], limit: int) -> None:
    """Compare two campaigns, or two runs, metric by metric and in provenance.

    \b
    A and B are each a campaign's results folder (DIR) or one run of one (DIR:RUN_ID,
    a unique prefix of the id will do):
      windquad compare results/flight_conditions results/pid/flight_conditions
          two campaigns: joined on the swept parameter columns (the design points both have)
      windquad compare results/controller_comparison:<RUN_A> results/controller_comparison:<RUN_B>
          two runs of one campaign (or of two); <RUN_A>, <RUN_B>: run ids
    Prints A, B and B - A of every metric, with its unit, on the shared points;
    how many points only one side has; the points a side holds several runs of
    (not paired: it names the columns that tell those runs apart; --on joins on
    them); and, once each, what differs in their provenance: the FMUs' sha256,
    the master settings, the package versions, the --set overrides and the
    parameters constant on each side."""
    from ..errors import StudyError
    from ..study.comparison import compare as compare_sides
    from ..study.comparison import compare_figure, parse_side

    try:
        sa, sb = parse_side(a), parse_side(b)
    except Exception as exc:
        raise click.BadParameter(str(exc), param_hint="A/B") from None
    try:
        c = compare_sides(sa, sb, list(on) or None)
    except StudyError as exc:
        raise click.ClickException(str(exc)) from None
    unknown = [m for m in metrics if m not in c.metrics]
    if unknown:
        raise click.BadParameter(f"{', '.join(unknown)}: not a metric both sides have ({', '.join(c.metrics)})",
                                 param_hint="--metric")
    shown = list(metrics) or c.metrics
    click.echo(f"A: {sa.name}\nB: {sb.name}")
    if c.keys:
        click.echo(f"joined on: {', '.join(c.keys)}; {len(c.table)} shared points, {c.only_a} runs only in A, "
                   f"{c.only_b} only in B")
    for u in c.unpaired:
        told = (f"told apart by {', '.join(u.differ)}" if u.differ else "not told apart by any parameter column")
        absent = f" ({', '.join(u.absent)}: no such column in {'B' if u.side == 'A' else 'A'})" if u.absent else ""
        hint = "" if u.absent or not u.differ else f"; --on {' --on '.join([*c.keys, *u.differ])} pairs them"
        click.echo(f"not paired: {len(u.points)} point{'s' if len(u.points) != 1 else ''} with several runs in "
                   f"{u.side} ({u.runs} runs), {told}{absent}{hint}")
        for point in u.points[:MAX_POINTS_LISTED]:
            click.echo("  at " + ", ".join(f"{k} = {cell(v)}" for k, v in point.items()))
        if len(u.points) > MAX_POINTS_LISTED:
            click.echo(f"  ... {len(u.points) - MAX_POINTS_LISTED} more")
    rows = c.table.to_dict("records")
    nan = any(isinstance(r.get(f"{m}_{s}"), float) and math.isnan(r[f"{m}_{s}"])
              for r in rows for m in shown for s in ("a", "b"))
    if len(rows) == 1:  # one pair: a metric per line
        per_metric = [{"metric": m, "unit": c.units.get(m, "-"), "A": rows[0][f"{m}_a"], "B": rows[0][f"{m}_b"],
                       "B - A": rows[0][f"{m}_diff"]} for m in shown]
        click.echo(table(per_metric, ["metric", "unit", "A", "B", "B - A"]))
    elif rows:
        for m in shown:  # a table per metric: the keys, then A, B and B - A in the metric's unit
            click.echo()
            unit = c.units.get(m, "-")
            click.echo(m + (f" [{unit}]" if unit not in ("-", "") else ""))
            per_point = [{**{k: r[k] for k in c.keys}, "A": r[f"{m}_a"], "B": r[f"{m}_b"], "B - A": r[f"{m}_diff"]}
                         for r in rows]
            click.echo(table(per_point, [*c.keys, "A", "B", "B - A"], limit=limit, units=c.units))
    if nan:
        click.echo("nan: the metric has no value in that run (runs.parquet's notes column says why)")
    click.echo("provenance: " + ("the same FMUs, master settings, versions and overrides" if not c.provenance
                                 else f"{len(c.provenance)} differences"))
    for line in c.provenance[:40]:
        click.echo(f"  {line}")
    if out is not None:
        try:
            click.echo(f"wrote {compare_figure(c, out)}")
        except StudyError as exc:
            raise click.ClickException(str(exc)) from None
