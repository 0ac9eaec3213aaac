"""The report of a campaign: Markdown plus a self-contained HTML page.

    write_report(results_dir) -> (results_dir/report.md, results_dir/report.html)

Reads what the campaign runner leaves in a results directory (DESIGN.md, "Results"):
runs.parquet (one row per run), manifest.json (the swept keys, the selected runs, how
the campaign was run) and timeseries/<run_id>.parquet (the recorded series of a run).

Both files carry the same content, one function per section: the campaign, how to
reproduce it, the run table, a comparison table per swept FMU, for a grid a 2-D map per
metric (study/maps.py), one figure per design axis (every main metric against it,
completed runs only; linked keys are one axis, study/axes.py), and for the best, the
median and the worst run by the tracking error (or the runs the experiment selects) the
figures the paper shows (docs/model.md section 5), then notes on the input.

The blocks and their rendering are in study/document.py, the figures in
study/figures.py; the Markdown refers to the PNGs written to results_dir/report_files/."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path, PurePath

import pandas as pd

from ..campaign.metrics import METRICS, MetricSettings
from ..campaign.results_folder import ResultsFolder
from ..errors import ResultsError
from ..paths import project_root
from .axes import Axis, design_axes, is_grid
from .document import Block, Bullets, Code, Heading, Image, Para, Table, figure_png, fmt, is_missing, write_document
from .figures import fmu_name, is_categorical, metric_figure, run_figure
from .maps import map_axes, map_figure
from .selection import ranking_metric, representative
from .sensitivity_report import sensitivity_section
from .stamps import manifest_view
from .tune_report import tune_section
from .units import column_codes, column_units, labelled

MAIN_METRICS = (
    "rms_pos_error", "max_pos_error_ss", "rms_wind_estimate_error", "final_wind_estimate_error",
    "rms_heading_error", "max_heading_rate", "saturation_fraction", "tau_total_variation_rate",
)
# the metrics of the comparison tables of a swept FMU
COMPARISON_METRICS = ("rms_pos_error_ss", "max_pos_error_ss", "rms_wind_estimate_static_error", "rms_tau_psi",
                      "tau_total_variation_rate")
# the campaigns reproduction.html reads (study/reproduction.py CAMPAIGNS; a report links back to it)
REPRODUCTION_CAMPAIGNS = ("paper_straight_line", "paper_sinusoid", "paper_baselines", "paper_sign_vs_tanh",
                          "robustness_wind", "robustness_gust", "step_size_study")
STATUS_ORDER = ("completed", "diverged", "discarded", "error", "invalid", "crashed", "timeout")
BOOKKEEPING = ("run_id", "index", "status", "message", "notes", "replicate",
               "wall_time_s", "setup_s", "init_s", "step_s", "write_s")

DEFAULT_SELECTED = 3  # best, median and worst
MAX_SELECTED = 8
MAX_TABLE_ROWS = 50
MAX_MESSAGE = 160


# ----------------------------------------------------------------------------- input

@dataclass
class _Campaign:
    """What the sections read: the results directory and what was found in it."""
    results_dir: Path
    runs: pd.DataFrame
    manifest: dict
    swept: list[str]                # swept keys that have a column
    metrics: list[str]              # main metrics that have a column
    notes: list[str]                # problems of the input, listed at the end
    units: dict[str, str]           # of runs.parquet's columns (its field metadata)
    axes: list[Axis]                # the design's axes: a key with its linked columns is one

    @property
    def name(self) -> str:
        return str(self.manifest.get("campaign") or self.results_dir.resolve().name)

    @property
    def done(self) -> pd.DataFrame:
        return self.runs[self.runs["status"] == "completed"]


def _read_campaign(results_dir: Path) -> _Campaign:
    runs, manifest = _load(results_dir)
    manifest = manifest_view(manifest)  # the invocation that last ran runs, not the latest look
    notes: list[str] = []
    swept = _swept(runs, manifest, notes)
    metrics = [m for m in MAIN_METRICS if m in runs.columns]
    asked = (manifest.get("experiment_data") or {}).get("metrics") or {}
    if "t_change" in asked and "settling_time" in runs.columns:  # the campaign measures a settling time
        metrics.append("settling_time")
    missing_metrics = [m for m in MAIN_METRICS if m not in runs.columns]
    if missing_metrics:
        notes.append(f"metric column(s) not in runs.parquet: {', '.join(missing_metrics)}")
    units = column_units(results_dir)
    return _Campaign(results_dir, runs, manifest, swept, metrics, notes, units,
                     design_axes(manifest, runs, swept, units, column_codes(results_dir)))


def _load(results_dir: Path) -> tuple[pd.DataFrame, dict]:
    """runs.parquet and the manifest through the results folder's door (campaign/results_folder.py)."""
    folder = ResultsFolder.open(results_dir)
    runs = folder.runs_frame().reset_index(drop=True)
    for text in ("message", "notes"):  # a column of nulls only is float: cast before filling with text
        runs[text] = runs[text].astype(object).fillna("").astype(str) if text in runs.columns else ""
    return runs, folder.manifest()


