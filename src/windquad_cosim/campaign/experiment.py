"""Experiments: a system (by `extends` of the shared wiring) plus parameter
overrides plus a design, expanded into runs with content-hash run ids.

    [design]
    method = "grid"        # grid | zip | random | lhs | sobol | saltelli | morris (salib_design.py)
    samples = 16           # random / lhs / sobol
    seed = 0               # sampler seed; replicate seeds derive from it
    replicates = 1
    seed_parameter = "wind.seed"   # what each replicate varies
    [design.values]        # grid / zip: "comp.param" = [v1, v2, ...]; in a grid,
                           # "a.p+b.q" = [[p1, q1], [p2, q2]] varies p and q together
    [design.ranges]        # random / lhs / sobol: "comp.param" = [low, high]
    [design.links]         # "comp.param" = "other.param": copied in every run
    [metrics]              # MetricSettings overrides (transient, settle_tol, ...)

Keys may name component parameters, `comp.fmu` (swap an FMU), or `master.X`.
Everything is checked before any run starts: every run's system goes through
the interface check."""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import hashlib
import itertools
import json
import math
import re
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SystemDescriptionError
from ..master.execution import effective_values, setting_values, typed_value
from ..master.system import (
    BOOLEAN,
    INTEGER,
    NUMBER,
    STRING,
    SYSTEM,
    VALUE,
    ListOf,
    MapOf,
    MasterSettings,
    SystemSpec,
    Table,
    check_system,
    float_interval,
    merge,
    parse_system,
    read_toml,
    split_endpoint,
    structural_values,
    value_problem,
)
from .controllers import ControllerSetting, Replacement, narrow_points, python_sources_to_fmus, replace_controller
from .extra_metrics import extra_problems, unrecorded
from .folder import check_name, plain_name
from .metrics import MetricSettings
from .salib_design import SALIB_KEYS, SALIB_METHODS
from .salib_design import points as salib_points
from .tune_spec import TUNE

METHODS = ("grid", "zip", "random", "lhs", "sobol", *SALIB_METHODS)
MAX_RUNS = 10_000_000  # a design beyond this is a typo, not a campaign: refused before anything is allocated

# The tables an experiment adds to a system file (master/system/schema.py declares the system's).
EXPERIMENT = SYSTEM.extended(
    campaign=Table({"name": STRING, "description": STRING, "series": BOOLEAN}),
    design=Table({
        "method": STRING, "samples": INTEGER, "seed": INTEGER, "replicates": INTEGER, "seed_parameter": STRING,
        "second_order": BOOLEAN, "levels": INTEGER,
        "values": MapOf(ListOf(VALUE), "lists of values"),
        "ranges": MapOf(ListOf(NUMBER, "[low, high] numbers"), "[low, high] ranges"),
        "links": MapOf(STRING, "'comp.param' names"),
    }),
    metrics=Table({**{name: NUMBER for name in MetricSettings.__dataclass_fields__ if name != "extra"},
                   "extra": ListOf(STRING, "\"f(comp.var)\" texts")}),
    report=Table({"selected_runs": ListOf(STRING, "run ids")}),
    tune=TUNE,  # `windquad tune` (tune_spec.py); run-campaign leaves it alone
).owning("design", "campaign", "report")  # an experiment's own: a file extending it states its own


class Run:
    """One run of an experiment: its design values, its id, and (computed when
    asked, never stored: a design may hold 100,000 runs) its merged system
    description `data` and its parsed `spec`. The runs of one structure (the same
    FMUs, step multiples, master settings and recording) share one _Shared."""

    __slots__ = ("index", "run_id", "values", "replicate", "fmu_sha256", "_shared", "_at")

    def __init__(self, index: int, run_id: str, values: dict[str, Any], replicate: int, shared: "_Shared",
                 at: int) -> None:
        self.index = index
        self.run_id = run_id
        self.values = values          # the design's values for this run (comp.param -> value)
        self.replicate = replicate
        self.fmu_sha256 = shared.fmu_sha256
        self._shared = shared
        self._at = at                 # the position in the design (before equal runs are dropped)

    @property
    def data(self) -> dict:
        """The merged system description of this run (shares unchanged tables with the experiment's: read only)."""
        return _apply(self._shared.data, self.values)

    @property
    def spec(self) -> SystemSpec:
        return parse_system(self.data, f"{self._shared.source} {_where(self._at, self.values)}".rstrip())

    @property
    def fmu_paths(self) -> dict[str, Path]:
        """component -> its FMU file, in component order."""
        return self._shared.fmu_paths

    def effective_values(self) -> dict[str, Any]:
        """Every effective value (master/execution/provenance.py effective_values and setting_values)."""
        return self._shared.effective_values(self)

    @property
    def check_key(self) -> str:
        """What a worker may take as checked (_Shared.check_key)."""
        return self._shared.check_key

    def __repr__(self) -> str:
        return f"Run(index={self.index}, run_id={self.run_id!r}, values={self.values!r})"


