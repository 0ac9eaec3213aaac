"""`windquad check-interface FMU`: does an FMU fit a role of the standard wiring?"""

from __future__ import annotations

from pathlib import Path

import click

from .exitcodes import ExitCode


@click.command("check-interface")
@click.argument("fmu", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--role", type=click.Choice(["controller", "plant", "wind", "reference"]), default="controller",
              help="The component of the standard wiring the FMU would replace.")
def check_interface_cmd(fmu: Path, role: str) -> None:
    """List every incompatibility of FMU with a role.

    FMU is an FMI 2.0 or 3.0 co-simulation FMU; it is compared with the variables,
    causalities and units the standard wiring (experiments/systems/windquad.toml)
    needs of the --role component. Exits 1 if there is any incompatibility."""
    from ..master.interfaces import interface_findings

    problems, warnings = interface_findings(fmu, role)
    for w in warnings:
        click.echo(f"warning: {w}")
    if not problems:
        click.echo(f"{fmu}: compatible with the {role} role")
        return
    click.echo(f"{fmu}: {len(problems)} incompatibilit{'y' if len(problems) == 1 else 'ies'} with the {role} role:")
    for p in problems:
        click.echo(f"  - {p}")
    raise click.exceptions.Exit(ExitCode.FAILED)