def _parameter_columns(runs: pd.DataFrame) -> list[str]:
    return [c for c in runs.columns if "." in c and c not in BOOKKEEPING
            and not c.endswith(".fmu") and not c.endswith(".fmu_sha256")]


def _swept(runs: pd.DataFrame, manifest: dict, notes: list[str]) -> list[str]:
    if "swept" in manifest and manifest["swept"] is not None:
        swept = [str(k) for k in manifest["swept"]]
    else:  # no manifest: the parameters that vary
        swept = [c for c in _parameter_columns(runs) if runs[c].astype(str).nunique() > 1]
        if swept:
            notes.append("manifest.json has no swept keys: taking the parameter columns that vary.")
    absent = [k for k in swept if k not in runs.columns]
    if absent:
        notes.append(f"swept key(s) without a column in runs.parquet: {', '.join(absent)}")
    return [k for k in swept if k in runs.columns]


def _read_series(results_dir: Path, run_id: str) -> tuple[pd.DataFrame | None, str]:
    """(series sorted by time, '') or (None, why not): a missing, damaged or swapped series is
    said in the report, never drawn as the run's (ResultsFolder.series)."""
    folder = ResultsFolder(results_dir)
    if not folder.has_series(run_id):
        return None, "no time series recorded"
    try:
        df = folder.series_frame(run_id)
    except ResultsError as exc:
        return None, f"time series refused: {exc}"
    if "run_id" in df.columns:
        df = df[df["run_id"].astype(str) == run_id]
    if df.empty:
        return None, "time series empty"
    return df, ""


# ----------------------------------------------------------------------------- formatting

def _short(text: str, n: int = MAX_MESSAGE) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[: n - 1] + "\u2026"


def _value(row: pd.Series, key: str) -> str:
    """A parameter's value in a table or a title: an FMU by its stem."""
    return fmu_name(row[key]) if key.endswith(".fmu") else fmt(row[key])


def _swept_text(row: pd.Series, swept: list[str]) -> str:
    return ", ".join(f"{k} = {_value(row, k)}" for k in swept)


# the reference FMU's integer codes of reference.shape (fmus/models/reference/model.toml)
SHAPES = {0: "line", 1: "sinusoid", 2: "circle", 3: "figure-eight"}


def condition_label(row: pd.Series, keys: list[str]) -> str:
    """A design condition named: 'stop_time=40, shape=line, a=(0,0)' (component prefixes dropped
    when the names stay distinct, an x/y pair as one vector, shape codes by name)."""
    short = {k: k.split(".", 1)[-1] for k in keys}
    if len(set(short.values())) < len(keys):
        short = {k: k for k in keys}
    parts, done = [], set()
    for k in keys:
        if k in done:
            continue
        pair = k[:-2] + "_y" if k.endswith("_x") else None
        if pair in keys:
            parts.append(f"{short[k][:-2]}=({fmt(row[k])},{fmt(row[pair])})")
            done |= {k, pair}
            continue
        v = row[k]
        text = SHAPES.get(int(v), fmt(v)) if k == "reference.shape" and not is_missing(v) else _value(row, k)
        parts.append(f"{short[k]}={text}")
        done.add(k)
    return ", ".join(parts)