@dataclass
class Experiment:
    name: str
    source: Path
    data: dict                      # merged TOML, --set applied
    runs: list[Run]
    swept: list[str]                # design keys, in order
    metric_settings: MetricSettings
    description: str = ""
    report: dict = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)  # the --set values, as given
    controller: Replacement | None = None   # what --controller replaced (campaign/controllers.py)
    sources: dict[str, dict] = field(default_factory=dict)  # comp -> the Python source its FMU was built from
    design_runs: int = 0                    # design points x replicates, before equal runs were merged
    # columns runs.parquet adds to some runs' rows (run_id -> {column: value}) and their (unit, description)
    run_columns: dict[str, dict[str, Any]] = field(default_factory=dict)
    column_fields: dict[str, tuple[str, str]] = field(default_factory=dict)
    series: bool = True  # [campaign] series = false: metrics-only runs, no series files (journal_lines.py)


def _partition(key: str) -> tuple[str, str, str]:
    """'comp.var' -> (comp, '.', var) as str.partition gives it, a quoted component name
    ('"Thrust Allocation".k') read as one (master/system/names.py)."""
    parts = split_endpoint(key)
    return (parts[0], ".", parts[1]) if parts else (key, "", "")


def _nested(key: str, value: Any) -> dict:
    """'controller.K_s_x' -> {'components': {'controller': {'parameters': {'K_s_x': v}}}}"""
    comp, _, var = _partition(key)
    if comp in ("master", "record"):
        return {comp: {var: value}}
    if var == "fmu":
        return {"components": {comp: {"fmu": str(value)}}}
    if var in ("step_multiple", "fmi_version"):
        return {"components": {comp: {var: value}}}
    return {"components": {comp: {"parameters": {var: value}}}}


def _apply(data: dict, values: dict[str, Any]) -> dict:
    """data with values set (master.system.merge's result, but the tables the
    values leave alone are shared with data, not copied)."""
    out = data
    for key, value in values.items():
        out = merge(out, _nested(key, value), copy_base=False)
    return out




def _check_key(key: str, data: dict, where: str, problems: list[str]) -> None:
    comp, dot, var = _partition(key)
    if not dot or not var:
        problems.append(f"{where}: '{key}' is not of the form component.parameter")
        return
    if comp == "record":
        if var != "interval":
            problems.append(f"{where}: '{key}': of [record] only record.interval can be set")
        return
    if comp == "master":
        if var not in vars(MasterSettings()):
            problems.append(f"{where}: master has no setting '{var}'"
                            + _did_you_mean(var, vars(MasterSettings())))
        return
    components = data.get("components", {})
    if comp not in components:
        problems.append(f"{where}: no component '{comp}'" + _did_you_mean(comp, components))


def _did_you_mean(name: str, choices) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    """scipy.stats.qmc.LatinHypercube(d=d, seed=seed).random(n), the same numbers
    (scramble, no optimisation; tests/campaign/test_designs.py compares them), without
    importing scipy.stats (about 1.5 s)."""
    rng = np.random.default_rng(seed)
    samples = rng.uniform(size=(n, d))
    perms = np.tile(np.arange(1, n + 1), (d, 1))
    for i in range(d):
        rng.shuffle(perms[i, :])
    return (perms.T - samples) / n


