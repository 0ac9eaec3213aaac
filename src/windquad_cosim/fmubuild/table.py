"""A time-series source: a CSV or Parquet table built into a co-simulation FMU of
the project's framework, whose outputs play the table's columns.

    build_table_fmu("measured_wind.csv", "build/fmus/fmi2/measured_wind.fmu")
    windquad table-fmu measured_wind.csv -o measured_wind.fmu [--linear] [--hold-outside]

The first column is the time [s], increasing; every other column becomes a
Real output of the same name. A column's unit is read from its header,
`wind_x [m/s]` (CSV), or from its field metadata `unit` (Parquet). Between rows
the output holds the row at or before t (`linear = false`) or interpolates
linearly; a time outside the table is refused with an error naming it, or held
at the first or last row (`hold_outside = true`). Both are parameters, so a
system may change them; the build's options give their start values.

The table is compiled into the FMU (its data as C arrays), so the FMU is
self-contained: it runs in windquad, fmpy, libcosim and ecos alike, and a run's
provenance names it by its sha256 like any other FMU. The FMI Cross-Check's
`*_in.csv` input files (a "time" column, then one per input) are such tables."""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

from ..errors import BuildError

_UNIT = re.compile(r"^\s*(.*?)\s*\[([^\]]*)\]\s*$")
_INDEX = re.compile(r"^.*\S\[\d+(,\s*\d+)*\]$")  # e[1], A[1,2]: an array's scalar, as result files name them
_C_NAME = re.compile(r"[^A-Za-z0-9_]")


MAX_COLUMNS_ENV = "WINDQUAD_TABLE_MAX_COLUMNS"
MAX_COLUMNS = 2000  # 2000 columns build in about 15 s; 20000 did not in 5 minutes


def max_columns() -> int:
    """The most columns a table may have (WINDQUAD_TABLE_MAX_COLUMNS, default MAX_COLUMNS)."""
    import os

    text = os.environ.get(MAX_COLUMNS_ENV)
    if text is None:
        return MAX_COLUMNS
    if not text.strip().isdigit() or int(text) < 2:
        raise BuildError(f"environment variable {MAX_COLUMNS_ENV}={text!r}: expected a whole number of at least 2")
    return int(text)