def run_name(row: pd.Series, swept: list[str], manifest: dict | None = None) -> str:
    """A run named by its controller and its condition ('controller_pid, a=(1,1)'), never by a
    hash or `controller.fmu`; the run id only for a run with neither."""
    record = (manifest or {}).get("controller")
    controller = ""
    if "controller.fmu" in row.index and not is_missing(row["controller.fmu"]):
        controller = fmu_name(row["controller.fmu"])
        if isinstance(record, dict) and Path(str(record.get("fmu", ""))).stem == controller:
            controller = str(record.get("name") or controller)  # a settings file's own name
    keys = [k for k in swept if k != "controller.fmu" and k in row.index]
    parts = [p for p in (controller, condition_label(row, keys) if keys else "") if p]
    return ", ".join(parts) or str(row["run_id"])


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


# ----------------------------------------------------------------------------- sections

def _campaign_section(c: _Campaign) -> list[Block]:
    """What ran: description, status counts, swept keys, when and where, the FMUs."""
    runs, manifest = c.runs, c.manifest
    blocks: list[Block] = []
    if manifest.get("description"):
        blocks.append(Para(str(manifest["description"]).strip()))
    counts = runs["status"].value_counts()
    order = [s for s in STATUS_ORDER if s in counts.index] + sorted(s for s in counts.index if s not in STATUS_ORDER)
    blocks.append(Para(f"{len(runs)} runs: " + ", ".join(f"{counts[s]} {s}" for s in order) + "."))
    facts = []
    if c.swept:
        facts.append("swept parameters: " + "; ".join(f"`{a.name}`" for a in c.axes)
                     + (" (a parenthesis: swept together; =: linked, the same values)"
                        if any(a.linked or not a.single for a in c.axes) else ""))
    else:
        facts.append("swept parameters: none (a single configuration)")
    if "replicate" in runs.columns and runs["replicate"].nunique() > 1:
        facts.append(f"replicates: {runs['replicate'].nunique()}")
    for key, label in (("started", "started"), ("finished", "finished"), ("host", "host"),
                       ("git_revision", "git revision")):
        if manifest.get(key):
            facts.append(f"{label}: {manifest[key]}")
    if "wall_time_s" in runs.columns:
        wall = pd.to_numeric(runs["wall_time_s"], errors="coerce")
        if wall.notna().any():
            facts.append(f"run wall time: total {fmt(wall.sum())} s, median {fmt(wall.median())} s per run")
    if isinstance(manifest.get("versions"), dict) and manifest["versions"]:
        facts.append("versions: " + ", ".join(f"{k} {v}" for k, v in manifest["versions"].items()))
    blocks.append(Bullets(facts))
    blocks += _controller_replaced(manifest.get("controller"))
    if isinstance(manifest.get("fmus"), dict) and manifest["fmus"]:
        rows = [[str(comp), path.strip(), str((f or {}).get("sha256", ""))[:16] if i == 0 else ""]
                for comp, f in manifest["fmus"].items()
                for i, path in enumerate(str((f or {}).get("path", "")).split(";"))]
        blocks.append(Table(["component", "FMU", "sha256 (first 16)"], rows, [False] * 3))
    return blocks


def _controller_replaced(record) -> list[Block]:
    """What `--controller` did to the experiment (campaign/controllers.py Replacement.record)."""
    if not isinstance(record, dict):
        return []
    source = record.get("source") or {}
    facts = [f"flown by `{record.get('name')}` ({record.get('given')}"
             + (f", built from {source.get('source')}, source sha256 {str(source.get('source_sha256'))[:16]}"
                if source else "") + f") instead of `{record.get('replaced')}`"]
    for key, what in (("sweeps_kept", "sweeps kept (same name and unit)"),
                      ("sweeps_dropped", "sweeps dropped (not parameters of it with that unit)"),
                      ("values_dropped", "values dropped")):
        if record.get(key):
            facts.append(f"{what}: " + ", ".join(f"`{k}`" for k in record[key]))
    facts += [str(n) for n in record.get("notes") or []]
    return [Para("Controller:"), Bullets(facts)]


def _reproduce_section(c: _Campaign) -> list[Block]:
    experiment = c.manifest.get("experiment") or "<experiment.toml>"
    command = str(c.manifest.get("command") or "")
    ran = "windquad " + command[command.index("run-campaign"):] if "run-campaign" in command else \
        f"windquad run-campaign {experiment}"  # as it was run, with its --set options
    blocks: list[Block] = [
        Heading(2, "Reproduce"),
        Code(f"{ran}\nwindquad report {c.results_dir}\nwindquad rerun {c.results_dir} RUN_ID"),
        Para("The same run-campaign command again picks up where a campaign stopped and runs nothing that is "
             "done: runs are identified by a hash of their content (run_id). `windquad rerun` reproduces one "
             "run from its row and journal alone and compares its series with the stored one exactly.")]
    return blocks + _reproduction_note(c)


