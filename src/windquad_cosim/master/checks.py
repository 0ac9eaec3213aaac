"""The interface check run before any FMU is instantiated: every problem of a
system description is listed at once, each naming the file, the component and
the variable, with a close match offered for a typo (FMPy's validators return a
list of problems; the caller raises or prints it)."""

from __future__ import annotations

import difflib
import math

from ..errors import SystemDescriptionError
from .component import REAL_TYPES, UnpackedFmu, unpack
from .system import ALGORITHMS, EXTRAPOLATIONS, SystemSpec


def _suggest(name: str, choices) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def grid_steps(span: float, step: float) -> int | None:
    """span / step as an integer, or None when step does not divide span."""
    if not (isinstance(step, (int, float)) and isinstance(span, (int, float))) or not step > 0 \
            or not math.isfinite(span / step):
        return None
    n = round(span / step)
    return n if n >= 1 and math.isclose(n * step, span, rel_tol=1e-9, abs_tol=1e-12) else None


def type_problem(where: str, var, value) -> str | None:
    """Whether value has the variable's type (Real, Integer, Boolean)."""
    t = var.type
    if t in REAL_TYPES:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{where} = {value!r}: expected a number ({var.type})"
    elif t in ("Integer", "Int32"):
        if isinstance(value, bool) or not isinstance(value, int):
            return f"{where} = {value!r}: expected an integer ({var.type})"
    elif t == "Boolean":
        if not isinstance(value, bool):
            return f"{where} = {value!r}: expected true or false (Boolean)"
    else:
        return f"{where}: type {t} is not supported"
    return None


def value_problem(where: str, var, value) -> str | None:
    """type_problem, then a finite value within the variable's min and max."""
    problem = type_problem(where, var, value)
    if problem:
        return problem
    if var.type in REAL_TYPES and not math.isfinite(value):
        return f"{where} = {value!r}: expected a finite number"
    lo, hi = var.min, var.max
    if lo is not None and float(value) < float(lo):
        return f"{where} = {value!r} is below its minimum {lo}"
    if hi is not None and float(value) > float(hi):
        return f"{where} = {value!r} is above its maximum {hi}"
    return None


def check_system(spec: SystemSpec) -> tuple[list[str], dict[str, UnpackedFmu]]:
    """Return (problems, unpacked FMUs by component); problems is empty when the system can run."""
    problems: list[str] = []
    fmus = _unpacked(spec, problems)
    driven = _check_connections(spec, fmus, problems)
    _check_values(spec, fmus, driven, problems)
    _check_record(spec, fmus, problems)
    return problems + _master_problems(spec), fmus


def _unpacked(spec: SystemSpec, problems: list[str]) -> dict[str, UnpackedFmu]:
    """The components' FMUs that can be used; the others are problems."""
    fmus: dict[str, UnpackedFmu] = {}
    for name, comp in spec.components.items():
        try:
            fmu = unpack(comp.fmu)
        except SystemDescriptionError as exc:
            problems.extend(f"component '{name}': {p}" for p in exc.problems)
            continue
        if fmu.md.coSimulation is None:
            problems.append(f"component '{name}': {comp.fmu} is a model-exchange-only FMU; "
                            "windquad needs co-simulation FMUs")
            continue
        if not fmu.binary().is_file():
            problems.append(f"component '{name}': {comp.fmu.name} has no binary for this platform "
                            f"({fmu.binary().relative_to(fmu.directory)}); rebuild it from its sources with "
                            "fmpy.build.build_platform_binary")
            continue
        if isinstance(comp.step_multiple, bool) or not isinstance(comp.step_multiple, int) \
                or comp.step_multiple < 1:
            problems.append(f"component '{name}': step_multiple must be a positive integer, "
                            f"got {comp.step_multiple!r}")
            continue
        fmus[name] = fmu
    return fmus


def _lookup(spec: SystemSpec, fmus: dict[str, UnpackedFmu], endpoint, role: str, problems: list[str]):
    """The endpoint's variable, or None (a problem, unless its component is already one)."""
    if endpoint.component not in spec.components:
        problems.append(f"{role} {endpoint}: no component '{endpoint.component}'"
                        + _suggest(endpoint.component, spec.components))
        return None
    fmu = fmus.get(endpoint.component)
    if fmu is None:
        return None  # already reported
    var = fmu.variables.get(endpoint.variable)
    if var is None:
        problems.append(f"{role} {endpoint}: component '{endpoint.component}' ({fmu.path.name}) has no "
                        f"variable '{endpoint.variable}'" + _suggest(endpoint.variable, fmu.variables))
    return var


def _check_connections(spec: SystemSpec, fmus: dict[str, UnpackedFmu], problems: list[str]) -> dict:
    """Check every connection; return the driven inputs, (component, variable) -> source."""
    driven: dict[tuple[str, str], str] = {}
    for conn in spec.connections:
        key = (conn.target.component, conn.target.variable)
        if key in driven:
            problems.append(f"input {conn.target} is driven twice: by {driven[key]} and by {conn.source}")
        else:
            driven[key] = str(conn.source)
        src = _lookup(spec, fmus, conn.source, "connection", problems)
        dst = _lookup(spec, fmus, conn.target, "connection", problems)
        if src is None or dst is None:
            continue
        if src.causality != "output":
            problems.append(f"connection {conn}: the source {conn.source} is an {src.causality}, not an output")
        if dst.causality != "input":
            problems.append(f"connection {conn}: the target {conn.target} is an {dst.causality}, not an input"
                            + (" (output-to-output)" if dst.causality == "output" else ""))
        if src.type not in REAL_TYPES or dst.type not in REAL_TYPES:
            if src.type != dst.type:
                problems.append(f"connection {conn}: type {src.type} does not match {dst.type}")
            else:
                problems.append(f"connection {conn}: only Real (Float64) connections are supported, not {src.type}")
        if src.unit and dst.unit and src.unit != dst.unit:
            problems.append(f"connection {conn}: unit '{src.unit}' of {conn.source} does not match "
                            f"'{dst.unit}' of {conn.target}")
    return driven