def _samples(method: str, ranges: dict[str, list], n: int, seed: int, problems: list[str],
             design: dict | None = None) -> list[dict]:
    keys = list(ranges)
    lows, highs = [], []
    for key in keys:
        r = ranges[key]
        if (not isinstance(r, list) or len(r) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                                          for v in r)):
            problems.append(f"design.ranges.{key} must be [low, high] numbers, got {r!r}")
            return []
        if not all(math.isfinite(v) for v in r):
            problems.append(f"design.ranges.{key} = {r}: low and high must be finite numbers")
            return []
        if r[0] > r[1]:
            problems.append(f"design.ranges.{key} = {r}: low {r[0]} is greater than high {r[1]}")
            return []
        lows.append(float(r[0]))
        highs.append(float(r[1]))
    if isinstance(n, int) and not isinstance(n, bool) and n > MAX_RUNS:
        problems.append(f"design.samples = {n}: at most {MAX_RUNS:,} runs in one campaign")
        return []
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        problems.append(f"design.samples must be a positive integer for method '{method}', got {n!r}")
        return []
    d = len(keys)
    design = design or {}
    if method in SALIB_METHODS:
        return salib_points({"method": method, "ranges": ranges, "samples": n, "seed": seed,
                             **{k: v for k, v in design.items() if k in SALIB_KEYS or k == "replicates"}}, problems)
    if method == "random":
        unit = np.random.default_rng(seed).random((n, d))
    elif method == "lhs":
        unit = latin_hypercube(n, d, seed)
    else:
        from scipy.stats import qmc

        with warnings.catch_warnings():  # scipy's note on n not a power of 2 (balance): docs/guide.md says it,
            warnings.simplefilter("ignore", UserWarning)  # the console need not print its source line
            unit = qmc.Sobol(d=d, scramble=True, seed=seed).random(n)
    # qmc.scale's arithmetic: sample * (upper - lower) + lower
    points = unit * (np.array(highs) - np.array(lows)) + np.array(lows) if d else unit
    return [dict(zip(keys, p)) for p in points.tolist()]


def expand_design(design: dict, problems: list[str]) -> tuple[list[dict], list[str]]:
    """The design's points (without replicates) and the swept keys."""
    method = design.get("method", "grid")
    if method not in METHODS:
        problems.append(f"design.method must be one of {METHODS}, got {method!r}")
        return [], []
    unknown = set(design) - {"method", "samples", "seed", "replicates", "seed_parameter", "values", "ranges",
                             "links", *SALIB_KEYS}
    if unknown:
        problems.append(f"design has unknown keys {sorted(unknown)}")
    values = design.get("values", {})
    ranges = design.get("ranges", {})
    for table in ("values", "ranges", "links"):
        if not isinstance(design.get(table, {}), dict):
            problems.append(f"design.{table} must be a table of \"comp.param\" keys, got {design[table]!r}")
    seed = design.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        problems.append(f"design.seed must be an integer, got {seed!r}")
    if problems:
        return [], []
    if method != "grid" and any("+" in key for key in values):
        problems.append(f"design.values: keys joined with '+' vary together inside a grid; method is '{method}'")
        return [], []
    if method in ("grid", "zip"):
        if ranges:
            problems.append(f"design.ranges is for random/lhs/sobol/saltelli/morris; method '{method}' takes "
                            "design.values")
        if not values:
            problems.append(f"the design is empty: method '{method}' needs design.values "
                            "(\"comp.param\" = [v1, v2, ...])")
            return [], []
        for key, vals in values.items():
            if not isinstance(vals, list) or not vals:
                problems.append(f"design.values.{key} must be a non-empty list, got {vals!r}")
        if problems:
            return [], []
        keys = list(values)
        if method == "grid":
            # "a+b" = [[a1, b1], [a2, b2]] moves a and b together inside the grid
            groups = []
            for key in keys:
                names = key.split("+")
                if len(names) > 1 and any(not isinstance(v, list) or len(v) != len(names) for v in values[key]):
                    problems.append(f"design.values.\"{key}\" must list [{', '.join(names)}] value lists")
                    return [], []
                groups.append([dict(zip(names, v if len(names) > 1 else [v])) for v in values[key]])
            if math.prod(len(g) for g in groups) > MAX_RUNS:
                problems.append(f"the grid crosses {' x '.join(str(len(g)) for g in groups)} values: more than "
                                f"{MAX_RUNS:,} runs in one campaign")
                return [], []
            points = [{k: v for part in combo for k, v in part.items()} for combo in itertools.product(*groups)]
            return points, [n for key in keys for n in key.split("+")]
        else:
            lengths = {k: len(v) for k, v in values.items()}
            if len(set(lengths.values())) != 1:
                problems.append(f"design method 'zip' needs lists of one length, got {lengths}")
                return [], []
            points = [dict(zip(keys, combo)) for combo in zip(*(values[k] for k in keys))]
        return points, keys
    if values:
        problems.append(f"design.values is for grid/zip; method '{method}' takes design.ranges")
    if not ranges:
        problems.append(f"the design is empty: method '{method}' needs design.ranges (\"comp.param\" = [low, high])")
        return [], []
    return _samples(method, ranges, design.get("samples"), int(design.get("seed", 0)), problems, design), \
        list(ranges)