def _reproduction_note(c: _Campaign) -> list[Block]:
    """The reproduction's sentence, only for a campaign of the project's own reproduction
    experiment (experiments/<name>.toml of REPRODUCTION_CAMPAIGNS), never a user's campaign
    that sits beside it or shares a name; changed by --set or --controller, it says so."""
    source = PurePath(str(c.manifest.get("experiment") or ""))
    ours = project_root() / "experiments" / f"{c.name}.toml"
    if c.name not in REPRODUCTION_CAMPAIGNS or source.name != ours.name or source.parent.name != "experiments" \
            or not ours.is_file() or (source.is_absolute() and Path(source) != ours):
        return []
    changes = [f"`{k} = {v}`" for k, v in (c.manifest.get("overrides") or {}).items()]
    if isinstance(c.manifest.get("controller"), dict):
        changes.append(f"flown by `{c.manifest['controller'].get('name')}`")
    link = "[reproduction.html](../reproduction.html)"  # beside the campaigns' folders (make run-campaign)
    if changes:
        return [Para(f"This campaign runs the paper reproduction's experiment `experiments/{ours.name}`, changed "
                     f"here ({', '.join(changes)}): the reproduction ({link}, `make run-campaign`) runs it "
                     "unchanged, so its numbers are not these.")]
    return [Para(f"This campaign is part of the paper reproduction: {link} (`make run-campaign`).")]


def _runs_section(c: _Campaign) -> list[Block]:
    """The run table (the first MAX_TABLE_ROWS), then the runs that did not complete."""
    runs, swept, metrics = c.runs, c.swept, c.metrics
    blocks: list[Block] = [Heading(2, "Runs")]
    if len(runs) > MAX_TABLE_ROWS:
        blocks.append(Para(f"The first {MAX_TABLE_ROWS} of {len(runs)} runs in design order; "
                           "every run is in `runs.parquet`."))
    has_message = bool((runs["message"].str.strip() != "").any())
    # a run by its controller and condition: the name holds the swept values, so they are not repeated
    named = "controller.fmu" in swept
    shown = [] if named else swept
    header = (["run"] if named else []) + ["run_id", "status"] + [labelled(k, c.units) for k in [*shown, *metrics]] \
        + (["message"] if has_message else [])
    numeric = [False] * (3 if named else 2) + [not is_categorical(runs[k]) for k in shown] + [True] * len(metrics) \
        + ([False] if has_message else [])
    rows, classes = [], []
    for _, row in runs.head(MAX_TABLE_ROWS).iterrows():
        cells = ([run_name(row, swept, c.manifest)] if named else []) + [row["run_id"], row["status"]] \
            + [_value(row, k) for k in shown] + [fmt(row[m]) for m in metrics]
        if has_message:
            cells.append(_short(row["message"]))
        rows.append(cells)
        classes.append("" if row["status"] == "completed" else "failed")
    blocks.append(Table(header, rows, numeric, classes))  # units in the header, from the field metadata
    return blocks + _missing_values(c) + _failed_runs(c)


def _missing_values(c: _Campaign) -> list[Block]:
    """Why a metric has no value ('-') in completed runs: its definition, and what those runs share."""
    done = c.done
    definitions = {m.name: m.description for m in METRICS}
    items = []
    for metric in c.metrics:
        missing = done[pd.to_numeric(done[metric], errors="coerce").isna()]
        if missing.empty:
            continue
        shared = [f"{k} = {_value(missing.iloc[0], k)}" for k in c.swept
                  if missing[k].astype(str).nunique() == 1 and done[k].astype(str).nunique() > 1]
        where = f" (all with {', '.join(shared)})" if shared else ""
        reasons = list(dict.fromkeys(r for r in (nan_reason(n, metric) for n in missing["notes"]) if r))
        if reasons:  # the runs' own notes (campaign/metrics.py metric_notes): what each lacked
            items.append(f"`{metric}` is `-` in {len(missing)} of {len(done)} completed runs{where}: "
                         + "; ".join(reasons) + ".")
            continue
        items.append(f"`{metric}` is `-` in {len(missing)} of {len(done)} completed runs{where}: it is the "
                     f"{definitions.get(metric, 'metric')}; those runs have no value by that definition.")
    return [Para("Missing values:"), Bullets(items)] if items else []


