"""Running a campaign: the runner plans what is left to run, hands it to an executor (local
worker processes or a Dask cluster, executors.py), journals each run as it comes back and
writes the tables, into results/<campaign>/:

    runs.parquet         one row per run: bookkeeping, every effective value (every parameter
                         of every component, comp.param), the master settings (master.X,
                         record.interval, comp.step_multiple), the FMUs (comp.fmu,
                         comp.fmu_sha256), the command line's overrides (JSON), the metrics;
                         each column's unit and meaning in its field metadata
    timeseries/          one Parquet file per run (a dataset with a run_id column), with
                         units as field metadata and the run's provenance as schema metadata
    manifest.json        the experiment as run, FMU sha256s, versions, git revision, host, and
                         `invocations`: every command that worked on the folder, appended
    runs/<run_id>.json   the journal: a finished run's row and its system description,
                         written the moment it finishes

Every file is written atomically, so killing the campaign at any moment loses
no finished run; the same command again runs only what has no journal entry."""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import json
import math
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import pyarrow as pa

from ..errors import CampaignError, ExitReason, ProjectNotFoundError, ResultsError, WorkerStartError
from ..master.execution import package_versions
from ..master.fmi import unpack
from ..master.system import endpoint_text, split_endpoint
from ..paths import project_root
from ..scratch import remove_orphans
from .executors import Executor, open_executor
from .experiment import Experiment, Run
from .extra_metrics import extra_names, parse_extras
from .folder import LOCK_NAME, move, remove
from .journal_lines import PATTERN as LINES_PATTERN
from .journal_lines import Damaged, LineJournal, read_lines, said_damaged
from .kept_entries import KeptFields
from .metrics import ESTIMATE_NAMES, METRIC_BY_NAME, METRIC_NAMES
from .options import CampaignOptions
from .results_folder import METRIC_SEAL, ResultsFolder, metric_seal
from .results_io import file_sha256, parquet_intact
from .run_task import RunTask
from .supervisor import START_HINT

BOOKKEEPING = ("run_id", "index", "status", "message", "replicate", "wall_time_s", "setup_s", "init_s", "step_s",
               "write_s", "estimate_s", "adaptive_steps", "adaptive_rejected", "adaptive_at_minimum",
               "coupling_iterations", "coupling_iterations_max", "coupling_residual", "coupling_redone",
               "reused", "loop", "notes")  # reused: the run's FMU instances were reset, not loaded

# unit and meaning of the columns of runs.parquet that are not values or metrics
BOOKKEEPING_FIELDS = {
    "run_id": ("-", "the run's id: a content hash of its FMUs, values, connections, master settings and recording"),
    "index": ("-", "the run's position in the experiment's design"),
    "status": ("-", "how the run ended: completed, terminated, diverged, discarded, error, invalid, crashed, "
                    "timeout, out_of_memory or not_converged"),
    "message": ("-", "why the run ended as it did (empty when completed)"),
    "replicate": ("-", "the replicate number of the design point (0 without replicates)"),
    "wall_time_s": ("s", "wall-clock time of the run, set-up to written series"),
    "setup_s": ("s", "wall-clock time to load (or reset) the FMUs and set their values"),
    "init_s": ("s", "wall-clock time of the initialisation mode"),
    "step_s": ("s", "wall-clock time of the stepping"),
    "write_s": ("s", "wall-clock time to measure the metrics and write the series"),
    "estimate_s": ("s", "wall-clock time of the error estimate's second pass at half the step (NaN without "
                        "master.error_estimate); wall_time_s includes it, so its cost as a ratio of the plain "
                        "run is estimate_s / (wall_time_s - estimate_s)"),
    "adaptive_steps": ("-", "master.step_control = adaptive: the steps the run accepted (NaN for a fixed step)"),
    "adaptive_rejected": ("-", "master.step_control = adaptive: the steps it rejected and took again at half"),
    "adaptive_at_minimum": ("-", "master.step_control = adaptive: the steps accepted at the minimum step with a "
                                 "local error beyond master.tolerance (0: the tolerance was met everywhere)"),
    "coupling_iterations": ("-", "master.coupling = iterative: the iterations of the algebraic loops over the run "
                                 "(NaN without a loop solved; docs/algebraic-loops.md)"),
    "coupling_iterations_max": ("-", "master.coupling = iterative: the most iterations one communication point took"),
    "coupling_residual": ("-", "master.coupling = iterative: the largest final residual of a communication point, "
                               "max |r| / (1 + |tear value|)"),
    "coupling_redone": ("-", "master.coupling_scope = step: the steps redone from saved FMU states"),
    "reused": ("-", "whether the run's FMU instances were reset from an earlier run instead of loaded"),
    "loop": ("-", "the stepping loop that ran the run: native (the C kernel) or python (master.kernel, and why "
                  "not native: the journal's loop_reason)"),
    "notes": ("-", "why the metrics that are NaN are NaN: a column the run did not record (an output its "
                   "controller does not have), a wind estimate constant over the whole run (counted as no "
                   "estimate), or a settling that never happened; and, for a controller without a tau_max, which "
                   "tau_max saturation_fraction counts against"),
    "overrides": ("-", "the command line's --set values of the invocation that ran the run, as JSON"),
}
FMU_FIELDS = {"fmu": "the component's FMU file (relative to the project when inside it)",
              "fmu_sha256": "the sha256 of the component's FMU file"}


