"""What a campaign keeps in memory of each finished run while it runs: the fields the
results table and the counts read, not the whole journal entry (which is on disk).

A journal entry as a worker sends it is a dict of some 70 keys, each key a string of its
own (unpickled per run), its system description or values and a copy of the [metrics]
settings beside: some 7 kB of Python objects per run, which a 100,000-run campaign held
until its end (BENCHMARKS.md, "Metrics-only campaigns"). A KeptEntry holds the values of
a fixed set of keys in one tuple, the keys shared by every run of the campaign."""

from __future__ import annotations

from itertools import repeat
from typing import Any, Iterable, Iterator, Mapping

_ABSENT = object()  # a key the entry did not have (get() gives the default, as a dict's would)
_SHARED = (str, dict, list)  # the values equal ones of which are kept once (the run id: never equal)
MAX_TEXTS = 10_000


class KeptFields:
    """The keys an experiment's runs keep (runs.parquet's bookkeeping and metrics, and the status)."""

    def __init__(self, keys: Iterable[str]) -> None:
        self.keys = tuple(dict.fromkeys(("run_id", "status", *keys)))
        self.index = {k: i for i, k in enumerate(self.keys)}
        self._texts: dict[str, str] = {}  # equal texts (status, loop, notes) kept once
        self._objects: list = []  # equal tables and lists (overrides, metric settings) kept once

    def keep(self, entry: Mapping[str, Any]) -> "KeptEntry":
        run_id, *values = map(entry.get, self.keys, repeat(_ABSENT))  # (in C: a resume keeps 100,000 lines)
        return KeptEntry(self, (run_id, *(self._share(v) if v.__class__ in _SHARED else v for v in values)))

    def _share(self, value):
        if value.__class__ is str:  # (a run's own message: kept as it is once the table is full)
            known = self._texts.get(value)
            if known is None and len(value) <= 1000 and len(self._texts) < MAX_TEXTS:
                known = self._texts[value] = value
            return value if known is None else known
        for known in self._objects:  # a campaign's few overrides and [metrics] settings
            if known == value:
                return known
        if len(self._objects) < 8:
            self._objects.append(value)
        return value


class KeptEntry(Mapping):
    """A finished run's kept fields, read as a (read-only) journal entry."""

    __slots__ = ("_fields", "_values")

    def __init__(self, fields: KeptFields, values: tuple) -> None:
        self._fields, self._values = fields, values

    def __getitem__(self, key: str) -> Any:
        i = self._fields.index.get(key)
        if i is None or self._values[i] is _ABSENT:
            raise KeyError(key)
        return self._values[i]

    def __iter__(self) -> Iterator[str]:
        return (k for k, v in zip(self._fields.keys, self._values) if v is not _ABSENT)

    def __len__(self) -> int:
        return sum(v is not _ABSENT for v in self._values)
