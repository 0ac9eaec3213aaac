"""Write a system as an SSP 1.0 archive: SystemStructure.ssd plus the FMUs under
resources/.

The SSD holds every component (its FMU under resources/, its inputs, outputs
and parameters as connectors with kind, type and unit, its parameter values as
an inline SSV parameter set named "initialValues"), every connection, the unit
definitions and the default experiment (start and stop time). What the SSD has
no place for goes into an annotation of the project's own,
type="com.windquad.master" on the default experiment:

    <wq:Master xmlns:wq="urn:windquad:ssp:master:1" step="0.01" algorithm="jacobi"
               extrapolation="zoh" divergenceLimit="1000000.0" recordInterval="0.05">
      <wq:Order><wq:Element name="wind"/>...</wq:Order>        (a fixed Gauss-Seidel order, if any)
      <wq:StepMultiple element="controller" value="2"/>        (components stepping slower)
      <wq:Record name="plant.x"/><wq:Record name="controller.w_hat_x?"/>...
      <wq:OptionalConnection name="autopilot.saturated -> controller.saturated?"/>
    </wq:Master>

An optional connection (master/system/optional.py) whose ends the packed FMUs have is also an
ssd:Connection; one whose optional end is absent is in the annotation only (SSP has no
connection to a connector that does not exist), so reading the archive back gives the same
connections, "?" included, and other SSP tools run the system this master runs.

The base step and the step multiples are also written in the Open Simulation
Platform's annotation (osp:FixedStepAlgorithm baseStepSize, osp:StepSizeHint),
so that libcosim and ecos run the archive at the same steps. The document is
validated against the SSP XSD before the archive is written (atomically)."""

from __future__ import annotations

import math
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

from lxml import etree

from ...errors import SystemDescriptionError
from ..fmi.component import unpack
from ..system.description import SystemSpec
from ..system.optional import dropped_connections
from .xml import (
    FMU_TYPE,
    MASTER_ANNOTATION,
    NS,
    OSP,
    OSP_ANNOTATION,
    SSC,
    SSD,
    SSD_NAME,
    SSV,
    WQ,
    base_unit,
    schema_problems,
)

PARAMETER_SET = "initialValues"  # the name libcosim's and ecos's examples use; ecos applies sets by name
_CONNECTOR_KINDS = ("input", "output", "parameter")
_SSC_TYPE = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer", "Boolean": "Boolean",
             "String": "String", "Enumeration": "Enumeration"}


def _number(value: float) -> str:
    return repr(float(value))


def _el(parent, ns: str, tag: str, **attrs: Any):
    return etree.SubElement(parent, f"{{{ns}}}{tag}", {k: str(v) for k, v in attrs.items() if v is not None})


def _value_element(parent, where: str, var, value: Any) -> None:
    kind = _SSC_TYPE.get(var.type)
    if isinstance(value, (list, tuple, dict)):
        raise SystemDescriptionError([f"{where} = {value!r}: an SSV parameter is a scalar; arrays cannot be exported"])
    if kind == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SystemDescriptionError([f"{where} = {value!r}: expected a finite number"])
        _el(parent, SSV, "Real", value=_number(value), unit=var.unit or None)
    elif kind in ("Integer", "Enumeration"):  # an Enumeration's value as its item's integer
        _el(parent, SSV, "Integer", value=int(value))
    elif kind == "Boolean":
        _el(parent, SSV, "Boolean", value="true" if value else "false")
    elif kind == "String":
        _el(parent, SSV, "String", value=str(value))
    else:
        raise SystemDescriptionError([f"{where}: type {var.type} has no SSV parameter type in SSP 1.0"])


def _resource_names(spec: SystemSpec, shas: dict[str, str]) -> dict[str, str]:
    """component -> its file under resources/: one file per distinct FMU, named after it."""
    by_sha: dict[str, str] = {}
    taken: set[str] = set()
    names = {}
    for name, comp in spec.components.items():
        sha = shas[name]
        if sha not in by_sha:
            # a member name that is a plain URI path as written: '#', '?', '%', '[' ... would be read as a
            # fragment, a query or an escape by other tools and by the reader (or fail xs:anyURI)
            stem = "".join(ch if (ch.isascii() and ch.isalnum()) or ch in "._- " else "_" for ch in comp.fmu.stem)
            candidate = f"resources/{stem}.fmu"
            if candidate in taken:
                candidate = f"resources/{stem}-{sha[:8]}.fmu"
            taken.add(candidate)
            by_sha[sha] = candidate
        names[name] = by_sha[sha]
    return names