def run_id_of(spec: SystemSpec, fmu_sha256: dict[str, str]) -> str:
    """Content hash of what determines a run's result: every component's FMU
    (sha256) and values, the connections, the master settings and the recording."""
    return hashlib.sha256(run_id_text(spec, fmu_sha256).encode()).hexdigest()[:16]


def run_id_text(spec: SystemSpec, fmu_sha256: dict[str, str]) -> str:
    """The text run_id_of hashes."""
    content = {
        "components": {n: {"fmu": fmu_sha256[n], "values": c.parameters, "step_multiple": c.step_multiple,
                           **({"sampled": c.sampled} if c.sampled is not None else {})}  # it fixes the order
                       for n, c in sorted(spec.components.items())},
        "connections": sorted(str(c) for c in spec.connections),
        "master": _hashed_master(spec.master),
        "record": [str(e) for e in spec.record],
        "interval": spec.output_interval,
    }
    return json.dumps(_normalised(content), sort_keys=True, default=str)


# Master settings added after run ids were first pinned: hashed only when they change
# something, so a run that does not use them keeps its id. While neither the error
# estimate nor the adaptive step is on, none of them changes anything.
# The iterative coupling's (master/execution/coupling.py) are hashed when it is on and they differ
# from their defaults.
_COUPLING_SETTINGS = ("coupling", "coupling_scope", "coupling_method", "coupling_tolerance", "coupling_max_iterations",
                      "coupling_relaxation", "tear")
_ADDED_SETTINGS = ("error_estimate", "error_order", "error_series", "step_parameters", "step_control", "tolerance",
                   "error_variables") + _COUPLING_SETTINGS


def _hashed_master(master) -> dict:
    out = asdict(master)
    out.pop("kernel", None)  # the loop (master.kernel) gives the same results bit for bit: not part of the id
    defaults = asdict(type(master)())
    off = out.get("error_estimate") == "none" and out.get("step_control") == "fixed"
    explicit = out.get("coupling", "explicit") == "explicit"
    for key in _ADDED_SETTINGS:
        if (explicit if key in _COUPLING_SETTINGS else off) or out.get(key) == defaults.get(key):
            out.pop(key, None)
    return out