@dataclass
class CampaignResult:
    directory: Path
    total: int
    ran: int
    skipped: int
    counts: dict[str, int] = field(default_factory=dict)


def task_of(run: Run, exp: Experiment, directory: Path) -> RunTask:
    return RunTask(run_id=run.run_id, index=run.index, data=run.data, source=f"{exp.source} run {run.index}",
                   timeseries=str(directory / "timeseries" / f"{run.run_id}.parquet"),
                   metrics=asdict(exp.metric_settings), overrides=dict(exp.overrides),
                   check_key=run.check_key, fmu_sha256=dict(run.fmu_sha256), provenance=_provenance(exp),
                   series=exp.series)


def _provenance(exp: Experiment) -> dict[str, Any]:
    """What a run's series records of the controller replaced (--controller) and the Python sources built."""
    return {**({"controller": exp.controller.record()} if exp.controller is not None else {}),
            **({"sources": exp.sources} if exp.sources else {})}


def read_journal(directory: Path, keys: Iterable[str] | None = None) -> dict[str, dict]:
    """Every run's journal entry: a metrics-only campaign's lines (journal_lines.py), then the files.
    With `keys`, of each line only those (kept_entries.py: 100,000 whole lines held some 1.4 GB)."""
    damaged: list[Damaged] = []
    fields = KeptFields(keys) if keys is not None else None
    entries = {e["run_id"]: fields.keep(e) if fields is not None else e
               for e in read_lines(directory / "runs", damaged)}
    entries.update(ResultsFolder(directory).journal())
    said_damaged(directory, damaged, entries)
    return entries


def run_values(run: Run) -> dict[str, Any]:
    """Every effective value of a run: every parameter of every component as its
    FMU gets it (the start value where nothing sets it), then the master
    settings, the recording interval and the step multiples."""
    return run.effective_values()


def kept_keys(exp: Experiment) -> tuple[str, ...]:
    """What _row reads of a journal entry: what a campaign keeps in memory of each finished run."""
    return (*BOOKKEEPING, "overrides", *METRIC_NAMES, *ESTIMATE_NAMES, *extra_names(exp.metric_settings.extra))


def _row(run: Run, entry: dict, exp: Experiment) -> dict:
    row = {k: entry.get(k) for k in BOOKKEEPING}
    row.update(run_id=run.run_id, index=run.index, replicate=run.replicate)
    values = run_values(run)
    for key in exp.swept:  # the design's keys first, as the FMU got them
        row[key] = values.get(key, run.values.get(key))
    row.update(values)
    for name, fmu in run.fmu_paths.items():
        row[endpoint_text(name, "fmu")] = _display_path(fmu)
        row[endpoint_text(name, "fmu_sha256")] = run.fmu_sha256[name]
    row["overrides"] = json.dumps(entry.get("overrides", exp.overrides), sort_keys=True, default=str)
    for name in METRIC_NAMES + ESTIMATE_NAMES + extra_names(exp.metric_settings.extra):
        value = entry.get(name)
        row[name] = float(value) if value is not None else float("nan")
    row.update(exp.run_columns.get(run.run_id, {}))  # e.g. `windquad tune`'s trial
    return row


