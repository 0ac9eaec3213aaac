"""The co-simulation capability flags an FMU declares (canHandleVariableCommunicationStepSize,
canBeInstantiatedOnlyOncePerProcess, ...). fmpy reads them for FMI 2.0 and 3.0; for FMI 1.0 it
leaves every flag at its default, so they are read here from the 1.0 modelDescription's
Implementation/CoSimulation_*/Capabilities element."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from .component import UnpackedFmu


def capability(fmu: UnpackedFmu, name: str) -> bool:
    """Whether the FMU declares the co-simulation capability `name` true (false when absent: the
    default of every such flag in FMI 1.0, 2.0 and 3.0)."""
    if fmu.md.fmiVersion == "1.0":
        return _fmi1_capabilities(str(Path(fmu.directory) / "modelDescription.xml")).get(name) in ("true", "1")
    return bool(getattr(fmu.md.coSimulation, name, False)) if fmu.md.coSimulation is not None else False


@lru_cache(maxsize=256)
def _fmi1_capabilities(path: str) -> dict[str, str]:
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    root = etree.parse(path, parser).getroot()  # bounded before, when the FMU was unpacked (xml_limits.py)
    found = root.find("Implementation/*/Capabilities")
    return dict(found.attrib) if found is not None else {}
