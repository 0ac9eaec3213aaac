"""Experiments: a system (by `extends` of the shared wiring) plus parameter
overrides plus a design, expanded into runs with content-hash run ids.

    [design]
    method = "grid"        # grid | zip | random | lhs | sobol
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

import difflib
import hashlib
import itertools
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SystemDescriptionError
from ..master.checks import check_system
from ..master.schema import INTEGER, NUMBER, STRING, SYSTEM, VALUE, ListOf, MapOf, Table
from ..master.system import MasterSettings, SystemSpec, merge, parse_system, read_toml
from .folder import check_name
from .metrics import MetricSettings

METHODS = ("grid", "zip", "random", "lhs", "sobol")

# The tables an experiment adds to a system file (master/schema.py declares the system's).
EXPERIMENT = SYSTEM.extended(
    campaign=Table({"name": STRING, "description": STRING}),
    design=Table({
        "method": STRING, "samples": INTEGER, "seed": INTEGER, "replicates": INTEGER, "seed_parameter": STRING,
        "values": MapOf(ListOf(VALUE), "lists of values"),
        "ranges": MapOf(ListOf(NUMBER, "[low, high] numbers"), "[low, high] ranges"),
        "links": MapOf(STRING, "'comp.param' names"),
    }),
    metrics=Table({name: NUMBER for name in MetricSettings.__dataclass_fields__}),
    report=Table({"selected_runs": ListOf(STRING, "run ids")}),
)


@dataclass
class Run:
    index: int
    run_id: str
    values: dict[str, Any]          # the design's values for this run (comp.param -> value)
    replicate: int
    data: dict                      # the merged system description of this run
    spec: SystemSpec
    fmu_sha256: dict[str, str] = field(default_factory=dict)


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


def _nested(key: str, value: Any) -> dict:
    """'controller.K_s_x' -> {'components': {'controller': {'parameters': {'K_s_x': v}}}}"""
    comp, _, var = key.partition(".")
    if comp in ("master", "record"):
        return {comp: {var: value}}
    if var == "fmu":
        return {"components": {comp: {"fmu": str(value)}}}
    if var in ("step_multiple", "fmi_version"):
        return {"components": {comp: {var: value}}}
    return {"components": {comp: {"parameters": {var: value}}}}


def _apply(data: dict, values: dict[str, Any]) -> dict:
    out = data
    for key, value in values.items():
        out = merge(out, _nested(key, value))
    return out


def _check_key(key: str, data: dict, where: str, problems: list[str]) -> None:
    comp, dot, var = key.partition(".")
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


def _samples(method: str, ranges: dict[str, list], n: int, seed: int, problems: list[str]) -> list[dict]:
    from scipy.stats import qmc

    keys = list(ranges)
    lows, highs = [], []
    for key in keys:
        r = ranges[key]
        if (not isinstance(r, list) or len(r) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                                          for v in r)):
            problems.append(f"design.ranges.{key} must be [low, high] numbers, got {r!r}")
            return []
        if r[0] > r[1]:
            problems.append(f"design.ranges.{key} = {r}: low {r[0]} is greater than high {r[1]}")
            return []
        lows.append(float(r[0]))
        highs.append(float(r[1]))
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        problems.append(f"design.samples must be a positive integer for method '{method}', got {n!r}")
        return []
    d = len(keys)
    if method == "random":
        unit = np.random.default_rng(seed).random((n, d))
    elif method == "lhs":
        unit = qmc.LatinHypercube(d=d, seed=seed).random(n)
    else:
        unit = qmc.Sobol(d=d, scramble=True, seed=seed).random(n)  # n not a power of 2 loses balance; scipy warns
    points = qmc.scale(unit, lows, highs) if d else unit
    return [{k: float(p[i]) for i, k in enumerate(keys)} for p in points]


def expand_design(design: dict, problems: list[str]) -> tuple[list[dict], list[str]]:
    """The design's points (without replicates) and the swept keys."""
    method = design.get("method", "grid")
    if method not in METHODS:
        problems.append(f"design.method must be one of {METHODS}, got {method!r}")
        return [], []
    unknown = set(design) - {"method", "samples", "seed", "replicates", "seed_parameter", "values", "ranges",
                             "links"}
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
            problems.append(f"design.ranges is for random/lhs/sobol; method '{method}' takes design.values")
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
    return _samples(method, ranges, design.get("samples"), int(design.get("seed", 0)), problems), list(ranges)