_INFERRED = (pa.bool_(), pa.int64(), pa.float64(), pa.string())  # what Arrow infers as the rule below says


def column_array(values: list) -> pa.Array:
    """One runs.parquet column with one type across runs: bool, int64 (text when an integer is
    past its range: an FMI 3.0 UInt64, exact rather than rounded), float64 (numbers, and booleans
    among numbers), else text (lists and tables as JSON)."""
    try:  # the common columns in one C pass (10,000 runs x 140 columns: the Python rule took a second)
        inferred = pa.array(values)
    except (pa.ArrowException, OverflowError, TypeError, ValueError):
        inferred = None
    if inferred is not None and inferred.type in _INFERRED:
        return inferred
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, pa.bool_())
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        if all(-(1 << 63) <= v < (1 << 63) for v in present):
            return pa.array(values, pa.int64())
        return pa.array([None if v is None else str(v) for v in values], pa.string())
    if all(isinstance(v, (int, float)) for v in present):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array([v if v is None or isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)
                     for v in values], pa.string())


def runs_fields(exp: Experiment, columns: Iterable[str]) -> dict[str, dict[str, str]]:
    """The field metadata (unit, description, kind) of every column of runs.parquet."""
    from ..master.execution import NO_UNIT, SETTINGS, UNIT_NOTE, setting_field, variable_field

    variables: dict[str, Any] = {}
    seen: set[int] = set()
    for run in exp.runs:  # a swept FMU: the first run whose FMU has the variable describes it
        if id(run.fmu_paths) in seen:
            continue  # the runs of one structure share their FMUs
        seen.add(id(run.fmu_paths))
        for name, fmu in run.fmu_paths.items():
            for var in unpack(fmu).variables.values():
                variables.setdefault(endpoint_text(name, var.name), var)
    out: dict[str, dict[str, str]] = {}
    extras = {m.name: m for m in parse_extras(exp.metric_settings.extra)}
    for col in columns:
        comp, rest = split_endpoint(col) or (col, "")
        if col in BOOKKEEPING_FIELDS:
            unit, text = BOOKKEEPING_FIELDS[col]
            out[col] = {"unit": unit, "description": text, "kind": "bookkeeping"}
            if unit == NO_UNIT:
                out[col][UNIT_NOTE] = "bookkeeping"
        elif col in METRIC_BY_NAME:
            m = METRIC_BY_NAME[col]
            out[col] = {"unit": m.unit, "description": f"{m.description} ({m.window}; docs/metrics.md)",
                        "kind": "metric"}
        elif col in extras:
            var = variables.get(extras[col].variable)
            out[col] = {"unit": (variable_field(var)["unit"] if var is not None else NO_UNIT),
                        "description": extras[col].describe(var.description if var is not None else ""),
                        "kind": "metric"}
        elif col in exp.column_fields:
            unit, text = exp.column_fields[col]
            out[col] = {"unit": unit, "description": text, "kind": "bookkeeping"}
        elif col in SETTINGS or rest == "step_multiple":
            out[col] = setting_field(col)
        elif rest in FMU_FIELDS:
            out[col] = {"unit": NO_UNIT, "description": f"{comp}: {FMU_FIELDS[rest]}", "kind": "fmu",
                        UNIT_NOTE: "a file name or a hash"}
        elif col in variables:
            out[col] = {**variable_field(variables[col], comp), "kind": "parameter"}
        else:
            out[col] = {"unit": NO_UNIT, "description": f"{col}: a value the system sets", "kind": "parameter",
                        UNIT_NOTE: "not a variable of the component's FMU"}
    return out


@functools.lru_cache(maxsize=1024)  # one per FMU file, asked for by every row
def _display_path(path: Path) -> str:
    """An FMU path as runs.parquet records it: relative to the repository when inside it."""
    try:
        return str(Path(path).resolve().relative_to(project_root()))
    except (ValueError, ProjectNotFoundError):
        return str(path)