def nan_reason(notes: str, metric: str) -> str:
    """The reason a run's notes (runs.parquet `notes`) give for `metric` being NaN, or ""."""
    for clause in str(notes or "").split("; "):
        why, _, names = clause.rpartition(": ")
        if metric in names.split(", "):
            return why
    return ""


def _failed_runs(c: _Campaign) -> list[Block]:
    failed = c.runs[c.runs["status"] != "completed"]
    if not len(failed):
        return []
    blocks: list[Block] = [Heading(3, f"Runs that did not complete ({len(failed)})")]
    if len(failed) > MAX_TABLE_ROWS:
        blocks.append(Para(f"The first {MAX_TABLE_ROWS} of {len(failed)}."))
    rows = [[r["run_id"], r["status"]] + [_value(r, k) for k in c.swept] + [_short(r["message"], 400) or "-"]
            for _, r in failed.head(MAX_TABLE_ROWS).iterrows()]
    blocks.append(Table(["run_id", "status"] + c.swept + ["message"], rows,
                        [False, False] + [False] * len(c.swept) + [False], ["failed"] * len(rows)))
    return blocks


def _comparison_sections(c: _Campaign) -> list[Block]:
    """A swept FMU (a controller comparison): one table per metric, FMU x condition."""
    runs = c.runs
    blocks: list[Block] = []
    for key in [k for k in c.swept if k.endswith(".fmu")]:
        conditions = [k for k in c.swept if k != key and k in runs.columns]
        title = "the controllers" if key == "controller.fmu" else key
        blocks.append(Heading(2, f"Comparison of {title}"))
        blocks.append(Para("Completed runs; one row per FMU (by its name), one column per condition: a "
                           "combination of the other swept values" +
                           (f" ({', '.join(f'`{k}`' for k in conditions)})" if conditions else "") +
                           "; the median when a condition has several runs. A cell says how many of its runs "
                           "did not complete: its median is over the others."))
        for metric in [m for m in COMPARISON_METRICS if m in runs.columns]:
            columns, rows = comparison_table(runs, key, conditions, metric)
            blocks.append(Heading(3, labelled(metric, c.units)))
            blocks.append(Table(["controller" if key == "controller.fmu" else key] + columns, rows,
                                [False] + [True] * len(columns)))
    return blocks


def comparison_table(runs: pd.DataFrame, key: str, conditions: list[str], metric: str
                     ) -> tuple[list[str], list[list[str]]]:
    """(the conditions, one row per FMU of key: its name, then per condition the metric's median
    over the completed runs and how many of the condition's runs did not complete)."""
    label = runs.apply(condition_label, axis=1, args=(conditions,)) if conditions else \
        pd.Series("all", index=runs.index)
    table = runs.assign(_condition=label, _fmu=runs[key].map(fmu_name),
                        _failed=(runs["status"] != "completed").astype(int))
    failed = table.pivot_table(index="_fmu", columns="_condition", values="_failed", aggfunc=["sum", "count"],
                               sort=False)
    done = table[table["status"] == "completed"]
    pivot = done.pivot_table(index="_fmu", columns="_condition", values=metric, aggfunc="median", sort=False) \
        if len(done) else pd.DataFrame()
    pivot = pivot.reindex(index=failed.index, columns=failed["sum"].columns)
    rows = [[str(i)] + [_median_cell(pivot.at[i, col], failed.at[i, ("sum", col)], failed.at[i, ("count", col)])
                        for col in pivot.columns] for i in pivot.index]
    return [str(col) for col in pivot.columns], rows


def _median_cell(value, failed, runs) -> str:
    """A comparison cell: the median of the completed runs, and how many of the cell's runs failed."""
    if is_missing(runs) or not runs:
        return "-"  # no run in that combination
    lost = int(failed)
    return fmt(value) + (f" ({lost} of {int(runs)} failed)" if lost else "")