def run_id_of(spec: SystemSpec, fmu_sha256: dict[str, str]) -> str:
    """Content hash of what determines a run's result: every component's FMU
    (sha256) and values, the connections, the master settings and the recording."""
    content = {
        "components": {n: {"fmu": fmu_sha256[n], "values": c.parameters, "step_multiple": c.step_multiple,
                           **({"sampled": c.sampled} if c.sampled is not None else {})}  # it fixes the order
                       for n, c in sorted(spec.components.items())},
        "connections": sorted(str(c) for c in spec.connections),
        "master": _hashed_master(spec.master),
        "record": [str(e) for e in spec.record],
        "interval": spec.output_interval,
    }
    text = json.dumps(_normalised(content), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# Master settings added after run ids were first pinned: hashed only when they change
# something, so a run that does not use them keeps its id. While neither the error
# estimate nor the adaptive step is on, none of them changes anything.
_ADDED_SETTINGS = ("error_estimate", "error_order", "error_series", "step_parameters", "step_control", "tolerance",
                   "error_variables")


def _hashed_master(master) -> dict:
    out = asdict(master)
    defaults = asdict(type(master)())
    off = out.get("error_estimate") == "none" and out.get("step_control") == "fixed"
    for key in _ADDED_SETTINGS:
        if off or out.get(key) == defaults.get(key):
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


def load_experiment(path: Path | str, overrides: dict[str, Any] | None = None) -> Experiment:
    """Read, expand and check an experiment; raises SystemDescriptionError
    listing every problem before anything runs."""
    path = Path(path)
    data = read_toml(path, EXPERIMENT)
    _resolve_design_fmus(data, path)
    problems: list[str] = []
    for key in overrides or {}:
        _check_key(key, data, "--set", problems)
    _raise(problems, path)
    given = dict(overrides or {})
    overrides = {k: (str(Path(str(v)).resolve()) if k.endswith(".fmu") and not str(v).startswith("@") else v)
                 for k, v in (overrides or {}).items()}
    data = _apply(data, overrides)
    campaign = data.get("campaign", {})
    name = check_name(str(campaign.get("name", path.stem)), str(path))  # not system.name: shared by experiments
    plan = _plan(data, problems)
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
    if problems:
        unique = list(dict.fromkeys(problems))
        raise SystemDescriptionError(unique[:30] + ([f"... and {len(unique) - 30} more"] if len(unique) > 30 else []),
                                     str(path))
    return Experiment(name=name, source=path, data=data, runs=runs, swept=plan.columns(), metric_settings=settings,
                      description=str(campaign.get("description", "")), report=dict(data.get("report", {})),
                      overrides=given)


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


def _plan(data: dict, problems: list[str]) -> _Plan:
    """Expand the design and check its keys, links, replicates and seed parameter."""
    design = data.get("design")
    if design is None:
        points, swept = [{}], []
    else:
        points, swept = expand_design(design, problems)
    design = design or {}
    for key in swept:
        _check_key(key, data, f"design key '{key}'", problems)
    links = design.get("links", {})
    for target, source in links.items():
        _check_key(target, data, "design.links", problems)
        if source not in swept:
            problems.append(f"design.links.{target} = '{source}': '{source}' is not a swept design key")
    replicates = design.get("replicates", 1)
    if isinstance(replicates, bool) or not isinstance(replicates, int) or replicates < 1:
        problems.append(f"design.replicates must be a positive integer, got {replicates!r}")
        replicates = 1
    seed_param = design.get("seed_parameter")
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
        if hasattr(settings, key) and (isinstance(value, bool) or not isinstance(value, (int, float))):
            problems.append(f"metrics.{key} must be a number, got {value!r}")


def _runs(path: Path, data: dict, plan: _Plan, problems: list[str]) -> list[Run]:
    """Every point x replicate as a checked Run; a run equal to an earlier one is dropped."""
    base_seed = int(plan.seed)
    runs: list[Run] = []
    seen: dict[str, int] = {}
    counter = itertools.count()
    for point in plan.points:
        for rep in range(plan.replicates):
            values = dict(point)
            for target, source in plan.links.items():
                values[target] = point[source]
            if plan.replicates > 1:
                values[plan.seed_param] = base_seed * 1000 + rep + 1
            run_data = _apply(data, values)
            index = next(counter)
            # the file alone names an experiment without a design: it is its one run
            where = f"run {index} ({', '.join(f'{k}={v!r}' for k, v in values.items())})" if values else ""
            try:
                spec = parse_system(run_data, f"{path} {where}".rstrip())
            except SystemDescriptionError as exc:
                problems.extend(f"{where}: {p}" if where else p for p in exc.problems)
                continue
            run_problems, fmus = check_system(spec)
            if run_problems:
                problems.extend(f"{where}: {p}" if where else p for p in run_problems)
                continue
            shas = {n: f.sha256 for n, f in fmus.items()}
            rid = run_id_of(spec, shas)
            if rid in seen:
                continue  # the same run twice (e.g. a swept value equal to another): run it once
            seen[rid] = len(runs)
            runs.append(Run(index=len(runs), run_id=rid, values=values, replicate=rep, data=run_data, spec=spec,
                            fmu_sha256=shas))
            if len(problems) > 20:
                break
    return runs
