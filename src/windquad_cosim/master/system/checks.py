"""The interface check run before any FMU is instantiated: every problem of a
system description is listed at once, each naming the file, the component and
the variable, with a close match offered for a typo (FMPy's validators return a
list of problems; the caller raises or prints it)."""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field

from ...errors import SystemDescriptionError
from ..fmi import capability
from ..fmi import types as fmitypes
from ..fmi.component import UnpackedFmu, element_count, is_array, refusal_of, unpack
from ..words import with_article
from .description import ALGORITHMS, EXTRAPOLATIONS, KERNELS, SystemSpec
from .optional import without_dropped
from .ordering import algebraic_loops
from .transforms import type_problem as transform_problem

_ELEMENT = re.compile(r"^(.*)\[(\d+)\]$")


def split_element(variable: str, variables=None) -> tuple[str, int | None]:
    """'u[2]' -> ('u', 2): one element of an array (flat, row-major index); 'u' -> ('u', None).
    A name that exists whole among `variables` (the FMU's, by name) is that variable: in FMI 1.0
    and 2.0 a name is an opaque string, and tools name scalars 'p.e[1]' or 'der(x)', so only a
    name that is not a variable is read as an element of an (FMI 3.0) array."""
    if variables is not None and variable in variables:
        return variable, None
    m = _ELEMENT.match(variable)
    return (m[1], int(m[2])) if m else (variable, None)


def version_of(var) -> str:
    """The FMI version a variable's type name belongs to (2.0 says Real and Integer)."""
    return "2.0" if var.type in ("Real", "Integer") else "3.0"


def _type_of(var, version: str | None = None):
    try:
        return fmitypes.fmi_type(var, version or version_of(var))
    except KeyError:
        return None


def _items(var) -> dict[int, str] | None:
    declared = getattr(var, "declaredType", None)
    if var.type != "Enumeration" or declared is None or not getattr(declared, "items", None):
        return None
    return {int(i.value): i.name for i in declared.items}


def unit_finding(a: str, unit_a: str | None, b: str, unit_b: str | None) -> tuple[str, str] | None:
    """The one unit check of check-interface and simulate: the same unit (or
    neither) agrees; a missing unit is unspecified in FMI, so it is a warning
    ("warning", text); two different units are an error ("error", text)."""
    if (unit_a or None) == (unit_b or None):
        return None
    if not unit_a or not unit_b:
        missing, other, unit = (a, b, unit_b) if not unit_a else (b, a, unit_a)
        return ("warning", f"{missing} has no unit, {other} is in '{unit}': not checked (FMI: a missing "
                           "unit is unspecified)")
    return ("error", f"unit '{unit_a}' of {a} does not match '{unit_b}' of {b}")


SET_MODES = ("instantiated", "initialization", "step")


def set_rule_problem(where: str, var, mode: str, version: str | None = None) -> str | None:
    """Whether FMI allows setting the variable in this mode (FMI 2.0 section
    4.2.4 / FMI 3.0 section 4.2 state tables): before initialisation mode
    parameters, inputs, and outputs and locals with initial exact or approx (a
    state's start value); in initialisation mode parameters with initial exact
    or approx and inputs; in step mode inputs and tunable parameters only.
    Never calculated parameters or constants. FMI 1.0 (`version`), which has no `initial`: before
    initialisation any non-constant with a start value, as SSP 1.0/2.0 section 5 reads it."""
    c, v = var.causality, var.variability
    if v == "constant":
        return f"{where}: '{var.name}' is a constant; FMI allows no set of a constant"
    if mode == "instantiated" and version == "1.0" and c in ("output", "internal"):
        if var.start is not None:
            return None
        return (f"{where}: '{var.name}' is {with_article(c)} without a start value; before initialisation FMI 1.0 "
                "allows setting parameters, inputs and variables with a start value")
    if mode == "instantiated" and c in ("output", "local"):
        # FMI 2.0 4.2.4 / FMI 3.0: before initialisation, any non-constant with initial exact or approx
        # (a state's start value: BouncingBall's h); none declared for an output or a local is calculated
        if getattr(var, "initial", None) in ("exact", "approx"):
            return None
        return (f"{where}: '{var.name}' is {with_article(c)} the FMU calculates (initial = calculated); before "
                "initialisation FMI allows setting parameters, inputs and variables with initial = exact or approx")
    if c not in ("parameter", "structuralParameter", "input"):
        return (f"{where}: '{var.name}' is a{'n' if c[0] in 'aeiou' else ''} {c}; FMI allows setting only "
                "parameters and inputs")
    if mode == "instantiated" or c == "input":
        return None
    if mode == "initialization":
        if getattr(var, "initial", None) in (None, "exact", "approx"):
            return None
        return f"{where}: '{var.name}' has initial = {var.initial}; FMI allows it to be set before " \
               "initialisation only"
    if c == "structuralParameter":
        return (f"{where}: '{var.name}' is a structural parameter; FMI changes it only in (re)configuration "
                "mode, before initialisation here")
    if v != "tunable":
        return (f"{where}: '{var.name}' is a {v} parameter; FMI allows it to be set only before "
                "initialisation mode ends (in step mode only tunable parameters and inputs may change)")
    return None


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