def _normalised(value):
    """1 and 1.0 are one value (a Real parameter); booleans stay booleans."""
    if isinstance(value, dict):
        return {k: _normalised(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_normalised(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def load_experiment(path: Path | str, overrides: dict[str, Any] | None = None,
                    controller: ControllerSetting | None = None, data: dict | None = None) -> Experiment:
    """Read, expand and check an experiment; raises SystemDescriptionError
    listing every problem before anything runs. With `controller`, its scenario is
    flown by that controller instead (campaign/controllers.py). `data`: the file's
    content already read (read_toml) and changed, e.g. by the benchmark (campaign/benchmark.py)."""
    path = Path(path)
    data = read_toml(path, EXPERIMENT) if data is None else data
    _resolve_design_fmus(data, path)
    sources = python_sources_to_fmus(data)
    replacement = replace_controller(data, controller, str(path)) if controller is not None else None
    if replacement is not None and replacement.setting.source:
        sources["controller"] = replacement.setting.source
    problems: list[str] = []
    for key in overrides or {}:
        _check_key(key, data, "--set", problems)
    _raise(problems, path)
    given = dict(overrides or {})
    overrides = {k: (str(Path(str(v)).resolve()) if k.endswith(".fmu") and not str(v).startswith("@") else v)
                 for k, v in (overrides or {}).items()}
    data = _apply(data, overrides)
    campaign = data.get("campaign", {})
    # not system.name: shared by experiments; the file's own name, made plain, when [campaign] gives none
    name = check_name(str(campaign["name"]), str(path)) if "name" in campaign else plain_name(path.stem)
    if replacement is not None:  # its own folder: the scenario's results under its own controller stay apart
        name = check_name(f"{name}--{re.sub(r'[^A-Za-z0-9._-]', '_', replacement.setting.name)}"[:128])
    plan = _plan(data, problems, replacement)
    settings = _metric_settings(data.get("metrics", {}), problems)
    _raise(problems, path)
    _check_setters(plan, data.get("metrics", {}), settings, problems)
    _raise(problems, path)
    collide = sorted(set(overrides) & (set(plan.swept) | set(plan.links)
                                       | ({plan.seed_param} if plan.replicates > 1 else set())))
    if collide:
        raise SystemDescriptionError([f"--set {k}: the design varies {k}; set it in the design or drop the --set"
                                      for k in collide], str(path))
    runs = _runs(path, data, plan, problems)
    if replacement is not None:
        replacement.points, replacement.runs = len(plan.points) * plan.replicates, len(runs)
    if runs and settings.extra:
        problems += unrecorded(settings.extra, runs[0].spec)
    if problems:
        unique = list(dict.fromkeys(problems))
        raise SystemDescriptionError(unique[:30] + ([f"... and {len(unique) - 30} more"] if len(unique) > 30 else []),
                                     str(path))
    return Experiment(name=name, source=path, data=data, runs=runs, swept=plan.columns(), metric_settings=settings,
                      description=str(campaign.get("description", "")), report=dict(data.get("report", {})),
                      overrides=given, controller=replacement, sources=sources,
                      design_runs=len(plan.points) * plan.replicates,
                      series=bool(campaign.get("series", True)))


def system_of_values(data: dict, values: dict[str, Any]) -> dict:
    """The system description of the run of an experiment's data (as its manifest keeps it) with values."""
    return copy.deepcopy(_apply(data, values))


def key_problems(key: str, data: dict, where: str) -> list[str]:
    """What is wrong with a design-like key (comp.param, master.X, record.interval) of data."""
    problems: list[str] = []
    _check_key(key, data, where, problems)
    return problems


def experiment_of_points(exp: Experiment, points: list[dict[str, Any]],
                         name: str | None = None) -> tuple[Experiment, list[str]]:
    """exp with one run per point instead of its design's (each point a full set of design
    values: e.g. a design point and a trial's values), checked as load_experiment checks a
    design; returns it and each point's run id (equal points share one run)."""
    keys = list(dict.fromkeys(k for point in points for k in point))
    problems: list[str] = []
    for key in keys:
        _check_key(key, exp.data, f"key '{key}'", problems)
    _raise(problems, exp.source)
    ids: list[str] = []
    runs = _runs(exp.source, exp.data, _Plan(points, keys, {}, 1, None, 0), problems, ids)
    if problems:
        raise SystemDescriptionError(list(dict.fromkeys(problems))[:30], str(exp.source))
    return dataclasses.replace(exp, runs=runs, swept=keys, name=name or exp.name, run_columns={},
                               column_fields={}), ids


def _raise(problems: list[str], path: Path) -> None:
    if problems:
        raise SystemDescriptionError(problems, str(path))


def _resolve_design_fmus(data: dict, path: Path) -> None:
    """FMU paths in design.values are relative to the experiment file: make them absolute."""
    design_values = data.get("design", {}).get("values", {}) if isinstance(data.get("design"), dict) else {}
    for key, vals in (design_values.items() if isinstance(design_values, dict) else ()):
        if key.endswith(".fmu") and isinstance(vals, list):
            data["design"]["values"][key] = [v if str(v).startswith("@") or Path(str(v)).is_absolute()
                                             else str((path.parent / str(v)).resolve()) for v in vals]


@dataclass
class _Plan:
    """The design expanded: its points and what each run adds to a point."""
    points: list[dict]
    swept: list[str]
    links: dict[str, str]           # target -> swept source
    replicates: int
    seed_param: str | None
    seed: int

    def columns(self) -> list[str]:
        """The keys a run's values hold, in order: swept, linked, then the replicate seed."""
        return (list(self.swept) + [k for k in self.links if k not in self.swept]
                + ([self.seed_param] if self.replicates > 1 else []))


def _plan(data: dict, problems: list[str], replacement: Replacement | None = None) -> _Plan:
    """Expand the design and check its keys, links, replicates and seed parameter
    (with a replacement controller: the sweeps it cannot take dropped, its own crossed in)."""
    design = data.get("design")
    if design is None:
        points, swept = [{}], []
    else:
        points, swept = expand_design(design, problems)
    design = design or {}
    links = design.get("links", {})
    seed_param = design.get("seed_parameter")
    if replacement is not None and not problems:
        points, swept, links, seed_param = narrow_points(replacement, points, swept, dict(links), seed_param,
                                                         expand_design)
    for key in swept:
        _check_key(key, data, f"design key '{key}'", problems)
    for target, source in links.items():
        _check_key(target, data, "design.links", problems)
        if source not in swept:
            problems.append(f"design.links.{target} = '{source}': '{source}' is not a swept design key")
    replicates = design.get("replicates", 1)
    if isinstance(replicates, bool) or not isinstance(replicates, int) or replicates < 1:
        problems.append(f"design.replicates must be a positive integer, got {replicates!r}")
        replicates = 1
    if replacement is not None and design.get("seed_parameter") and not seed_param:
        replicates = 1  # the replicates varied a parameter the new controller does not have: one run
    if replicates > 1:
        if not seed_param:
            problems.append("design.replicates > 1 needs design.seed_parameter (e.g. \"wind.seed\"): "
                            "otherwise the replicates would be identical runs")
        else:
            _check_key(seed_param, data, "design.seed_parameter", problems)
    seed = design.get("seed", 0)
    return _Plan(points, swept, links, replicates, seed_param, seed)


def _metric_settings(metric_raw: dict, problems: list[str]) -> MetricSettings:
    settings = MetricSettings()
    for key, value in metric_raw.items():
        if not hasattr(settings, key):
            problems.append(f"metrics has no setting '{key}'" + _did_you_mean(key, vars(settings)))
        else:
            setattr(settings, key, value)
    return settings


def _check_setters(plan: _Plan, metric_raw: dict, settings: MetricSettings, problems: list[str]) -> None:
    """No key set twice by the design; every metric setting a number."""
    setters = [*plan.swept, *plan.links, *([plan.seed_param] if plan.replicates > 1 and plan.seed_param else [])]
    twice = sorted({k for k in setters if setters.count(k) > 1})
    if twice:
        problems += [f"design: {k} is set more than once (by design.values, design.links or "
                     "design.seed_parameter); one of them would silently win" for k in twice]
    for key, value in metric_raw.items():
        if key == "extra":
            problems += extra_problems(value)
        elif hasattr(settings, key) and (isinstance(value, bool) or not isinstance(value, (int, float))):
            problems.append(f"metrics.{key} must be a number, got {value!r}")


def _where(at: int, values: dict) -> str:
    """How messages name a run: 'run 3 (wind.w0_x=1.0, ...)'; '' for the one run of a file without a design."""
    return f"run {at} ({', '.join(f'{k}={v!r}' for k, v in values.items())})" if values else ""


# design keys that change a run's structure (its FMUs, time grid, recording); the others set plain values
_STRUCTURAL = ("fmu", "step_multiple", "fmi_version")


def _plain(key: str) -> bool:
    comp, _, var = _partition(key)
    return comp not in ("master", "record") and var not in _STRUCTURAL


_SLOT = "@@windquad-run-value-{}@@"


class _Shared:
    """What the runs of one structure share: the experiment's data, the FMUs, and
    what the first run's full interface check leaves to check per run (the value
    of each plain design key: value_problem, as check_system does) and the run
    id's JSON text cut where those values go (run_id_of's text, hashed the same)."""

    def __init__(self, data: dict, source: Path, spec: SystemSpec, fmus: dict, plain: list[str]) -> None:
        self.data = data
        self.source = source
        self.fmu_paths = {n: c.fmu for n, c in spec.components.items()}
        self.fmu_sha256 = {n: f.sha256 for n, f in fmus.items()}
        self._spec = spec
        self._base_values: dict[str, Any] | None = None
        self.fast = all(self._checkable(k, spec, fmus) for k in plain)
        order = {(n, k): (i, j) for i, (n, c) in enumerate(spec.components.items())
                 for j, k in enumerate(c.parameters)}
        self.checks = sorted(plain, key=lambda k: order.get(_partition(k)[::2], (1 << 30, 0)))
        self._vars = {k: fmus[_partition(k)[0]].variables.get(_partition(k)[2]) for k in plain} \
            if self.fast else {}
        self._structural = {n: structural_values(spec, n, f) for n, f in fmus.items()}
        self._quick = {k: float_interval(var, fmus[_partition(k)[0]].md.fmiVersion)
                       for k, var in self._vars.items()}
        self._fmus = fmus
        self._id_keys: list[str] = []
        self._id_parts = [run_id_text(spec, self.fmu_sha256)]
        self._id_head = None
        if self.fast and plain:
            self._cut_id_text(plain)

    @staticmethod
    def _checkable(key: str, spec: SystemSpec, fmus: dict) -> bool:
        comp, _, name = _partition(key)
        var = fmus[comp].variables.get(name) if comp in fmus else None
        return var is not None and var.causality != "structuralParameter"

    def _cut_id_text(self, plain: list[str]) -> None:
        """run_id_of's text with each plain key's value cut out."""
        template = copy.copy(self._spec)
        template.components = {n: copy.copy(c) for n, c in self._spec.components.items()}
        for i, key in enumerate(plain):
            comp, _, name = _partition(key)
            c = template.components[comp]
            c.parameters = {**c.parameters, name: _SLOT.format(i)}
        text = run_id_text(template, self.fmu_sha256)
        slots = [json.dumps(_SLOT.format(i)) for i in range(len(plain))]
        if any(text.count(slot) != 1 for slot in slots):
            self.fast = False  # a value that looks like a slot: every run is checked in full
            return
        cuts = sorted((text.find(slot), len(slot), key) for slot, key in zip(slots, plain))
        parts, last = [], 0
        for at, width, _ in cuts:
            parts.append(text[last:at])
            last = at + width
        self._id_parts = [*parts, text[last:]]
        self._id_keys = [key for _, _, key in cuts]

    def problems(self, values: dict) -> list[str]:
        """check_system's problems of a run of this structure (its full check found none in the first)."""
        out = []
        for key in self.checks:
            value, quick = values[key], self._quick[key]
            if quick is not None and type(value) is float and quick[0] <= value <= quick[1]:
                continue  # a finite float in range: value_problem would find nothing
            comp, _, name = _partition(key)
            fmu = self._fmus[comp]
            problem = value_problem(key, self._vars[key], values[key], fmu.md.fmiVersion,
                                    self._structural[comp])
            if problem:
                out.append(problem)
        return out

    @functools.cached_property
    def check_key(self) -> str:
        """A name for this structure with its checked values left out: the runs
        that share it differ only in values problems() has checked, so a worker
        that checked one of them in full need not check the others again ("":
        every run of it was checked in full, and a worker checks it in full)."""
        if not self.fast:
            return ""
        text = "\x00".join([*self._id_parts, *self.checks,
                             json.dumps(asdict(self._spec.master), sort_keys=True, default=str)])
        return hashlib.sha256(text.encode()).hexdigest()

    def run_id(self, values: dict) -> str:
        if self._id_head is None:
            self._id_head = hashlib.sha256(self._id_parts[0].encode())
        pieces = []
        for key, part in zip(self._id_keys, self._id_parts[1:]):
            value = values[key]
            # json.dumps writes a finite float as repr() does
            text = repr(value) if type(value) is float and math.isfinite(value) else \
                json.dumps(_normalised(value), sort_keys=True, default=str)
            pieces += [text, part]
        digest = self._id_head.copy()  # the text up to the first value is hashed once
        digest.update("".join(pieces).encode())
        return digest.hexdigest()[:16]

    def effective_values(self, run: Run) -> dict[str, Any]:
        if not self.fast:
            spec = run.spec
            return {**effective_values(spec, self._fmus), **setting_values(spec)}
        if self._base_values is None:
            self._base_values = {**effective_values(self._spec, self._fmus), **setting_values(self._spec)}
        out = dict(self._base_values)
        for key, value in run.values.items():
            var = self._vars.get(key)
            out[key] = typed_value(var, value) if var is not None else value
        return out


def _runs(path: Path, data: dict, plan: _Plan, problems: list[str], ids: list | None = None) -> list[Run]:
    """Every point x replicate as a checked Run; a run equal to an earlier one is dropped.
    The first run of each structure goes through the full interface check; the
    others of it only check their plain values (what else the check looks at
    they share)."""
    base_seed = int(plan.seed)
    runs: list[Run] = []
    found: dict[str, list[tuple[int, str]]] = {}  # a problem -> the runs (index, values) that have it
    seen: dict[str, int] = {}
    counter = itertools.count()
    plain = [k for k in plan.columns() if _plain(k)]
    structural = [k for k in plan.columns() if not _plain(k)]
    structures: dict[str, _Shared] = {}
    for point in plan.points:
        for rep in range(plan.replicates):
            values = dict(point)
            for target, source in plan.links.items():
                values[target] = point[source]
            if plan.replicates > 1:
                values[plan.seed_param] = base_seed * 1000 + rep + 1
            index = next(counter)
            structure = json.dumps([values[k] for k in structural], default=str) if structural else ""
            shared = structures.get(structure)
            if shared is not None:
                run_problems, rid = shared.problems(values), None
            else:
                run_problems, shared, rid = _full_check(path, data, values, index, plain)
                if shared is not None and shared.fast:
                    structures[structure] = shared
            if run_problems:
                _found(found, run_problems, index, _where(index, values))
                continue
            rid = rid or shared.run_id(values)
            if ids is not None:
                ids.append(rid)  # the point's run, also when an earlier point is the same run
            if rid in seen:
                continue  # the same run twice (e.g. a swept value equal to another): run it once
            seen[rid] = len(runs)
            runs.append(Run(len(runs), rid, values, rep, shared, index))
        if len(found) > 20:
            break
    total = len(plan.points) * plan.replicates
    for problem, where in found.items():
        problems.append(_in_runs(problem, where, total))
    return runs


def _full_check(path: Path, data: dict, values: dict, index: int,
                plain: list[str]) -> tuple[list[str], _Shared | None, str | None]:
    """A run parsed and fully checked: (problems, its _Shared, its run id)."""
    where = _where(index, values)
    try:
        spec = parse_system(_apply(data, values), f"{path} {where}".rstrip())
    except SystemDescriptionError as exc:
        return list(exc.problems), None, None
    run_problems, fmus = check_system(spec)
    if run_problems:
        return run_problems, None, None
    shared = _Shared(data, path, spec, fmus, plain)
    return [], shared, run_id_of(spec, shared.fmu_sha256)


def _found(found: dict[str, list[tuple[int, str]]], problems: list[str], index: int, where: str) -> None:
    for p in problems:
        found.setdefault(p, []).append((index, where))


def _in_runs(problem: str, where: list[tuple[int, str]], total: int) -> str:
    """A problem once, with the runs that have it: 'run 3 (k=v): ...' for one run,
    'in runs 0-30 (all 31): ...' or 'in runs 0-4, 9 (6 of 31): ...' for several."""
    indices = sorted({i for i, _ in where})  # a problem found twice in one run (a doubled driver) counts once
    if len(indices) == 1:
        return f"{where[0][1]}: {problem}" if where[0][1] else problem
    spans, start = [], indices[0]
    for prev, cur in zip(indices, [*indices[1:], None]):
        if cur != prev + 1:
            spans.append(f"{start}" if start == prev else f"{start}-{prev}")
            start = cur
    shown = ", ".join(spans[:MAX_SPANS]) + (", ..." if len(spans) > MAX_SPANS else "")
    count = f"all {total}" if len(indices) == total else f"{len(indices)} of {total}"
    return f"in runs {shown} ({count}): {problem}"


MAX_SPANS = 10  # a message names at most this many spans of runs
