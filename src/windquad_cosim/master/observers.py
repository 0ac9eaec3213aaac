"""Observers only read the simulation; the Recorder keeps chosen variables at
an output interval in columnar numpy buffers and hands them out as a pyarrow
Table (one call from pandas)."""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np
import pyarrow as pa


class SimulationView(Protocol):
    """What an observer may read of a running simulation (execution.Simulation is one)."""

    @property
    def time(self) -> float: ...
    step_index: int

    def reader(self, names: list[str]) -> Callable[[np.ndarray], None]: ...


class Observer:
    """Called after initialisation and after every base step."""

    def initialized(self, sim: SimulationView) -> None: ...

    def stepped(self, sim: SimulationView) -> None: ...

    def finished(self, sim: SimulationView) -> None:
        """Called when an FMU ended the run off the output interval (its final state)."""


class Recorder(Observer):
    """Records `names` every `every` base steps (and at the start)."""

    def __init__(self, names: list[str], every: int, expected_rows: int = 1024):
        self.names = list(names)
        self.every = every
        self._rows = max(expected_rows, 1)
        self._data = np.empty((self._rows, len(self.names) + 1))
        self._n = 0
        self._read = None

    @property
    def started(self) -> bool:
        """Whether the simulation has been initialised with this recorder, so
        that it holds at least the initial row (a run refused before has none)."""
        return self._read is not None

    def initialized(self, sim: SimulationView) -> None:
        self._read = sim.reader(self.names)
        self._n = 0
        self._append(sim)

    def stepped(self, sim: SimulationView) -> None:
        if sim.step_index % self.every == 0:
            self._append(sim)

    def finished(self, sim: SimulationView) -> None:
        if self._read is not None:
            self._append(sim)

    def _append(self, sim: SimulationView) -> None:
        if self._n == self._rows:
            self._rows *= 2
            self._data = np.resize(self._data, (self._rows, self._data.shape[1]))
        row = self._data[self._n]
        row[0] = sim.time
        self._read(row[1:])
        self._n += 1

    def table(self, metadata: dict[str, str] | None = None) -> pa.Table:
        data = self._data[: self._n]
        columns = {"time": data[:, 0]}
        for i, name in enumerate(self.names, start=1):
            columns[name] = data[:, i].copy()
        return pa.table(columns, metadata=metadata)