def transform_element(parent: etree._Element, t) -> etree._Element:
    """SSP's ssc:LinearTransformation / ...MappingTransformation of a transformation (the reader's inverse)."""
    if t.kind == "linear":
        return _el(parent, SSC, "LinearTransformation", factor=_number(t.factor), offset=_number(t.offset))
    kinds = {type(s) for s, _ in t.table}
    name = "EnumerationMappingTransformation" if t.kind == "enum" else (
        "BooleanMappingTransformation" if kinds == {bool} else "IntegerMappingTransformation")
    element = _el(parent, SSC, name)
    word = lambda v: ("true" if v else "false") if isinstance(v, bool) else str(v)
    for s, target in t.table:
        _el(element, SSC, "MapEntry", source=word(s), target=word(target))
    return element


def _experiment(root: etree._Element, spec: SystemSpec) -> None:
    """The default experiment, with the OSP base step and the master settings in com.windquad.master."""
    m = spec.master
    experiment = _el(root, SSD, "DefaultExperiment", startTime=_number(m.start_time), stopTime=_number(m.stop_time))
    annotations = _el(experiment, SSD, "Annotations")
    osp = _el(annotations, SSC, "Annotation", type=OSP_ANNOTATION)
    _el(_el(osp, OSP, "Algorithm"), OSP, "FixedStepAlgorithm", baseStepSize=_number(m.step))
    ours = _el(_el(annotations, SSC, "Annotation", type=MASTER_ANNOTATION), WQ, "Master",
               step=_number(m.step), algorithm=m.algorithm, extrapolation=m.extrapolation,
               divergenceLimit=_number(m.divergence_limit), recordInterval=_number(spec.output_interval))
    if m.order:
        order = _el(ours, WQ, "Order")
        for name in m.order:
            _el(order, WQ, "Element", name=name)
    if m.error_estimate != "none":  # the error estimate (master/execution/richardson.py), written only when on
        ours.set("errorEstimate", m.error_estimate)
        ours.set("errorOrder", _number(m.error_order))
        ours.set("errorSeries", "true" if m.error_series else "false")
    for name in m.step_parameters:
        _el(ours, WQ, "StepParameter", name=name)
    if m.step_control != "fixed":  # the adaptive step (master/execution/adaptive.py), written only when on
        ours.set("stepControl", m.step_control)
        ours.set("tolerance", _number(m.tolerance))
    for name in m.error_variables:
        _el(ours, WQ, "ErrorVariable", name=name)
    for name, comp in spec.components.items():
        if comp.step_multiple != 1:
            _el(ours, WQ, "StepMultiple", element=name, value=comp.step_multiple)
        if comp.relative_tolerance is not None:  # the FMU's own tolerance, when the system sets one
            _el(ours, WQ, "RelativeTolerance", element=name, value=comp.relative_tolerance
                if isinstance(comp.relative_tolerance, str) else _number(comp.relative_tolerance))
        if comp.sampled is not None:  # it fixes the Gauss-Seidel order (and the run id)
            _el(ours, WQ, "Sampled", element=name, value="true" if comp.sampled else "false")
    for e in spec.record:
        _el(ours, WQ, "Record", name=f"{e}{'?' if e.optional else ''}")
    for c in spec.connections:  # "?" marks what a standard SSP connection cannot say
        if c.optional:
            _el(ours, WQ, "OptionalConnection", name=str(c))