def type_problem(where: str, var, value, version: str | None = None,
                 structural: dict[str, int] | None = None) -> str | None:
    """Whether value has the variable's type and lies within its type's range:
    one value for a scalar, a list of exactly its element count for an array."""
    t = _type_of(var, version)
    if t is None:
        return f"{where}: type {var.type} is not supported"
    items = _items(var)
    if is_array(var):
        n = element_count(var, structural)
        if not isinstance(value, list):
            return f"{where} = {value!r}: '{var.name}' is an array of {n} {t.name} values; give a list"
        if len(value) != n:
            return f"{where}: {len(value)} values for '{var.name}', an array of {n} {t.name} values"
        for i, x in enumerate(value):
            problem = fmitypes.value_problem(f"{where}[{i}]", t, x, items)
            if problem:
                return problem
        return None
    if isinstance(value, list):
        return f"{where} = {value!r}: '{var.name}' is a scalar {t.name}; give one value, not a list"
    return fmitypes.value_problem(where, t, value, items)


def _bound(t, text):
    if text is None:
        return None
    try:
        return int(text) if t.kind in ("int", "enum") else float(text)
    except (TypeError, ValueError):
        return float(text)


def value_problem(where: str, var, value, version: str | None = None,
                  structural: dict[str, int] | None = None) -> str | None:
    """type_problem (kind and type range), then the variable's own min and max."""
    problem = type_problem(where, var, value, version, structural)
    if problem:
        return problem
    t = _type_of(var, version)
    if t.kind not in ("float", "int", "enum"):
        return None
    if t.kind == "float":
        for i, x in enumerate(value if isinstance(value, list) else [value]):
            if not math.isfinite(x):
                at = f"{where}[{i}]" if isinstance(value, list) else where
                return f"{at} = {x!r}: expected a finite number"
    lo, hi = _bound(t, var.min), _bound(t, var.max)
    for i, x in enumerate(value if isinstance(value, list) else [value]):
        at = f"{where}[{i}]" if isinstance(value, list) else where
        if lo is not None and x < lo:
            return f"{at} = {x!r} is below its minimum {var.min} ({t.name} range [{t.lo}, {t.hi}])"
        if hi is not None and x > hi:
            return f"{at} = {x!r} is above its maximum {var.max} ({t.name} range [{t.lo}, {t.hi}])"
    return None


def float_interval(var, version: str | None = None) -> tuple[float, float] | None:
    """For a scalar float variable, the closed interval of the finite floats
    value_problem accepts (its type's range and its own min and max); None for
    other variables. A campaign checks a design value against it first and asks
    value_problem only outside it (for the message)."""
    t = _type_of(var, version)
    if t is None or t.kind != "float" or is_array(var) or _items(var) is not None:
        return None
    try:
        lo, hi = _bound(t, var.min), _bound(t, var.max)
    except (TypeError, ValueError):
        return None
    lo = max(x for x in (lo, t.lo, -math.inf) if x is not None)
    hi = min(x for x in (hi, t.hi, math.inf) if x is not None)
    return float(lo), float(hi)


@dataclass
class CheckReport:
    """The interface check's findings: problems stop the run, warnings do not; notes say what
    the check decided for the run (an optional connection dropped, master/system/optional.py)."""

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    fmus: dict[str, UnpackedFmu] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    spec: SystemSpec | None = None  # the spec a run uses: without the dropped optional connections


