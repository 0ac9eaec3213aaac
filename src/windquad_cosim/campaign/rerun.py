"""Reproducing one stored run of a campaign from its row and journal alone
(`windquad rerun RESULTS_DIR RUN_ID`).

The journal entry (runs/<run_id>.json) holds the run's resolved system
description (or, for a journal written before it did, the timeseries file's
`windquad.system` metadata does); runs.parquet's row holds every effective
value and each FMU's sha256. Before anything runs, the FMUs the description
names must have the sha256 of the row and the description must give every
value of the row: otherwise the run cannot be the same and the rerun says
which FMU or value differs. The run is then executed as a campaign worker
executes it (run_task.execute_run) into a new file, and compared exactly with
the stored series: every column, every value, bit for bit (NaN included)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import CampaignError, SystemDescriptionError
from ..master.execution import effective_values, read_provenance, setting_values
from ..master.fmi import unpack
from ..master.system import endpoint_text, parse_system
from .experiment import system_of_values
from .journal_lines import find_line
from .results_folder import ResultsFolder
from .run_task import RunTask
from .thread_supervisors import stop_thread_supervisor, supervised_run

RERUNS = "reruns"  # RESULTS_DIR/reruns/<run_id>.parquet: where a rerun goes by default


@dataclass
class RerunResult:
    run_id: str
    out: Path                       # the new series
    stored: Path | None             # the stored series it was compared with (None: there is none)
    status: str                     # how the rerun ended
    differences: list[str] = field(default_factory=list)  # empty: identical
    message: str = ""               # why the rerun ended as it did (empty when completed)

    @property
    def identical(self) -> bool | None:
        """Whether the rerun's series equals the stored one exactly (None: nothing to compare)."""
        return None if self.stored is None else not self.differences


def find_run(results_dir: Path, run_id: str) -> dict[str, Any]:
    """The row of runs.parquet of run_id (a unique prefix will do), checked against its journal."""
    return ResultsFolder.open(results_dir).row(run_id)


def default_rerun_path(results_dir: Path, run_id: str) -> Path:
    """RESULTS_DIR/reruns/<run_id>.parquet, or .2, .3, ... when taken: never an existing file."""
    folder = Path(results_dir) / RERUNS
    path, n = folder / f"{run_id}.parquet", 1
    while path.exists():
        n += 1
        path = folder / f"{run_id}.{n}.parquet"
    return path


def _system_of(folder: ResultsFolder, run_id: str, stored: Path | None) -> tuple[dict, dict]:
    """(the run's system description, its journal entry)."""
    entry = folder.entry(run_id) or find_line(folder.journal_dir, run_id) or {}  # a metrics-only line journal
    system = entry.get("system")
    if system is None and isinstance(entry.get("values"), dict):
        data = folder.manifest().get("experiment_data")  # ResultsError when the manifest is damaged
        system = system_of_values(data, entry["values"]) if isinstance(data, dict) else None
    if system is None and stored is not None:
        system = read_provenance(folder.series_schema(run_id)).get("system")
    if not isinstance(system, dict):
        raise CampaignError(f"run {run_id}: neither its journal ({folder.entry_path(run_id)}) nor its series holds "
                            "the run's system description (written by an older windquad): it cannot be rerun from "
                            "its results; run the campaign again")
    return system, entry


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, (list, dict)):
        a = json.dumps(a, sort_keys=True, default=str)
    return a == b or (isinstance(a, (int, float)) and isinstance(b, (int, float)) and float(a) == float(b))


def check_reproducible(spec, row: dict[str, Any]) -> list[str]:
    """What keeps a run from being the run of row: an FMU whose sha256 is not the
    row's, a value the description gives otherwise than the row."""
    problems = []
    fmus = {}
    for name, comp in spec.components.items():
        fmus[name] = unpack(comp.fmu)
        want = row.get(endpoint_text(name, "fmu_sha256"))
        if want is not None and fmus[name].sha256 != want:
            problems.append(f"{name}: {comp.fmu} has sha256 {fmus[name].sha256[:16]}..., the run's FMU had "
                            f"{want[:16]}... (rebuilt or changed since the run)")
    if problems:
        return problems
    values = {**effective_values(spec, fmus), **setting_values(spec)}
    for key, value in values.items():
        if key in row and not _same(value, row[key]):
            problems.append(f"{key}: the description gives {value!r}, the run's row {row[key]!r}")
    return problems