def build_ssd(spec: SystemSpec) -> tuple[etree._Element, dict[str, Path]]:
    """The SSD of the system and the archive members to copy (member -> FMU file)."""
    fmus = {name: unpack(comp.fmu) for name, comp in spec.components.items()}
    resources = _resource_names(spec, {n: f.sha256 for n, f in fmus.items()})
    root = etree.Element(f"{{{SSD}}}SystemStructureDescription",
                         {"name": spec.name, "version": "1.0", "generationTool": "windquad-cosim"},
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp", "wq")})
    description = spec.raw.get("system", {}).get("description") if isinstance(spec.raw, dict) else None
    system = _el(root, SSD, "System", name=spec.name, description=description)
    elements = _el(system, SSD, "Elements")
    units: set[str] = set()
    enumerations: dict[str, list] = {}  # the enumerations the connectors name, defined in the SSD
    # libcosim stops at any Enumeration connector ("Don't know how to handle Enumeration type"): one is
    # written only where a connection needs it, so that a system without such a connection runs there
    connected = {(e.component, e.variable) for c in spec.connections for e in (c.source, c.target)}
    for name, comp in spec.components.items():
        fmu = fmus[name]
        element = _el(elements, SSD, "Component", name=name, type=FMU_TYPE, source=resources[name],
                      implementation="CoSimulation")
        connectors = _el(element, SSD, "Connectors")
        for var in fmu.md.modelVariables:
            kind = _SSC_TYPE.get(var.type)
            if var.causality not in _CONNECTOR_KINDS or kind is None or getattr(var, "dimensions", None):
                continue  # SSP 1.0 has no connector for FMI 3.0's other types and arrays
            if kind == "Enumeration" and (name, var.name) not in connected:
                continue
            connector = _el(connectors, SSD, "Connector", name=var.name, kind=var.causality)
            if kind == "Enumeration":  # named by its FMU's type (the values are the items' integers)
                declared = getattr(var, "declaredType", None)
                enum_name = getattr(declared, "name", None) or var.name
                _el(connector, SSC, kind, name=enum_name)
                enumerations.setdefault(enum_name, list(getattr(declared, "items", None) or ()))
                continue
            _el(connector, SSC, kind, unit=(var.unit or None) if kind == "Real" else None)
            if kind == "Real" and var.unit:
                units.add(var.unit)
        if comp.parameters:
            binding = _el(_el(element, SSD, "ParameterBindings"), SSD, "ParameterBinding")
            pset = _el(_el(binding, SSD, "ParameterValues"), SSV, "ParameterSet", version="1.0", name=PARAMETER_SET)
            parameters = _el(pset, SSV, "Parameters")
            for pname, value in comp.parameters.items():
                var = fmu.variables.get(pname)
                if var is None:
                    raise SystemDescriptionError([f"component '{name}' parameter {pname}: {fmu.path.name} has no "
                                                  f"variable '{pname}'"], spec.source)
                _value_element(_el(parameters, SSV, "Parameter", name=pname), f"{name}.{pname}", var, value)
        if comp.step_multiple > 1:
            ann = _el(_el(element, SSD, "Annotations"), SSC, "Annotation", type=OSP_ANNOTATION)
            _el(ann, OSP, "StepSizeHint", value=_number(spec.master.step * comp.step_multiple))
    written = {(n, c.get("name")) for n, e in zip(spec.components, elements)
               for c in e.iterfind(f"{{{SSD}}}Connectors/{{{SSD}}}Connector")}
    # an optional connection with an absent end is no SSP connection (no connector to name): it
    # is kept in our annotation only (below), so that it round-trips and connects a swapped FMU
    absent = {id(c) for c, _ in dropped_connections(spec, fmus)}
    wired = [c for c in spec.connections if id(c) not in absent]
    missing = [f"connection {c}: {end}: {fmus[end.component].path.name} has no connector '{end.variable}'"
               for c in wired for end in (c.source, c.target)
               if end.component in fmus and (end.component, end.variable) not in written]
    if missing:
        raise SystemDescriptionError(missing, spec.source)
    if wired:
        connections = _el(system, SSD, "Connections")
        for c in wired:
            conn = _el(connections, SSD, "Connection", startElement=c.source.component,
                       startConnector=c.source.variable, endElement=c.target.component, endConnector=c.target.variable)
            if c.transform is not None:
                transform_element(conn, c.transform)
    if any(enumerations.values()):  # SSP 1.0: a connector's Enumeration name refers into these
        table = _el(root, SSD, "Enumerations")
        for enum_name, items in enumerations.items():
            if items:
                enumeration = _el(table, SSC, "Enumeration", name=enum_name)
                for item in items:
                    _el(enumeration, SSC, "Item", name=item.name, value=int(item.value))
    defined = [(u, base_unit(u)) for u in sorted(units)]
    if any(b is not None for _, b in defined):
        unit_table = _el(root, SSD, "Units")
        for unit, base in defined:
            if base is None:
                continue  # a unit name the table does not know: named on its connectors, not defined
            exps, factor = base
            _el(_el(unit_table, SSC, "Unit", name=unit), SSC, "BaseUnit",
                **{k: e for k, e in exps.items()}, **({"factor": _number(factor)} if factor != 1.0 else {}))
    _experiment(root, spec)
    members = {resources[n]: fmus[n].path for n in spec.components}
    return root, members


ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest time a zip holds: no clock time in the archive


def _entry(name: str, compression: int) -> zipfile.ZipInfo:
    """A zip entry with fixed time and mode: the same system gives the same bytes."""
    info = zipfile.ZipInfo(name, date_time=ZIP_EPOCH)
    info.compress_type = compression
    info.create_system = 3  # unix, so the mode below is read as such
    info.external_attr = 0o100644 << 16  # a regular file, rw-r--r--
    return info


def write_ssp(spec: SystemSpec, out: Path | str) -> Path:
    """Write the system as an SSP archive at `out`; refuses an SSD that fails the SSP schema."""
    out = Path(out)
    root, members = build_ssd(spec)
    problems = schema_problems(root, "SystemStructureDescription", SSD_NAME)
    if problems:  # a bug of this writer, reported as what it is rather than written
        raise SystemDescriptionError([f"the SSD to write fails the SSP 1.0 schema: {p}" for p in problems],
                                     spec.source)
    text = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as f, zipfile.ZipFile(f, "w") as z:
            z.writestr(_entry(SSD_NAME, zipfile.ZIP_DEFLATED), text)
            for member, path in sorted(members.items()):  # an FMU is compressed already
                z.writestr(_entry(member, zipfile.ZIP_STORED), Path(path).read_bytes())
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out