def check_report(spec: SystemSpec) -> CheckReport:
    """Every problem and warning of a system, before anything is instantiated."""
    report = CheckReport()
    problems = report.problems
    fmus = report.fmus = _unpacked(spec, problems)
    problems.extend(_once_per_process(fmus))
    spec = report.spec = without_dropped(spec, fmus)
    report.notes = list(spec.dropped)
    driven = _check_connections(spec, fmus, problems, report.warnings)
    _check_values(spec, fmus, driven, problems)
    _check_record(spec, fmus, problems)
    problems.extend(_master_problems(spec))
    if not problems:
        report.warnings.extend(algebraic_loops(spec, fmus))
    return report


def check_system(spec: SystemSpec) -> tuple[list[str], dict[str, UnpackedFmu]]:
    """Return (problems, unpacked FMUs by component); problems is empty when the system can run."""
    report = check_report(spec)
    return report.problems, report.fmus


def _once_per_process(fmus: dict[str, UnpackedFmu]) -> list[str]:
    """Components that would be instances of one library of an FMU that declares
    canBeInstantiatedOnlyOncePerProcess (one file is extracted, and its library loaded, once)."""
    users: dict[object, list[str]] = {}
    for name, fmu in fmus.items():
        if capability(fmu, "canBeInstantiatedOnlyOncePerProcess"):
            users.setdefault(fmu.directory, []).append(name)
    return [f"components {', '.join(repr(n) for n in names)}: {fmus[names[0]].path.name} declares "
            "canBeInstantiatedOnlyOncePerProcess = true: FMI allows one instance of it per process, "
            f"and these would be {len(names)} instances of it"
            for names in users.values() if len(names) > 1]


def _unpacked(spec: SystemSpec, problems: list[str]) -> dict[str, UnpackedFmu]:
    """The components' FMUs that can be used; the others are problems."""
    fmus: dict[str, UnpackedFmu] = {}
    for name, comp in spec.components.items():
        try:
            fmu = unpack(comp.fmu)
        except SystemDescriptionError as exc:
            problems.extend(f"component '{name}': {p}" for p in exc.problems)
            continue
        refusal = refusal_of(fmu)
        if refusal:
            problems.append(f"component '{name}': {refusal}")
            continue
        unsupported = [f"{v.name} ({v.type})" for v in fmu.md.modelVariables
                       if v.causality != "independent" and v.type != "Clock"
                       and not fmitypes.is_supported(v, fmu.md.fmiVersion)]
        if unsupported:
            problems.append(f"component '{name}': variables of types windquad does not know: "
                            + ", ".join(unsupported))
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
        if fmu.md.fmiVersion == "1.0" and isinstance(comp.relative_tolerance, float):  # never silently dropped
            problems.append(f"component '{name}': relative_tolerance = {comp.relative_tolerance:g}: {fmu.path.name} "
                            "is FMI 1.0, whose co-simulation has no tolerance argument (leave it out, or \"none\")")
            continue
        fmus[name] = fmu
    return fmus


def _lookup(spec: SystemSpec, fmus: dict[str, UnpackedFmu], endpoint, role: str, problems: list[str]):
    """The endpoint's variable, or None (a problem, unless its component is
    already one). 'u[2]' names element 2 of the array u."""
    if endpoint.component not in spec.components:
        said = f": no component '{endpoint.component}'"
        if not any(said in p for p in problems):  # once per unknown name, not once per connection
            problems.append(f"{role} {endpoint}{said}" + _suggest(endpoint.component, spec.components))
        return None
    fmu = fmus.get(endpoint.component)
    if fmu is None:
        return None  # already reported
    name, index = split_element(endpoint.variable, fmu.variables)
    var = fmu.variables.get(name)
    if var is None:
        problems.append(f"{role} {endpoint}: component '{endpoint.component}' ({fmu.path.name}) has no "
                        f"variable '{name}'" + _suggest(name, fmu.variables))
        return None
    if index is not None:
        if not is_array(var):
            problems.append(f"{role} {endpoint}: '{name}' is a scalar; it has no element [{index}]")
            return None
        n = element_count(var, structural_values(spec, endpoint.component, fmu))
        if index >= n:
            problems.append(f"{role} {endpoint}: '{name}' has {n} elements (0 to {n - 1})")
            return None
    return var