ROWS_PER_SLICE = 2_000  # rows made as Python dicts at once: a slice of 10,000 peaked at 40-70 MB of them, 2,000 at 8 MB


def _joined(parts: list[pa.Table]) -> pa.Table:
    """The slices as one table: a column absent from a slice is null there, and a column typed
    otherwise in one slice (int64 in one, float64 or text in another) takes column_array's type
    of all its values, as one pass would have given it."""
    names = list(dict.fromkeys(n for p in parts for n in p.column_names))
    by_name = [dict(zip(p.column_names, p.columns)) for p in parts]
    columns = {}
    for name in names:
        chunks = [cols.get(name) for cols in by_name]
        types = {c.type for c in chunks if c is not None and c.type != pa.null()}
        if len(types) <= 1:
            kind = next(iter(types), pa.null())
            pieces = [pa.nulls(len(p), kind) if c is None else c if c.type == kind else c.cast(kind)
                      for c, p in zip(chunks, parts)]
            columns[name] = pa.chunked_array([a for piece in pieces for a in getattr(piece, "chunks", [piece])],
                                             kind)
        else:
            values = [v for c, p in zip(chunks, parts) for v in (c.to_pylist() if c is not None else [None] * len(p))]
            columns[name] = pa.chunked_array([column_array(values)])
    return pa.table(columns)


def write_runs_table(exp: Experiment, directory: Path, journal: dict[str, dict]) -> pa.Table:
    """runs.parquet from the journal: one row per finished run (see the module docstring)."""
    from ..master.execution import with_field_metadata

    done = [run for run in exp.runs if run.run_id in journal]
    # in slices of rows, each made columnar before the next: the Python rows of 100,000 runs
    # x 150 columns would hold gigabytes at once, their Arrow columns a tenth of it
    parts = []
    for at in range(0, len(done), ROWS_PER_SLICE):
        rows = [_row(run, journal[run.run_id], exp) for run in done[at:at + ROWS_PER_SLICE]]
        names = list(dict.fromkeys(k for row in rows for k in row))
        parts.append(pa.table({k: column_array([row.get(k) for row in rows]) for k in names}))
        del rows
    if parts:
        table = _joined(parts) if len(parts) > 1 else parts[0]
        del parts
    else:
        table = pa.table({k: pa.array([], pa.string()) for k in ("run_id", "status", "message")})
    table = with_field_metadata(table, runs_fields(exp, table.column_names))
    meta = {**(table.schema.metadata or {}), TABLE_KEY: _table_key(exp).encode()}
    ResultsFolder(directory).write_runs(table.replace_schema_metadata(meta))
    return table


TABLE_KEY = b"windquad.runs_table_key"


def _table_key(exp: Experiment) -> str:
    """What runs.parquet's rows depend on beside the journal: a resume with the same key, the
    same finished runs and no journal file newer than the table need not write it again."""
    from .. import __version__

    text = json.dumps([__version__, exp.swept, asdict(exp.metric_settings), exp.overrides, exp.column_fields,
                       sorted(exp.run_columns.items()), BOOKKEEPING], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _table_current(exp: Experiment, directory: Path, journal: dict[str, dict]) -> bool:
    """Whether runs.parquet already holds exactly the journal's runs as this experiment writes them
    (a resume with nothing to do then costs the journal's reading, not 100,000 rows made again)."""
    import pyarrow.parquet as pq

    path = directory / "runs.parquet"
    try:
        meta = pq.read_schema(path).metadata or {}
        if meta.get(TABLE_KEY, b"").decode() != _table_key(exp):
            return False
        written = path.stat().st_mtime_ns
        with os.scandir(directory / "runs") as entries:
            if any(e.is_file() and e.stat().st_mtime_ns > written for e in entries):
                return False
        ids = pq.read_table(path, columns=["run_id"]).column("run_id").to_pylist()
    except (OSError, ValueError, pa.ArrowException):
        return False
    return len(ids) == len(journal) and set(ids) == set(journal)


def _git_revision() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=project_root(), capture_output=True, text=True,
                              timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError, ProjectNotFoundError):
        return None


