"""`windquad accuracy RESULTS_DIR`: a step-size study campaign against the
monolithic reference (windquad_cosim.study.accuracy); register it on the main group
in cli/main.py with main.add_command(accuracy)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("results_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
def accuracy(results_dir: Path) -> None:
    """Compare every run of RESULTS_DIR with the monolithic reference; write
    RESULTS_DIR/accuracy.md and accuracy.png and print the table and orders."""
    from ..study.accuracy import error_columns, order_columns, write_accuracy
    from ..study.monolithic import MonolithicError

    try:
        md, png, errors, orders = write_accuracy(results_dir)
    except (FileNotFoundError, ValueError, MonolithicError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(_text_table(errors, error_columns(errors)))
    click.echo("")
    click.echo("observed orders (theoretical 1: sampled-and-held controller at h_c = step):")
    click.echo(_text_table(orders, order_columns(orders)))
    click.echo(f"\nwrote {md}")
    click.echo(f"wrote {png}")


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return " ".join(f"{v:.3f}" for v in value)
    return str(value)


def _text_table(frame, columns: list[str]) -> str:
    cells = [[_fmt(row[c]) for c in columns] for _, row in frame.iterrows()]
    widths = [max(len(c), *(len(r[i]) for r in cells)) if cells else len(c) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths)) for r in cells]
    return "\n".join(lines)
