"""What a campaign keeps in memory of each finished run while it runs: the fields the
results table and the counts read, not the whole journal entry (which is on disk).

A journal entry as a worker sends it is a dict of some 70 keys, each key a string of its
own (unpickled per run), its system description or values and a copy of the [metrics]
settings beside: some 7 kB of Python objects per run, which a 100,000-run campaign held
until its end (BENCHMARKS.md, "Metrics-only campaigns"). A KeptEntry holds the values of
a fixed set of keys in one tuple, the keys shared by every run of the campaign."""

from __future__ import annotations

from typing import Any, Iterable, Iterator, Mapping

_ABSENT = object()  # a key the entry did not have (get() gives the default, as a dict's would)


class KeptFields:
    """The keys an experiment's runs keep (runs.parquet's bookkeeping and metrics, and the status)."""

    def __init__(self, keys: Iterable[str]) -> None:
        self.keys = tuple(dict.fromkeys(("run_id", "status", *keys)))
        self.index = {k: i for i, k in enumerate(self.keys)}
        self._shared: dict[str, Any] = {}  # equal non-numbers (overrides, loop, status) kept once

    def keep(self, entry: Mapping[str, Any]) -> "KeptEntry":
        values = []
        for k in self.keys:
            v = entry.get(k, _ABSENT)
            if isinstance(v, (str, dict, list)):
                v = self._share(v)
            values.append(v)
        return KeptEntry(self, tuple(values))

    def _share(self, value):
        key = value if isinstance(value, str) else repr(value)
        if len(key) > 1000:  # a long message: seldom the same, not worth a table entry
            return value
        return self._shared.setdefault(key, value)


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