def _check_values(spec: SystemSpec, fmus: dict[str, UnpackedFmu], driven: dict, problems: list[str]) -> None:
    """Every value given names a parameter or undriven input and fits it; every continuous input gets a value."""
    for name, comp in spec.components.items():
        fmu = fmus.get(name)
        if fmu is None:
            continue
        for pname, value in comp.parameters.items():
            var = fmu.variables.get(pname)
            where = f"component '{name}' parameter {pname}"
            if var is None:
                problems.append(f"{where}: {fmu.path.name} has no variable '{pname}'"
                                + _suggest(pname, [v for v, x in fmu.variables.items()
                                                   if x.causality in ("parameter", "input")]))
                continue
            if var.causality not in ("parameter", "input"):
                problems.append(f"{where}: '{pname}' is an {var.causality}; only parameters and inputs take values")
                continue
            if (name, pname) in driven:
                problems.append(f"{where}: '{pname}' is an input driven by {driven[(name, pname)]}; "
                                "it cannot also be given a value")
                continue
            problem = value_problem(f"{name}.{pname}", var, value)
            if problem:
                problems.append(problem)
        for var in fmu.md.modelVariables:
            # a discrete input is a flag from an optional partner (the controller's `saturated` from the
            # full vehicle's autopilot): unconnected, it keeps its start value; a continuous one is a wiring bug
            if var.variability == "discrete":
                continue
            if var.causality == "input" and (name, var.name) not in driven and var.name not in comp.parameters:
                problems.append(f"input {name}.{var.name} is neither connected nor given a value "
                                f"(connect it, or set it under [components.{name}.parameters])")


def _check_record(spec: SystemSpec, fmus: dict[str, UnpackedFmu], problems: list[str]) -> None:
    for endpoint in spec.record:
        fmu = fmus.get(endpoint.component)
        if endpoint.optional and fmu is not None and endpoint.variable not in fmu.variables:
            continue  # "comp.var?": recorded when the FMU has it (alternative controllers)
        _lookup(spec, fmus, endpoint, "recorded variable", problems)


def _master_problems(spec: SystemSpec) -> list[str]:
    """The master settings: numbers first (nothing else is checked without them), then the time grid."""
    m = spec.master
    numbers = {"step": m.step, "stop_time": m.stop_time, "start_time": m.start_time,
               "divergence_limit": m.divergence_limit}
    bad = [f"master.{k} must be a number, got {v!r}" for k, v in numbers.items()
           if isinstance(v, bool) or not isinstance(v, (int, float))]
    if bad:
        return bad
    problems: list[str] = []
    if not m.step > 0:
        problems.append(f"master.step must be positive, got {m.step!r}")
    if not m.divergence_limit > 0:
        problems.append(f"master.divergence_limit must be positive, got {m.divergence_limit!r}")
    if m.extrapolation not in EXTRAPOLATIONS:
        problems.append(f"master.extrapolation {m.extrapolation!r} is not one of {EXTRAPOLATIONS}")
    steps = grid_steps(m.stop_time - m.start_time, m.step) if m.stop_time > m.start_time else None
    if steps is None:
        problems.append(f"master.step {m.step} s does not divide the simulated time "
                        f"{m.stop_time - m.start_time} s (start {m.start_time}, stop {m.stop_time}) "
                        "into a whole number of steps")
    else:
        for name, comp in spec.components.items():
            if isinstance(comp.step_multiple, int) and comp.step_multiple >= 1 and steps % comp.step_multiple:
                problems.append(f"component '{name}': step_multiple {comp.step_multiple} does not divide "
                                f"the {steps} base steps of the run")
    every = grid_steps(spec.output_interval, m.step)
    if every is None:
        problems.append(f"record.interval {spec.output_interval} s is not a whole multiple of master.step {m.step} s")
    elif steps is not None and steps % every:
        problems.append(f"record.interval {spec.output_interval} s does not divide the simulated time "
                        f"{m.stop_time - m.start_time} s: the final state would not be recorded")
    if m.algorithm not in ALGORITHMS:
        problems.append(f"master.algorithm {m.algorithm!r} is not one of {ALGORITHMS}")
    if m.order:
        missing = set(spec.components) - set(m.order)
        unknown = [c for c in m.order if c not in spec.components]
        if missing or unknown or len(set(m.order)) != len(m.order):
            problems.append(f"master.order {m.order} must name every component exactly once "
                            f"(missing {sorted(missing)}, unknown {unknown})")
    return problems


def checked(spec: SystemSpec) -> dict[str, UnpackedFmu]:
    """Run the check; raise SystemDescriptionError listing every problem."""
    problems, fmus = check_system(spec)
    if problems:
        raise SystemDescriptionError(problems, spec.source)
    return fmus
