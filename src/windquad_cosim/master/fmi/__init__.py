"""The component layer over fmpy: one FMU instance (FMI 2.0 and 3.0), the FMI types as the master
handles them, the archive checks made before anything is extracted, and crash isolation.

May import: `windquad_cosim.errors`, `windquad_cosim.scratch`, `windquad_cosim.paths`, fmpy, numpy.
Nothing else of the master: the other rooms build on this one."""

from .archive import check_archive, check_zip
from .capabilities import capability
from .component import REAL_TYPES, Component, InstancePool, UnpackedFmu, fmu_tolerance, refusal_of, unpack
from .crash import ProcessCrashed, run_located
from .types import FmiType, fmi_type

__all__ = [
    "Component", "FmiType", "InstancePool", "ProcessCrashed", "REAL_TYPES", "UnpackedFmu", "capability",
    "check_archive", "check_zip", "fmi_type", "fmu_tolerance", "refusal_of", "run_located", "unpack",
]