def series_differences(new: pa.Table, stored: pa.Table) -> list[str]:
    """How two recorded series differ, exactly: columns, rows, and every value
    compared bit for bit (a float's bits, so NaN equals NaN and 0.0 is not -0.0)."""
    out = []
    if new.column_names != stored.column_names:
        out.append(f"columns differ: {new.column_names} vs {stored.column_names}")
        return out
    if new.num_rows != stored.num_rows:
        out.append(f"{new.num_rows} rows vs {stored.num_rows} stored")
        return out
    for name in new.column_names:
        a, b = new.column(name), stored.column(name)
        if a.type != b.type:
            out.append(f"{name}: type {a.type} vs {b.type}")
        elif pa.types.is_floating(a.type):
            x, y = a.to_numpy(), b.to_numpy()
            bad = np.nonzero(x.view(np.int64) != y.view(np.int64))[0]
            if bad.size:
                i = int(bad[0])
                out.append(f"{name}: {bad.size} values differ, first at row {i}: {x[i]!r} vs {y[i]!r}")
        elif not a.equals(b):
            out.append(f"{name}: values differ")
    return out


def _check_target(results_dir: Path, target: Path, run_id: str) -> None:
    """A rerun writes outside the campaign's results, or into its reruns/ folder, never over
    what the campaign wrote (its series, runs.parquet, the journal), and never through a link."""
    folder = results_dir.resolve()
    reruns = results_dir / "reruns"
    if reruns.is_symlink():
        raise CampaignError(f"{reruns} is a link; a rerun writes into the results folder only: remove the link")
    where = target.parent.resolve() / target.name
    try:
        inside = where.relative_to(folder)
    except ValueError:
        return  # the user's own file elsewhere
    if inside.parts[:1] != ("reruns",) or len(inside.parts) != 2:
        raise CampaignError(f"{target} is inside the results folder {results_dir}: a rerun never writes over what "
                            f"the campaign wrote (run {run_id}); write to {reruns}/ or outside the folder")


def campaign_timeout(folder: ResultsFolder) -> float | None:
    """The run timeout the campaign ran with (manifest.json: the latest invocation that had one), if any."""
    manifest = folder.manifest()
    invocations = manifest.get("invocations") if isinstance(manifest.get("invocations"), list) else []
    for record in [manifest, *reversed([i for i in invocations if isinstance(i, dict)])]:
        value = record.get("run_timeout_s")
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
            return float(value)
    return None


def rerun(results_dir: Path | str, run_id: str, out: Path | str | None = None,
          timeout: float | None = None) -> RerunResult:
    """Run one stored run again (see the module docstring) into `out` (a file, or
    a folder that gets <run_id>.parquet; default: default_rerun_path), never over
    the stored series, and compare it with the stored series. It runs in a supervised
    worker process, within `timeout` seconds (default: the campaign's run timeout; none
    when the campaign had none)."""
    folder = ResultsFolder.open(results_dir)
    results_dir = folder.path
    row = folder.row(run_id)
    run_id = str(row["run_id"])
    stored = folder.check_series(run_id) if folder.promises_series(run_id) else None  # (lost: refused)
    if out is None:
        target = default_rerun_path(results_dir, run_id)
    else:
        target = Path(out)
        if target.is_dir() or str(out).endswith(("/", "\\")):
            target = target / f"{run_id}.parquet"
    _check_target(results_dir, target, run_id)
    system, entry = _system_of(folder, run_id, stored)
    source = f"{results_dir} run {run_id}"
    spec = parse_system(system, source)
    problems = check_reproducible(spec, row)
    if problems:
        raise SystemDescriptionError(problems, f"{source} cannot be reproduced")
    task = RunTask(run_id=run_id, index=int(row.get("index") or 0), data=system, source=source,
                   timeseries=str(target), metrics=dict(entry.get("metric_settings") or {}),
                   overrides=dict(entry.get("overrides") or json.loads(row.get("overrides") or "{}")))
    limit = timeout if timeout is not None else campaign_timeout(folder)
    try:
        result = supervised_run(task, limit)
    finally:
        stop_thread_supervisor()  # its worker and scratch folder go with it
    if not target.is_file():
        raise CampaignError(f"run {run_id} ended {result.status} without a series: {result.message}")
    diffs = series_differences(pq.read_table(target), folder.series(run_id)) if stored is not None else []
    return RerunResult(run_id=run_id, out=target, stored=stored, status=result.status, differences=diffs,
                       message=result.message)
