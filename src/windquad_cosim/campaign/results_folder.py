"""One campaign's results folder, and the one door every command goes through to it.

    folder = ResultsFolder.open(path)          # a folder with runs.parquet, else ResultsError
    folder.runs()                              # runs.parquet, its schema checked (run_id, status)
    folder.row(run_id) / folder.resolve(ids)   # a run's row (a unique prefix of its id will do)
    folder.manifest() / folder.entry(run_id)   # manifest.json, a journal entry (JSON checked)
    folder.series(run_id)                      # a run's series, only if it is that run's (below)
    folder.check_output(path)                  # refuses a write into the campaign's own files

What the folder holds (campaign/runner.py writes it): runs.parquet, manifest.json, the
journal runs/<run_id>.json and the series timeseries/<run_id>.parquet. Only the campaign
writes them; other commands write beside them (export/, plots/, reruns/, the report).

A run's series is served only when it is that run's, whole: the journal keeps the sha256
of the footer of the file the run wrote (results_io.series_footer), so a truncated,
swapped or foreign file is refused, naming the file and how to re-derive it; a journal
written before the footer was kept falls back on the file's own run id. A served run's
row must agree with its journal entry (status, metrics): a row edited or left over from
another table is refused too. Every failure to read is a ResultsError, never a bare
pyarrow or JSON error."""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import ResultsError
from .folder import LOCK_NAME, FolderLock, campaign_folder, inside
from .results_io import parquet_intact, series_footer, write_json_atomic, write_parquet_atomic

RUNS_TABLE = "runs.parquet"
MANIFEST = "manifest.json"
JOURNAL = "runs"
SERIES = "timeseries"
# what only the campaign writes; a command's output may not land on or under these
OWNED = (RUNS_TABLE, MANIFEST, JOURNAL, SERIES, LOCK_NAME, ".tmp", "stale")
REQUIRED_COLUMNS = ("run_id", "status")
SERIES_RUN_ID = "windquad.run_id"  # a campaign series' schema metadata: its run's id
METRIC_SEAL = "metrics_sha256"     # a journal entry's seal over its series footer and metrics


def _read_error(path: Path, what: str, exc: BaseException) -> ResultsError:
    if isinstance(exc, ValueError) and "JSON" in what:
        return ResultsError(f"{path}: not valid JSON ({exc}): not a readable {what}")
    return ResultsError(f"{path}: not a readable {what} ({type(exc).__name__}: {exc})")


def metric_seal(entry: dict) -> str:
    """sha256 of a journal entry's series footer, metric settings and metric values: a
    metric changed in the journal without its series (by hand) no longer matches."""
    from .metrics import METRIC_NAMES  # (the error estimate's are of a second pass: not in the series)

    values = {n: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
              for n in METRIC_NAMES if n in entry for v in (entry[n],)}
    data = {"footer": entry.get("series_footer"), "settings": entry.get("metric_settings"), "values": values}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=repr).encode()).hexdigest()