def _versions() -> dict[str, str]:
    return package_versions()


def _fmus_in_use(exp: Experiment) -> dict[str, dict[str, str]]:
    """comp -> its FMU's path and sha256; a swept FMU lists every one it takes."""
    out = {}
    for name in (exp.runs[0].fmu_paths if exp.runs else {}):
        used = {(str(r.fmu_paths[name]), r.fmu_sha256[name]) for r in exp.runs}
        paths, shas = zip(*sorted(used))
        out[name] = {"path": "; ".join(paths), "sha256": "; ".join(shas)}
    return out


def previous_invocations(directory: Path) -> list[dict]:
    """The invocations an existing manifest.json records; a manifest written
    before they were kept gives its one invocation (what ran is then unknown)."""
    try:
        old = json.loads((Path(directory) / "manifest.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return []
    if not isinstance(old, dict):  # not a manifest: no history to keep
        return []
    if isinstance(old.get("invocations"), list):
        return list(old["invocations"])
    if "command" not in old:
        return []
    return [{"command": old.get("command"), "executor": old.get("executor"), "workers": old.get("workers"),
             "started": old.get("started"), "finished": old.get("finished"), "counts": old.get("counts"),
             "ran": None}]


def new_invocation(exp: Experiment, options: CampaignOptions, started: str) -> dict:
    """The record of this invocation in manifest.json's `invocations` (completed as runs finish)."""
    return {"command": " ".join(sys.argv), "executor": options.executor, "workers": options.workers,
            "run_timeout_s": options.run_timeout, "fresh": options.fresh, "retry_failed": options.retry_failed,
            "verify": options.verify,
            "overrides": dict(exp.overrides), "git_revision": _git_revision(), "started": started,
            "finished": None, "counts": {}, "ran": [],
            # "finished" when every run was done, "interrupted" by Ctrl-C, "stopped: <error>"; an invocation
            # killed outright (SIGKILL, power) keeps "not finished"
            "outcome": "not finished"}


def write_manifest(exp: Experiment, directory: Path, options: CampaignOptions, started: str,
                   finished: str | None, counts: dict[str, int], invocations: list[dict] | None = None) -> None:
    """manifest.json: the experiment as run and the folder's history. `invocations`
    lists every command that worked on the folder, oldest first (the last one is this
    invocation; --fresh keeps the history too); the top-level command, executor and
    times are the latest invocation's, counts are over every run in the folder."""
    ResultsFolder(directory).write_manifest({
        "campaign": exp.name, "description": exp.description, "experiment": str(exp.source),
        "experiment_data": exp.data, "swept": exp.swept, "runs": len(exp.runs),
        "selected_runs": exp.report.get("selected_runs"),
        "fmus": _fmus_in_use(exp),
        "started": started, "finished": finished, "host": platform.node(), "platform": platform.platform(),
        "git_revision": _git_revision(), "versions": _versions(), "counts": counts,
        "executor": options.executor, "workers": options.workers, "run_timeout_s": options.run_timeout,
        "command": " ".join(sys.argv), "overrides": dict(exp.overrides), **_provenance(exp),
        "design_runs": exp.design_runs,
        "invocations": invocations if invocations is not None else previous_invocations(directory),
    })


# --fresh moves every run (its journal and series) to stale/<time>/, never deleting one, and deletes
# only what is drawn from them again; reruns/ and stale/ are the user's: kept
FRESH_DELETES = (".tmp", "runs.parquet", "manifest.json", "report.md", "report.html", "report_files")


def _prepare(exp: Experiment, directory: Path, options: CampaignOptions) -> dict[str, dict]:
    if options.fresh:
        others = [p.name for p in directory.iterdir() if p.name != LOCK_NAME]
        if others and not (directory / "manifest.json").is_file():
            raise CampaignError(f"{directory} holds files ({', '.join(sorted(others)[:5])}) but no manifest.json: "
                                "it is not a campaign's results folder, and --fresh deletes nothing there; "
                                "choose another --out-dir or campaign name")
        finished = [*(directory / "runs").glob("*.json"), *(directory / "timeseries").glob("*.parquet")]
        lines = sorted((directory / "runs").glob(LINES_PATTERN))  # a metrics-only campaign's journal
        if finished or lines:
            runs = len({p.stem for p in finished} | {e["run_id"] for e in read_lines(directory / "runs")})
            aside = _set_aside(directory, finished + lines)
            print(f"{exp.name}: --fresh: {runs} earlier runs moved to {aside} (nothing deleted)", file=sys.stderr)
        for name in FRESH_DELETES:
            remove(directory / name, directory)
    (directory / "runs").mkdir(parents=True, exist_ok=True)
    (directory / "timeseries").mkdir(parents=True, exist_ok=True)
    for leftovers in (directory / ".tmp", directory / "runs" / ".tmp"):  # of a killed write
        remove(leftovers, directory)
    journal = read_journal(directory, (*kept_keys(exp), "metric_settings", "series"))  # what resuming reads
    _drop_lost_series(directory, journal, options.verify)
    current = {r.run_id for r in exp.runs}
    for run_id in [k for k in journal if k not in current]:
        journal.pop(run_id)  # (a line of another version of the experiment; a file of one is moved below)
    metrics = METRIC_NAMES + ESTIMATE_NAMES + extra_names(exp.metric_settings.extra)
    bad = [k for k, e in journal.items() if any(not _metric_value(e.get(m)) for m in metrics)]
    for run_id in bad:  # a damaged or hand-edited entry is no finished run: it runs again
        journal.pop(run_id)
    if bad:
        print(f"{exp.name}: {len(bad)} journal entries have a metric that is no number and run again: "
              f"{', '.join(bad[:5])}{' ...' if len(bad) > 5 else ''}", file=sys.stderr)
    stale = [p for p in [*(directory / "runs").glob("*.json"), *(directory / "timeseries").glob("*.parquet")]
             if p.stem not in current]
    if stale:  # runs of another version of the experiment: kept aside, out of the dataset
        aside = _set_aside(directory, stale)
        for path in stale:
            journal.pop(path.stem, None)
        print(f"{exp.name}: {len(stale)} files of runs not in this experiment moved to {aside}", file=sys.stderr)
    if options.retry_failed:
        journal = {k: v for k, v in journal.items() if v.get("status") == ExitReason.COMPLETED.value}
    _refresh_metrics(exp, directory, journal)
    return journal


def _metric_value(value: Any) -> bool:
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))


