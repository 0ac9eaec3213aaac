"""What the SSP reader and writer share: the SSP 1.0 namespaces, the project's
own annotation, validation against the SSP XSD schemas that fmpy ships
(fmpy/ssp/schema), and SI base units of unit names such as "m/s2" or "N.m".

The XML is parsed without network access, DTDs or entity expansion: an SSD is
data from someone else."""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

from lxml import etree

from ...errors import SystemDescriptionError
from ..fmi.xml_limits import check_declared

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
SSB = "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
WQ = "urn:windquad:ssp:master:1"          # the project's own annotation content
NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "ssm": SSM, "ssb": SSB, "osp": OSP, "wq": WQ}

MASTER_ANNOTATION = "com.windquad.master"   # algorithm, step, step multiples, extrapolation, recording
OSP_ANNOTATION = "com.opensimulationplatform"  # libcosim's and ecos's: base step, step size hints
SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"

_SCHEMAS = {"SystemStructureDescription": "SystemStructureDescription.xsd",
            "ParameterSet": "SystemStructureParameterValues.xsd",
            "ParameterMapping": "SystemStructureParameterMapping.xsd"}


def parse_xml(path: Path, where: str) -> etree._ElementTree:
    """An XML file, parsed safely; a malformed one is a SystemDescriptionError."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False)
    check_declared(Path(path), where)  # what it declares is bounded before a tree is built (fmi/xml_limits.py)
    try:
        return etree.parse(str(path), parser)
    except OSError as exc:
        raise SystemDescriptionError([f"{where} cannot be read: {exc}"]) from None
    except etree.XMLSyntaxError as exc:
        raise SystemDescriptionError([f"{where} is not well-formed XML: {exc}"]) from None


@lru_cache(maxsize=None)
def _schema(kind: str) -> etree.XMLSchema:
    import fmpy.ssp
    return etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / _SCHEMAS[kind]))


def schema_problems(root: etree._Element, kind: str, where: str) -> list[str]:
    """Where the document departs from the SSP schema (empty: valid)."""
    schema = _schema(kind)
    if schema.validate(root):
        return []
    return [f"{where} line {e.line}: {e.message}" for e in list(schema.error_log)[:20]]


def validated_as_1_0(root: etree._Element, kind: str, where: str) -> list[str]:
    """schema_problems against the SSP 1.0 schema. fmpy ships no SSP 2.0 schema: a
    document of version 2.x (OMSimulator writes them) is checked as 1.0, its
    version read as "1.0", so a 2.0-only element is reported, never skipped."""
    version = root.get("version") or ""
    if version.startswith("2."):
        import copy
        root = copy.deepcopy(root)
        root.set("version", "1.0")
        for el in root.iter():  # 2.0's typed connectors and values are checked as their 1.0 kind
            if isinstance(el.tag, str) and etree.QName(el).namespace in (SSC, SSV) \
                    and etree.QName(el).localname in SSP2_TYPES:
                el.tag = f"{{{etree.QName(el).namespace}}}{SSP2_TYPES[etree.QName(el).localname]}"
    return schema_problems(root, kind, where)


# SSP 2.0's connector and parameter types over 1.0's Real and Integer
SSP2_TYPES = {"Float64": "Real", "Float32": "Real", **{t: "Integer" for t in (
    "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")}}


# -- SI base units of a unit name -------------------------------------------------------
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_DERIVED = {  # symbol: (exponents over BASE, factor)
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0), "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0), "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "Hz": ({"s": -1}, 1.0), "g": ({"kg": 1}, 1e-3), "km": ({"m": 1}, 1e3), "mm": ({"m": 1}, 1e-3),
    "cm": ({"m": 1}, 1e-2), "min": ({"s": 1}, 60.0), "h": ({"s": 1}, 3600.0),
    "deg": ({"rad": 1}, 0.017453292519943295), "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0),
}
_TOKEN = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


def base_unit(name: str) -> tuple[dict[str, int], float] | None:
    """The exponents over the SI base units and the factor of a unit name written
    as FMI does ("m/s2", "N.m", "kg.m2", "1/s"); None when it is not understood."""
    if name in ("", "1", "-"):
        return {}, 1.0
    numerator, *denominators = name.split("/")
    exps: dict[str, int] = {}
    factor = 1.0
    for part, sign in [(numerator, 1)] + [(d, -1) for d in denominators]:
        for token in part.split("."):
            if token == "1":
                continue
            m = _TOKEN.match(token)
            if m is None:
                return None
            symbol, power = m[1], int(m[2] or 1) * sign
            if symbol in BASE:
                sub, f = {symbol: 1}, 1.0
            elif symbol in _DERIVED:
                sub, f = _DERIVED[symbol]
            else:
                return None
            for k, e in sub.items():
                exps[k] = exps.get(k, 0) + e * power
            factor *= f ** power
    return {k: e for k, e in exps.items() if e}, factor
