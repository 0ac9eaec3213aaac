"""Read an SSP (an .ssp archive, an unpacked SystemStructure.ssd, or the folder
holding one) into the same dict the TOML reader produces, so that
parse_system and the declared schema apply unchanged.

An archive goes through the FMU archive checks (size, ratio, path traversal;
master/fmi/archive.py) and is extracted once per process into an owned scratch
folder. The SSD is validated against the SSP 1.0 XSD that fmpy ships, and
external .ssv files are read as the inline parameter sets are.
fmpy's SSD reader (read_ssd) is not used for the SSD itself: it opens only zip
archives (no unpacked .ssd), drops the default experiment, the connectors'
types and units, the unit definitions and every annotation, looks for
connection transformations in the wrong namespace (ssd: instead of ssc:, so it
misses them), resolves parameter sources only as archive member names, and
raises bare exceptions. Those parts are read here with lxml.

What is read: the components (FMUs, named by any string), their connectors
(kind, type, unit), the connections with their transformations (linear,
Boolean, integer and enumeration mappings; master/system/transforms.py),
parameter values (inline or separate .ssv, on a component or on the system
with "component.parameter" names, a prefix prepended to the set's names,
through a parameter mapping, inline or .ssm, with its transformations; in the
order SSP section 5 gives: later bindings over earlier, the system's over a
component's), SSP 1.0 and 2.0 documents (one namespace), the unit definitions, the default
experiment, the project's annotation (com.windquad.master: algorithm, step,
step multiples, extrapolation, recording), the Open Simulation Platform's base
step and step size hints, and OMSimulator's fixed master step. Other
annotations are left alone, as SSP allows. Everything else that changes what
runs is refused by name: nested systems, signal dictionaries, connections to
the system's own connectors, an enumeration mapping of a parameter,
parameter sources inside an FMU, model-exchange or non-FMU components,
Binary values, and units that differ from the FMU's. A component whose FMU
cannot run is reported once, before anything that would follow from it."""

from __future__ import annotations

import atexit
import difflib
import math
import shutil
import threading
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import unquote, urlparse

from lxml import etree

from ...errors import SystemDescriptionError
from ...scratch import make_scratch
from ..fmi.archive import check_zip
from ..fmi.component import REAL_TYPES, refusal_of, unpack
from ..system.names import endpoint_text, split_connection, split_endpoint
from ..system.transforms import SEPARATOR, enum_word, parse_transform
from ..system.transforms import type_problem as transform_problem
from ..words import with_article
from .xml import (
    FMU_TYPE,
    MASTER_ANNOTATION,
    NS,
    OSP_ANNOTATION,
    SSD_NAME,
    SSP2_TYPES,
    base_unit,
    parse_xml,
    validated_as_1_0,
)

SSP_SUFFIXES = (".ssp", ".ssd")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary", *SSP2_TYPES)
_FMU_TYPE_OF = {"Real": REAL_TYPES, "Integer": ("Integer", "Int32", "Int64", "Int16", "Int8", "UInt8", "UInt16",
                                                 "UInt32", "UInt64"),
                "Boolean": ("Boolean",), "String": ("String",), "Enumeration": ("Enumeration",)}
# SSP 2.0's types name one FMI type each (FMI 2.0's Real and Integer are Float64 and Int32)
_FMU_TYPE_OF.update({t: (t,) for t in SSP2_TYPES})
_FMU_TYPE_OF["Float64"] += ("Real",)
_FMU_TYPE_OF["Int32"] += ("Integer",)

_extracted: dict[tuple[str, float, int], Path] = {}
_lock = threading.Lock()


def is_ssp(path: Path | str) -> bool:
    """Whether a system file is an SSP (by its name: .ssp, .ssd, or a folder holding a SystemStructure.ssd)."""
    path = Path(path)
    return path.suffix.lower() in SSP_SUFFIXES or (path.is_dir() and (path / SSD_NAME).is_file())


def _release() -> None:
    with _lock:
        for folder in _extracted.values():
            shutil.rmtree(folder, ignore_errors=True)
        _extracted.clear()