def read_table(path: Path) -> tuple[list[str], list[str | None], list[list[float]]]:
    """(column names, units, columns of floats) of a CSV or Parquet table."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path) if path.suffix.lower() == ".parquet" else pacsv.read_csv(path)
    except (OSError, pa.ArrowException) as exc:
        raise BuildError(f"{path}: not a readable CSV or Parquet table: {exc}") from None
    cap = max_columns()
    if table.num_columns > cap:  # each column is a C field and an output: thousands take minutes to compile
        raise BuildError(f"{path}: {table.num_columns} columns, more than {cap} (the time and {cap - 1} outputs); "
                         f"split the table, or raise {MAX_COLUMNS_ENV}")
    if table.num_columns == 1:  # a CSV of another separator reads as one column of text
        sep = next((c for c in (";", "\t", "|") if c in table.schema.names[0]), None)
        raise BuildError(f"{path}: one column only ('{table.schema.names[0][:60]}'); expected a time column and "
                         "at least one more" + (f", separated by commas (this file is separated by {sep!r})"
                                                if sep else ""))
    names, units, columns = [], [], []
    for i, (field, column) in enumerate(zip(table.schema, table.columns)):
        name, unit = field.name, None
        if not name.strip():  # before its cells: an empty header is most often a trailing comma
            raise BuildError(f"{path}: column {i + 1} has no name"
                             + (" (a trailing comma?)" if i == table.num_columns - 1 else ""))
        m = None if _INDEX.match(name) else _UNIT.match(name)
        if m:
            name, unit = m[1], m[2] or None
        meta = field.metadata or {}
        unit = unit or (meta.get(b"unit", b"").decode() or None)
        try:
            cells = column.cast(pa.float64()).to_pylist()
        except pa.ArrowException:  # text, a list, a timestamp: no number of seconds or of the signal
            raise BuildError(f"{path}: column '{field.name}' is not numbers (its type is {field.type})") from None
        empty = next((r for r, v in enumerate(cells) if v is None), None)
        if empty is not None:  # pyarrow's CSV reader reads an empty cell, NaN and null as null
            raise BuildError(f"{path}: column '{field.name}', data row {empty + 1}: an empty or NaN cell; "
                             "expected a finite number")
        values = [float(v) for v in cells]
        if any(not math.isfinite(v) for v in values):
            raise BuildError(f"{path}: column '{field.name}' has a value that is not a finite number")
        names.append(name)
        units.append(unit)
        columns.append(values)
    if len(names) < 2 or not columns[0]:
        raise BuildError(f"{path}: expected a time column and at least one more, with at least one row")
    times = columns[0]
    back = next((r for r, (a, b) in enumerate(zip(times, times[1:])) if b <= a), None)
    if back is not None:
        raise BuildError(f"{path}: the time column '{names[0]}' must increase strictly; data row {back + 2} "
                         f"has {times[back + 1]!r} after {times[back]!r}")
    if units[0] not in (None, "s"):  # the FMU's time is in seconds; a table in ms would play 1000 times slower
        raise BuildError(f"{path}: the time column '{names[0]}' is in [{units[0]}]; expected seconds [s]")
    problems = _name_problems(names)
    if problems:
        raise BuildError(f"{path}: " + "; ".join(problems))
    return names, units, columns


def _name_problems(names: list[str]) -> list[str]:
    """Output names the FMU cannot have: empty, twice, or a name of its own (time, its parameters, the C
    names of the other columns)."""
    problems, seen = [], set()
    c_names = {f"column_{j}" for j in range(len(names) - 1)}
    for i, name in enumerate(names[1:]):
        if not name.strip():
            problems.append(f"column {i + 2} has no name")
        elif name in seen:
            problems.append(f"column '{name}' is there twice")
        elif name in {"time", "linear", "hold_outside"} or (name in c_names and name != f"column_{i}"):
            problems.append(f"column '{name}': the FMU has a variable of that name; rename the column")
        seen.add(name)
    return problems


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _model_toml(identifier: str, names: list[str], units: list, linear: bool, hold_outside: bool) -> str:
    lines = ["[model]", f"identifier = {_toml_string(identifier)}",
             f"description = {_toml_string('Time-series source: ' + ', '.join(names[1:]))}", ""]
    for i, (name, unit) in enumerate(zip(names[1:], units[1:])):
        lines += ["[[variable]]", f"name = \"column_{i}\"",
                  *([f"fmi_name = {_toml_string(name)}"] if name != f"column_{i}" else []),
                  "causality = \"output\"", f"description = {_toml_string(f'column {name} of the table')}"]
        lines += [f"unit = {_toml_string(unit)}"] if unit else []
        lines.append("")
    lines += ["[[variable]]", 'name = "linear"', 'type = "Boolean"', 'causality = "parameter"',
              f"start = {'true' if linear else 'false'}",
              'description = "Interpolate linearly between rows (false: hold the row at or before t)"', "",
              "[[variable]]", 'name = "hold_outside"', 'type = "Boolean"', 'causality = "parameter"',
              f"start = {'true' if hold_outside else 'false'}",
              'description = "Hold the first or last row outside the table (false: a time outside is an error)"',
              ""]
    return "\n".join(lines)


def _model_c(names: list[str], columns: list[list[float]]) -> str:
    n, rows = len(names) - 1, len(columns[0])
    data = ",\n".join("    {" + ", ".join(repr(c[r]) for c in columns[1:]) + "}" for r in range(rows))
    times = ", ".join(repr(t) for t in columns[0])
    outputs = "\n".join(f"    m->v.column_{i} = out[{i}];" for i in range(n))
    return f'''/* Generated by windquad_cosim.fmubuild.table: a table played as outputs. */
#include "cosim.h"

#define N_ROWS {rows}
#define N_COLUMNS {n}
static const double T[N_ROWS] = {{{times}}};
static const double Y[N_ROWS][N_COLUMNS] = {{
{data}
}};

/* the row at or before t (0 before the first); a row within the time tolerance of t counts as
 * reached: an importer's t = n h is an ulp off the table's n h at times (cosim_time_tolerance) */
static long row_at(const Instance *inst, double t) {{
    long lo = 0, hi = N_ROWS - 1;
    double tol = cosim_time_tolerance(inst, t);
    if (t < T[0]) return 0;
    while (lo < hi) {{
        long mid = (lo + hi + 1) / 2;
        if (T[mid] <= t + tol) lo = mid; else hi = mid - 1;
    }}
    return lo;
}}

static bool outside(const Instance *inst, double t) {{
    return t < T[0] - cosim_time_tolerance(inst, t) || t > T[N_ROWS - 1] + cosim_time_tolerance(inst, t);
}}

Status model_initialize(Instance *inst, ModelData *m) {{
    if (!m->v.hold_outside && outside(inst, m->v.time)) {{
        cosim_error(inst, "the start time %g is outside the table [%g, %g] (hold_outside = false)", m->v.time,
                    T[0], T[N_ROWS - 1]);
        return STATUS_ERROR;
    }}
    return STATUS_OK;
}}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {{
    double out[N_COLUMNS];
    long i = row_at(inst, t), c;
    for (c = 0; c < N_COLUMNS; c++) {{
        out[c] = Y[i][c];
        if (m->v.linear && i + 1 < N_ROWS && t > T[i]) {{  /* (t may be an ulp short of T[i]: then T[i]) */
            double w = (t - T[i]) / (T[i + 1] - T[i]);
            out[c] = Y[i][c] + w * (Y[i + 1][c] - Y[i][c]);
        }}
    }}
{outputs}
}}

Status model_do_step(Instance *inst, ModelData *m, double t, double h) {{
    if (!m->v.hold_outside && outside(inst, t + h)) {{
        cosim_error(inst, "t = %g is outside the table [%g, %g] (hold_outside = false)", t + h, T[0],
                    T[N_ROWS - 1]);
        return STATUS_ERROR;
    }}
    return STATUS_OK;
}}
'''


def build_table_fmu(table: Path | str, out: Path | str, version: str = "2.0", linear: bool = False,
                    hold_outside: bool = False) -> Path:
    """Build the table's FMU at `out` (FMI 1.0, 2.0 or 3.0) and return its path."""
    from .build import build_fmu

    table, out = Path(table), Path(out)
    names, units, columns = read_table(table)
    identifier = "wqtable_" + _C_NAME.sub("_", out.stem)
    with tempfile.TemporaryDirectory(prefix="wq-table-") as tmp:
        model = Path(tmp) / "models" / out.stem
        model.mkdir(parents=True)
        (model / "model.toml").write_text(_model_toml(identifier, names, units, linear, hold_outside))
        (model / "model.c").write_text(_model_c(names, columns))
        built = build_fmu(model, version, Path(tmp) / "out", force=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        built.replace(out)
    return out
