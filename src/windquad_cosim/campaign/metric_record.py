"""What a metrics-only run ([campaign] series = false) records: only the columns its
metrics read, not every `[record] variables` entry. Its series never leaves the worker,
so a column no metric reads would only cost memory and time.

The columns come from the metrics' own declarations: metrics.NEEDS (each quadrotor
metric's inputs), metrics.SAMPLED (the controller's every-sample statistics that replace
some of them), the [metrics] extra variables (extra_metrics.py) and, with the co-simulation
error estimate, the columns it summarises (metrics.ESTIMATE_NEEDS). The run table's other
columns (values, bookkeeping) come from the run itself, not from its series. An entry of
[record] that a metric reads but the system does not have stays as written ("comp.var?"
is NaN where the FMU lacks it), so the metrics and their notes are those of the whole
recording."""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

from .extra_metrics import parse_extras
from .metrics import ESTIMATE_NEEDS, NEEDS, SAMPLED

if TYPE_CHECKING:
    from ..master.system import SystemSpec

QUADROTOR_COLUMNS = frozenset(c for needs in (*NEEDS.values(), *SAMPLED.values()) for c in needs)


def metric_columns(metric_settings: dict, estimate: bool = False) -> frozenset[str]:
    """The recorded columns (comp.var) the metrics of an experiment's [metrics] read."""
    extra = {m.variable for m in parse_extras(metric_settings.get("extra") or [])}
    return QUADROTOR_COLUMNS | extra | (frozenset(ESTIMATE_NEEDS) if estimate else frozenset())


def _read(text: str, columns: frozenset[str]) -> bool:
    """Whether a recorded entry gives a column the metrics read (an array entry gives comp.var[i])."""
    return text in columns or any(c.startswith(text + "[") for c in columns)


def metrics_spec(spec: "SystemSpec", metric_settings: dict) -> "SystemSpec":
    """spec recording only what its metrics read (a copy; spec is unchanged)."""
    columns = metric_columns(metric_settings, estimate=spec.master.error_estimate != "none")
    out = copy.copy(spec)
    out.record = [e for e in spec.record if _read(str(e), columns)]
    return out