def _metrics_section(c: _Campaign) -> list[Block]:
    """Every main metric against each swept parameter, completed runs only."""
    done = c.done
    blocks: list[Block] = [Heading(2, "Metrics against the swept parameters")]
    if not c.swept:
        return blocks + [Para("No parameter was swept.")]
    if done.empty:
        return blocks + [Para("No run completed: nothing to draw.")]
    if not c.metrics:
        return blocks + [Para("runs.parquet has none of the main metrics.")]
    blocks.append(Para(f"Completed runs only ({len(done)}); every point is a run, replicates included."))
    titles = {m: labelled(m, c.units) for m in c.metrics}
    group = next((k for k in c.swept if k.endswith(".fmu")), None)  # a controller comparison: one series each
    if group:
        who = "controller" if group == "controller.fmu" else f"`{group}`"
        blocks.append(Para(f"One colour per {who}; integer codes and values with few levels on categorical "
                           "axes, each FMU's points side by side."))
    for i, axis in enumerate(c.axes):
        blocks.append(Heading(3, axis.name))
        plain = axis.single and not axis.codes  # else its values by label: '(a, b)', a code's name
        column = axis.columns[0] if plain else axis.name
        frame = done if plain else done.assign(**{column: axis.labels(done)})
        png = figure_png(metric_figure(frame, column, c.metrics, titles, group=group, order=axis.order or None,
                                       xlabel=axis.axis_label))
        blocks.append(Image(png, f"metrics_{i:02d}_{_safe(axis.name)}.png", f"metrics against {axis.name}"))
    return blocks


def _maps_section(c: _Campaign) -> list[Block]:
    """A grid over two or more design axes: every main metric as a 2-D map."""
    done = c.done
    if len(c.axes) < 2 or done.empty or not c.metrics or not is_grid(c.runs, c.axes):
        return []
    x, y, facet, rest = map_axes(c.axes, c.runs)
    where = f", one panel per value of `{facet.name}`" if facet else ""
    folded = f"; each cell the median over `{'`, `'.join(a.name for a in rest)}`" if rest else ""
    blocks: list[Block] = [Heading(2, "Maps over the grid"),
                           Para(f"Each metric over `{x.name}` and `{y.name}`{where}{folded}: a cell is a design "
                                "point, its colour and the number in it the metric of its completed run (the "
                                "median when it has several); one colour scale per metric.")]
    for i, metric in enumerate(c.metrics):
        label = labelled(metric, c.units)
        png = figure_png(map_figure(done, x, y, facet, metric, label, rest))
        blocks.append(Image(png, f"map_{i:02d}_{_safe(metric)}.png", f"{metric} over {x.name} and {y.name}"))
    return blocks


def _selected_section(c: _Campaign, selected: int | None) -> list[Block]:
    """The time series of a few runs: those manifest.json selects, else the best, the median and
    the worst by a metric (study/selection.py)."""
    picked, how = _selected_ids(c, selected)
    folder = ResultsFolder(c.results_dir)
    # a campaign that keeps no series (metrics-only): said once, not under every run
    none_kept = bool(picked) and not any(folder.has_series(rid) for rid, _ in picked)
    if not picked:
        text = "No run selected."
    elif none_kept:
        text = (f"The runs are {how}. No figure: this campaign keeps no time series (a metrics-only "
                f"campaign, `series = false`); `windquad rerun {c.results_dir} RUN_ID` writes a run's series.")
    else:
        text = f"Time series of {how}."
    blocks: list[Block] = [Heading(2, "Selected runs"), Para(text)]
    by_id = c.runs.set_index("run_id", drop=False)
    for rid, place in picked:
        row = by_id.loc[rid]
        if isinstance(row, pd.DataFrame):  # a duplicated run_id: take its first row
            row = row.iloc[0]
        blocks += _selected_run(c, rid, row, place, draw=not none_kept)
    return blocks


def _selected_run(c: _Campaign, rid: str, row: pd.Series, place: str = "", draw: bool = True) -> list[Block]:
    facts = [f"status: {row['status']}" + (f" ({_short(row['message'])})" if row["message"] else "")]
    if c.swept:
        facts.append(_swept_text(row, c.swept))
    if c.metrics and row["status"] == "completed":
        facts.append(", ".join(f"{m} = {fmt(row[m])}" for m in c.metrics))
    name = run_name(row, c.swept, c.manifest)
    facts.append(f"run id: {rid}")
    blocks: list[Block] = [Heading(3, f"{place}: {name}" if place else name), Bullets(facts)]
    if not draw:
        return blocks
    df, why = _read_series(c.results_dir, rid)
    if df is None:
        return blocks + [Para(f"No figure: {why}.")]
    title = (f"{place}: " if place else "") + name + (f" ({row['status']})" if row["status"] != "completed" else "")
    if c.swept:
        parts = [f"{k} = {_value(row, k)}" for k in c.swept]
        title += "\n" + "\n".join(", ".join(parts[i:i + 3]) for i in range(0, len(parts), 3))
    tau_max, note = _tau_max(row)
    png = figure_png(run_figure(df, title, tau_max, note))
    return blocks + [Image(png, f"run_{rid}.png", f"time series of run {rid}")]