def structural_values(spec: SystemSpec, component: str, fmu: UnpackedFmu) -> dict[str, int]:
    """The structural parameters a system gives a component (they size its arrays)."""
    given = spec.components[component].parameters
    return {k: v for k, v in given.items() if k in fmu.variables and isinstance(v, int)
            and fmu.variables[k].causality == "structuralParameter"}


def endpoint_size(spec: SystemSpec, fmus: dict[str, UnpackedFmu], endpoint) -> int:
    """How many values an endpoint carries: 1 for a scalar or one element, the array's count otherwise."""
    fmu = fmus[endpoint.component]
    name, index = split_element(endpoint.variable, fmu.variables)
    var = fmu.variables[name]
    return 1 if index is not None or not is_array(var) else \
        element_count(var, structural_values(spec, endpoint.component, fmu))


def _check_connections(spec: SystemSpec, fmus: dict[str, UnpackedFmu], problems: list[str],
                       warnings: list[str] | None = None) -> dict:
    """Check every connection; return the driven inputs, (component, variable) -> source,
    an array input driven element by element as (component, 'u[i]') for each element."""
    driven: dict[tuple[str, str], str] = {}
    for conn in spec.connections:
        src = _lookup(spec, fmus, conn.source, "connection", problems)
        dst = _lookup(spec, fmus, conn.target, "connection", problems)
        if src is None or dst is None:
            key = (conn.target.component, conn.target.variable)
            if key in driven:
                problems.append(f"input {conn.target} is driven twice: by {driven[key]} and by {conn.source}")
            driven.setdefault(key, str(conn.source))
            continue
        name, index = split_element(conn.target.variable, fmus[conn.target.component].variables)
        n_dst = endpoint_size(spec, fmus, conn.target)
        keys = [(conn.target.component, name)] if not is_array(dst) else (
            [(conn.target.component, f"{name}[{index}]")] if index is not None else
            [(conn.target.component, f"{name}[{i}]") for i in range(n_dst)])
        twice = [k for k in keys if k in driven]
        if twice:
            problems.append(f"input {conn.target} is driven twice: by {driven[twice[0]]} and by {conn.source}")
        for k in keys:
            driven.setdefault(k, str(conn.source))
        if src.causality != "output":
            problems.append(f"connection {conn}: the source {conn.source} is {with_article(src.causality)}, "
                            "not an output")
        if dst.causality != "input":
            problems.append(f"connection {conn}: the target {conn.target} is {with_article(dst.causality)}, "
                            "not an input"
                            + (" (output-to-output)" if dst.causality == "output" else ""))
        st = _type_of(src, fmus[conn.source.component].md.fmiVersion)
        dt = _type_of(dst, fmus[conn.target.component].md.fmiVersion)
        if st is not None and dt is not None:
            problem = fmitypes.connection_problem(st, dt)
            if problem:
                problems.append(f"connection {conn}: type {src.type} does not match {dst.type}: {problem}")
        if conn.transform is not None:
            problem = transform_problem(conn.transform, dst.type, f"connection {conn}") \
                or _enum_items_problem(conn, src, dst)
            if problem:
                problems.append(problem)
        n_src = endpoint_size(spec, fmus, conn.source)
        if n_src != n_dst:
            problems.append(f"connection {conn}: {conn.source} has {n_src} values, {conn.target} {n_dst} "
                            "(connect arrays of one size, or one element to one element: 'y[0] -> u[1]')")
        finding = unit_finding(str(conn.source), src.unit, str(conn.target), dst.unit)
        if finding and finding[0] == "error":
            problems.append(f"connection {conn}: {finding[1]}")
        elif finding and warnings is not None:
            warnings.append(f"connection {conn}: {finding[1]}")
    _check_aliased_inputs(spec, fmus, driven, problems)
    return driven


def _enum_items_problem(conn, src, dst) -> str | None:
    """An enumeration mapping names items of the source's and the target's enumerations: one that
    is not an item would never match (or never be given) and the entry would be dropped unseen."""
    if conn.transform.kind != "enum":
        return None
    for end, var, names in ((conn.source, src, [s for s, _ in conn.transform.table]),
                            (conn.target, dst, [t for _, t in conn.transform.table])):
        items = [i.name for i in getattr(getattr(var, "declaredType", None), "items", None) or ()]
        for name in names:
            if name not in items:
                return (f"connection {conn}: '{name}' is not an item of {end}'s enumeration "
                        f"(its items: {', '.join(items) or 'none'})")
    return None