def _same_value(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if a is None or b is None:  # a NaN metric is None in a journal, NaN in the table
        return all(v is None or (isinstance(v, float) and math.isnan(v)) for v in (a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    return a == b


def match_run_id(known: list[str], rid: str) -> tuple[str, str | None]:
    """The one id of `known` that `rid` is a prefix of, or a problem naming what it matched:
    nothing, several runs (named, so that the user can type more of the one meant), or every
    run (an empty id)."""
    if not rid.strip():
        return "", "an empty run id (it would match every run)"
    found = [k for k in known if k.startswith(rid)]
    if len(found) == 1:
        return found[0], None
    if not found:
        return "", f"no run with id {rid!r}"
    shown = ", ".join(sorted(found)[:8]) + (", ..." if len(found) > 8 else "")
    return "", f"{len(found)} runs start with {rid!r} ({shown}): give more of the id"


class ResultsFolder:
    """A campaign's results folder; see the module docstring."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self._runs: pa.Table | None = None
        self._journal_ids: set[str] | None = None

    # ------------------------------------------------------------------ opening

    @classmethod
    def for_campaign(cls, out_dir: Path | str, name: str) -> "ResultsFolder":
        """OUT_DIR/<name>, the folder a campaign writes (a plain name, never a link)."""
        return cls(campaign_folder(out_dir, name))

    @classmethod
    def open(cls, path: Path | str) -> "ResultsFolder":
        """An existing campaign's results folder: a folder with runs.parquet."""
        path = Path(path)
        if not path.is_dir():
            raise ResultsError(f"{path}: no such results directory")
        if not (path / RUNS_TABLE).is_file():
            raise ResultsError(f"{path} has no {RUNS_TABLE}: is it a campaign's results folder?")
        return cls(path)

    def __repr__(self) -> str:
        return f"ResultsFolder({str(self.path)!r})"

    @property
    def name(self) -> str:
        return self.path.resolve().name

    # ------------------------------------------------------------------ paths

    @property
    def runs_path(self) -> Path:
        return self.path / RUNS_TABLE

    @property
    def manifest_path(self) -> Path:
        return self.path / MANIFEST

    @property
    def journal_dir(self) -> Path:
        return self.path / JOURNAL

    @property
    def series_dir(self) -> Path:
        return self.path / SERIES

    def entry_path(self, run_id: str) -> Path:
        return self.journal_dir / f"{run_id}.json"

    def series_path(self, run_id: str) -> Path:
        return self.series_dir / f"{run_id}.parquet"

    def lock(self) -> FolderLock:
        return FolderLock(self.path)

    # ------------------------------------------------------------------ the runs table

    def runs(self, columns: list[str] | None = None) -> pa.Table:
        """runs.parquet (or those of its columns that it has), its run_id and status columns checked."""
        if self._runs is None:
            try:
                schema = pq.read_schema(self.runs_path)
            except (OSError, ValueError, pa.ArrowException) as exc:
                raise _read_error(self.runs_path, "runs table (Parquet)", exc) from None
            missing = [c for c in REQUIRED_COLUMNS if c not in schema.names]
            if missing:
                raise ResultsError(f"{self.runs_path}: missing column(s) {', '.join(missing)}: not a campaign's "
                                   f"runs table (columns: {', '.join(schema.names[:8])}"
                                    f"{', ...' if len(schema.names) > 8 else ''})")
            try:
                self._runs = pq.read_table(self.runs_path)
                # Parquet does not check that text is UTF-8: a flipped byte in a string column reads,
                # and fails only when a value is taken (a UnicodeDecodeError in whichever command)
                self._runs.validate(full=True)
            except (OSError, ValueError, pa.ArrowException) as exc:
                self._runs = None
                raise _read_error(self.runs_path, "runs table (Parquet)", exc) from None
            self._check_rows_known(self._runs)
        if columns is None:
            return self._runs
        return self._runs.select([c for c in columns if c in self._runs.column_names])

    def runs_frame(self):
        """runs.parquet as a pandas DataFrame, run_id and status as text, sorted by index."""
        runs = self.runs().to_pandas()
        runs["run_id"] = runs["run_id"].astype(str)
        runs["status"] = runs["status"].astype(str)
        return runs.sort_values("index", kind="stable") if "index" in runs.columns else runs

    def run_ids(self) -> list[str]:
        return [str(r) for r in self.runs().column("run_id").to_pylist()]

    def journal_ids(self) -> set[str]:
        """The run ids with a journal entry (their file names: nothing is parsed)."""
        if self._journal_ids is None:
            self._journal_ids = {p.stem for p in self.journal_dir.glob("*.json")} if self.journal_dir.is_dir() \
                else set()
        return self._journal_ids

    def _check_rows_known(self, table: pa.Table) -> None:
        """Every row of the table is a run of this folder's journal (a folder without a journal:
        a table copied alone, nothing to check against)."""
        known = self.journal_ids()
        if not known:
            return
        foreign = [str(r) for r in table.column("run_id").to_pylist() if str(r) not in known]
        if foreign:
            raise ResultsError(f"{self.runs_path}: {len(foreign)} of its {table.num_rows} rows are runs its journal "
                                f"({self.journal_dir}) does not hold ({', '.join(foreign[:3])}"
                                f"{', ...' if len(foreign) > 3 else ''}): it is not the table this campaign "
                                "wrote; run the campaign again (run-campaign) to write it from the journal")

    def resolve(self, run_ids: Iterable[str]) -> list[str]:
        """Each id, or a unique prefix of one, as the full run id; one ResultsError listing every
        unknown or ambiguous one. An empty id is refused (it would be a prefix of every run)."""
        known = self.run_ids()
        out, problems = [], []
        for rid in run_ids:
            found, problem = match_run_id(known, str(rid))
            if problem:
                problems.append(problem)
            else:
                out.append(found)
        if problems:
            some = ", ".join(known[:5]) + (", ..." if len(known) > 5 else "")
            unknown = known and any(p.startswith("no run") for p in problems)  # an ambiguous one names its own
            raise ResultsError(f"{self.runs_path}: " + "; ".join(problems) + (f" (ids: {some})" if unknown else ""))
        return list(dict.fromkeys(out))

    def row(self, run_id: str) -> dict[str, Any]:
        """A run's row (a unique prefix of its id will do), checked against its journal entry."""
        rid = self.resolve([run_id])[0]
        table = self.runs()
        import pyarrow.compute as pc

        row = table.filter(pc.equal(table.column("run_id"), rid)).slice(0, 1).to_pylist()[0]
        self.check_row(row)
        return row

    def check_row(self, row: dict[str, Any]) -> None:
        """A row agrees with its run's journal entry: status and every metric the entry holds."""
        from .metrics import ESTIMATE_NAMES, METRIC_NAMES

        rid = str(row["run_id"])
        entry = self.entry(rid)
        if entry is None:
            return
        differ = [k for k in ("status", *METRIC_NAMES, *ESTIMATE_NAMES)
                  if k in row and k in entry and not _same_value(row[k], entry[k])]
        if differ:
            raise ResultsError(f"{self.runs_path}: run {rid}'s row differs from its journal {self.entry_path(rid)} "
                                f"in {', '.join(differ[:5])}{', ...' if len(differ) > 5 else ''}: one was changed "
                                "after the campaign wrote them; run the campaign again (run-campaign) to measure "
                                "and write them again")

    # ------------------------------------------------------------------ the journal and the manifest

    def entry(self, run_id: str) -> dict | None:
        """A run's journal entry; None when it has none; ResultsError when it is not a JSON object."""
        path = self.entry_path(run_id)
        if not path.is_file():
            return None
        try:
            entry = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise _read_error(path, "journal entry (JSON)", exc) from None
        if not isinstance(entry, dict):
            raise ResultsError(f"{path}: expected a JSON object (a journal entry), found {type(entry).__name__}")
        return entry

    def journal(self) -> dict[str, dict]:
        """Every readable journal entry by run id. The campaign writes them atomically, so one
        that cannot be read is not the campaign's: it is skipped (its run runs again)."""
        entries = {}
        for path in self.journal_dir.glob("*.json"):
            try:
                entry = json.loads(path.read_text())
            except (OSError, UnicodeDecodeError, ValueError):
                continue
            if isinstance(entry, dict):
                entries[str(entry.get("run_id", path.stem))] = entry
        return entries

    def manifest(self) -> dict:
        """manifest.json, or {} when there is none; ResultsError when it is not a JSON object."""
        path = self.manifest_path
        if not path.is_file():
            return {}
        try:
            manifest = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise _read_error(path, "manifest (JSON)", exc) from None
        if not isinstance(manifest, dict):
            raise ResultsError(f"{path}: expected a JSON object (a manifest), found {type(manifest).__name__}")
        return manifest

    # ------------------------------------------------------------------ series

    def has_series(self, run_id: str) -> bool:
        return self.series_path(run_id).is_file()

    def promises_series(self, run_id: str) -> bool:
        """Whether the run has a series, or its journal entry says it wrote one (then a missing
        file is a lost one, not a run without a series)."""
        return self.has_series(run_id) or bool((self.entry(run_id) or {}).get("series"))

    def check_series(self, run_id: str) -> Path:
        """The path of a run's series, once it is known to be that run's, whole (module docstring)."""
        path = self.series_path(run_id)
        if not path.is_file():
            ended = self.entry(run_id) or {}
            status = ended.get("status")
            how = (f": it ended {status}" + (f" ({ended['message']})" if ended.get("message") else "")
                   if status and status != "completed" and not ended.get("series") else "")
            raise ResultsError(f"{path}: no series stored for run {run_id}{how}")
        entry = self.entry(run_id)
        footer = (entry or {}).get("series_footer")
        again = "run the campaign again (run-campaign) to run it again"
        if not parquet_intact(path, footer):
            why = ("is not the file its run wrote: its footer's sha256 is not the one the journal "
                   f"{self.entry_path(run_id)} recorded (damaged, truncated, or another run's file)") if footer \
                else "is not a whole Parquet file (truncated or damaged)"
            raise ResultsError(f"{path} {why}; {again}")
        try:
            meta = pq.read_schema(path).metadata or {}
        except (OSError, ValueError, pa.ArrowException) as exc:
            raise _read_error(path, "series (Parquet)", exc) from None
        owner = meta.get(SERIES_RUN_ID.encode(), b"").decode(errors="replace")
        if owner and owner != run_id:
            raise ResultsError(f"{path} holds the series of run {owner}, not of run {run_id}; {again}")
        return path

    def series_schema(self, run_id: str) -> pa.Schema:
        path = self.check_series(run_id)
        try:
            return pq.read_schema(path)
        except (OSError, ValueError, pa.ArrowException) as exc:
            raise _read_error(path, "series (Parquet)", exc) from None

    def series(self, run_id: str, columns: list[str] | None = None) -> pa.Table:
        """A run's series, checked (check_series) and, when its journal keeps the sha256 of the
        whole file, its every byte checked too (a byte changed in a data page leaves the footer
        whole, and Parquet pages carry no checksum); read once, from memory."""
        path = self.check_series(run_id)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise _read_error(path, "series (Parquet)", exc) from None
        want = (self.entry(run_id) or {}).get("series_sha256")
        if want and hashlib.sha256(data).hexdigest() != want:
            raise ResultsError(f"{path} is not the file its run wrote: its sha256 is not the one the journal "
                               f"{self.entry_path(run_id)} recorded (a byte of its data changed); run the "
                               "campaign again with --verify (run-campaign --verify) to run it again")
        try:
            return pq.read_table(pa.BufferReader(data), columns=columns)
        except (OSError, ValueError, pa.ArrowException) as exc:
            raise ResultsError(f"{path}: its data cannot be read ({type(exc).__name__}: {exc}); "
                                "run the campaign again (run-campaign) to run it again") from None

    def series_frame(self, run_id: str):
        """A run's series as a pandas DataFrame sorted by time."""
        df = self.series(run_id).to_pandas()
        if "time" not in df.columns:
            raise ResultsError(f"{self.series_path(run_id)}: a series without a time column")
        return df.sort_values("time", kind="stable").reset_index(drop=True)

    # ------------------------------------------------------------------ writing

    def write_entry(self, entry: dict) -> Path:
        return write_json_atomic(entry, self.entry_path(str(entry["run_id"])), indent=None)

    def write_runs(self, table: pa.Table) -> Path:
        self._runs = None
        return write_parquet_atomic(table, self.runs_path)

    def write_manifest(self, manifest: dict) -> Path:
        return write_json_atomic(manifest, self.manifest_path)

    def footer(self, run_id: str) -> str | None:
        return series_footer(self.series_path(run_id))

    def owns(self, target: Path | str) -> bool:
        """Whether target (a file or folder, once its links are resolved) is, or lies in, one of the
        files only the campaign writes, or is the folder itself."""
        root = self.path.resolve()
        where = Path(os.path.abspath(target))
        where = where.parent.resolve() / where.name
        if where == root or where.resolve() == root:
            return True
        if not inside(where, root):
            return False
        return where.resolve().relative_to(root).parts[0] in OWNED


def campaign_of(target: Path | str) -> ResultsFolder | None:
    """The campaign results folder whose own files target would write, if any: the nearest folder
    above target that holds two of runs.parquet, manifest.json and the journal runs/ (an export's
    folder holds runs.parquet and timeseries/ only)."""
    where = Path(os.path.abspath(target))
    for folder in [where, *where.parents]:
        try:
            marks = ((folder / RUNS_TABLE).is_file(), (folder / MANIFEST).is_file(), (folder / JOURNAL).is_dir())
            if folder.is_dir() and sum(marks) >= 2:
                found = ResultsFolder(folder)
                return found if found.owns(target) else None
        except OSError:
            return None
    return None


def check_output(target: Path | str, command: str) -> None:
    """Refuse an output that would write over a campaign's own files (runs.parquet, manifest.json,
    the journal, the series): only the campaign writes them."""
    owner = campaign_of(target)
    if owner is not None:
        raise ResultsError(f"{command}: {target} would write into the results folder {owner.path}'s own files "
                            f"({', '.join(OWNED[:4])}), which only its campaign writes; choose a folder "
                            "outside it, or one of its subfolders such as export/")