def _selected_ids(c: _Campaign, selected: int | None) -> tuple[list[tuple[str, str]], str]:
    """[(run_id, its place in the ranking or '')] and how they were chosen."""
    runs, notes = c.runs, c.notes
    known = set(runs["run_id"])
    from_manifest = c.manifest.get("selected_runs")
    if from_manifest is not None:
        ids = [str(r) for r in from_manifest]
        unknown = [r for r in ids if r not in known]
        if unknown:
            notes.append(f"selected run(s) not in runs.parquet: {', '.join(unknown)}")
        picked = [(r, "") for r in dict.fromkeys(r for r in ids if r in known)]
        how = "the runs manifest.json selects"
    else:
        n = min(DEFAULT_SELECTED if selected is None else selected, MAX_SELECTED)
        metric = ranking_metric(runs, c.metrics)
        if metric is None:  # no metric to rank by: the first completed
            picked = [(r, "") for r in runs.loc[runs["status"] == "completed", "run_id"].tolist()[:n]]
            how = f"the first {len(picked)} completed run{'s' if len(picked) != 1 else ''} (no metric to rank by)"
        else:
            picked = representative(runs, metric, n)
            ranked = int(pd.to_numeric(c.done[metric], errors="coerce").notna().sum())
            how = (f"{len(picked)} of the {ranked} completed runs with a value of `{labelled(metric, c.units)}`, "
                   f"chosen by it: " + ", ".join(dict.fromkeys(p for _, p in picked)) + " (lowest is best)")
        if len(picked) < n:
            how += f" ({n} asked for)"
    if len(picked) > MAX_SELECTED:
        notes.append(f"{len(picked)} runs selected; drawing the first {MAX_SELECTED}.")
        picked = picked[:MAX_SELECTED]
    return picked, how


def _tau_max(row: pd.Series) -> tuple[float | None, str]:
    for key in ("controller.tau_max", "plant.tau_max"):
        if key in row.index and not is_missing(row[key]):
            try:
                return float(row[key]), ""
            except (TypeError, ValueError):
                pass
    return MetricSettings().tau_max, " (default)"


def _notes_section(c: _Campaign) -> list[Block]:
    return [Heading(2, "Notes"), Bullets(c.notes)] if c.notes else []


# ----------------------------------------------------------------------------- the report

def _build(results_dir: Path, selected: int | None) -> tuple[str, list[Block]]:
    c = _read_campaign(results_dir)
    blocks: list[Block] = [Heading(1, f"Campaign report: {c.name}")]
    blocks += _campaign_section(c)
    blocks += _reproduce_section(c)
    blocks += _runs_section(c)
    blocks += _comparison_sections(c)
    blocks += _maps_section(c)
    blocks += _metrics_section(c)
    blocks += sensitivity_section(results_dir)  # after `windquad sensitivity`
    blocks += tune_section(results_dir)  # of a `windquad tune` folder
    blocks += _selected_section(c, selected)  # may add notes: before the notes
    blocks += _notes_section(c)
    return c.name, blocks


def write_report(results_dir: Path, selected: int | None = None) -> tuple[Path, Path]:
    """Write results_dir/report.md (figures in results_dir/report_files/) and a
    self-contained results_dir/report.html; return both paths.

    `selected`: how many completed runs get time-series figures (default 3: the best, the median
    and the worst by the tracking error, at most 8)
    when manifest.json does not list `selected_runs`; the manifest's list wins."""
    results_dir = Path(results_dir)
    if selected is not None and selected < 0:
        raise ValueError(f"selected must be >= 0, not {selected}")
    title, blocks = _build(results_dir, selected)
    return write_document(results_dir, "report", f"Campaign report: {title}", blocks)
