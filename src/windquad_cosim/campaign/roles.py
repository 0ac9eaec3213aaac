"""The interface contract of each role in the standard wiring
(experiments/systems/windquad.toml), and the check that a candidate FMU meets it.

A role's contract is derived, not written twice: its variables are the ones the
standard wiring connects or records for that component; causality, type and
unit are those of the project's own FMU for the role. Variables recorded or connected with a
trailing "?" are optional (e.g. a controller's wind estimate w_hat_x). For a
controller that means:

    required inputs   x, y [m], psi [rad], r [rad/s], x_d, y_d [m], vx_d, vy_d [m/s], ax_d, ay_d [m/s2]
    required outputs  v_q [m/s], tau_psi [N.m], psi_d [rad]
    optional outputs  w_hat_x, w_hat_y [m/s], s_x, s_y [m]

All Real (Float64), co-simulation, FMI 2.0 or 3.0. `windquad check-interface`
prints every mismatch and exits non-zero when there is one."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import SystemDescriptionError
from ..master.fmi import REAL_TYPES, refusal_of, unpack
from ..master.system import parse_system, read_toml, unit_finding, with_article
from ..paths import project_root

ROLES = ("controller", "plant", "wind", "reference")


def standard_wiring() -> Path:
    """The project's experiments/systems/windquad.toml (looked up when needed, not at import)."""
    return project_root() / "experiments" / "systems" / "windquad.toml"


@dataclass(frozen=True)
class Requirement:
    name: str
    causality: str
    unit: str | None
    required: bool


def contract(role: str, wiring: Path | None = None) -> list[Requirement]:
    """What a component in `role` must (and may) offer, in wiring order (default: the standard wiring)."""
    wiring = standard_wiring() if wiring is None else wiring
    spec = parse_system(read_toml(wiring), str(wiring))
    if role not in spec.components:
        raise SystemDescriptionError([f"role '{role}' is not a component of {wiring} (roles: {', '.join(ROLES)})"])
    names: dict[str, bool] = {}
    for c in spec.connections:
        for end in (c.source, c.target):
            if end.component == role:  # "?": the wiring connects it when the FMU has it
                names[end.variable] = names.get(end.variable, False) or not end.optional
    for e in spec.record:
        if e.component == role:
            names[e.variable] = names.get(e.variable, False) or not e.optional
    standard = unpack(spec.components[role].fmu).variables
    return [Requirement(n, standard[n].causality, standard[n].unit, req) for n, req in names.items()]


def check_interface(fmu_path: Path | str, role: str = "controller", wiring: Path | None = None) -> list[str]:
    """Every incompatibility of the FMU with the role's contract (empty: compatible)."""
    return interface_findings(fmu_path, role, wiring)[0]


def interface_findings(fmu_path: Path | str, role: str = "controller",
                       wiring: Path | None = None) -> tuple[list[str], list[str]]:
    """(problems, warnings) of the FMU against the role's contract. Units are
    judged by the one check `simulate` uses too (checks.unit_finding): a
    different unit is a problem, a missing one a warning."""
    try:
        fmu = unpack(fmu_path)
    except SystemDescriptionError as exc:
        return exc.problems, []
    problems: list[str] = []
    warnings: list[str] = []
    refusal = refusal_of(fmu)
    if refusal:
        problems.append(refusal)
    elif not fmu.binary().is_file():  # it may fit the role, but it cannot run here (as simulate says)
        problems.append(f"{fmu.path.name} has no binary for this platform "
                        f"({fmu.binary().relative_to(fmu.directory)}); rebuild it from its sources with "
                        "fmpy.build.build_platform_binary")
    have = fmu.variables
    for req in contract(role, wiring):
        v = have.get(req.name)
        kind = "required" if req.required else "optional"
        if v is None:
            if req.required:
                import difflib
                close = difflib.get_close_matches(req.name, list(have), n=1, cutoff=0.6)
                hint = f" (it has '{close[0]}': renamed?)" if close else ""
                problems.append(f"missing {kind} {req.causality} '{req.name}' [{req.unit}]{hint}")
            continue
        if v.causality != req.causality:
            problems.append(f"'{req.name}' is {with_article(v.causality)}; "
                            f"the {role} contract needs {with_article(req.causality)}")
        if v.type not in REAL_TYPES:
            problems.append(f"'{req.name}' is {v.type}; the {role} contract needs Real (Float64)")
        finding = unit_finding(f"'{req.name}'", v.unit, f"the {role} contract", req.unit)
        if finding and finding[0] == "error":
            problems.append(f"'{req.name}' has unit {v.unit!r}; the {role} contract needs {req.unit!r}")
        elif finding:
            warnings.append(finding[1])
    cells: dict[tuple[str, int], list[str]] = {}
    for req in contract(role, wiring):
        v = have.get(req.name)
        if v is not None and v.causality == "input":
            cells.setdefault((v.type, v.valueReference), []).append(req.name)
    problems += [f"inputs {', '.join(n)} share value reference {vr}: they are one value and cannot be driven apart"
                 for (_, vr), n in cells.items() if len(n) > 1]
    continuous = [r.name for r in contract(role, wiring) if r.causality == "output" and r.name in have
                  and have[r.name].variability == "continuous"]
    if continuous and _sampled_in(role, wiring):
        warnings.append(f"outputs {', '.join(continuous)} are declared continuous, but the wiring treats the {role} "
                        "as sampled (sampled = true): Gauss-Seidel steps it first and holds its commands over each "
                        "step; declare them discrete, or set sampled = false if the law is continuous")
    return problems, warnings


def _sampled_in(role: str, wiring: Path | None) -> bool:
    """Whether the wiring says the role's component samples its inputs."""
    path = standard_wiring() if wiring is None else wiring
    return parse_system(read_toml(path), str(path)).components[role].sampled is True