def ssd_location(path: Path | str) -> tuple[Path, Path]:
    """(the SSD file, the folder its relative sources resolve in, the archive's root for an .ssp)."""
    path = Path(path).resolve()
    if not path.exists():
        raise SystemDescriptionError([f"{path} does not exist"])
    if path.is_dir():
        ssd = path / SSD_NAME
        if not ssd.is_file():
            raise SystemDescriptionError([f"{path} is a folder without a {SSD_NAME}"])
        return ssd, path
    if path.suffix.lower() == ".ssd":
        return path, path.parent
    stat = path.stat()
    key = (str(path), stat.st_mtime, stat.st_size)
    with _lock:
        folder = _extracted.get(key)
        if folder is None:
            names = check_zip(path, "SSP archive")
            if SSD_NAME not in names:
                shown = ", ".join(sorted(names)[:8]) or "nothing"
                raise SystemDescriptionError([f"{path} is not an SSP: the archive has no {SSD_NAME} at its root "
                                              f"(it holds {shown})"])
            folder = Path(make_scratch(f"ssp-{path.stem}"))
            try:
                with zipfile.ZipFile(path) as z:
                    z.extractall(folder)
            except (zipfile.BadZipFile, OSError, ValueError) as exc:
                shutil.rmtree(folder, ignore_errors=True)
                raise SystemDescriptionError([f"{path} cannot be extracted: {exc}"]) from exc
            if not _extracted:
                atexit.register(_release)
            _extracted[key] = folder
    return folder / SSD_NAME, folder


MASTER_ATTRIBUTES = {"step", "algorithm", "extrapolation", "divergenceLimit", "recordInterval", "errorEstimate",
                     "errorOrder", "errorSeries", "stepControl", "tolerance"}
