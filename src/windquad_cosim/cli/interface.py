"""`windquad check-interface FMU|SSP`: does an FMU fit a role of the standard wiring,
and does a whole SSP system pass the interface check?"""

from __future__ import annotations

from pathlib import Path

import click

from .exitcodes import ExitCode

ROLE_CHOICES = ["controller", "plant", "wind", "reference"]


@click.command("check-interface")
@click.argument("fmu", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--role", type=click.Choice(ROLE_CHOICES), default="controller",
              help="The component of the standard wiring the FMU would replace. For an SSP, when given: check "
                   "only this component against its role (otherwise every component named after a role).")
@click.pass_context
def check_interface_cmd(ctx: click.Context, fmu: Path, role: str) -> None:
    """List every incompatibility of FMU with a role.

    FMU is an FMI 1.0, 2.0 or 3.0 co-simulation FMU; it is compared with the variables,
    causalities and units the standard wiring (experiments/systems/windquad.toml)
    needs of the --role component. FMU may also be an SSP (an .ssp archive or an
    unpacked .ssd) or a system TOML file (an experiment with a [design] is refused:
    `windquad run-campaign --dry-run` checks each of its runs): then the whole system goes
    through the interface check (its FMUs, connections, parameter values and master
    settings; an optional connection "a.y -> b.u?" whose end is absent is dropped,
    and a note says so), and each component named after a role is compared with
    that role. Exits 1 if there is any incompatibility."""
    from ..campaign.roles import interface_findings

    if fmu.suffix.lower() in (".ssp", ".ssd", ".toml"):
        explicit = ctx.get_parameter_source("role") is not click.core.ParameterSource.DEFAULT
        _check_ssp(fmu, role if explicit else None)
        return
    problems, warnings = interface_findings(fmu, role)
    for w in warnings:
        click.echo(f"warning: {w}")
    if not problems:
        click.echo(f"{fmu}: compatible with the {role} role")
        return
    _fail(f"{fmu}: {len(problems)} incompatibilit{'y' if len(problems) == 1 else 'ies'} with the {role} role:",
          problems)


def _check_ssp(path: Path, role: str | None) -> None:
    from ..campaign.roles import check_interface
    from ..master.system import check_report, load_system

    spec = load_system(path)  # a malformed SSP raises here, with every problem
    report = check_report(spec)
    problems = report.problems
    for n in report.notes:  # an optional connection dropped (master/system/optional.py)
        click.echo(f"note: {n}")
    roles = [role] if role else [r for r in ROLE_CHOICES if r in spec.components]
    if role and role not in spec.components:
        problems.append(f"the system has no component '{role}' (components: {', '.join(spec.components)})")
        roles = []
    for r in roles:
        problems += [f"component '{r}' in the {r} role: {p}" for p in check_interface(spec.components[r].fmu, r)]
    if not problems:
        checked = f"; {', '.join(roles)} compatible with {'its role' if len(roles) == 1 else 'their roles'}" \
            if roles else ""
        click.echo(f"{path}: the system passes the interface check ({len(spec.components)} components{checked})")
        return
    _fail(f"{path}: {len(problems)} problem{'' if len(problems) == 1 else 's'}:", problems)


def _fail(head: str, problems: list[str]) -> None:
    click.echo(head)
    for p in problems:
        click.echo(f"  - {p}")
    raise click.exceptions.Exit(ExitCode.FAILED)