def _set_aside(directory: Path, files: list[Path]) -> Path:
    """Move runs' journal and series files to stale/<time>/runs/ and .../timeseries/: out of the
    dataset, never deleted. Returns the folder."""
    aside = directory / "stale" / _dt.datetime.now().strftime("%Y%m%dT%H%M%S")
    n = 1
    while aside.exists():  # two in one second (a --fresh, then a stale set): each its own folder
        aside, n = aside.with_name(f"{aside.name.split('-')[0]}-{n}"), n + 1
    for path in files:
        move(path, aside / path.parent.name / path.name, directory)
    return aside


def _forget_lost(directory: Path, journal: dict[str, dict], lost: list[str], why: str) -> None:
    """Finished runs whose series cannot serve are not done: their journal entry and series go,
    and they run again; said once, with the first few."""
    for run_id in lost:
        journal.pop(run_id, None)
        remove(directory / "timeseries" / f"{run_id}.parquet", directory)
        remove(directory / "runs" / f"{run_id}.json", directory)
    if lost:
        print(f"{directory.name}: {len(lost)} finished runs {why} and run again: "
              f"{', '.join(lost[:5])}{' ...' if len(lost) > 5 else ''}", file=sys.stderr)


def _drop_lost_series(directory: Path, journal: dict[str, dict], verify: bool = False) -> None:
    """A finished run whose series file is missing or damaged is not done: it runs again. Its
    footer is checked (12 bytes and the footer read per file); with verify, every byte (the
    sha256 of the whole file, which a byte changed in a data page fails)."""
    from .run_task import MEASURED

    def damaged(run_id: str, entry: dict) -> bool:
        path = directory / "timeseries" / f"{run_id}.parquet"
        if not parquet_intact(path, entry.get("series_footer")):  # (journals before it: the magic only)
            return True
        return bool(verify and entry.get("series_sha256") and file_sha256(path) != entry["series_sha256"])

    lost = [run_id for run_id, entry in journal.items() if entry.get("series", entry.get("status") in MEASURED)
            and damaged(run_id, entry)]
    _forget_lost(directory, journal, lost, "lost or damaged their series")