MASTER_ELEMENTS = {"Order", "StepMultiple", "Sampled", "RelativeTolerance", "Record", "StepParameter", "ErrorVariable",
                   "OptionalConnection"}


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.ssd, self.base = ssd_location(path)
        self.archive = path.is_file() and path.suffix.lower() != ".ssd"
        self.where = f"{path}" + (f" ({SSD_NAME})" if self.archive else "")
        self.problems: list[str] = []
        self.refused: set[str] = set()  # components whose FMU cannot run: reported once, not in what follows

    # -- helpers ------------------------------------------------------------------------------
    def unsupported(self, what: str, where: str) -> None:
        self.problems.append(f"{where}: {what} is not supported by windquad")

    def resolve(self, source: str, where: str) -> Path | None:
        """A source URI relative to the SSD; inside the archive for an .ssp."""
        uri = urlparse(source)
        if uri.scheme not in ("", "file") or uri.netloc:
            self.problems.append(f"{where}: source '{source}': only relative file references are supported")
            return None
        text = unquote(uri.path).replace("\\", "/")
        if self.archive and (PurePosixPath(text).is_absolute() or ".." in PurePosixPath(text).parts):
            self.problems.append(f"{where}: source '{source}' points outside the archive")
            return None
        return (self.base / text).resolve()

    def _strict(self, master, where: str) -> None:
        """Our own annotation is read whole: an attribute or element it does not define is refused."""
        unknown = sorted(set(master.attrib) - MASTER_ATTRIBUTES)
        if unknown:
            self.problems.append(f"{where}: unknown attributes {', '.join(unknown)} of wq:Master "
                                 f"(known: {', '.join(sorted(MASTER_ATTRIBUTES))})")
        for child in master:
            if isinstance(child.tag, str) and self.local(child) not in MASTER_ELEMENTS:
                self.problems.append(f"{where}: unknown element wq:{self.local(child)} in wq:Master "
                                     f"(known: {', '.join(sorted(MASTER_ELEMENTS))})")
            elif isinstance(child.tag, str) and self.local(child) == "Order" and child.text and child.text.strip():
                self.problems.append(f"{where}: wq:Order lists wq:Element children, not text "
                                     f"({child.text.strip()!r})")

    @staticmethod
    def local(element) -> str:
        return etree.QName(element).localname

    # -- the document ------------------------------------------------------------------------
    def read(self) -> dict:
        root = parse_xml(self.ssd, self.where).getroot()
        if root.tag != f"{{{NS['ssd']}}}SystemStructureDescription":
            raise SystemDescriptionError([f"{self.where}: not an SSD: the root element is "
                                          f"'{etree.QName(root).localname}', expected ssd:SystemStructureDescription"])
        problems = validated_as_1_0(root, "SystemStructureDescription", SSD_NAME)
        if problems:
            raise SystemDescriptionError([f"fails the SSP 1.0 schema: {p}" for p in problems], str(self.path))
        self.units = {u.get("name"): self._unit_of(u) for u in root.findall("ssd:Units/ssc:Unit", NS)}
        system = root.find("ssd:System", NS)
        sname = system.get("name")
        data: dict[str, Any] = {"system": {"name": root.get("name") or sname}}
        if system.get("description"):
            data["system"]["description"] = system.get("description")
        components, connectors = self._components(system, sname)
        connections = self._connections(system, sname, connectors)
        for element in system.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            self._binding(element, f"system '{sname}' parameter binding", components, None)
        if system.find("ssd:SignalDictionaries", NS) is not None:
            self.unsupported("ssd:SignalDictionaries (signal dictionaries)", f"system '{sname}'")
        self.sampled: dict[str, bool] = {}
        self.tolerances: dict[str, float | str] = {}
        self.optional: list[str] = []
        master, record, multiples = self._experiment(root, system)
        connections = self._optional(connections, connectors)
        for name, tolerance in self.tolerances.items():
            if name in components:
                components[name]["relative_tolerance"] = tolerance
            elif name not in self.refused:
                self.problems.append(f"{MASTER_ANNOTATION} annotation: relative tolerance of unknown component "
                                     f"'{name}'")
        for name, sampled in self.sampled.items():
            if name in components:
                components[name]["sampled"] = sampled
            elif name not in self.refused:
                self.problems.append(f"{MASTER_ANNOTATION} annotation: sampled flag of unknown component '{name}'")
        self._step_hints(system, master, multiples)
        for name, multiple in multiples.items():
            if name in components:
                components[name]["step_multiple"] = multiple
            elif name not in self.refused:
                self.problems.append(f"{MASTER_ANNOTATION} annotation: step multiple of unknown component '{name}'")
        self._check_fmus(components, connectors)
        if self.problems:
            raise SystemDescriptionError(list(dict.fromkeys(self.problems)), str(self.path))
        versions = {c.pop("_version") for c in components.values()}
        if len(versions) == 1:
            data["system"]["fmi_version"] = versions.pop()
            for c in components.values():
                c.pop("fmi_version")
        for c in components.values():
            c.pop("_connectors")
        data["components"] = components
        data["connections"] = connections
        data["master"] = master
        if record is None:  # no recording stated: every output connector of every component
            record = {"variables": [endpoint_text(n, c) for n, cs in connectors.items()
                                    for c, (kind, _, _) in cs.items() if kind == "output"]}
        data["record"] = record
        return data

    def _unit_of(self, unit) -> tuple[dict[str, int], float, float] | None:
        base = unit.find("ssc:BaseUnit", NS)
        if base is None:
            return None
        exps = {k: int(base.get(k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if base.get(k)}
        return {k: e for k, e in exps.items() if e}, float(base.get("factor", 1.0)), float(base.get("offset", 0.0))

    def _same_unit(self, a: str | None, b: str | None) -> bool:
        if not a or not b or a == b:
            return True
        da = self.units.get(a) or _as_definition(base_unit(a))
        db = self.units.get(b) or _as_definition(base_unit(b))
        return da is not None and db is not None and da[0] == db[0] \
            and math.isclose(da[1], db[1], rel_tol=1e-12) and da[2] == db[2]

    # -- components ---------------------------------------------------------------------------
    def _components(self, system, sname: str) -> tuple[dict, dict]:
        components: dict[str, dict] = {}
        connectors: dict[str, dict] = {}
        for element in system.findall("ssd:Elements/*", NS):
            kind = self.local(element)
            name = element.get("name") or ""
            if kind == "System":
                self.unsupported(f"a nested system (ssd:System '{name}')", f"system '{sname}'")
                continue
            if kind == "SignalDictionaryReference":
                self.unsupported(f"a signal dictionary reference ('{name}')", f"system '{sname}'")
                continue
            if kind != "Component":
                continue
            where = f"component '{name}'"
            if not name:
                self.problems.append(f"a component of system '{sname}' has no name")
                continue
            if name in components:
                self.problems.append(f"{where}: two components of system '{sname}' have this name")
                continue
            ctype = element.get("type", FMU_TYPE)
            if ctype != FMU_TYPE:
                self.unsupported(f"component type '{ctype}' (only FMUs, {FMU_TYPE}, are)", where)
                continue
            if element.get("implementation") == "ModelExchange":
                self.unsupported("implementation 'ModelExchange' (co-simulation FMUs are)", where)
                continue
            fmu = self.resolve(element.get("source"), where)
            if fmu is None:
                continue
            if not fmu.is_file():
                inside = "in the archive" if self.archive else "next to the SSD"
                self.problems.append(f"{where}: its FMU '{element.get('source')}' is not {inside} ({fmu})")
                self.refused.add(name)
                continue
            cause = self._root_cause(fmu)
            if cause:  # an FMU that cannot run: its one problem, before anything following from it
                self.problems.extend(f"{where}: {c}" for c in cause)
                self.refused.add(name)
                continue
            declared = {}
            for c in element.findall("ssd:Connectors/ssd:Connector", NS):
                ctype_el = _typed(c, "ssc")
                ctype_name = self.local(ctype_el) if ctype_el is not None else None
                unit = ctype_el.get("unit") if ctype_el is not None else None
                if ctype_name == "Binary":
                    self.unsupported(f"a connector of type {ctype_name} ('{c.get('name')}')", where)
                declared[c.get("name")] = (c.get("kind"), ctype_name, unit)
            connectors[name] = declared
            comp = {"fmu": str(fmu), "parameters": {}, "_connectors": declared, "_version": None}
            components[name] = comp
            for b in element.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                self._binding(b, f"{where} parameter binding", components, name)
        return components, connectors

    @staticmethod
    def _root_cause(fmu: Path) -> list[str]:
        """Why an FMU cannot run at all (unreadable, an FMI version or kind the master does not
        run, no binary for this platform), or nothing."""
        try:
            unpacked = unpack(fmu)
        except SystemDescriptionError as exc:
            return list(exc.problems)
        refusal = refusal_of(unpacked)
        if refusal:
            return [refusal]
        if not unpacked.binary().is_file():
            return [f"{fmu.name} has no binary for this platform "
                    f"({unpacked.binary().relative_to(unpacked.directory)})"]
        return []

    def _connections(self, system, sname: str, connectors: dict) -> list[str]:
        out = []
        for c in system.findall("ssd:Connections/ssd:Connection", NS):
            a, ac, b, bc = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
            text = f"{endpoint_text(a or sname, ac or '')} -> {endpoint_text(b or sname, bc or '')}"
            where = f"connection {text}"
            if a is None or b is None:
                self.unsupported("a connection to the system's own connectors", where)
                continue
            for t in c:
                if isinstance(t.tag, str) and etree.QName(t).namespace == NS["ssc"] \
                        and self.local(t).endswith("Transformation"):
                    transform = self._transform(t, where)
                    if transform is not None:
                        text += SEPARATOR + transform
            ok = True
            if a in self.refused or b in self.refused:
                continue  # its component's own problem is reported once, not again for each connection
            for elem, conn in ((a, ac), (b, bc)):
                if elem not in connectors:
                    self.problems.append(f"{where}: no component '{elem}'" + _close(elem, connectors))
                    ok = False
                elif conn not in connectors[elem]:
                    self.problems.append(f"{where}: component '{elem}' has no connector '{conn}'"
                                         + _close(conn, connectors[elem]))
                    ok = False
            if ok and SEPARATOR in text:  # a transformation fits its connectors' declared type (SSP section 4)
                transform = parse_transform(text.rpartition(SEPARATOR)[2], where, self.problems)
                declared = connectors[b][bc][1]
                problem = transform_problem(transform, declared, where) if transform and declared else None
                if problem or transform is None:
                    self.problems.extend([problem] if problem else [])
                    ok = False
            if ok:
                out.append(text)
        return out

    def _transform(self, element, where: str) -> str | None:
        """An ssc:...Transformation as the text after a connection's bar (master/system/transforms.py)."""
        kind = self.local(element)
        if kind == "LinearTransformation":
            factor = self._convert(element.get("factor", "1"), float, f"{where}: LinearTransformation factor")
            offset = self._convert(element.get("offset", "0"), float, f"{where}: LinearTransformation offset")
            return f"factor={factor!r} offset={offset!r}"
        word = {"BooleanMappingTransformation": "map", "IntegerMappingTransformation": "map",
                "EnumerationMappingTransformation": "enum"}.get(kind)
        if word is None:
            self.unsupported(f"ssc:{kind}", where)
            return None
        if word == "enum":  # item names as written, quoted where they have to be ("Option 1")
            return " ".join(["enum", *(f"{enum_word(e.get('source') or '')}={enum_word(e.get('target') or '')}"
                                       for e in element.findall("ssc:MapEntry", NS))])
        entries = [f"{e.get('source')}={e.get('target')}" for e in element.findall("ssc:MapEntry", NS)]
        if kind == "BooleanMappingTransformation":  # xs:boolean: 1 and 0 are true and false too
            words = {"1": "true", "0": "false"}
            entries = ["=".join(words.get(v.strip(), v.strip()) for v in e.split("=", 1)) for e in entries]
        if any(" " in e for e in entries):
            self.unsupported(f"ssc:{kind} of a value with a space in it", where)
            return None
        return " ".join([word, *entries])

    def _optional(self, connections: list[str], connectors: dict) -> list[str]:
        """The SSD's connections with our annotation's optional ones: "?" put back on those the SSD
        has, the others (an optional end the FMUs lack, master/system/optional.py) added; a connection
        the FMUs could make but the SSD leaves out would run differently elsewhere: refused."""
        out = list(connections)
        for text in self.optional:
            where = f"{MASTER_ANNOTATION} annotation: OptionalConnection '{text}'"
            ends = list(split_connection(text) or ())
            parts = [split_endpoint(e.rstrip("?")) for e in ends]
            if len(ends) != 2 or not all(parts) or not any(e.endswith("?") for e in ends):
                self.problems.append(f"{where}: expected 'comp.output -> comp.input' with a '?' on an end")
                continue
            plain = " -> ".join(e.rstrip("?") for e in ends)
            if plain in out:
                out[out.index(plain)] = text
                continue
            unknown = [c for c, _ in parts if c not in connectors]
            if unknown:
                self.problems.append(f"{where}: no component '{unknown[0]}'" + _close(unknown[0], connectors))
                continue
            absent = [e for e, (c, v) in zip(ends, parts) if v not in connectors[c]]
            if not absent or not all(e.endswith("?") for e in absent):
                self.problems.append(f"{where}: not among the SSD's connections, yet its FMUs have "
                                     "both ends (or an absent end has no '?')")
                continue
            out.append(text)
        return out

    # -- parameters ---------------------------------------------------------------------------
    def _binding(self, binding, where: str, components: dict, owner: str | None) -> None:
        btype = binding.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            self.unsupported(f"parameter binding type '{btype}'", where)
            return
        if binding.get("sourceBase") == "component":
            self.unsupported("a parameter source inside the component (sourceBase=\"component\")", where)
            return
        sets = []
        if binding.get("source"):
            sets.extend(self._read_ssv(binding.get("source"), where))
        for pset in binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
            sets.append([(p.get("name"), _typed(p, "ssv"))
                         for p in pset.findall("ssv:Parameters/ssv:Parameter", NS)])
        mapping = self._mapping(binding, where)
        # SSP 1.0 and 2.0 (section 5, ParameterBinding): the prefix is prepended to every name of the
        # parameter source before name resolution and mapping
        prefix = binding.get("prefix") or ""
        for pset in sets:
            seen: dict[str, int] = {}
            for pname, _ in pset:
                seen[pname] = seen.get(pname, 0) + 1
            doubled = [f"'{n}' ({k} times)" for n, k in seen.items() if k > 1]
            if doubled:  # one of the values would win, silently
                self.problems.append(f"{where}: a parameter set gives parameter(s) more than once: "
                                     f"{', '.join(doubled[:5])}{', ...' if len(doubled) > 5 else ''}; give each once")
                continue
            for source_name, value_el in pset:
                source_name = prefix + source_name
                # with a mapping only the mapped values apply, under their mapped-to names (one may
                # map to several); without one every value applies under its own name
                targets = mapping.get(source_name, []) if mapping is not None else [(source_name, None)]
                for pname, transform in targets:
                    self._apply_value(components, owner, pname, value_el, transform, where)

    def _apply_value(self, components: dict, owner: str | None, pname: str, value_el, transform,
                     where: str) -> None:
        """One parameter value of a binding, transformed by its mapping entry, onto its component.
        Bindings apply in element order, the system's after the components' (section 5: a later
        binding at one level takes priority, a higher level over a lower)."""
        comp = owner
        if comp is None:  # a system's binding names "component.parameter"
            # the longest component name that prefixes it: a component name may hold dots
            comp = max((c for c in components if pname.startswith(c + ".")), key=len, default=None)
            rest = pname[len(comp) + 1:] if comp is not None else ""
            if comp is None and any(pname.startswith(c + ".") for c in self.refused):
                return  # its component's problem is already reported
            head = pname.partition(".")[0]
            if comp is None and "." in pname and _close(head, components):  # a typo, not the system's own
                self.problems.append(f"{where}: parameter '{pname}': no component '{head}'"
                                     + _close(head, components) + " (a system's binding names "
                                     "'component.parameter')")
                return
            if comp is None:
                self.unsupported(f"parameter '{pname}' for the system's own connectors "
                                 "(expected 'component.parameter')", where)
                return
            pname = rest
        value = self._value(value_el, f"{where}: parameter '{pname}'")
        if value is None:
            return
        if transform is not None:
            problem = transform_problem(transform, _value_type(value), f"{where}: parameter '{pname}'")
            if problem:
                self.problems.append(problem)
                return
            value = transform.apply(value)
        components[comp]["parameters"][pname] = value
        if value_el is not None and value_el.get("unit"):
            components[comp].setdefault("_units", {})[pname] = value_el.get("unit")

    def _read_ssv(self, source: str, where: str) -> list:
        path = self.resolve(source, where)
        if path is None:
            return []
        if not path.is_file():
            self.problems.append(f"{where}: parameter file '{source}' does not exist ({path})")
            return []
        root = parse_xml(path, f"{where}: {source}").getroot()
        problems = validated_as_1_0(root, "ParameterSet", source)
        if problems:
            self.problems.extend(f"{where}: {source} fails the SSP 1.0 schema: {p}" for p in problems)
            return []
        # read as an inline set is (fmpy's read_ssv knows neither SSP 2.0's types nor a value's unit for
        # every type)
        return [[(p.get("name"), _typed(p, "ssv")) for p in root.findall("ssv:Parameters/ssv:Parameter", NS)]]

    def _mapping(self, binding, where: str) -> dict[str, list] | None:
        """The binding's parameter mapping (inline, or an .ssm file): source name -> [(target name,
        its transformation or None)]; None when the binding has no mapping."""
        out: dict[str, list] | None = None
        for m in binding.findall("ssd:ParameterMapping", NS):
            out = {} if out is None else out
            if m.get("source"):
                path = self.resolve(m.get("source"), where)
                if path is None:
                    continue
                if not path.is_file():
                    self.problems.append(f"{where}: parameter mapping '{m.get('source')}' does not exist ({path})")
                    continue
                doc = parse_xml(path, f"{where}: {m.get('source')}").getroot()
                problems = validated_as_1_0(doc, "ParameterMapping", m.get("source"))
                if problems:
                    self.problems.extend(f"{where}: fails the SSP 1.0 schema: {p}" for p in problems)
                    continue
            else:
                doc = m.find("ssm:ParameterMapping", NS)
                if doc is None:
                    continue
            for entry in doc.findall("ssm:MappingEntry", NS):
                transform = None
                elements = [t for t in entry if isinstance(t.tag, str) and self.local(t).endswith("Transformation")]
                entry_where = f"{where}: mapping '{entry.get('source')}' -> '{entry.get('target')}'"
                if elements:
                    text = self._transform(elements[0], entry_where)
                    if text is None:
                        continue
                    transform = parse_transform(text, entry_where, self.problems)
                    if transform is not None and transform.kind == "enum":
                        self.unsupported("an EnumerationMappingTransformation of a parameter (SSV has no "
                                         "Enumeration values windquad reads)", entry_where)
                        continue
                out.setdefault(entry.get("source"), []).append((entry.get("target"), transform))
        return out

    def _value(self, el, where: str) -> Any:
        if el is None:
            self.problems.append(f"{where} has no value")
            return None
        kind, text = self.local(el), el.get("value")
        if kind == "Binary":
            self.unsupported(f"a {kind} value", where)
            return None
        if kind == "Enumeration":  # an item by name: its integer is known once the FMU is (_check_fmus)
            return _Item(text or "")
        try:
            if kind == "Real" or SSP2_TYPES.get(kind) == "Real":
                return float(text)
            if kind == "Integer" or SSP2_TYPES.get(kind) == "Integer":
                return int(text)
            if kind == "Boolean":
                if text not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                return text in ("true", "1")
            if kind == "String":
                return text
        except (TypeError, ValueError):
            self.problems.append(f"{where}: '{text}' is not a {kind} value")
            return None
        self.problems.append(f"{where}: value of unknown type {kind}")
        return None

    # -- experiment and master settings ---------------------------------------------------------
    def _experiment(self, root, system) -> tuple[dict, dict | None, dict]:
        master: dict[str, Any] = {}
        record = None
        multiples: dict[str, int] = {}
        exp = root.find("ssd:DefaultExperiment", NS)
        annotations = list(root.findall("ssd:Annotations/ssc:Annotation", NS)) \
            + list(system.findall("ssd:Annotations/ssc:Annotation", NS))
        if exp is not None:
            for attr, key in (("startTime", "start_time"), ("stopTime", "stop_time")):
                if exp.get(attr) is not None:
                    master[key] = float(exp.get(attr))
            annotations += list(exp.findall("ssd:Annotations/ssc:Annotation", NS))
        ours = [a for a in annotations if a.get("type") == MASTER_ANNOTATION]
        for a in annotations:
            if a.get("type") == OSP_ANNOTATION:
                fixed = a.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
                if fixed is not None and fixed.get("baseStepSize"):
                    master.setdefault("step", self._convert(fixed.get("baseStepSize"), float,
                                                             "OSP FixedStepAlgorithm baseStepSize"))
            elif a.get("type") == "org.openmodelica":  # OMSimulator: <oms:FixedStepMaster stepSize=...>
                for el in a.iter():
                    if isinstance(el.tag, str) and self.local(el) == "FixedStepMaster" and el.get("stepSize"):
                        master.setdefault("step", self._convert(el.get("stepSize"), float,
                                                                 "OMSimulator FixedStepMaster stepSize"))
        for a in ours:
            m = a.find("wq:Master", NS)
            if m is None:
                self.problems.append(f"{MASTER_ANNOTATION} annotation without a wq:Master element")
                continue
            where = f"{MASTER_ANNOTATION} annotation"
            self._strict(m, where)
            osp_step = master.get("step")
            if m.get("step") is not None and osp_step is not None and \
                    self._convert(m.get("step"), float, f"{where}: step") != osp_step:
                self.problems.append(f"{where}: step {m.get('step')} contradicts the OSP/OMSimulator base step "
                                     f"{osp_step:g} of the same file")
            for attr, key, kind in (("step", "step", float), ("algorithm", "algorithm", str),
                                    ("extrapolation", "extrapolation", str),
                                    ("divergenceLimit", "divergence_limit", float),
                                    ("errorEstimate", "error_estimate", str), ("errorOrder", "error_order", float),
                                    ("stepControl", "step_control", str), ("tolerance", "tolerance", float)):
                if m.get(attr) is not None:
                    master[key] = self._convert(m.get(attr), kind, f"{where}: {attr}")
            if m.get("errorSeries") is not None:
                master["error_series"] = m.get("errorSeries") == "true"
            step_parameters = [e.get("name") for e in m.findall("wq:StepParameter", NS)]
            if step_parameters:
                master["step_parameters"] = step_parameters
            error_variables = [e.get("name") for e in m.findall("wq:ErrorVariable", NS)]
            if error_variables:
                master["error_variables"] = error_variables
            order = [e.get("name") for e in m.findall("wq:Order/wq:Element", NS)]
            if order:
                master["order"] = order
            for e in m.findall("wq:StepMultiple", NS):
                multiples[e.get("element")] = self._convert(e.get("value"), int, f"{where}: StepMultiple")
            for e in m.findall("wq:RelativeTolerance", NS):
                text = e.get("value")
                self.tolerances[e.get("element")] = text if text == "none" else \
                    self._convert(text, float, f"{where}: RelativeTolerance")
            for e in m.findall("wq:Sampled", NS):
                if e.get("value") not in ("true", "false"):
                    self.problems.append(f"{where}: Sampled of '{e.get('element')}' must be true or false")
                self.sampled[e.get("element")] = e.get("value") == "true"
            self.optional += [e.get("name") or "" for e in m.findall("wq:OptionalConnection", NS)]
            names = [e.get("name") for e in m.findall("wq:Record", NS)]
            if names or m.get("recordInterval"):
                record = {"variables": names}
                if m.get("recordInterval"):
                    record["interval"] = self._convert(m.get("recordInterval"), float, f"{where}: recordInterval")
        return master, record, multiples

    def _convert(self, text, kind, where: str):
        try:
            return kind(text)
        except (TypeError, ValueError):
            self.problems.append(f"{where}: '{text}' is not {'a number' if kind is not str else 'text'}")
            return kind() if kind is not str else ""

    def _step_hints(self, system, master: dict, multiples: dict) -> None:
        """osp:StepSizeHint of a component (libcosim's, ecos's) as a step multiple, unless ours says."""
        step = master.get("step")
        for element in system.findall("ssd:Elements/ssd:Component", NS):
            for a in element.findall("ssd:Annotations/ssc:Annotation", NS):
                hint = a.find("osp:StepSizeHint", NS) if a.get("type") == OSP_ANNOTATION else None
                name = element.get("name") or ""
                if hint is None or name in multiples or not step:
                    continue
                ratio = float(hint.get("value")) / step
                if ratio < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
                    self.problems.append(f"component '{name}': osp:StepSizeHint {hint.get('value')} s is not a "
                                         f"whole multiple of the base step {step:g} s")
                elif round(ratio) > 1:
                    multiples[name] = round(ratio)

    # -- against the FMUs -----------------------------------------------------------------------
    def _check_fmus(self, components: dict, connectors: dict) -> None:
        for name, comp in components.items():
            try:
                fmu = unpack(comp["fmu"])
            except SystemDescriptionError as exc:
                self.problems.extend(f"component '{name}': {p}" for p in exc.problems)
                continue
            version = fmu.md.fmiVersion if fmu.md.fmiVersion in ("1.0", "2.0") else "3.0"
            comp["_version"] = comp["fmi_version"] = version
            have = fmu.variables
            for cname, (kind, ctype, unit) in comp["_connectors"].items():
                where = f"component '{name}' connector '{cname}'"
                var = have.get(cname)
                if var is None:
                    self.problems.append(f"{where}: {fmu.path.name} has no variable '{cname}'" + _close(cname, have))
                    continue
                if kind in ("input", "output", "parameter") and var.causality != kind and not (
                        kind == "parameter" and var.causality in ("parameter", "calculatedParameter", "input")):
                    self.problems.append(f"{where} is {with_article(kind)};"
                                       f" in {fmu.path.name} '{cname}' is {with_article(var.causality)}")
                if ctype in _FMU_TYPE_OF and var.type not in _FMU_TYPE_OF[ctype]:
                    self.problems.append(f"{where} is {ctype}; in {fmu.path.name} '{cname}' is {var.type}")
                if not self._same_unit(unit, var.unit):
                    self.problems.append(f"{where} has unit '{unit}'; {fmu.path.name} declares '{var.unit}' "
                                         "(unit conversion is not supported)")
            for pname, value in comp["parameters"].items():
                if isinstance(value, _Item):
                    comp["parameters"][pname] = self._item_value(name, pname, value, have.get(pname), fmu.path.name)
            for pname, unit in comp.pop("_units", {}).items():
                var = have.get(pname)
                if var is not None and not self._same_unit(unit, var.unit):
                    self.problems.append(f"component '{name}' parameter '{pname}' has unit '{unit}'; "
                                         f"{fmu.path.name} declares '{var.unit}' (unit conversion is not supported)")


    def _item_value(self, comp: str, pname: str, item: "_Item", var, fmu: str) -> int | None:
        """An ssv:Enumeration value (an item's name) as the integer of that item of the FMU's enumeration."""
        where = f"component '{comp}' parameter '{pname}'"
        if var is None:
            self.problems.append(f"{where}: {fmu} has no variable '{pname}'")
            return None
        items = {i.name: int(i.value) for i in getattr(getattr(var, "declaredType", None), "items", None) or ()}
        if var.type != "Enumeration":
            self.problems.append(f"{where}: an Enumeration value ('{item.name}'); in {fmu} '{pname}' is {var.type}")
        elif item.name not in items:
            self.problems.append(f"{where}: '{item.name}' is not an item of its enumeration in {fmu} "
                                 f"(its items: {', '.join(items)})")
        return items.get(item.name)


class _Item:
    """An ssv:Enumeration value: an item of the FMU's enumeration, by name."""

    def __init__(self, name: str):
        self.name = name


def _value_type(value) -> str:
    """The FMI 2.0 type name of a parameter value read from an SSV (for a transformation's check)."""
    if isinstance(value, _Item):
        return "Enumeration"
    return "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else \
        "Real" if isinstance(value, float) else "String"


def _typed(element, prefix: str):
    """The type child (Real, Integer, ...) of a connector (ssc:) or parameter (ssv:), or None."""
    return next((t for t in element if isinstance(t.tag, str) and etree.QName(t).namespace == NS[prefix]
                 and etree.QName(t).localname in _TYPES), None)


def _as_definition(base):
    return None if base is None else (base[0], base[1], 0.0)


def _close(name: str, choices) -> str:
    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def read_ssp(path: Path | str) -> dict:
    """The system of an SSP as the dict the TOML reader produces (FMU paths absolute)."""
    return _Reader(Path(path)).read()