def _check_aliased_inputs(spec: SystemSpec, fmus: dict[str, UnpackedFmu], driven: dict, problems: list[str]) -> None:
    """Two inputs of one FMU that share a value reference are one memory cell: driven (or set)
    separately, one value would silently overwrite the other."""
    for name, fmu in fmus.items():
        given = spec.components[name].parameters
        cells: dict[tuple[str, int], list[str]] = {}
        for var in fmu.md.modelVariables:
            if var.causality == "input" and ((name, var.name) in driven or var.name in given):
                cells.setdefault((var.type, var.valueReference), []).append(var.name)
        for (vtype, vr), names in cells.items():
            if len(names) > 1:
                problems.append(f"component '{name}': inputs {', '.join(names)} share value reference {vr} "
                                f"({vtype}) in {fmu.path.name}, so they are one value: they cannot be given "
                                "different values (a faulty modelDescription.xml)")


def _check_values(spec: SystemSpec, fmus: dict[str, UnpackedFmu], driven: dict, problems: list[str]) -> None:
    """Every value given names a parameter or undriven input FMI lets the master
    set before initialisation, and fits it. An input neither connected nor given
    a value keeps its start value; one without a start value is an error."""
    for name, comp in spec.components.items():
        fmu = fmus.get(name)
        if fmu is None:
            continue
        version = fmu.md.fmiVersion
        structural = structural_values(spec, name, fmu)
        for pname, value in comp.parameters.items():
            var = fmu.variables.get(pname)
            where = f"component '{name}' parameter {pname}"
            if var is None:
                problems.append(f"{where}: {fmu.path.name} has no variable '{pname}'"
                                + _suggest(pname, [v for v, x in fmu.variables.items()
                                                   if x.causality in ("parameter", "input")]))
                continue
            rule = set_rule_problem(where, var, "instantiated", version)
            if rule:
                problems.append(rule)
                continue
            if (name, pname) in driven or any((name, f"{pname}[{i}]") in driven
                                              for i in range(element_count(var, structural))):
                src = driven.get((name, pname)) or next(v for (c, k), v in driven.items()
                                                        if c == name and split_element(k, fmu.variables)[0] == pname)
                problems.append(f"{where}: '{pname}' is an input driven by {src}; "
                                "it cannot also be given a value")
                continue
            problem = value_problem(f"{name}.{pname}", var, value, version, structural)
            if problem:
                problems.append(problem)
        for var in fmu.md.modelVariables:
            if var.causality != "input" or var.start is not None or var.name in comp.parameters:
                continue
            if (name, var.name) in driven or (is_array(var) and all(
                    (name, f"{var.name}[{i}]") in driven for i in range(element_count(var, structural)))):
                continue
            problems.append(f"input {name}.{var.name} has no start value: connect it, or set it under "
                            f"[components.{name}.parameters]")


def _check_record(spec: SystemSpec, fmus: dict[str, UnpackedFmu], problems: list[str]) -> None:
    for endpoint in spec.record:
        fmu = fmus.get(endpoint.component)
        if endpoint.optional and fmu is not None and \
                split_element(endpoint.variable, fmu.variables)[0] not in fmu.variables:
            continue  # "comp.var?": recorded when the FMU has it (alternative controllers)
        var = _lookup(spec, fmus, endpoint, "recorded variable", problems)
        if var is not None and var.type == "Clock":
            problems.append(f"recorded variable {endpoint}: a Clock has no value to record")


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
        problems.append(f"record.interval {spec.output_interval} s is not a whole multiple of master.step {m.step} s "
                        f"(change record.interval to a multiple of the step, e.g. {m.step}, or master.step to "
                        f"a divisor of {spec.output_interval})")
    elif steps is not None and steps % every:
        problems.append(f"record.interval {spec.output_interval} s does not divide the simulated time "
                        f"{m.stop_time - m.start_time} s: the final state would not be recorded")
    if m.algorithm not in ALGORITHMS:
        problems.append(f"master.algorithm {m.algorithm!r} is not one of {ALGORITHMS}")
    if m.kernel not in KERNELS:
        problems.append(f"master.kernel {m.kernel!r} is not one of {KERNELS}")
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