def _refresh_metrics(exp: Experiment, directory: Path, journal: dict[str, dict]) -> None:
    """Finished runs measured under other [metrics] settings, without one of today's
    metrics (a journal written before a metric was added or renamed), or whose metrics
    no longer match their seal (a journal edited by hand: ResultsFolder.metric_seal) are
    measured again from their stored series (the simulation itself is not repeated);
    a metric that differs from its series' is said."""
    from .run_task import MEASURED, run_metrics

    folder = ResultsFolder(directory)
    wanted = asdict(exp.metric_settings)
    lost, edited, unmeasured = [], [], []
    for run in exp.runs:
        entry = journal.get(run.run_id)
        if entry is None or entry.get("status") not in MEASURED:
            continue
        same_settings = (entry.get("metric_settings") == wanted and "notes" in entry
                         and all(n in entry for n in METRIC_NAMES))
        metrics_only = entry.get("series") is False  # measured in memory: no series, no seal over one
        if same_settings and (metrics_only or entry.get(METRIC_SEAL) == metric_seal(entry)):
            continue
        if metrics_only:  # other [metrics]: nothing to measure again from, it runs again
            unmeasured.append(run.run_id)
            continue
        if not folder.has_series(run.run_id):
            continue
        try:
            table = folder.series(run.run_id)
        except ResultsError:  # its data damaged (the footer whole): not done
            lost.append(run.run_id)
            continue
        measured = run_metrics(table, wanted)
        if same_settings:  # the settings unchanged: a metric that differs was changed in the journal
            differ = [n for n in METRIC_NAMES if not _same_metric(entry.get(n), measured.get(n))]
            if differ:
                edited.append(f"{run.run_id} ({', '.join(differ[:3])}{', ...' if len(differ) > 3 else ''})")
        entry.update(measured)
        entry[METRIC_SEAL] = metric_seal(entry)
        folder.write_entry(entry)
    if edited:
        print(f"{directory.name}: {len(edited)} finished runs had journal metrics that do not match their series, "
              f"measured again from the series: {', '.join(edited[:5])}{' ...' if len(edited) > 5 else ''}",
              file=sys.stderr)
    _forget_lost(directory, journal, lost, "whose series cannot be read to measure them again")
    _forget_lost(directory, journal, unmeasured, "measured under other [metrics] settings, metrics-only (no series "
                 "to measure again),")


def _same_metric(a: Any, b: Any) -> bool:
    a = float("nan") if a is None else a
    b = float("nan") if b is None else b
    try:
        return (math.isnan(a) and math.isnan(b)) or float(a) == float(b)
    except TypeError:
        return a == b


class _Tasks:
    """The RunTasks of runs, made one at a time as they are taken (len() without making them)."""

    def __init__(self, runs: list[Run], exp: Experiment, directory: Path) -> None:
        self._runs, self._exp, self._directory = runs, exp, directory

    def __len__(self) -> int:
        return len(self._runs)

    def __iter__(self):
        return (task_of(r, self._exp, self._directory) for r in self._runs)


def run_campaign(exp: Experiment, options: CampaignOptions,
                 on_result: Callable[[dict], None] | None = None) -> CampaignResult:
    """Run every run of exp that has no journal entry; see the module docstring."""
    if getattr(mp.current_process(), "_inheriting", False):  # multiprocessing's own test, as spawn makes it
        raise WorkerStartError("a campaign was started while a worker process was importing the main module. "
                               + START_HINT)
    options.check()
    folder = ResultsFolder.for_campaign(options.out_dir, exp.name)
    directory = folder.path
    remove_orphans()  # scratch folders of windquad processes that were killed
    lock = folder.lock().acquire()  # before --fresh deletes anything
    try:
        executor = open_executor(options)  # an unreachable scheduler fails before --fresh deletes anything
    except BaseException:
        lock.release()
        raise
    try:
        return _run_locked(exp, options, directory, executor, on_result)
    finally:
        lock.release()


