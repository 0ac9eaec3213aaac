"""The co-simulation master: system descriptions, the FMU component layer, the
interface check and role contracts, the Gauss-Seidel ordering, the algorithms, the
execution and its observers.

This is the one documented import place of the public Python API:

    from windquad_cosim.master import load_system, Simulation

May import: `windquad_cosim.errors`, `windquad_cosim.paths`, fmpy, numpy, pyarrow.
Never the campaign, study, bench or cli layers, nor `fmubuild`."""

from .algorithm import Algorithm, GaussSeidel, Jacobi
from .execution import Manipulator, ScheduledSet, Simulation, simulate
from .observers import Observer, Recorder
from .system import ComponentSpec, Connection, MasterSettings, SystemSpec, load_system, parse_system

__all__ = [
    "Algorithm", "ComponentSpec", "Connection", "GaussSeidel", "Jacobi", "Manipulator", "MasterSettings", "Observer",
    "Recorder", "ScheduledSet", "Simulation", "SystemSpec", "load_system", "parse_system", "simulate",
]