def _run_locked(exp: Experiment, options: CampaignOptions, directory: Path, executor: Executor,
                on_result: Callable[[dict], None] | None) -> CampaignResult:
    history = previous_invocations(directory)  # before --fresh deletes the manifest: the history stays
    try:
        journal = _prepare(exp, directory, options)
    except BaseException:
        executor.close()
        raise
    kept = KeptFields(kept_keys(exp))  # in memory only what runs.parquet reads (kept_entries.py)
    journal = {run_id: kept.keep(entry) for run_id, entry in journal.items()}
    folder = ResultsFolder(directory)
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    invocation = new_invocation(exp, options, started)
    invocations = [*history, invocation]
    todo = [r for r in exp.runs if r.run_id not in journal]
    counts: dict[str, int] = {}
    for entry in journal.values():
        counts[entry["status"]] = counts.get(entry["status"], 0) + 1
    write_manifest(exp, directory, options, started, None, counts, invocations)
    if not _table_current(exp, directory, journal):
        write_runs_table(exp, directory, journal)
    # the tasks made as the workers take them (a task holds its run's whole system description)
    tasks = _Tasks(todo, exp, directory)
    of_id = {r.run_id: r for r in todo}
    results = executor.results(tasks)
    lines = None if exp.series else LineJournal(directory / "runs")
    bar = None
    if options.progress and todo:  # a bar on a terminal, a line every 10 % in a log
        from .progress import Progress
        bar = Progress(total=len(exp.runs), initial=len(exp.runs) - len(todo), desc=exp.name, unit="run")
    last_table, table_cost = time.monotonic(), 0.0
    ran = 0
    try:
        for record in results:
            # the journal alone reproduces the run (windquad rerun): its system description and overrides
            result = record.as_row()
            run = of_id.get(result["run_id"])
            if lines is not None:  # metrics-only: a line, with the run's values instead of its system
                result = {**result, "values": run.values if run is not None else None,
                          "overrides": dict(exp.overrides)}
                lines.append(result)
            else:
                result = {**result, "system": run.data if run is not None else None, "overrides": dict(exp.overrides)}
                if result.get("series"):  # a hand-edited metric is found by the next resume (_refresh_metrics)
                    result[METRIC_SEAL] = metric_seal(result)
                folder.write_entry(result)
            journal[result["run_id"]] = kept.keep(result)
            counts[result["status"]] = counts.get(result["status"], 0) + 1
            invocation["counts"][result["status"]] = invocation["counts"].get(result["status"], 0) + 1
            invocation["ran"].append(result["run_id"])
            ran += 1
            if bar is not None:
                failed = sum(n for s, n in counts.items() if s != ExitReason.COMPLETED.value)
                bar.set_postfix(failed=failed)
                bar.update(1)
            if on_result is not None:
                on_result(result)
            # partial results stay readable during long campaigns; rewriting them takes
            # at most 1/20 of the time (runs.parquet of 10,000 runs takes a second or two)
            if time.monotonic() - last_table > max(5.0, 20 * table_cost):
                t0 = time.monotonic()
                write_runs_table(exp, directory, journal)
                write_manifest(exp, directory, options, started, None, counts, invocations)
                last_table = time.monotonic()
                table_cost = last_table - t0
        invocation["outcome"] = "finished"
    except KeyboardInterrupt:
        invocation["outcome"] = "interrupted"
        raise
    except BaseException as exc:
        invocation["outcome"] = f"stopped: {type(exc).__name__}: {exc}"
        raise
    finally:
        results.close()  # stops the workers at once, also on Ctrl-C
        if lines is not None:
            lines.close()
        executor.close()
        if bar is not None:
            bar.close()
        if ran:  # else the table written above holds every finished run
            write_runs_table(exp, directory, journal)
        finished = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        invocation["finished"] = finished
        write_manifest(exp, directory, options, started, finished, counts, invocations)
    return CampaignResult(directory=directory, total=len(exp.runs), ran=ran, skipped=len(exp.runs) - len(todo),
                          counts=counts)
